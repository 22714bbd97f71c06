"""Configuration: the structured-config schemas registered with Hydra, and composition helpers.

Every YAML file in ``protocols/`` starts from a schema registered here (``base_<name>``), so an
unknown key or a wrong type fails at composition, and :func:`to_object` turns the composed config
into the dataclasses, whose ``__post_init__`` checks values (one line naming the key).
"""
from __future__ import annotations

from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from study.config.schema import register_schemas
from study.sim.config import ConfigError

__all__ = ["ConfigError", "register_schemas", "to_object", "compose", "CONFIG_MODULE"]

#: Where the configuration tree lives, as a package (found from an installed package too).
CONFIG_MODULE = "protocols"


def to_object(cfg: DictConfig) -> Any:
    """Instantiate the schemas (running their value checks); errors become :class:`ConfigError`."""
    try:
        return OmegaConf.to_object(cfg)
    except ConfigError:
        raise
    except OmegaConfBaseException as exc:
        raise ConfigError(str(exc).splitlines()[0]) from None


def compose(config_name: str, overrides: list[str] | None = None) -> DictConfig:
    """Compose ``protocols/<config_name>.yaml`` with overrides, outside of a Hydra app (tests,
    library use)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))
