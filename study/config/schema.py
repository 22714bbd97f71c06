"""Top-level schemas of each verb and the registration of every component schema.

Groups (docs/design.md): protocol, apparatus, operator, segmenter, assistance, storage, report. A
group
option's YAML lists ``base_<group>`` (or ``base_<option>`` where options differ in shape) first in
its defaults, which types it.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from study.sim.config import ApparatusConfig, AssistanceConfig
from study.sim.operators.config import SyntheticOperatorConfig, DeviceOperatorConfig

_registered = False

#: The largest seed a verb takes (numpy's generators take any whole number >= 0; SQLite stores
#: up to 2**63 - 1, and plans add to it).
MAX_SEED = 2**32 - 1


@dataclass
class DemosConfig:
    """``study demos``: record a demonstration dataset with synthetic operators."""

    apparatus: ApparatusConfig = MISSING
    operator: SyntheticOperatorConfig = MISSING
    #: Number of demonstrations, 1..100000.
    n: int = 14
    #: Output folder (created; an existing trial file in it is never overwritten).
    out: str = "demos"
    #: Seed of the dataset: operator skills, peg pairs and noise all derive from it; 0..2**32-1.
    seed: int = 0
    #: Spread of the operators' skill (a multiplier drawn from [1 - spread, 1 + spread]),
    #: [0, 1).
    skill_spread: float = 0.35
    #: Worker processes recording in parallel, 1..256.
    workers: int = 1
    #: No progress: neither the line per demonstration (with elapsed time and time left) nor
    #: the bar on a terminal.
    quiet: bool = False

    def __post_init__(self) -> None:
        from contracts.errors import require, require_finite_range

        require(1 <= self.n <= 100_000, "n", self.n, "must be 1..100000")
        require(bool(self.out), "out", self.out, "must be a folder path")
        require(0 <= self.seed <= MAX_SEED, "seed", self.seed, f"must be 0..{MAX_SEED}")
        require_finite_range("skill_spread", self.skill_spread, 0, 1, hi_open=True)
        require(1 <= self.workers <= 256, "workers", self.workers, "must be 1..256")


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


def register_schemas() -> None:
    """Register every schema with Hydra's ConfigStore (idempotent)."""
    global _registered
    if _registered:
        return
    cs = ConfigStore.instance()
    cs.store(group="apparatus", name="base_apparatus", node=ApparatusConfig)
    cs.store(group="assistance", name="base_assistance", node=AssistanceConfig)
    cs.store(group="operator", name="base_synthetic", node=SyntheticOperatorConfig)
    cs.store(group="operator", name="base_device", node=DeviceOperatorConfig)
    cs.store(name="base_demos", node=DemosConfig)
    cs.store(name="base_trial", node=TrialVerbConfig)
    for module_name in SCHEMA_MODULES:
        importlib.import_module(module_name).register(cs)
    _registered = True


#: Modules with a ``register(cs: ConfigStore)`` function that stores their schemas (protocol,
#: segmenter, storage, report, verbs). Add a component's module here.
SCHEMA_MODULES: tuple[str, ...] = (
    "study.protocol.schema", "study.storage.config", "study.verbs.plan", "study.verbs.tlx",
    "study.verbs.status", "study.verbs.export", "study.verbs.import_records", "study.verbs.correct",
    "study.verbs.verify", "study.verbs.run",
    "study.verbs.report", "study.verbs.power", "study.verbs.fit", "study.verbs.evaluate",
    "segmenter.config", "study.verbs.main", "study.verbs.calibrate",
)
