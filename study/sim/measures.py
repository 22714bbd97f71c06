"""Every per-trial measure, computed once when the trial ends and stored with its record (the
trial row's metrics): the report's secondary outcomes, what the synthetic NASA-TLX model reads,
and the closed-loop segmentation measures (:mod:`study.closed_loop`)."""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from study.sim.activations import DEFAULT_TOLERANCE_S, ClosedLoopMeasures
from study.sim.result import TrialResult


@dataclass(frozen=True)
class TrialMeasures:
    """One trial's measures.

    ``regrasps`` counts regrasps and replacements of the tube; ``grasp_orientation_error_rad`` is
    the mean approach error of the valid grasps (None without one); ``assist_fraction`` the
    fraction of control steps the assistance overrode the orientation.
    """

    orientation_corrections: int
    regrasps: int
    drops: int
    grasp_failures: int
    grasp_orientation_error_rad: Optional[float]
    path_length_m: float
    rcm_error_max_mm: float
    assist_fraction: float
    duration_s: float
    closed_loop: ClosedLoopMeasures

    def to_dict(self) -> dict:
        """As stored in the trial row's metrics (plain JSON; ``closed_loop`` nested, with its
        tolerance)."""
        d = asdict(self)
        d["closed_loop"] = self.closed_loop.to_json()
        return d


def trial_measures(result: TrialResult,
                   tolerance_s: float = DEFAULT_TOLERANCE_S) -> TrialMeasures:
    """The measures of a finished trial.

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
    a, stats = result.arrays, result.operator_stats
    pos = a["kinematics"][:, :3]
    path = float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))) if len(pos) > 1 else 0.0
    grasps = [g for g in result.grasp_log if g["valid"]]
    grasp_err = float(np.mean([g["approach_error_rad"] for g in grasps])) if grasps else None
    return TrialMeasures(
        orientation_corrections=int(stats.get("orientation_corrections", 0)),
        regrasps=int(stats.get("regrasps", 0)) + int(stats.get("replacements", 0)),
        drops=int(result.drops),
        grasp_failures=int(result.grasp_failures),
        grasp_orientation_error_rad=grasp_err,
        path_length_m=path,
        rcm_error_max_mm=1000.0 * float(result.rcm_error_max_m or 0.0),
        assist_fraction=float(np.mean(a["assist_active"])) if len(a["assist_active"]) else 0.0,
        duration_s=float(result.duration_s),
        closed_loop=ClosedLoopMeasures.of(a, tolerance_s))
