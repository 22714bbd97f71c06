"""Configuration: the structured-config schemas registered with Hydra, and composition helpers.

Every YAML file in ``protocols/`` starts from a schema registered here (``base_<name>``), so an
unknown key or a wrong type fails at composition, and :func:`to_object` turns the composed config
into the dataclasses, whose ``__post_init__`` checks values (one line naming the key).
"""
from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from contracts.errors import ConfigError, require
from study.config.schema import register_schemas

__all__ = ["ConfigError", "require", "register_schemas", "to_object", "compose", "load_protocol",
           "CONFIG_MODULE"]

#: Where the configuration tree lives, as a package (found from an installed package too).
CONFIG_MODULE = "protocols"


def undeclared_keys(cfg: Any, path: str = "") -> list[str]:
    """Keys of schema-typed nodes that their dataclass does not declare. Hydra's ``+key=value``
    and ``++key=value`` add keys with the struct flag lifted, and ``OmegaConf.to_object`` then
    drops them without a word; a misspelt ``+segmenter.visual.epoch=3`` would silently do
    nothing."""
    import dataclasses

    from omegaconf import ListConfig

    out: list[str] = []
    if isinstance(cfg, (DictConfig, ListConfig)) and (cfg._is_none() or cfg._is_missing()
                                                      or cfg._is_interpolation()):
        return out
    if isinstance(cfg, DictConfig):
        typ = OmegaConf.get_type(cfg)
        declared = ({f.name for f in dataclasses.fields(typ)}
                    if typ is not None and dataclasses.is_dataclass(typ) else None)
        for key in cfg.keys():
            name = f"{path}.{key}" if path else str(key)
            if declared is not None and key not in declared:
                out.append(name)
                continue
            out += undeclared_keys(cfg._get_node(key), name)
    elif isinstance(cfg, ListConfig):
        for i in range(len(cfg)):
            out += undeclared_keys(cfg._get_node(i), f"{path}[{i}]")
    return out


def to_object(cfg: DictConfig, verb: str | None = None) -> Any:
    """Instantiate the schemas (running their value checks); errors become :class:`ConfigError`.
    A key no schema declares (added with ``+``/``++``) is refused, naming it."""
    extra = undeclared_keys(cfg)
    if extra:
        raise ConfigError(f"unknown config key {extra[0]!r}"
                          + (f" (and {len(extra) - 1} more)" if len(extra) > 1 else "")
                          + (f"; 'study {verb} --help' lists the allowed keys" if verb
                             else "; no schema declares it"))
    from segmenter.errors import SegmenterConfigError

    try:
        return OmegaConf.to_object(cfg)
    except ConfigError:
        raise
    except SegmenterConfigError as exc:  # a segmenter schema's own value check
        raise ConfigError(str(exc)) from None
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


def load_protocol(name: str = "seed", overrides: list[str] | None = None):
    """A protocol of ``protocols/protocol/``, composed and validated.

    Parameters
    ----------
    name : str
        The protocol's file name without ``.yaml`` (``seed``, ``validity``).
    overrides : list of str, optional
        ``protocol.*`` overrides, e.g. ``["protocol.n_left_pegs=2"]``.

    Returns
    -------
    study.protocol.ProtocolConfig
    """
    return to_object(compose("plan", [f"protocol={name}", *(overrides or [])])).protocol
