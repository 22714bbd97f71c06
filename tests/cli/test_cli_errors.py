"""User errors of ``--multirun`` are one line like single runs'; a closed stdout and Ctrl-C end
the process quietly."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from harness_helpers import REPO, env, one_line_error, study_cli


def test_multirun_unknown_key_is_one_line_naming_what_is_allowed(tmp_path):
    r = study_cli("status", "--multirun", "study=a,b", "bad_key=1", cwd=tmp_path)
    line = one_line_error(r)
    assert "'bad_key'" in line and "allowed: study, storage" in line
    assert r.stdout == "" and list(tmp_path.iterdir()) == []  # no job ran, no sweep folder


def test_multirun_bad_value_in_a_later_sweep_value_is_one_line(tmp_path):
    r = study_cli("plan", "-m", "participant_index=0,1,-1", cwd=tmp_path)
    line = one_line_error(r)
    assert line.startswith("study plan: error: participant_index=-1")
    assert r.stdout == ""  # the jobs with good values did not run either
    line = one_line_error(study_cli("plan", "-m", "protocol=seed,nosuch", cwd=tmp_path))
    assert "'protocol/nosuch'" in line and "seed" in line and "validity" in line
    line = one_line_error(study_cli("plan", "-m", "protocol.blocks.0.trails=1,2", cwd=tmp_path))
    assert "'protocol.blocks.0.trails'" in line and "trials" in line


def test_multirun_good_sweep_still_runs(tmp_path):
    r = study_cli("plan", "-m", "participant_index=0,1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "plan for index 0" in r.stdout and "plan for index 1" in r.stdout


def test_single_run_errors_name_what_is_allowed():
    line = one_line_error(study_cli("plan", "protocol.blocks.0.trails=3"))
    assert "protocol.blocks.0.trails" in line
    assert "phase, condition, trials" in line
    line = one_line_error(study_cli("status", "study=a,b"))
    assert "--multirun" in line


def _closed_pipe_run(*args: str) -> subprocess.CompletedProcess:
    """``study ARGS`` with a stdout whose reader has already gone (``| head -1`` after its
    line): every write fails with EPIPE."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run([sys.executable, "-m", "study.cli", *args], cwd=REPO, env=env(),
                              stdout=w, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(w)


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["plan"], ["plan", "--help"],
                                  ["plan", "--cfg", "job"], ["plan", "--info"],
                                  ["status", "-sc", "install=bash"]])
def test_closed_stdout_exits_quietly(args):
    r = _closed_pipe_run(*args)
    assert r.returncode == 141, r.stderr
    assert r.stderr == ""


def test_head_of_a_pipe():
    r = subprocess.run(f"{sys.executable} -m study.cli plan | head -1", shell=True, cwd=REPO,
                       env=env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("plan for index 0")
    assert r.stderr == ""


def _interrupt(args: list[str], cwd, started: str, *, group: bool = False):
    """Start ``study ARGS``, wait for the line ``started`` on stdout, then Ctrl-C it (SIGINT to
    the process, or to its whole process group as a terminal does)."""
    # a terminal's Ctrl-C: SIGINT is not ignored in the child even where the test runner was
    # started in the background (where a shell ignores SIGINT for it and its children)
    proc = subprocess.Popen([sys.executable, "-m", "study.cli", *args], cwd=cwd, env=env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=group,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = proc.stdout.readline()
        assert started in line, (line, proc.stderr.read() if proc.poll() is not None else "")
        time.sleep(0.5)
        if group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err


def test_ctrl_c_is_one_line_and_status_130(tmp_path):
    rc, err = _interrupt(["demos", "n=2", "out=d"], tmp_path, "recording")
    assert rc == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "study demos: interrupted"


def test_ctrl_c_reaching_forked_workers_too(tmp_path):
    rc, err = _interrupt(["demos", "n=4", "workers=2", "out=d"], tmp_path, "recording",
                         group=True)
    assert rc == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert err.strip().splitlines()[-1] == "study demos: interrupted"
