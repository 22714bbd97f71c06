"""The registration of every schema with Hydra's ConfigStore: the simulator's groups here, then
each module the verb registry names (:mod:`study.verb_registry`: the config groups' modules and
each verb's, whose ``register(cs)`` stores its config dataclass).

Groups (docs/design.md): protocol, apparatus, operator, segmenter, assistance, storage, report. A
group option's YAML lists ``base_<group>`` (or ``base_<option>`` where options differ in shape)
first in its defaults, which types it.
"""
from __future__ import annotations

import importlib

from hydra.core.config_store import ConfigStore

from study.sim.config import ApparatusConfig, AssistanceConfig
from study.sim.operators.config import DeviceOperatorConfig, SyntheticOperatorConfig
from study.verb_registry import schema_modules

_registered = False

#: The largest seed a verb takes (numpy's generators take any whole number >= 0; SQLite stores
#: up to 2**63 - 1, and plans add to it).
MAX_SEED = 2**32 - 1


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
    for module_name in schema_modules():   # the config groups', then each verb's (registry)
        importlib.import_module(module_name).register(cs)
    _registered = True
