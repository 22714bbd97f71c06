"""A ``study calibrate`` population as a user runs it: real simulated members in real
subprocesses, through Hydra's submitit launcher (real submitit, local processes), into one
SQLite study; a member killed mid-session resumes where the database says it stopped; a member
already complete is skipped."""
from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing

import pytest
from harness_helpers import study_process

from study.storage import StudyStore

STUDY = [sys.executable, "-m", "study.cli"]
TINY = ("protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true},"
        "{phase:test,condition:placebo,trials:1,tlx:true}]")


def _env():
    return dict(os.environ, MUJOCO_GL="egl", OMP_NUM_THREADS="1")


def _run(args, cwd, timeout=600):
    return study_process(*args, cwd=cwd, timeout=timeout)


def _committed(db) -> int:
    if not db.exists():
        return 0
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)) as c:
            return c.execute("SELECT COUNT(*) FROM trials WHERE outcome IS NOT NULL").fetchone()[0]
    except sqlite3.Error:
        return 0


def _kill_mid_session(args, cwd, db) -> None:
    """Start a member and SIGKILL it once its first trial is committed (it is then in its
    second)."""
    proc = subprocess.Popen(STUDY + args, cwd=cwd, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while _committed(db) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, "the member finished before it could be interrupted"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.slow
def test_a_population_resumes_an_interrupted_member_and_runs_the_rest_through_submitit(tmp_path):
    db = tmp_path / "studies" / "pop" / "study.sqlite"
    _kill_mid_session(["calibrate", "study=pop", "participant=1", TINY], tmp_path, db)
    with StudyStore.open(tmp_path / "studies", "pop", create=False) as store:
        assert store.latest_session("P00001").status == "running"

    # the population's one --multirun: member 1 resumes, member 2 is new; two submitit jobs
    args = ["calibrate", "--multirun", "study=pop", "participant=1,2",
            "hydra/launcher=submitit_local", f"hydra.sweep.dir={tmp_path / 'sweep'}", TINY]
    r = _run(args, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    logs = sorted((tmp_path / "sweep" / ".submitit").glob("*/*_log.out"))
    assert len(logs) == 2                      # each member a submitit job, a process of its own
    lines = sorted(ln for f in logs for ln in f.read_text().splitlines() if ln.startswith("pop: "))
    assert lines[0].startswith("pop: P00001 resumed, ") and lines[0].endswith(", complete")
    assert lines[1] == "pop: P00002 2 trials run, complete"
    with StudyStore.open(tmp_path / "studies", "pop", create=False) as store:
        assert store.integrity_check() == "ok"
        trials = store.trials_table()
        assert sorted(p.index for p in store.participants()) == [0, 1]
        assert all(s.status == "completed" for s in store.sessions())
    final = trials.sort_values("attempt").groupby(["participant", "block", "trial"]).tail(1)
    assert len(final) == 4 and "aborted" not in set(final.outcome)
    assert set(trials.loc[trials.outcome == "aborted", "reason"]) <= {"crash"}
    # per_condition seeds: the same pegs, another operator seed in each condition
    for _, g in final.groupby("participant"):
        assert g.peg_from.nunique() == 1 and g.peg_to.nunique() == 1 and g.seed.nunique() == 2

    # run again, both members in one job: both complete, both skipped, nothing recorded
    again = _run(["calibrate", "study=pop", "participant=1", "members_per_job=2", TINY], tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "pop: P00001 is complete: skipped" in again.stdout
    assert "pop: P00002 is complete: skipped" in again.stdout
    with StudyStore.open(tmp_path / "studies", "pop", create=False) as store:
        assert len(store.trials_table()) == len(trials)
