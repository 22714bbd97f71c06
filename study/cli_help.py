"""``study VERB --help``: the verb's purpose, its config groups and their options, and each
top-level key of its config with type, default and description.

Descriptions come from the schemas: a field's ``#:`` comment (the lines right above it, or one at
the end of its line), else a docstring right below it, else ``field(metadata={"help": ...})``.
A group's options are the YAML files of its folder in ``protocols/`` (and of ``--config-dir``).
"""
from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import textwrap
from pathlib import Path
from typing import Any, Optional

WIDTH = 100


def field_docs(cls: type) -> dict[str, str]:
    """Field name -> its description in the dataclass source (base classes included)."""
    docs: dict[str, str] = {}
    for klass in reversed(getattr(cls, "__mro__", ())):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            src = textwrap.dedent(inspect.getsource(klass))
            tree = ast.parse(src)
        except (OSError, TypeError, SyntaxError):
            continue
        lines = src.splitlines()
        cdef = next((n for n in tree.body if isinstance(n, ast.ClassDef)), None)
        if cdef is None:
            continue
        body = cdef.body
        for i, node in enumerate(body):
            if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
                continue
            block: list[str] = []
            j = node.lineno - 2
            while j >= 0 and lines[j].strip().startswith("#:"):
                block.insert(0, lines[j].strip()[2:].strip())
                j -= 1
            if not block:
                m = re.search(r"#:\s*(.+)$", lines[node.lineno - 1])
                if m:
                    block = [m.group(1).strip()]
            if not block and i + 1 < len(body):
                nxt = body[i + 1]
                if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) \
                        and isinstance(nxt.value.value, str):
                    block = [" ".join(nxt.value.value.split())]
            if block:
                docs[node.target.id] = " ".join(b for b in block if b)
    for f in dataclasses.fields(cls) if dataclasses.is_dataclass(cls) else ():
        text = f.metadata.get("help") or f.metadata.get("doc") if f.metadata else None
        if text:
            docs[f.name] = str(text)
    return docs


def _config_roots(config_dir: Optional[str] = None) -> list[Path]:
    from importlib.resources import files

    roots = [Path(str(files("protocols")))]
    if config_dir:
        roots.append(Path(config_dir))
    return roots


def group_options(group: str, config_dir: Optional[str] = None) -> list[str]:
    """The options of a config group: the YAML files of its folder."""
    names: set[str] = set()
    for root in _config_roots(config_dir):
        folder = root / group
        if folder.is_dir():
            names |= {p.stem for p in folder.glob("*.yaml")} | {p.stem for p in
                                                                folder.glob("*.yml")}
    return sorted(names)


def option_summary(group: str, option: str, config_dir: Optional[str] = None) -> str:
    """The first sentence of an option's YAML header comment, without its schema reference."""
    for root in _config_roots(config_dir):
        path = root / group / f"{option}.yaml"
        if not path.is_file():
            continue
        head = []
        for line in path.read_text().splitlines():
            if not line.startswith("#"):
                break
            text = line.lstrip("#").strip()
            if not text:
                break
            head.append(text)
        text = " ".join(head)
        text = re.sub(r"\s*\(schema:[^)]*\)", "", text)
        m = re.match(r"(.+?[.:;])(\s|$)", text)
        return (m.group(1) if m else text).rstrip(".:;")
    return ""


def _class_summary(cls: Any) -> str:
    doc = inspect.getdoc(cls) if isinstance(cls, type) else None
    if not doc or doc.startswith(f"{cls.__name__}("):  # dataclass's generated signature
        return ""
    first = doc.strip().split("\n\n")[0]
    return " ".join(first.split())


def _type_name(annotation: Any) -> str:
    text = annotation if isinstance(annotation, str) else getattr(
        annotation, "__name__", str(annotation))
    text = text.replace("typing.", "")
    m = re.fullmatch(r"Optional\[(.+)\]", text)
    if m:
        return f"{m.group(1)} or null"
    return text


def _default(node) -> str:
    import json

    from omegaconf import DictConfig, ListConfig, OmegaConf

    if node._is_missing():
        return "required"
    if node._is_interpolation():
        return str(node._value())
    if isinstance(node, (DictConfig, ListConfig)):
        if node._is_none():
            return "null"
        text = json.dumps(OmegaConf.to_container(node, resolve=False))
        return text if len(text) <= 60 else f"({len(node)} entries; --cfg job shows them)"
    value = node._value()
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value if value else "''"
    return str(value)


def _wrap(text: str, indent: int) -> list[str]:
    return textwrap.wrap(text, width=WIDTH, initial_indent=" " * indent,
                         subsequent_indent=" " * indent, break_on_hyphens=False)


def key_rows(cfg, choices: dict[str, str], config_dir: Optional[str] = None) -> list[dict]:
    """One row per top-level key: name, type, default, description."""
    from omegaconf import DictConfig, OmegaConf

    schema = OmegaConf.get_type(cfg)
    docs = field_docs(schema) if dataclasses.is_dataclass(schema) else {}
    types = {f.name: f.type for f in dataclasses.fields(schema)} \
        if dataclasses.is_dataclass(schema) else {}
    rows = []
    for key in cfg.keys():
        if key == "hydra":
            continue
        node = cfg._get_node(key)
        kind = OmegaConf.get_type(node) if isinstance(node, DictConfig) and \
            not node._is_missing() and not node._is_none() else None
        doc = docs.get(str(key), "")
        if key in choices:
            typ = "group"
            default = str(choices[key])
            doc = doc or option_summary(str(key), default, config_dir) or _class_summary(kind)
        elif kind is not None and dataclasses.is_dataclass(kind):
            typ = "section"
            default = f"{len(node)} keys; --cfg job shows them"
            doc = doc or _class_summary(kind)
        else:
            typ = _type_name(types.get(str(key), type(node._value()).__name__
                                       if not isinstance(node, DictConfig) else "dict"))
            default = _default(node)
        rows.append({"key": str(key), "type": typ, "default": default, "doc": doc.strip()})
    return rows


def render(verb: str, summary: str, module_doc: str, cfg, *,
           config_dir: Optional[str] = None) -> str:
    """The help text of ``study VERB --help`` for a config composed with its Hydra node."""
    choices = {str(k): str(v) for k, v in cfg.hydra.runtime.choices.items()
               if not str(k).startswith("hydra/") and v is not None}
    out = [f"study {verb}: {summary}", ""]
    if module_doc.strip():
        out += [module_doc.strip(), ""]
    groups = [g for g in cfg.keys() if g in choices]
    if groups:
        out.append("Config groups (GROUP=OPTION; the default first):")
        width = max(len(g) for g in groups)
        for g in groups:
            opts = group_options(str(g), config_dir)
            default = choices[g]
            ordered = [f"{default} (default)"] + [o for o in opts if o != default]
            out.append(f"  {g + ':':<{width + 1}} {' | '.join(ordered)}")
        out.append("")
    rows = key_rows(cfg, choices, config_dir)
    nested = next((r["key"] for r in rows if r["type"] in ("group", "section")), None)
    out.append("Keys (KEY=VALUE" + (f"; keys inside a group or section with dots, e.g. "
                                     f"{nested}.KEY=VALUE" if nested else "") + "):")
    for row in rows:
        key, typ, default = row["key"], row["type"], row["default"]
        if default == "required":
            head = f"  {key}: {typ} (required)"
        elif typ == "section":
            head = f"  {key}: section ({default})"
        else:
            head = f"  {key}: {typ} = {default}"
        out.append(head)
        if row["doc"]:
            doc = row["doc"]
            out += _wrap(doc if doc[-1] in ".!?)" else doc + ".", 6)
    out += ["", f"'study {verb} --cfg job' prints the whole composed config ('--cfg hydra' "
            "Hydra's, '--cfg all' both);",
            f"'study {verb} --multirun KEY=a,b ...' runs one job per value."]
    return "\n".join(out)

