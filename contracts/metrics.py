"""The per-trial metrics: computed once when a trial ends (``study.sim.measures``), stored with
the trial's row, exported as columns of the trials table after its fixed columns, and read by
the analysis (the secondary outcomes). Name -> unit (``count`` for whole numbers). And the
study's primary outcomes, which the report, ``study power`` and ``study calibrate`` test."""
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

#: The primary outcome measured per trial: its completion time.
PRIMARY_TIME = "completion_time_s"
#: The workload measures of a NASA-TLX form: the weighted workload of a weighted form, the raw
#: TLX of a raw one (``contracts.tlx_form.TlxFormSpec.workload_measure``).
WORKLOAD_MEASURES: tuple[str, ...] = ("wwl", "raw_tlx")
#: The primary outcomes with the default (weighted) form; a raw form puts ``raw_tlx`` in the
#: place of ``wwl``.
PRIMARY_MEASURES: tuple[str, ...] = (PRIMARY_TIME, "wwl")
#: Every measure that can be a primary outcome, whatever the form.
PRIMARY_FAMILY: tuple[str, ...] = (PRIMARY_TIME,) + WORKLOAD_MEASURES
