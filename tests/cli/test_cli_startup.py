"""The verbs that touch no model or simulator import none at start-up (no timing here: the
figures are ``python -m study.bench.startup``'s)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from harness_helpers import REPO, env

HEAVY = ("torch", "mujoco", "matplotlib", "scipy", "sklearn", "pandas", "pyarrow", "OpenGL")

_PROBE = """
import json, sys
from study.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps([m for m in {heavy!r} if m in sys.modules]), file=sys.stderr)
"""


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    from study.storage import StudyStore

    root = tmp_path_factory.mktemp("studies")
    with StudyStore.open(root, "s", create=True):
        pass
    return root


def _heavy_imported(*args: str) -> list[str]:
    r = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=HEAVY), *args], cwd=REPO,
                       env=env(), capture_output=True, text=True, timeout=120)
    return json.loads(r.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("args", [
    ["--help"], ["--version"], ["plan"], ["status", "--help"], ["tlx", "--help"],
    ["export", "--help"], ["import", "--help"], ["correct", "--help"], ["run", "--help"],
    ["fit", "--help"], ["status", "--cfg", "job"],
])
def test_no_model_or_simulator_at_start_up(args):
    assert _heavy_imported(*args) == []


def test_status_of_a_study_imports_no_model_or_simulator(small_study):
    assert _heavy_imported("status", f"storage.root={small_study}", "study=s") == []
