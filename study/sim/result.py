"""A trial's result, typed: what the simulation returns and the trial file stores.

:class:`TrialResult` holds every manifest entry of the trial file as a typed field, and the
arrays. Its :attr:`~TrialResult.manifest` is the trial file's manifest (without the entries the
writer adds: schema, version, checksum, array names), so ``study.trialfile.write_trial`` writes a
result as it writes a :class:`study.trialfile.TrialRecord`. :func:`read_result` (or
:meth:`TrialResult.from_record` on what ``read_trial`` returns) rebuilds a result from a file;
``read_trial`` itself keeps returning the file's plain :class:`~study.trialfile.TrialRecord`.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from contracts.kinematics import KINEMATIC_FIELDS, KINEMATIC_UNITS
from contracts.labels import vocabulary
from contracts.outcomes import Outcome
from study.sim.recorder import EVENT_NAMES
from study.trialfile import TrialRecord, read_trial

UNITS = {"time": "s", "length": "m", "angle": "rad"}
#: Manifest entries the trial file's writer adds; not part of the result.
FILE_KEYS = ("schema", "schema_version", "checksum_sha256", "arrays")


@dataclass(frozen=True)
class TrialResult:
    """One trial: what it was, how it ended, what it measured, and its arrays.

    Times are simulated seconds unless named ``wall``; lengths in metres.
    """

    trial_id: str
    seed: int
    condition: str
    trial_index: int
    #: left (origin) and right (target) peg indices and their board positions (x, y), m
    origin: int
    target: int
    origin_xy: tuple[float, float]
    target_xy: tuple[float, float]
    outcome: Outcome
    #: first operator motion to task complete; None unless a success
    completion_time_s: Optional[float]
    t_first_motion_s: Optional[float]
    duration_s: float
    wall_time_s: float
    #: simulated / wall seconds (None without wall time)
    realtime_factor: Optional[float]
    paced_realtime: bool
    #: ``[start, end]`` simulated times that fell below real time (paced trials)
    below_realtime_stretches_s: list[list[float]]
    #: None for a trial without a control step
    rcm_error_max_m: Optional[float]
    tip_error_max_m: Optional[float]
    drops: int
    grasp_attempts: int
    grasp_failures: int
    #: one entry per grasp attempt (``study.sim.apparatus``)
    grasp_log: list[dict]
    operator_stats: dict
    #: the assistance settings (``study.sim.config.AssistanceConfig`` as a dict)
    assistance: dict
    #: ``[t, from, to]`` of each true transition (to -1: done)
    segment_transitions: list[list]
    kinematics_hz: float
    frames_hz: Optional[float]
    physics_hz: float
    #: ``(height, width)`` of the frames kept; None without frames
    frame_size: Optional[tuple[int, int]]
    software: dict
    extra: dict = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    vocabulary: dict = field(default_factory=vocabulary)
    kinematic_fields: tuple[str, ...] = KINEMATIC_FIELDS
    kinematic_units: tuple[str, ...] = KINEMATIC_UNITS
    units: dict = field(default_factory=lambda: dict(UNITS))
    event_names: tuple[str, ...] = EVENT_NAMES

    @property
    def n_steps(self) -> int:
        """Control steps recorded."""
        return len(self.arrays["t"])

    @property
    def frames(self) -> Optional[np.ndarray]:
        """The endoscope frames, None when they were not kept."""
        return self.arrays.get("frames")

    @property
    def segments(self) -> list[str]:
        """Segment names by id."""
        return list(self.vocabulary["segments"])

    def events(self) -> list[tuple[float, str]]:
        """``(time, name)`` of every event, in order."""
        return [(float(t), self.event_names[int(c)])
                for t, c in zip(self.arrays["event_t"], self.arrays["event_code"])]

    @property
    def manifest(self) -> dict[str, Any]:
        """The trial file's manifest (plain JSON data), without the writer's entries."""
        return {
            "trial_id": self.trial_id,
            "seed": self.seed,
            "condition": self.condition,
            "trial_index": self.trial_index,
            "pegs": {"origin": self.origin, "target": self.target,
                     "origin_xy": list(self.origin_xy), "target_xy": list(self.target_xy)},
            "vocabulary": self.vocabulary,
            "rates": {"kinematics_hz": self.kinematics_hz, "frames_hz": self.frames_hz,
                      "physics_hz": self.physics_hz},
            "frame_size": None if self.frame_size is None else list(self.frame_size),
            "kinematic_fields": list(self.kinematic_fields),
            "kinematic_units": list(self.kinematic_units),
            "units": self.units,
            "event_names": list(self.event_names),
            "outcome": self.outcome.to_dict(),
            "completion_time_s": self.completion_time_s,
            "t_first_motion_s": self.t_first_motion_s,
            "duration_s": self.duration_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "paced_realtime": self.paced_realtime,
            "below_realtime_stretches_s": self.below_realtime_stretches_s,
            "rcm_error_max_m": self.rcm_error_max_m,
            "tip_error_max_m": self.tip_error_max_m,
            "drops": self.drops,
            "grasp_attempts": self.grasp_attempts,
            "grasp_failures": self.grasp_failures,
            "grasp_log": self.grasp_log,
            "operator_stats": self.operator_stats,
            "assistance": self.assistance,
            "segment_transitions": self.segment_transitions,
            "software": self.software,
            **({"extra": self.extra} if self.extra else {}),
        }

    def to_record(self) -> TrialRecord:
        """The result as the trial file's plain record (manifest and arrays)."""
        return TrialRecord(manifest=self.manifest, arrays=self.arrays)

    @classmethod
    def from_record(cls, record: TrialRecord) -> "TrialResult":
        """Rebuild a result from a trial file's record (``study.trialfile.read_trial``).

        Parameters
        ----------
        record : TrialRecord
            The manifest and arrays of a trial file.

        Returns
        -------
        TrialResult
            Its :attr:`manifest` equals the file's, less :data:`FILE_KEYS`.
        """
        m = record.manifest
        pegs, rates = m["pegs"], m["rates"]
        return cls(
            trial_id=m["trial_id"], seed=m["seed"], condition=m["condition"],
            trial_index=m["trial_index"], origin=pegs["origin"], target=pegs["target"],
            origin_xy=tuple(pegs["origin_xy"]), target_xy=tuple(pegs["target_xy"]),
            outcome=Outcome.from_dict(m["outcome"]),
            completion_time_s=m["completion_time_s"], t_first_motion_s=m["t_first_motion_s"],
            duration_s=m["duration_s"], wall_time_s=m["wall_time_s"],
            realtime_factor=m["realtime_factor"], paced_realtime=m["paced_realtime"],
            below_realtime_stretches_s=m["below_realtime_stretches_s"],
            rcm_error_max_m=m["rcm_error_max_m"], tip_error_max_m=m["tip_error_max_m"],
            drops=m["drops"], grasp_attempts=m["grasp_attempts"],
            grasp_failures=m["grasp_failures"], grasp_log=m["grasp_log"],
            operator_stats=m["operator_stats"], assistance=m["assistance"],
            segment_transitions=m["segment_transitions"],
            kinematics_hz=rates["kinematics_hz"], frames_hz=rates["frames_hz"],
            physics_hz=rates["physics_hz"],
            frame_size=None if m["frame_size"] is None else tuple(m["frame_size"]),
            software=m["software"], extra=m.get("extra", {}), arrays=record.arrays,
            vocabulary=m["vocabulary"], kinematic_fields=tuple(m["kinematic_fields"]),
            kinematic_units=tuple(m["kinematic_units"]), units=m["units"],
            event_names=tuple(m["event_names"]))


def read_result(path: str | os.PathLike, *, verify: bool = True,
                skip: tuple[str, ...] = ()) -> TrialResult:
    """Read a trial file as a :class:`TrialResult`.

    Parameters
    ----------
    path : path-like
        The ``.trial.zip`` file.
    verify, skip
        As ``study.trialfile.read_trial``.

    Returns
    -------
    TrialResult
    """
    return TrialResult.from_record(read_trial(path, verify=verify, skip=skip))
