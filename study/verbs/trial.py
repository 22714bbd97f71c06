"""Run one trial of the apparatus and write its trial file into ``out``.

Pick the pegs (``origin`` left, ``target`` right), the operator's seed and practice level, and the
assistance (``assistance=none|oracle|placebo|wrong_target``; ``assist`` driven by a segmenter needs
a model). Prints the outcome, completion time and the RCM error; an existing file is never
overwritten.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import MISSING

from study.config.schema import MAX_SEED
from study.errors import UserError
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.sim.operators.config import DeviceOperatorConfig
from study.trialfile import SUFFIX, write_trial


@dataclass
class TrialVerbConfig:
    """``study trial``: one trial of the apparatus, written as a trial file."""

    apparatus: ApparatusConfig = MISSING
    operator: Any = MISSING
    assistance: AssistanceConfig = MISSING
    #: Left peg the tube starts on (an index into apparatus.board's left pegs).
    origin: int = 0
    #: Right peg it goes to (an index into apparatus.board's right pegs).
    target: int = 0
    #: The operator's noise seed, 0..2**32-1.
    seed: int = 0
    #: How many trials the operator has done before (learning), 0..100000.
    trial_index: int = 0
    #: Output folder of the trial file.
    out: str = "trials"

    def __post_init__(self) -> None:
        from contracts.errors import require

        n_left = len(self.apparatus.board.left_pegs)
        n_right = len(self.apparatus.board.right_pegs)
        require(0 <= self.origin < n_left, "origin", self.origin,
                 f"must be a left peg index 0..{n_left - 1}")
        require(0 <= self.target < n_right, "target", self.target,
                 f"must be a right peg index 0..{n_right - 1}")
        require(0 <= self.seed <= MAX_SEED, "seed", self.seed, f"must be 0..{MAX_SEED}")
        require(0 <= self.trial_index <= 100_000, "trial_index", self.trial_index,
                "must be 0..100000")


def register(cs) -> None:
    cs.store(name="base_trial", node=TrialVerbConfig)


def run(cfg: TrialVerbConfig) -> dict:
    from study.sim.apparatus import Apparatus
    from study.sim.episode import TrialSpec, run_episode
    from study.operators import make_operator

    if cfg.assistance.mode != "none" and cfg.assistance.source == "segmenter":
        raise UserError("assistance driven by the segmenter needs a trained model; use "
                        "assistance=oracle here, or 'study run' with a fitted study")
    name = (f"trial_o{cfg.origin}_t{cfg.target}_s{cfg.seed}_{cfg.assistance.mode}"
            f"{'_oracle' if cfg.assistance.source == 'oracle' and cfg.assistance.mode != 'none' else ''}")  # noqa: E501
    path = Path(cfg.out) / f"{name}{SUFFIX}"
    if path.exists():
        raise UserError(f"{path} exists; recorded trials are never overwritten (choose out=)")
    if isinstance(cfg.operator, DeviceOperatorConfig):
        from study.station import require_display

        require_display(cfg.operator.kind)
    ap = Apparatus(cfg.apparatus)
    operator = make_operator(cfg.operator, ap, cfg.origin, cfg.target)
    spec = TrialSpec(trial_id=name, origin=cfg.origin, target=cfg.target, seed=cfg.seed,
                     condition=cfg.assistance.mode, trial_index=cfg.trial_index)
    record = run_episode(ap, spec, operator, cfg.assistance)
    ap.close()
    write_trial(path, record)
    ct, rcm = record.completion_time_s, record.rcm_error_max_m
    print(f"{path}: {record.outcome.kind} ({record.outcome.reason})"
          f"{'' if ct is None else f', completion time {ct:.2f} s'}"
          + (f", max RCM error {1000 * rcm:.2f} mm, "
             f"{record.realtime_factor:.1f}x real time" if rcm is not None else ""))
    return record.manifest
