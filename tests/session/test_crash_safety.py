"""Crash safety and concurrency with real processes: a worker SIGKILLed while it writes trials
leaves a consistent database that holds everything it committed; resuming records the attempt in
progress as aborted and reruns it; concurrent writers to one study stay consistent."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from harness_helpers import HERE, check_consistent, env

from study.storage import StudyStore

WORKER = str(HERE / "store_worker.py")


def worker(root, study, participant, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, WORKER, str(root), study, participant, *args],
                            env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, bufsize=1)


@pytest.mark.parametrize("kill_after, delay_ms", [(1, 0), (4, 7), (9, 15)])
def test_sigkill_mid_session_loses_nothing_committed(tmp_path, kill_after, delay_ms):
    root = tmp_path / "studies"
    proc = worker(root, "crash", "S01", "--frames", "60")
    committed = []
    try:
        for line in proc.stdout:
            if line.startswith("committed"):
                committed.append(tuple(int(x) for x in line.split()[1:]))
                if len(committed) == kill_after:
                    time.sleep(delay_ms / 1000)
                    os.kill(proc.pid, signal.SIGKILL)
                    break
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()

    with StudyStore.open(root, "crash") as store:
        check_consistent(store)
        (session,) = store.sessions("S01")
        rows = store.trials(session.id)
        recorded = {(r["block"], r["trial"], r["attempt"]) for r in rows}
        assert set(committed) <= recorded  # nothing committed is lost
        assert session.status == "running"
        before = {r["id"]: r for r in rows}
        pending = {(t.block, t.trial, t.attempt) for t in store.in_progress(session.id)}

    resumed = subprocess.run([sys.executable, WORKER, str(root), "crash", "S01", "--resume"],
                             env=env(), capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert "done" in resumed.stdout

    with StudyStore.open(root, "crash") as store:
        check_consistent(store)
        (session,) = store.sessions("S01")
        assert session.status == "completed"
        rows = store.trials(session.id)
        for rid, r in before.items():  # earlier records unchanged
            now = [x for x in rows if x["id"] == rid][0]
            assert now == r
        aborted = {(r["block"], r["trial"], r["attempt"]) for r in rows
                   if r["outcome"] == "aborted"}
        assert aborted == pending  # the attempt in progress, and only it, became aborted
        finals = [(r["block"], r["trial"]) for r in rows if r["outcome"] != "aborted"]
        assert sorted(finals) == sorted((b["block"], t["trial"]) for b in session.plan["blocks"]
                                        for t in b["trials"])
        for r in rows:
            if r["outcome"] == "aborted":
                assert r["reason"] == "crash"
                retry = [x for x in rows if (x["block"], x["trial"]) == (r["block"], r["trial"])
                         and x["attempt"] == r["attempt"] + 1][0]
                assert retry["seed"] == r["seed"]
        assert store.integrity_check() == "ok"


def test_concurrent_sessions_into_one_study(tmp_path):
    root = tmp_path / "studies"
    StudyStore.open(root, "conc").close()  # both workers find the schema in place or not: fine
    procs = [worker(root, "conc", code, "--frames", "4") for code in ("S01", "S02", "S03")]
    outs = [p.communicate(timeout=180) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert out.count("committed") == 12
    with StudyStore.open(root, "conc") as store:
        check_consistent(store)
        assert sorted(p.index for p in store.participants()) == [0, 1, 2]
        assert all(s.status == "completed" for s in store.sessions())
        df = store.trials_table()
        assert len(df) == 36 and df.groupby("participant").size().tolist() == [12, 12, 12]
        # every insert was audited exactly once
        n_audit = store.conn.execute("SELECT COUNT(*) FROM audit_log WHERE table_name = 'trials' "
                                     "AND action = 'insert'").fetchone()[0]
        assert n_audit == 36


def test_racing_writers_on_the_same_records(tmp_path):
    root = tmp_path / "studies"
    code = ("import sys; from study.storage import StudyStore, StorageError\n"
            "s = StudyStore.open(sys.argv[1], 'race')\n"
            "try:\n"
            "    s.enroll_participant('S07', synthetic=True); print('enrolled')\n"
            "except StorageError as e:\n"
            "    print('refused', e)\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(root)], env=env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(4)]
    outs = [p.communicate(timeout=60) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    results = [o.split()[0] for o, _ in outs]
    assert results.count("enrolled") == 1 and results.count("refused") == 3

    # two connections to one session: the second cannot start a trial the first is running,
    # nor record an attempt twice
    from harness_helpers import enroll_and_start, run_trial

    a = StudyStore.open(root, "race")
    b = StudyStore.open(root, "race")
    _, session = enroll_and_start(a, "S07")
    spec = a.begin_trial(session.id)
    from study.storage import StorageError, TrialInProgressError

    with pytest.raises(TrialInProgressError):
        b.begin_trial(session.id)
    run_trial(a, spec)
    from contracts.outcomes import SUCCESS

    with pytest.raises(StorageError, match="already recorded"):
        b.commit_trial(spec, SUCCESS, completion_time_s=1.0, trial_file=spec.file_path)
    check_consistent(b)
    a.close()
    b.close()
