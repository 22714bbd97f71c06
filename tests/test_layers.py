"""The layering rule of docs/design.md, checked on the source: dependencies point one way.

Every import of the project's own packages is read from the code (function-level imports
included; imports under ``if TYPE_CHECKING:`` are annotations only and are skipped) and checked
against what each layer may import."""
import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PROJECT = ("contracts", "segmenter", "analysis", "study", "protocols")

#: package (a folder or a module, dotted) -> the project modules it may import (dotted prefixes)
ALLOWED = {
    "contracts": ("contracts",),
    "segmenter": ("contracts", "segmenter"),
    "analysis": ("contracts", "analysis"),
    "study.errors": ("contracts", "study.errors", "study.trialfile", "study.faults"),
    "study.faults": ("study.faults",),
    "study.trialfile": ("contracts", "study.trialfile", "study.faults"),
    "study.progress": ("contracts", "study.progress"),
    "study.sim": ("contracts", "segmenter.metrics", "study.sim", "study.trialfile",
                  "study.errors"),
    "study.station": ("contracts", "study.station", "study.sim", "study.tlx", "study.errors"),
    "study.tlx": ("contracts", "study.tlx", "study.errors"),
    "study.protocol": ("contracts", "study.protocol", "study.errors"),
    "study.storage": ("contracts", "study.storage", "study.protocol", "study.tlx",
                      "study.trialfile", "study.errors", "study.faults"),
    "study.session": ("contracts", "segmenter", "study.session", "study.sim", "study.station",
                      "study.operators", "study.storage", "study.protocol", "study.tlx",
                      "study.trialfile", "study.closed_loop", "study.errors", "study.progress",
                      "study.faults"),
}


def _imports(path: Path):
    """Dotted names of the project modules a file imports, with their line numbers."""
    tree = ast.parse(path.read_text(), str(path))
    skip = set()
    for node in ast.walk(tree):   # annotations only: not imported at run time
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for b in node.body for n in ast.walk(b))
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            if name.split(".")[0] in PROJECT:
                yield name, node.lineno


def _files(package: str):
    base = REPO.joinpath(*package.split("."))
    return sorted(base.rglob("*.py")) if base.is_dir() else [base.with_suffix(".py")]


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_each_layer_imports_only_what_is_below_it(package):
    allowed = ALLOWED[package]
    wrong = [f"{f.relative_to(REPO)}:{line} imports {name}"
             for f in _files(package) for name, line in _imports(f)
             if not any(name == a or name.startswith(a + ".") for a in allowed)]
    assert not wrong, "\n".join(wrong)


def test_nothing_below_the_command_line_imports_a_verb():
    wrong = [f"{f.relative_to(REPO)}:{line} imports {name}"
             for pkg in ("contracts", "segmenter", "analysis", "study")
             for f in _files(pkg)
             if not (f.is_relative_to(REPO / "study" / "verbs")
                     or f.is_relative_to(REPO / "study" / "bench")
                     or f.name.startswith("cli"))
             for name, line in _imports(f)
             if name.startswith(("study.verbs", "study.cli"))]
    assert not wrong, "\n".join(wrong)


def _all_imports(path: Path):
    """Every project import of a file, those under ``if TYPE_CHECKING:`` included."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.split(".")[0] in PROJECT)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and \
                node.module.split(".")[0] in PROJECT:
            yield node.module


def test_no_two_layers_import_each_other_not_even_for_annotations():
    """An import kept under TYPE_CHECKING still ties two layers together: none goes both ways."""
    layers = sorted(ALLOWED, key=len, reverse=True)   # the most specific layer of a module

    def layer(name):
        return next((p for p in layers if name == p or name.startswith(p + ".")), None)

    edges = {(package, layer(name)) for package in ALLOWED for f in _files(package)
             for name in _all_imports(f)}
    both = sorted({tuple(sorted((a, b))) for a, b in edges
                   if b is not None and a != b and (b, a) in edges})
    assert not both, both
