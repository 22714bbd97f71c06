"""Running ``study`` as a real subprocess for the dispatcher's tests."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def env(**extra: str) -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")])
    e.update(extra)
    return e


def study(*args: str, cwd=None, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "study.cli", *args], cwd=cwd or REPO,
                          env=kw.pop("env", None) or env(), capture_output=True, text=True,
                          timeout=timeout, **kw)


def one_line_error(r: subprocess.CompletedProcess) -> str:
    """The single stderr line of a user error (exit status 2, no traceback)."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]
