"""Synthetic participants on a real Slurm cluster: a single-node cluster started for this module
(tests/helpers/slurm_cluster.py), ``study run --multirun hydra/launcher=slurm`` through
hydra-submitit-launcher's real ``sbatch``, and the records it leaves compared with the same
participants run in this process; a ``study calibrate`` population with one job cancelled by
``scancel`` mid-member, resubmitted, against the same members run with joblib."""
from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing

import pandas as pd
import pytest
from harness_helpers import env, study_cli, study_process
from slurm_cluster import PARTITION, start_cluster

from study.storage import StudyStore

BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
          "{phase:test,condition:placebo,trials:2,tlx:true}]")
SESSION = ("protocol=validity", "apparatus.frames.enabled=false", BLOCKS)
COMPARED = ["participant", "participant_index", "block", "trial", "attempt", "condition",
            "origin", "target", "seed", "outcome", "completion_time_s",
            "orientation_corrections", "drops", "regrasps"]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = start_cluster(tmp_path_factory.mktemp("slurm"))
    try:
        yield c
    finally:
        c.close()


def _records(root, study):
    with StudyStore.open(root, study, create=False) as store:
        trials = store.trials_table()
        tlx = store.tlx_table()
    cols = [c for c in COMPARED if c in trials.columns]
    trials = trials[cols].sort_values(["participant", "block", "trial", "attempt"])
    tlx = tlx[["participant", "block", "wwl"]].sort_values(["participant", "block"])
    return trials.reset_index(drop=True), tlx.reset_index(drop=True)


def test_participants_through_sbatch_record_what_they_record_in_process(cluster, tmp_path):
    r = study_process("run", "--multirun", "study=sl", "participant=P01,P02", *SESSION,
                      "hydra/launcher=slurm", f"hydra.launcher.partition={PARTITION}",
                      "hydra.launcher.mem_gb=1", f"hydra.sweep.dir={tmp_path / 'sweep'}",
                      cwd=tmp_path, timeout=300, environ=env(SLURM_CONF=str(cluster.conf)))
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    # the jobs went through Slurm: submitit's folders carry Slurm's job ids, each job's log
    # says it finished, and the queue is empty again
    logs = sorted((tmp_path / "sweep" / ".submitit").glob("*_*/*_log.out"))
    assert len(logs) == 2
    assert all("Job completed successfully" in p.read_text() for p in logs)
    assert cluster.run("sinfo", "-h", "-o", "%P %a").stdout.split() == [f"{PARTITION}*", "up"]
    for pid in ("P01", "P02"):   # the same participants, one after the other, in this process
        ref = study_cli("run", "study=ref", f"participant={pid}", *SESSION, cwd=tmp_path)
        assert ref.returncode == 0, ref.stderr
    root = tmp_path / "studies"
    slurm_trials, slurm_tlx = _records(root, "sl")
    ref_trials, ref_tlx = _records(root, "ref")
    assert len(slurm_trials) == 8 and set(slurm_trials.outcome) == {"success"}
    pd.testing.assert_frame_equal(slurm_trials, ref_trials)
    pd.testing.assert_frame_equal(slurm_tlx, ref_tlx)


CAL_BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
              "{phase:test,condition:placebo,trials:2,tlx:true}]")


def _finals(root, study):
    """Each member's final attempt of each trial, and its forms, as the population's records."""
    trials, tlx = _records(root, study)
    final = trials.groupby(["participant", "block", "trial"]).tail(1).reset_index(drop=True)
    return final, tlx


def _running_member_job(cluster, db, timeout_s=240):
    """The Slurm job id of a member whose first trial is committed (it is then in its second)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if db.exists():
            try:
                with closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)) as c:
                    done = c.execute("SELECT COUNT(*) FROM trials WHERE outcome = 'success'"
                                     ).fetchone()[0]
            except sqlite3.Error:
                done = 0
            running = cluster.run("squeue", "-h", "-t", "RUNNING", "-o", "%i").stdout.split()
            if done >= 1 and running:
                return running[0]
        time.sleep(0.1)
    raise AssertionError("no member was running with a committed trial")


def test_a_population_cancelled_with_scancel_resumes_when_resubmitted(cluster, tmp_path):
    args = ["calibrate", "--multirun", "study=cal", "participant=1,2,3", CAL_BLOCKS,
            "hydra/launcher=slurm", f"hydra.launcher.partition={PARTITION}",
            "hydra.launcher.mem_gb=1", "hydra.launcher.array_parallelism=1",
            f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    e = env(SLURM_CONF=str(cluster.conf))
    db = tmp_path / "studies" / "cal" / "study.sqlite"
    # Ctrl-C as at a terminal (a test runner's worker may ignore SIGINT, which its children
    # would inherit)
    first = subprocess.Popen([sys.executable, "-m", "study.cli", *args], cwd=tmp_path, env=e,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        job = _running_member_job(cluster, db)
        # one job at a time: the running one is the member with a committed trial; its
        # processes killed at once (scancel's TERM is caught by submitit, which lets the member go
        # on for KillWait seconds)
        assert cluster.run("scancel", "--full", "--signal=KILL", job).returncode == 0
        # the other members finish; without Slurm's accounting database (sacct) submitit cannot
        # tell a cancelled job from a running one and would wait for its result: the
        # experimenter stops the launcher, as after a node failure
        deadline = time.monotonic() + 240
        while cluster.run("squeue", "-h").stdout.strip() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert cluster.run("squeue", "-h").stdout.strip() == ""
        first.send_signal(signal.SIGINT)
        out, _ = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode != 0, out[-2000:]
    with StudyStore.open(tmp_path / "studies", "cal", create=False) as store:
        statuses = sorted(s.status for s in store.sessions())
    assert "running" in statuses, statuses               # the cancelled member, mid-session

    again = study_process(*args[:-1], f"hydra.sweep.dir={tmp_path / 'sweep2'}", cwd=tmp_path,
                          timeout=300, environ=e)
    assert again.returncode == 0, (again.stdout[-2000:], again.stderr[-2000:])
    lines = sorted(ln for f in (tmp_path / "sweep2" / ".submitit").glob("*_*/*_log.out")
                   for ln in f.read_text().splitlines() if ln.startswith("cal: "))
    assert sum(" is complete: skipped" in ln for ln in lines) == statuses.count("completed")
    assert sum(" resumed, " in ln for ln in lines) == 1, lines

    # the same members with joblib on this machine: the same final trials and forms
    ref = study_process("calibrate", "--multirun", "study=ref", "participant=1,2,3", CAL_BLOCKS,
                        "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                        f"hydra.sweep.dir={tmp_path / 'sweep3'}", cwd=tmp_path, timeout=300)
    assert ref.returncode == 0, ref.stderr[-2000:]
    root = tmp_path / "studies"
    slurm_final, slurm_tlx = _finals(root, "cal")
    ref_final, ref_tlx = _finals(root, "ref")
    assert len(slurm_final) == 12 and set(slurm_final.outcome) == {"success"}
    assert sorted(slurm_final.attempt) == [1] * 11 + [2]   # the cancelled trial, run again
    pd.testing.assert_frame_equal(slurm_final.drop(columns="attempt"),
                                  ref_final.drop(columns="attempt"))
    pd.testing.assert_frame_equal(slurm_tlx, ref_tlx)
    with StudyStore.open(root, "cal", create=False) as store:
        trials = store.trials_table()
    assert set(trials.loc[trials.outcome == "aborted", "reason"]) == {"crash"}  # the cancelled
