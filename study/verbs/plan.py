"""Show the session plan a protocol gives a participant: the counterbalanced block order, each
trial's pegs (left peg -> right peg, numbered 0-2 per side) and operator seed, NASA-TLX forms and
rest breaks; protocol keys set on the command line (``protocol.blocks=...``) are named in the
header. Nothing is recorded.

    study plan protocol=seed participant_index=1 seed=0
"""
from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING

from contracts.errors import require
from study.protocol.schema import ProtocolConfig


@dataclass
class PlanConfig:
    protocol: ProtocolConfig = MISSING
    #: Counterbalancing position of the participant (0, 1, ...), 0..99999.
    participant_index: int = 0
    #: The study seed (plans derive from it and the participant index), 0..2**32-1.
    seed: int = 0
    #: Print the plan as JSON instead of text.
    json: bool = False

    def __post_init__(self) -> None:
        from study.config.schema import MAX_SEED

        require(0 <= self.participant_index <= 99_999, "participant_index",
                self.participant_index, "must be 0..99999")
        require(0 <= self.seed <= MAX_SEED, "seed", self.seed, f"must be 0..{MAX_SEED}")


def register(cs) -> None:
    cs.store(name="base_plan", node=PlanConfig)


def run(cfg: PlanConfig) -> dict:
    import json

    from study.protocol.plan import make_plan, plan_lines, plan_rng

    plan = make_plan(cfg.protocol, cfg.participant_index,
                     plan_rng(cfg.seed, cfg.participant_index), study_seed=cfg.seed)
    if cfg.json:
        print(json.dumps(plan, indent=1))
    else:
        print("\n".join(plan_lines(plan, overridden=overridden_fields(cfg.protocol))))
    return plan


def overridden_fields(protocol: ProtocolConfig) -> list[str]:
    """The protocol's fields that differ from those of the protocol file the job chose
    (``protocol=NAME``, Hydra's recorded group choice): what the command line changed, such as
    ``protocol.blocks=[...]``. Compared as data, the composed protocol against the file's own
    composed alone; empty outside a Hydra job (a library call)."""
    from dataclasses import fields

    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    choice = HydraConfig.get().runtime.choices.get("protocol")
    if not choice:
        return []
    from hydra import compose

    from study.config import to_object

    named = to_object(compose(config_name="plan", overrides=[f"protocol={choice}"])).protocol
    return [f.name for f in fields(protocol) if getattr(protocol, f.name) != getattr(named, f.name)]
