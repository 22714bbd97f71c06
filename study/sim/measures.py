"""Every per-trial measure, computed once when the trial ends and stored with its record (the
trial row's metrics): the report's secondary outcomes, what the synthetic NASA-TLX model reads,
and the closed-loop segmentation measures (:mod:`study.closed_loop`).

Every measure comes from the recording the apparatus keeps for every operator alike (the 50 Hz
kinematics, the assistance flag, the labels and the event log of :mod:`study.sim.recorder`),
never from an operator's own bookkeeping (``operator_stats``): a person at the keyboard, the
gamepad or over the network is measured exactly as the synthetic operator is. The definitions
(thresholds below, as named constants; ``docs/data-dictionary.md`` states them):

- **movement**: a maximal run of samples in which the tool moves (angular speed above
  :data:`MOVING_ANGULAR_SPEED` or tip speed above :data:`MOVING_TIP_SPEED`), pauses of at most
  :data:`MOVEMENT_GAP_S` bridged, and the assistance not overriding the orientation
  (``assist_active == 0``: a sample the assistance drives splits or ends a movement).
- **orientation correction**: a movement whose orientation at its end differs from that at its
  start (the sample before it) by at least :data:`CORRECTION_MIN_DEG`.
- **grasp failure**: a ``grasp_failed`` event (jaws closed without capturing the tube).
- **regrasp**: a grasp attempt (``grasp`` or ``grasp_failed`` event) after the first successful
  ``grasp`` of the same half of the task (half 1: segments 0-4, half 2: segments 5-8, from the
  label at the event): a pick-up after a drop or to re-place the tube, or a new grip.
- **drop**: a ``drop`` event.
- **path length**: the summed distance between consecutive tip samples.
- **idle time**: the time, from the first motion on, in samples whose tip speed is below
  :data:`IDLE_TIP_SPEED`, whose jaw speed is below :data:`IDLE_JAW_SPEED` and, unless the
  assistance drives the orientation, whose angular speed is below :data:`IDLE_ANGULAR_SPEED`.

:data:`MEASURES_VERSION` is stored with them; a stored row without it (a trial recorded before
these definitions) has its measures recomputed from its trial file where it is read
(:mod:`study.measures_read`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from study.sim.activations import DEFAULT_TOLERANCE_S, ClosedLoopMeasures
from study.sim.result import TrialResult

#: The version of the definitions below, stored as ``measures_version`` in a trial's metrics.
MEASURES_VERSION = 2
#: A tool turning faster than this (rad/s) is moving.
MOVING_ANGULAR_SPEED = 0.02
#: A tip faster than this (m/s) is moving.
MOVING_TIP_SPEED = 0.001
#: Pauses this short (s) do not end a movement.
MOVEMENT_GAP_S = 0.1
#: A movement that turns the tool at least this much (deg, start to end) is an orientation
#: correction (the synthetic operator corrects an error it sees above 7 deg at skill 1).
CORRECTION_MIN_DEG = 10.0
#: Idle: tip slower than this (m/s) ...
IDLE_TIP_SPEED = 0.002
#: ... jaws slower than this (rad/s) ...
IDLE_JAW_SPEED = 0.05
#: ... and the tool turning slower than this (rad/s) unless the assistance turns it.
IDLE_ANGULAR_SPEED = 0.05
#: The first segment of the task's second half (reach_right).
SECOND_HALF_FROM = 5


@dataclass(frozen=True)
class TrialMeasures:
    """One trial's measures (the definitions of :mod:`study.sim.measures`).

    ``grasp_orientation_error_rad`` is the mean approach error of the valid grasps (None without
    one); ``assist_fraction`` the fraction of control steps the assistance overrode the
    orientation.
    """

    orientation_corrections: int
    regrasps: int
    drops: int
    grasp_failures: int
    grasp_orientation_error_rad: Optional[float]
    path_length_m: float
    idle_time_s: float
    rcm_error_max_mm: float
    assist_fraction: float
    duration_s: float
    closed_loop: ClosedLoopMeasures
    measures_version: int = MEASURES_VERSION

    def to_dict(self) -> dict:
        """As stored in the trial row's metrics (plain JSON; ``closed_loop`` nested, with its
        tolerance)."""
        d = asdict(self)
        d["closed_loop"] = self.closed_loop.to_json()
        return d


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` of each maximal run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _bridge(mask: np.ndarray, max_gap: int) -> np.ndarray:
    """``mask`` with inner runs of False of at most ``max_gap`` samples filled."""
    out = mask.copy()
    for a, b in _runs(~mask):
        if a > 0 and b < len(mask) and b - a <= max_gap:
            out[a:b] = True
    return out


def _angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """The rotation angle between two unit quaternions (wxyz), rad."""
    d = abs(float(np.dot(q1, q2))) / (np.linalg.norm(q1) * np.linalg.norm(q2) + 1e-300)
    return 2.0 * float(np.arccos(min(1.0, d)))


def _dt(t: np.ndarray, hz: float) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else 1.0 / hz


def movements(result: TrialResult) -> list[tuple[int, int]]:
    """``[start, end)`` sample indices of the trial's movements (not driven by the assistance)."""
    a = result.arrays
    k = a["kinematics"]
    if not len(k):
        return []
    w = np.linalg.norm(k[:, 6:9], axis=1)
    v = np.linalg.norm(k[:, 3:6], axis=1)
    gap = int(round(MOVEMENT_GAP_S / _dt(a["t"], result.kinematics_hz)))
    moving = _bridge((w > MOVING_ANGULAR_SPEED) | (v > MOVING_TIP_SPEED), gap)
    return _runs(moving & (np.asarray(a["assist_active"]) == 0))


def orientation_corrections(result: TrialResult) -> int:
    """Movements that turn the tool by at least :data:`CORRECTION_MIN_DEG`."""
    q = result.arrays["kinematics"][:, 9:13]
    lim = np.deg2rad(CORRECTION_MIN_DEG)
    return sum(1 for s, e in movements(result) if _angle(q[max(s - 1, 0)], q[e - 1]) >= lim)


def _half(result: TrialResult, t: float) -> int:
    """0 or 1: the half of the task the label at time ``t`` belongs to."""
    ts, labels = result.arrays["t"], result.arrays["labels"]
    if not len(ts):
        return 0
    i = min(int(np.searchsorted(ts, t - 1e-9)), len(ts) - 1)
    return int(labels[i] >= SECOND_HALF_FROM)


def regrasps(result: TrialResult) -> int:
    """Grasp attempts after the first successful grasp of the same half of the task."""
    grasped = [False, False]
    n = 0
    for t, name in result.events():
        if name not in ("grasp", "grasp_failed"):
            continue
        h = _half(result, t)
        if grasped[h]:
            n += 1
        if name == "grasp":
            grasped[h] = True
    return n


def idle_time_s(result: TrialResult) -> float:
    """Seconds from the first motion on with the tip, the jaws and (unassisted) the tool still."""
    a = result.arrays
    t, k = a["t"], a["kinematics"]
    starts = [te for te, name in result.events() if name == "first_motion"]
    if len(t) < 2 or not starts:
        return 0.0
    dt = _dt(t, result.kinematics_hz)
    v = np.linalg.norm(k[:, 3:6], axis=1)
    w = np.linalg.norm(k[:, 6:9], axis=1)
    jaw = np.abs(np.gradient(k[:, 13], t))
    assisted = np.asarray(a["assist_active"]) != 0
    idle = ((v < IDLE_TIP_SPEED) & (jaw < IDLE_JAW_SPEED)
            & ((w < IDLE_ANGULAR_SPEED) | assisted) & (t > starts[0]))
    return float(np.count_nonzero(idle) * dt)


def trial_measures(result: TrialResult,
                   tolerance_s: float = DEFAULT_TOLERANCE_S) -> TrialMeasures:
    """The measures of a finished trial, from its recording alone.

    Parameters
    ----------
    result : TrialResult
        The trial (from :func:`study.sim.episode.run_episode`, or rebuilt from its file).
    tolerance_s : float
        The transition tolerance of the closed-loop measures, s (the study's,
        :func:`study.closed_loop.study_tolerance`).

    Returns
    -------
    TrialMeasures
    """
    a = result.arrays
    pos = a["kinematics"][:, :3]
    path = float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))) if len(pos) > 1 else 0.0
    grasps = [g for g in result.grasp_log if g["valid"]]
    grasp_err = float(np.mean([g["approach_error_rad"] for g in grasps])) if grasps else None
    names = [name for _, name in result.events()]
    return TrialMeasures(
        orientation_corrections=orientation_corrections(result),
        regrasps=regrasps(result),
        drops=names.count("drop"),
        grasp_failures=names.count("grasp_failed"),
        grasp_orientation_error_rad=grasp_err,
        path_length_m=path,
        idle_time_s=idle_time_s(result),
        rcm_error_max_mm=1000.0 * float(result.rcm_error_max_m or 0.0),
        assist_fraction=float(np.mean(a["assist_active"])) if len(a["assist_active"]) else 0.0,
        duration_s=float(result.duration_s),
        closed_loop=ClosedLoopMeasures.of(a, tolerance_s))
