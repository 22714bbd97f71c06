"""The dispatcher's side of Hydra: its command-line flags, the overrides as the verb's job will see
them, composition exactly as that job composes, and one-line messages for composition errors.

Nothing here imports a model or the simulator: the verb's schemas are what Hydra needs, and
registering them imports the verb modules' config dataclasses only.
"""
from __future__ import annotations

import argparse
import itertools
import re
from contextlib import closing, contextmanager
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional, Sequence

#: Flags of Hydra's own command line that take no value, and those that take one (Hydra 1.3's
#: ``hydra._internal.utils.get_args_parser``). ``--info`` takes an optional value.
_FLAGS = ("--help", "--hydra-help", "--resolve", "--run", "--multirun", "--shell-completion")
_VALUED = ("--cfg", "--package", "--config-path", "--config-name", "--config-dir",
           "--experimental-rerun")


class UsageError(Exception):
    """A bad command line: the dispatcher prints it as one line and exits with status 2."""


@dataclass
class Args:
    """The verb's command line, split into Hydra's flags and the overrides."""

    overrides: list[str]
    flags: argparse.Namespace
    #: The flags as Hydra's own parser accepts them (before the overrides: Hydra's parser refuses
    #: overrides on both sides of a flag, so ``a=1 --cfg job b=2`` is reordered).
    flag_tokens: list[str] = field(default_factory=list)

    def hydra_argv(self, prog: str) -> list[str]:
        return [prog, *self.flag_tokens, *self.overrides]


def _parser() -> argparse.ArgumentParser:
    from hydra._internal.utils import get_args_parser

    parser = get_args_parser()

    def error(message: str):  # argparse would print its usage block and exit
        raise UsageError(message)

    parser.error = error  # type: ignore[method-assign]
    return parser


def parse_args(rest: list[str]) -> Args:
    """Hydra's flags anywhere among the overrides (``--cfg job``, ``-c job``, ``--cfg=job``,
    ``-m``, ``-sc install=bash``, ...)."""
    parser = _parser()
    ns = parser.parse_intermixed_args(rest)
    tokens: list[str] = []
    for action in parser._actions:
        if not action.option_strings or action.dest in ("help", "version", "overrides"):
            continue
        value = getattr(ns, action.dest, None)
        if value in (None, False):
            continue
        opt = max(action.option_strings, key=len)
        tokens += [opt] if value is True else [opt, str(value)]
    if ns.help:
        tokens.insert(0, "--help")
    return Args(overrides=list(ns.overrides), flags=ns, flag_tokens=tokens)


# --- the verb's schema -------------------------------------------------------------------------

def verb_schema_node(verb: str):
    """The structured config ``base_<verb>`` registered for the verb (a DictConfig typed by the
    verb's dataclass), or None."""
    from hydra.core.config_store import ConfigStore

    from study.config import register_schemas

    register_schemas()
    try:
        return ConfigStore.instance().load(f"base_{verb}.yaml").node
    except Exception:  # noqa: BLE001 - no schema registered under that name
        return None


def _open_dict_node(node, parts: list[str]):
    """Walk ``parts`` into a schema node; return (the dict-typed node reached, the rest of the
    key) for the first plain ``dict`` field on the way, or None."""
    from omegaconf import DictConfig, OmegaConf

    cur = node
    for i, part in enumerate(parts[:-1]):
        if not isinstance(cur, DictConfig) or cur._is_missing() or cur._is_none() \
                or part not in cur:
            return None
        child = cur._get_node(part)
        if isinstance(child, DictConfig) and not child._is_missing() and \
                OmegaConf.get_type(child) is dict:
            return child, parts[i + 1:]
        cur = child
    return None


_PLAIN_OVERRIDE = re.compile(r"^([A-Za-z_][\w]*(?:\.[\w-]+)+)=(.*)$", re.S)


def rewrite_overrides(verb: str, overrides: list[str], schema=None) -> list[str]:
    """``metadata.FIELD=VALUE`` for a free ``dict`` field of the verb's config (``study run``'s
    ``metadata``) becomes ``++metadata.FIELD=VALUE``: Hydra refuses to set a key that is not
    there yet without the ``+``, which the documented form leaves out. ``++`` adds the key or
    replaces it, whichever applies. Other overrides are left as they are."""
    out = []
    for o in overrides:
        m = _PLAIN_OVERRIDE.match(o)
        if m:
            if schema is None:
                schema = verb_schema_node(verb)
                if schema is None:
                    return list(overrides)
            hit = _open_dict_node(schema, m.group(1).split("."))
            if hit is not None:
                o = "++" + o
        out.append(o)
    return out


def remember_protocol(verb: str, overrides: list[str]) -> list[str]:
    """A study remembers its protocol: for ``study run`` with no ``protocol`` override, the
    protocol of the study's first session (``protocol=NAME``) is added when it is not the
    default, with a note on stderr. Protocol keys given on the command line
    (``protocol.blocks=...``) are not remembered; the session runner refuses a protocol that
    differs from the study's."""
    import sqlite3
    import sys
    from importlib import resources

    if verb != "run" or any(_key(o).startswith("protocol") for o in overrides):
        return overrides
    values = {_key(o): o.partition("=")[2] for o in overrides if "=" in o}
    study = values.get("study")
    if not study or "," in study:
        return overrides
    from contracts.files import DB_NAME
    from study.storage.config import StorageConfig

    db = Path(values.get("storage.root", StorageConfig.root)) / study / DB_NAME
    if not db.is_file():
        return overrides
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)) as c:
            row = c.execute("SELECT protocol FROM sessions ORDER BY id LIMIT 1").fetchone()
    except sqlite3.Error:
        return overrides  # the runner reports a damaged database
    if row is None or row[0] == "seed":
        return overrides
    if not resources.files("protocols").joinpath("protocol", f"{row[0]}.yaml").is_file():
        return overrides
    print(f"study run: protocol={row[0]} (the study's protocol, from its first session)",
          file=sys.stderr)
    return [*overrides, f"protocol={row[0]}"]


def _key(override: str) -> str:
    return override.partition("=")[0].lstrip("+~")


# --- composition -------------------------------------------------------------------------------

@contextmanager
def composer(config_dir: Optional[str] = None) -> Iterator[Callable[..., Any]]:
    """Compose configs as the verb's Hydra job does (``pkg://protocols``, the registered schemas),
    with one config loader for several compositions. ``config_dir`` is Hydra's
    ``--config-dir``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from study.config import CONFIG_MODULE, register_schemas

    register_schemas()
    extra = []
    if config_dir:
        from pathlib import Path

        extra = [f"hydra.searchpath=[file://{Path(config_dir).resolve()}]"]
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        def compose(verb: str, overrides: list[str], hydra_config: bool = False):
            return hydra_compose(config_name=verb, overrides=[*overrides, *extra],
                                 return_hydra_config=hydra_config)

        yield compose
    GlobalHydra.instance().clear()


def compose_verb(verb: str, overrides: list[str], *, config_dir: Optional[str] = None,
                 hydra_config: bool = False):
    """The verb's composed config for command-line overrides, as ``study VERB ...`` composes it
    (overrides rewritten by :func:`rewrite_overrides` first)."""
    with composer(config_dir) as compose:
        return compose(verb, rewrite_overrides(verb, overrides), hydra_config)


def is_composition_error(exc: BaseException) -> bool:
    return type(exc).__name__ in ("ConfigCompositionException", "MissingConfigException",
                                  "OverrideParseException", "HydraException")


def composition_message(verb: str, exc: BaseException,
                        allowed_at: Optional[Callable[[str], Optional[list[str]]]] = None,
                        overrides: Sequence[str] = ()) -> str:
    """One line for a Hydra composition error: the key or value, and what is allowed.
    ``allowed_at(path)`` lists the keys of the config node at ``path`` ('' for the top);
    ``overrides`` are the command line's, for naming the one Hydra's grammar cannot read."""
    text = str(exc)
    if type(exc).__name__ == "OverrideParseException":
        return grammar_message(overrides, exc)
    m = re.search(r"Could not override '([^']+)'", text)
    if m:
        key = m.group(1)
        parent, _, last = key.rpartition(".")
        keys = allowed_at(parent) if allowed_at else None
        where = f" under {parent!r}" if parent else ""
        near = did_you_mean(last, keys or [])
        hint = f" (did you mean {(parent + '.' if parent else '') + near!r}?)" if near else ""
        allowed = f"; allowed{where}: {', '.join(keys)}" if keys else ""
        return (f"unknown config key {key!r}{hint}{allowed} ('study {verb} --help' describes "
                f"the keys)")
    m = re.search(r"Could not append to config\. An item is already at '([^']+)'", text)
    if m:
        return f"{m.group(1)!r} is already set; drop the '+' to change it"
    m = re.search(r"Ambiguous value for argument '([^']+)'", text)
    if m:
        return (f"ambiguous value in {m.group(1)!r}: a list is KEY=[a,b], a string "
                f"KEY='a,b', a sweep over the values needs --multirun")
    cause = str(exc.__cause__).splitlines()[0] if exc.__cause__ else ""
    first = text.splitlines()[0] if text else type(exc).__name__
    m = re.search(r"Could not find '([^']+)'", text)
    if m:
        opts = [o for o in re.findall(r"^\t(\S+)$", text, flags=re.M)
                if not o.startswith("base_")]
        return f"no config {m.group(1)!r}" + (f"; available: {', '.join(opts)}" if opts else "")
    m = re.search(r"In '([^']+)': Could not load '([^']+)'", text)
    if m:
        return f"no config {m.group(2)!r} (in {m.group(1)!r})"
    return f"{first}{': ' + cause if cause and cause not in first else ''}"


def did_you_mean(key: str, allowed: Sequence[str]) -> Optional[str]:
    """The allowed key nearest to a mistyped one (:func:`difflib.get_close_matches`), or None.

    Examples
    --------
    >>> did_you_mean("particpant_index", ["participant", "participant_index", "seed"])
    'participant_index'
    """
    import difflib

    near = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
    return near[0] if near else None


#: How a value Hydra's grammar cannot read unquoted gets through the shell to Hydra.
QUOTING = ("quote a value with spaces or punctuation (; ' \" [ ] = ...) for Hydra inside the "
           "shell's quotes, which the shell strips")


def grammar_message(overrides: Sequence[str], exc: Optional[BaseException] = None) -> str:
    """One line for an override Hydra's grammar cannot read (``reason=typo; checked`` as the
    shell hands it over): which override, and how to quote it from a shell, e.g.
    ``'reason="typo; checked"'``. Each override is parsed alone to find the one at fault."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    for o in overrides:
        try:
            parser.parse_overrides([o])
        except Exception as one:  # noqa: BLE001 - the grammar's own error, any type
            return (f"Hydra's override grammar cannot read {o!r} ({_grammar_detail(one, o)})"
                    f"; {QUOTING}: {quoted_for_shell(o)}")
    detail = _grammar_detail(exc, "") if exc is not None else "unreadable"
    return (f"Hydra's override grammar cannot read the command line ({detail}); {QUOTING}: "
            """'key="a value; with spaces"'""")


def _grammar_detail(exc: BaseException, override: str) -> str:
    first = (str(exc).splitlines() or [""])[0].replace(f": {override}", "").strip()
    return ("a character it does not allow unquoted" if "LexerNoViableAlt" in first or not first
            else first)


def quoted_for_shell(override: str) -> str:
    """``KEY=VALUE`` written for a shell so that Hydra gets ``KEY="VALUE"``, a quoted string
    (``KEY='VALUE'`` when the value holds a double quote).

    Examples
    --------
    >>> print(quoted_for_shell("reason=typo; checked against the paper sheet"))
    'reason="typo; checked against the paper sheet"'
    """
    import shlex

    key, eq, value = override.partition("=")
    if not eq:
        return shlex.quote(override)
    value = value.strip()
    if '"' not in value:
        inner = f'{key}="{value}"'
    elif "'" not in value:
        inner = f"{key}='{value}'"
    else:
        inner = f'{key}="' + value.replace('"', '\\"') + '"'
    return shlex.quote(inner)


def node_keys(cfg, path: str) -> Optional[list[str]]:
    """The keys of the config node at ``path`` (dots; list indices as numbers)."""
    from omegaconf import DictConfig, OmegaConf

    try:
        node = OmegaConf.select(cfg, path, throw_on_missing=False) if path else cfg
    except Exception:  # noqa: BLE001
        return None
    if isinstance(node, DictConfig) and not node._is_missing() and not node._is_none():
        return [str(k) for k in node.keys() if k != "hydra"]
    return None


def allowed_keys_finder(verb: str, overrides: list[str], compose) -> Callable[[str], Any]:
    """``allowed_at(path)`` for :func:`composition_message`: the keys at ``path`` of the config
    composed without the override that failed (its group choices kept)."""
    def allowed_at(path: str) -> Optional[list[str]]:
        full = f"{path}." if path else ""
        kept = [o for o in overrides
                if not re.match(rf"^[+~]*{re.escape(full)}[^.=]+=", o)]
        for attempt in (kept, [o for o in kept if "." not in o.split("=", 1)[0]], []):
            try:
                return node_keys(compose(verb, attempt), path)
            except Exception:  # noqa: BLE001 - other overrides fail too: try with fewer
                continue
        return None

    return allowed_at


# --- multirun ----------------------------------------------------------------------------------

def job_override_lists(overrides: list[str], limit: int = 200) -> list[list[str]]:
    """The override lists of the jobs a ``--multirun`` sweep launches, as Hydra's basic sweeper
    splits them; to check each key and value once, not every job: the first job, then each
    other value of each sweep with the rest of the first job (at most ``limit`` lists).
    Sweeps that cannot be enumerated here (intervals, globs) are left out of the check."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    lists: dict[str, list[str]] = {}
    for o in parsed:
        key = o.get_key_element()
        if o.is_sweep_override():
            try:
                values = [f"{key}={v}" for v in o.sweep_string_iterator()]
            except Exception:  # noqa: BLE001 - a sweep only its sweeper enumerates
                continue
            if values:
                lists[key] = values
        else:
            lists[key] = [f"{key}={o.get_value_element_as_str()}"]
    columns = list(lists.values())
    first = [c[0] for c in columns]
    jobs = [first]
    for i, column in enumerate(columns):
        for value in column[1:]:
            job = list(first)
            job[i] = value
            jobs.append(job)
    seen: set[tuple[str, ...]] = set()
    out = []
    for job in itertools.islice(jobs, limit):
        if tuple(job) not in seen:
            seen.add(tuple(job))
            out.append(job)
    return out
