"""A study remembers its protocol: later sessions follow the protocol the first one stored, and
a call composing another protocol is refused in one line."""
import os
import subprocess
import sys

QUICK = ["apparatus.task.timeout_s=1", "apparatus.frames.enabled=false"]


def _run(cwd, *args):
    return subprocess.run([sys.executable, "-m", "study.cli", "run", "study=v", *args, *QUICK],
                          cwd=cwd, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, MUJOCO_GL="egl"))


def test_later_sessions_follow_the_studys_protocol(tmp_path):
    r = _run(tmp_path, "participant=P01", "protocol=validity")
    assert r.returncode == 0, r.stderr
    r = _run(tmp_path, "participant=P02")
    assert r.returncode == 0, r.stderr
    assert "protocol=validity (the study's protocol, from its first session)" in r.stderr
    assert "(protocol validity," in r.stdout
    r = _run(tmp_path, "participant=P03", "protocol=seed")
    assert r.returncode == 2
    assert "study v follows protocol 'validity' as its first session stored it" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
