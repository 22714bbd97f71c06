"""`study run` as a user runs it: real subprocesses, the real simulator, a real SQLite store,
SIGKILL mid-trial, two processes on one session, participants in parallel. The session's rules
one by one (order, counterbalancing, files, forms, resume) are tested in-process in
test_runner.py."""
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
SMALL = ["protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
         "{phase:test,condition:assisted_oracle,trials:2,tlx:true}]"]


def _env():
    return dict(os.environ, MUJOCO_GL="egl", OMP_NUM_THREADS="1")


def _run(args, cwd, timeout=300):
    return study_process(*args, cwd=cwd, timeout=timeout)


def _n_trials(db):
    if not db.exists():
        return 0
    try:
        with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)) as c:
            return c.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    except sqlite3.Error:
        return 0


def test_sigkill_mid_trial_then_resume_loses_and_duplicates_nothing(tmp_path):
    db = tmp_path / "studies" / "k" / "study.sqlite"
    proc = subprocess.Popen(STUDY + ["run", "study=k", "participant=P01", *SMALL], cwd=tmp_path,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 240
    while _n_trials(db) < 1 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.8)  # well inside the second trial
    assert proc.poll() is None, proc.stderr.read().decode()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    with StudyStore.open(tmp_path / "studies", "k", create=False) as store:
        committed = store.trials_table()
    assert len(committed) >= 1
    before = committed[["block", "trial", "attempt", "outcome", "completion_time_s",
                        "trial_file", "file_sha256"]].reset_index(drop=True)
    r = _run(["run", "study=k", "participant=P01", *SMALL], tmp_path)
    assert r.returncode == 2 and "resume=true" in r.stderr
    r = _run(["run", "study=k", "participant=P01", "resume=true", *SMALL], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "recorded as aborted" in r.stdout
    with StudyStore.open(tmp_path / "studies", "k", create=False) as store:
        after = store.trials_table()
        assert store.integrity_check() == "ok"
    # what was committed before the kill is unchanged
    kept = after[["block", "trial", "attempt", "outcome", "completion_time_s", "trial_file",
                  "file_sha256"]].reset_index(drop=True).iloc[:len(before)]
    assert kept.equals(before)
    final = after[after.outcome != "aborted"]
    assert len(final) == 4                                   # every planned trial, once
    assert not final.duplicated(["block", "trial"]).any()
    aborted = after[after.outcome == "aborted"]
    assert len(aborted) == 1 and aborted.reason.iloc[0] == "crash"
    rerun = final[(final.block == aborted.block.iloc[0]) & (final.trial == aborted.trial.iloc[0])]
    assert rerun.attempt.iloc[0] == 2 and rerun.seed.iloc[0] == aborted.seed.iloc[0]


def test_a_live_session_cannot_be_taken_over_by_a_resume(tmp_path):
    """A second process with resume=true while the first runs the session: refused in one line
    naming the owner; the first finishes every trial, none marked aborted."""
    db = tmp_path / "studies" / "L" / "study.sqlite"
    proc = subprocess.Popen(STUDY + ["run", "study=L", "participant=P02", *SMALL], cwd=tmp_path,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while _n_trials(db) < 1 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()
    r = _run(["run", "study=L", "participant=P02", "resume=true", *SMALL], tmp_path)
    assert r.returncode == 2
    (line,) = r.stderr.strip().splitlines()
    assert f"participant P02's session is in use by pid {proc.pid} on host" in line
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    with StudyStore.open(tmp_path / "studies", "L", create=False) as store:
        trials = store.trials_table()
    assert len(trials) == 4 and set(trials.outcome) == {"success"}


def test_missing_model_is_one_clear_line_and_records_nothing(tmp_path):
    r = _run(["run", "study=m", "participant=P01"], tmp_path)
    assert r.returncode == 2
    assert "no segmenter model" in r.stderr and "study fit" in r.stderr
    assert r.stderr.strip().count("\n") == 0
    assert not (tmp_path / "studies" / "m" / "study.sqlite").exists()


TINY = ["protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true},"
        "{phase:test,condition:assisted_oracle,trials:1,tlx:true}]"]


@pytest.mark.slow
def test_multirun_joblib_runs_participants_in_parallel_into_one_study(tmp_path):
    r = _run(["run", "--multirun", "study=par", "participant=P01,P02,P03",
              "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
              f"hydra.sweep.dir={tmp_path / 'sweep'}", *TINY], tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    with StudyStore.open(tmp_path / "studies", "par", create=False) as store:
        assert store.integrity_check() == "ok"
        assert store.conn.execute("PRAGMA foreign_key_check").fetchall() == []
        trials, tlx = store.trials_table(), store.tlx_table()
        sessions = store.sessions()
        indexes = sorted(p.index for p in store.participants())
    assert sorted(trials.participant.unique()) == ["P01", "P02", "P03"]
    assert len(trials) == 6 and set(trials.outcome) == {"success"}
    assert not trials.duplicated(["participant", "block", "trial", "attempt"]).any()
    assert len(tlx) == 6 and all(s.status == "completed" for s in sessions)
    assert indexes == [0, 1, 2]  # counterbalancing indexes were handed out once each


def test_slurm_launcher_config_composes(tmp_path):
    """The included Slurm config (protocols/hydra/launcher/slurm.yaml) selects submitit's Slurm
    launcher with one CPU per participant."""
    from hydra import compose, initialize_config_module

    from study.config.schema import register_schemas

    register_schemas()
    with initialize_config_module("protocols", version_base=None):
        cfg = compose("run", overrides=["study=s", "participant=P01", "hydra/launcher=slurm"],
                      return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert launcher.cpus_per_task == 1 and "export OMP_NUM_THREADS=1" in launcher.setup
