"""Fault injection on the commit path, with real processes: ``study run`` SIGKILLed at every named
kill point (``study.faults``), then resumed, then ``study verify`` (in this process: what it reads
is the subject); the write-ahead log deleted after a kill; the lock file removed under a live
session; a stale owner; hostile IDs.

Each run is a 4-trial session (two blocks of two, each with a NASA-TLX form) of a synthetic
participant, frames off and a short trial timeout, so a trial takes a fraction of a second; what
is checked is what survives: no completed trial thrown away (no aborted row for a trial whose
file was written), none lost, none duplicated, one form per block, and ``study verify`` clean.
"""
from __future__ import annotations

import os
import signal
import socket
import sqlite3
import time

import pytest
from harness_helpers import study_cli, study_popen, study_process

from study.faults import POINTS

BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
          "{phase:test,condition:placebo,trials:2,tlx:true}]")
SESSION = ("study=S", "protocol=validity", "apparatus.frames.enabled=false",
           "operator.skill=5", BLOCKS)


def run(cwd, *extra, participant="P01", kill_at=None):
    return study_process("run", f"participant={participant}", *SESSION, *extra, cwd=cwd,
                         kill_at=kill_at)


def db(cwd) -> sqlite3.Connection:
    conn = sqlite3.connect(cwd / "studies" / "S" / "study.sqlite")
    conn.row_factory = sqlite3.Row
    return conn


def trial_files(cwd) -> set[str]:
    folder = cwd / "studies" / "S"
    return {p.relative_to(folder).as_posix() for p in (folder / "trials").rglob("*.trial.zip")}


def check_complete(cwd, files_before_resume: set[str]) -> list[sqlite3.Row]:
    """The session finished with one final row per planned trial and a form per block, every
    file written before the resume recorded as a final (not aborted) trial, and verify clean."""
    conn = db(cwd)
    rows = conn.execute("SELECT * FROM trials ORDER BY block, trial, attempt").fetchall()
    finals = [(r["block"], r["trial"]) for r in rows if r["outcome"] != "aborted"]
    assert sorted(finals) == [(1, 1), (1, 2), (2, 1), (2, 2)]          # none lost, none twice
    named = {r["trial_file"]: r["outcome"] for r in rows if r["trial_file"]}
    for f in files_before_resume:                                     # none thrown away
        assert named.get(f) in ("success", "failed"), (f, named.get(f))
    assert conn.execute("SELECT status FROM sessions").fetchone()[0] == "completed"
    forms = conn.execute("SELECT block FROM tlx_forms ORDER BY block").fetchall()
    assert [f[0] for f in forms] == [1, 2]
    conn.close()
    v = study_cli("verify", "study=S", cwd=cwd)     # in this process: what it reads is the subject
    assert v.returncode == 0, v.stdout + v.stderr
    return rows


@pytest.mark.parametrize("point", [p for p in POINTS if not p.startswith("import_")])
def test_a_kill_at_each_point_of_the_commit_path_loses_and_throws_away_nothing(tmp_path, point):
    # the third time for the trial's points (block 2's first trial), the first otherwise
    kill_at = point + (":3" if point.startswith("trial_") else "")
    killed = run(tmp_path, kill_at=kill_at)
    assert killed.returncode == -signal.SIGKILL, killed.stdout + killed.stderr
    before = trial_files(tmp_path)
    resumed = run(tmp_path, "resume=true")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    rows = check_complete(tmp_path, before)
    aborted = [r for r in rows if r["outcome"] == "aborted"]
    # every kill came after the trial's bytes were synced, or between trials: nothing to rerun
    assert aborted == [], [dict(r) for r in aborted]
    if point in ("trial_file_linked", "trial_folder_synced", "trial_file_written"):
        assert "recorded from trials/P01/s01-b02-t01-a1.trial.zip" in resumed.stdout
        conn = db(tmp_path)
        (row,) = conn.execute("SELECT id FROM trials WHERE block = 2 AND trial = 1").fetchall()
        actors = {a[0] for a in conn.execute(
            "SELECT actor FROM audit_log WHERE table_name = 'trials' AND row_id = ?", (row[0],))}
        conn.close()
        assert actors == {"harness (recovery: study run resume=true)"}
    assert not list((tmp_path / "studies" / "S" / "trials").rglob("*.tmp"))


def test_a_kill_mid_trial_records_the_attempt_as_aborted_and_runs_it_again(tmp_path):
    proc = study_popen("run", "participant=P01", *SESSION[:3], BLOCKS, cwd=tmp_path)
    for line in proc.stdout:
        if "trial 1 of 4" in line:
            time.sleep(0.5)          # inside trial 2, before its file
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait(timeout=30)
    before = trial_files(tmp_path)
    resumed = run(tmp_path, "resume=true")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    rows = check_complete(tmp_path, before)
    assert [(r["block"], r["trial"], r["attempt"], r["reason"]) for r in rows
            if r["outcome"] == "aborted"] == [(1, 2, 1, "crash")]


@pytest.mark.parametrize("kill_at, lost_form", [("trial_row_committed:3", False),
                                                ("tlx_form_stored:1", True)])
def test_a_lost_write_ahead_log_is_rebuilt_from_the_trial_files(tmp_path, kill_at, lost_form):
    killed = run(tmp_path, kill_at=kill_at)
    assert killed.returncode == -signal.SIGKILL
    before = trial_files(tmp_path)
    for suffix in ("-wal", "-shm"):
        (tmp_path / "studies" / "S" / f"study.sqlite{suffix}").unlink(missing_ok=True)
    resumed = run(tmp_path, "resume=true")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "lost its write-ahead log" in resumed.stdout
    assert ("block 1's NASA-TLX form is not in the database" in resumed.stdout) == lost_form
    rows = check_complete(tmp_path, before)
    assert [r for r in rows if r["outcome"] == "aborted"] == []


def test_verify_repair_rebuilds_after_a_lost_log_and_names_the_lost_form(tmp_path):
    assert run(tmp_path, kill_at="tlx_form_stored:1").returncode == -signal.SIGKILL
    for suffix in ("-wal", "-shm"):
        (tmp_path / "studies" / "S" / f"study.sqlite{suffix}").unlink(missing_ok=True)
    v = study_cli("verify", "study=S", cwd=tmp_path)
    assert v.returncode == 1 and "start and row were lost" in v.stdout
    r = study_cli("verify", "study=S", "repair=true", "by=AB", cwd=tmp_path)   # relative root
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("recovered: P01 session 1 block 1") == 2
    assert "block 1's NASA-TLX form is not in the database" in r.stdout
    assert "study tlx study=S participant=P01 block=1" in r.stdout


def test_verify_repair_with_the_default_relative_root(tmp_path):
    assert run(tmp_path, kill_at="trial_folder_synced:2").returncode == -signal.SIGKILL
    r = study_cli("verify", "study=S", "repair=true", "by=XX", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "recovered: P01 session 1 block 1 trial 2 attempt 1" in r.stdout
    resumed = run(tmp_path, "resume=true")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    check_complete(tmp_path, trial_files(tmp_path))


def test_a_running_session_is_not_taken_over_when_its_lock_file_is_removed(tmp_path):
    first = study_popen("run", "participant=P01", *SESSION[:3], BLOCKS, cwd=tmp_path)
    try:
        for line in first.stdout:
            if "trial 1 of 4" in line:
                break
        (tmp_path / "studies" / "S" / "locks" / "P01.lock").unlink()
        second = run(tmp_path, "resume=true")
        assert second.returncode == 2, second.stdout + second.stderr
        assert f"pid {first.pid} on host {socket.gethostname()}" in second.stderr
        assert "wait for it to end" in second.stderr
        rest = first.stdout.read()
        assert first.wait(timeout=120) == 0, rest
    finally:
        if first.poll() is None:
            first.kill()
    check_complete(tmp_path, trial_files(tmp_path))


def test_a_stale_owner_is_named_and_taken_over_only_deliberately(tmp_path):
    assert run(tmp_path, kill_at="trial_row_committed:1").returncode == -signal.SIGKILL
    conn = db(tmp_path)   # an owner that cannot be shown gone: a live pid, a stopped heartbeat
    conn.execute("UPDATE session_owners SET pid = ?, heartbeat_at = '2026-01-01T00:00:00.000Z'",
                 (os.getpid(),))
    conn.commit()
    conn.close()
    refused = run(tmp_path, "resume=true")
    assert refused.returncode == 2
    assert f"pid {os.getpid()}" in refused.stderr and "takeover=true" in refused.stderr
    taken = run(tmp_path, "resume=true", "takeover=true")
    assert taken.returncode == 0, taken.stdout + taken.stderr
    check_complete(tmp_path, trial_files(tmp_path))
    conn = db(tmp_path)
    (entry,) = conn.execute("SELECT actor, reason FROM audit_log WHERE table_name = "
                            "'session_owners'").fetchall()
    conn.close()
    assert "taken over from a stale owner" in entry["reason"]


HOSTILE_IDS = ("../../../../victim1", "JaneDoe1", "P01/../../x")


@pytest.mark.parametrize("existing_study", [False, True])
def test_a_hostile_participant_id_touches_no_file(tmp_path, existing_study):
    work = tmp_path / "a" / "b" / "c" / "d"
    work.mkdir(parents=True)
    if existing_study:
        assert run(work).returncode == 0
    victim = tmp_path / "victim1.lock"
    victim.write_text("precious")
    before = sorted(p.as_posix() for p in tmp_path.rglob("*"))
    for pid in HOSTILE_IDS:
        r = run(work, participant=pid)
        assert r.returncode == 2, r.stdout + r.stderr
        assert "is not a valid pseudonymous ID" in r.stderr and "Traceback" not in r.stderr
        assert victim.read_text() == "precious"
        assert sorted(p.as_posix() for p in tmp_path.rglob("*")) == before, pid
