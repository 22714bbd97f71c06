"""The per-trial metrics: computed once when a trial ends (``study.sim.measures``), stored with
the trial's row, exported as columns of the trials table after its fixed columns, and read by
the analysis (the secondary outcomes). Name -> unit (``count`` for whole numbers)."""
from __future__ import annotations

#: Every exported per-trial metric, in the trials table's column order.
TRIAL_METRICS: dict[str, str] = {
    "drops": "count",
    "regrasps": "count",
    "orientation_corrections": "count",
    "grasp_failures": "count",
    "grasp_orientation_error_rad": "rad",
    "path_length_m": "m",
    "idle_time_s": "s",
    "rcm_error_max_mm": "mm",
    "assist_fraction": "0-1",
}
#: The metrics the report analyses as secondary outcomes, and that ``study import`` checks when
#: a trials table carries them.
SECONDARY_OUTCOMES: tuple[str, ...] = ("drops", "regrasps", "grasp_orientation_error_rad",
                                       "path_length_m")
