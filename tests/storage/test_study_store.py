"""The study database: pragmas, schema versions and migrations, participants and consent,
sessions, trial commits that never overwrite, the append-only audit log, status and export."""
from __future__ import annotations

import json
import sqlite3
from contextlib import closing

import pandas as pd
import pytest
from harness_helpers import (PERSON_META, check_consistent, enroll_and_start, make_record,
                             run_session, run_trial, seed_protocol, study_cli)

from contracts.outcomes import SUCCESS, Outcome
from study.errors import UserError
from study.storage import LATEST_VERSION, StorageError, StudyStore, TrialInProgressError
from study.storage import schema as S
from study.storage.store import migrate
from study.trialfile import write_trial
from study.verbs.status import status_lines

TRIAL_COLUMNS = ["study", "participant", "session", "block", "phase", "condition", "trial",
                 "attempt", "peg_from", "peg_to", "outcome", "reason", "completion_time_s",
                 "synthetic", "trial_file"]
TLX_COLUMNS = ["study", "participant", "block", "condition", "mental", "physical", "temporal",
               "performance", "effort", "frustration", "w_mental", "w_physical", "w_temporal",
               "w_performance", "w_effort", "w_frustration", "wwl", "raw_tlx", "entry",
               "synthetic"]


@pytest.fixture
def store(tmp_path):
    s = StudyStore.open(tmp_path / "studies", "s1")
    yield s
    s.close()


def raw(store) -> sqlite3.Connection:
    return sqlite3.connect(store.db_path, isolation_level=None)


def test_database_settings(store):
    c = store.conn
    assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert c.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    assert c.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert c.execute("PRAGMA busy_timeout").fetchone()[0] == 60000
    assert c.execute("PRAGMA application_id").fetchone()[0] == S.APPLICATION_ID
    assert c.execute("PRAGMA user_version").fetchone()[0] == LATEST_VERSION
    assert store.db_path.name == "study.sqlite" and store.db_path.parent.name == "s1"
    tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"schema_version", "participants", "sessions", "blocks", "trials", "tlx_forms",
            "audit_log"} <= tables


def test_newer_schema_is_refused(store, tmp_path):
    with closing(raw(store)) as c:
        c.execute("INSERT INTO schema_version VALUES (99, 'x', 'from the future')")
    store.close()
    with pytest.raises(StorageError, match="schema version 99, newer than this harness"):
        StudyStore.open(tmp_path / "studies", "s1")
    r = study_cli("status", f"storage.root={tmp_path / 'studies'}", "study=s1")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "newer than this harness" in r.stderr
    with closing(sqlite3.connect(store.db_path)) as c:  # untouched
        assert c.execute("SELECT MAX(version) FROM schema_version").fetchone()[0] == 99


def test_migrations_apply_in_order(store):
    store.close()
    applied = []
    n = S.LATEST_VERSION

    def next1(conn):
        applied.append(n + 1)
        conn.execute("ALTER TABLE participants ADD COLUMN notes TEXT")

    def next2(conn):
        applied.append(n + 2)
        conn.execute("CREATE TABLE extra (id INTEGER PRIMARY KEY)")

    migrations = S.MIGRATIONS + (S.Migration(n + 1, "notes", next1),
                                 S.Migration(n + 2, "extra", next2))
    conn = sqlite3.connect(store.db_path, isolation_level=None)
    assert migrate(conn, store.db_path, migrations) == n + 2
    assert applied == [n + 1, n + 2]
    assert [r[0] for r in conn.execute("SELECT version FROM schema_version ORDER BY version")] \
        == list(range(1, n + 3))
    assert conn.execute("PRAGMA user_version").fetchone()[0] == n + 2
    assert migrate(conn, store.db_path, migrations) == n + 2 and applied == [n + 1, n + 2]
    conn.close()


def test_a_version_1_database_is_upgraded_in_place(tmp_path):
    """A study recorded before ``study import`` existed (schema v1) gains the import tables on
    open, keeping its records."""
    folder = tmp_path / "old"
    folder.mkdir()
    conn = sqlite3.connect(folder / "study.sqlite", isolation_level=None)
    assert migrate(conn, folder / "study.sqlite", S.MIGRATIONS[:1]) == 1
    conn.close()
    with StudyStore.open(tmp_path, "old") as st:
        assert st.schema_version == S.LATEST_VERSION >= 2
        names = {r[0] for r in st.conn.execute("SELECT name FROM sqlite_master")}
        assert {"imports", "imported_rows", "audit_imported_rows_insert"} <= names
        st.enroll_participant("P01", synthetic=True)
        assert [p.code for p in st.participants()] == ["P01"]


def test_a_failed_migration_changes_nothing(store):
    store.close()
    n = S.LATEST_VERSION

    def broken(conn):
        conn.execute("CREATE TABLE half (id INTEGER)")
        raise RuntimeError("boom")

    conn = sqlite3.connect(store.db_path, isolation_level=None)
    with pytest.raises(RuntimeError):
        migrate(conn, store.db_path, S.MIGRATIONS + (S.Migration(n + 1, "broken", broken),))
    assert conn.execute("SELECT MAX(version) FROM schema_version").fetchone()[0] == n
    assert not conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'half'").fetchone()
    conn.close()


def test_other_sqlite_files_are_refused(tmp_path):
    (tmp_path / "x").mkdir()
    with closing(sqlite3.connect(tmp_path / "x" / "study.sqlite")) as c:
        c.execute("CREATE TABLE t (a)")
        c.commit()
    with pytest.raises(StorageError, match="not a study database"):
        StudyStore.open(tmp_path, "x")
    with pytest.raises(StorageError, match="no study 'y'"):
        StudyStore.open(tmp_path, "y", create=False)


def test_participants_pseudonymous_validated_and_consented(store):
    fields = seed_protocol().participant_fields
    for bad in ("Alice", "P01 Smith", "P 01", "", "1234"):
        with pytest.raises(UserError, match="pseudonymous ID"):
            store.enroll_participant(bad, metadata=PERSON_META, fields=fields,
                                     consent="command_line")
    with pytest.raises(UserError, match="'name' is not defined by the protocol"):
        store.enroll_participant("P01", metadata={**PERSON_META, "name": "Alice"}, fields=fields,
                                 consent="command_line")
    with pytest.raises(UserError, match="handedness='both' is not allowed"):
        store.enroll_participant("P01", metadata={**PERSON_META, "handedness": "both"},
                                 fields=fields, consent="command_line")
    with pytest.raises(UserError, match="missing: age_band"):
        store.enroll_participant("P01", metadata={k: v for k, v in PERSON_META.items()
                                                  if k != "age_band"}, fields=fields,
                                 consent="command_line")
    with pytest.raises(StorageError, match="informed consent"):
        store.enroll_participant("P01", metadata=PERSON_META, fields=fields)
    p = store.enroll_participant("P01", metadata=PERSON_META, fields=fields,
                                 consent="command_line")
    assert p.index == 0 and p.consent_method == "command_line" and p.consent_confirmed_at
    assert not p.synthetic and p.metadata == PERSON_META
    s = store.enroll_participant("S02", synthetic=True, fields=fields)
    assert s.index == 1 and s.synthetic and s.consent_method == "not_applicable_synthetic"
    with pytest.raises(StorageError, match="already enrolled"):
        store.enroll_participant("S02", synthetic=True, fields=fields)
    with pytest.raises(StorageError, match="index 1 is already taken"):
        store.enroll_participant("S03", synthetic=True, fields=fields, participant_index=1)
    # the database refuses a person without a consent time, whatever the caller
    with pytest.raises(sqlite3.IntegrityError):
        store.conn.execute("INSERT INTO participants (code, participant_index, synthetic, "
                           "metadata_json, fields_json, consent_method, enrolled_at) VALUES "
                           "('P09', 9, 0, '{}', '[]', 'prompt', 'now')")
    assert len(store.participants_table()) == 2


def test_sessions_plans_and_finishing(store):
    p, session = enroll_and_start(store, "P01", synthetic=False)
    assert session.number == 1 and session.status == "running"
    assert session.plan["participant_index"] == p.index and session.code_version
    assert store.session_config(session.id) == {"test": True}
    assert [b["block"] for b in store.conn.execute(
        "SELECT block FROM blocks WHERE session_id = ?", (session.id,))] == [1, 2, 3, 4]
    with pytest.raises(StorageError, match="still running"):
        enroll_and_start(store, "P01")
    with pytest.raises(StorageError, match="12 trial"):
        store.finish_session(session.id)
    from study.protocol import make_plan, plan_rng

    other = make_plan(seed_protocol(), 5, plan_rng(0, 5))
    with pytest.raises(StorageError, match="index 5"):
        store.start_session("P01", other)
    store.abandon_session(session.id, "participant left")
    assert store.session(session.id).status == "abandoned"
    _, s2 = enroll_and_start(store, "P01")
    assert s2.number == 2
    assert run_session(store, s2.id) == 12
    assert store.begin_trial(s2.id) is None
    assert store.finish_session(s2.id).status == "completed"
    check_consistent(store)


def test_commits_never_overwrite_and_need_the_file(store, tmp_path):
    _, session = enroll_and_start(store, "S01")
    spec = store.begin_trial(session.id)
    assert spec.attempt == 1 and spec.seq == 1 and spec.file_path.parent.name == "S01"
    with pytest.raises(StorageError, match="does not exist"):
        store.commit_trial(spec, SUCCESS, completion_time_s=10, trial_file=spec.file_path)
    outside = tmp_path / "elsewhere.trial.zip"
    write_trial(outside, make_record(spec))
    with pytest.raises(StorageError, match="outside the study folder"):
        store.commit_trial(spec, SUCCESS, completion_time_s=10, trial_file=outside)
    junk = store.folder / "trials" / "junk.trial.zip"
    junk.parent.mkdir(parents=True, exist_ok=True)
    junk.write_bytes(b"not a zip")
    with pytest.raises(StorageError, match="not a trial file"):
        store.commit_trial(spec, SUCCESS, completion_time_s=10, trial_file=junk)
    with pytest.raises(StorageError, match="needs its trial file"):
        store.commit_trial(spec, Outcome("failed", "timeout"), completion_time_s=240)
    write_trial(spec.file_path, make_record(spec))
    with pytest.raises(StorageError, match="completion time"):
        store.commit_trial(spec, SUCCESS, trial_file=spec.file_path)
    store.commit_trial(spec, SUCCESS, completion_time_s=42.5, trial_file=spec.file_path)
    with pytest.raises(StorageError, match="already recorded .*refusing to overwrite"):
        store.commit_trial(spec, SUCCESS, completion_time_s=41.0, trial_file=spec.file_path)
    with pytest.raises(FileExistsError):
        write_trial(spec.file_path, make_record(spec))
    (row,) = store.trials(session.id)
    assert row["completion_time_s"] == 42.5 and row["trial_file"] == spec.file_rel
    # the database refuses the same key or a changed file reference, whatever the caller
    with pytest.raises(sqlite3.IntegrityError):
        store.conn.execute("UPDATE trials SET trial_file = 'x.trial.zip' WHERE id = ?",
                           (row["id"],))
    with pytest.raises(sqlite3.IntegrityError):
        store.conn.execute("DELETE FROM trials")


def test_an_unrecorded_attempt_is_aborted_and_rerun_with_its_seed(store):
    _, session = enroll_and_start(store, "S01")
    run_trial(store, store.begin_trial(session.id))
    spec = store.begin_trial(session.id)  # ... and the process dies here
    with pytest.raises(TrialInProgressError, match="never recorded"):
        store.begin_trial(session.id)
    assert [s.trial for s in store.in_progress(session.id)] == [2]
    assert "in progress, not recorded" in "\n".join(status_lines(store.status()))
    (marked,) = store.mark_aborted_in_progress(session.id)
    assert (marked.block, marked.trial, marked.attempt) == (1, 2, 1)
    retry = store.begin_trial(session.id)
    assert (retry.block, retry.trial, retry.attempt, retry.seed) == (1, 2, 2, spec.seed)
    assert retry.file_rel != spec.file_rel
    run_trial(store, retry)
    rows = store.trials(session.id)
    assert [(r["trial"], r["attempt"], r["outcome"], r["reason"]) for r in rows] == [
        (1, 1, "success", "completed"), (2, 1, "aborted", "crash"), (2, 2, "success", "completed")]


def test_audit_log_records_changes_and_refuses_edits(store):
    p, session = enroll_and_start(store, "P01", synthetic=False)
    run_session(store, session.id)
    store.correct_participant("P01", "handedness", "left", reason="misheard at intake",
                              actor="AB")
    store.correct_trial(session.id, 2, 1, 1, "outcome", "failed:timeout",
                        reason="video shows a timeout", actor="AB")
    with pytest.raises(StorageError, match="aborted outcomes are never changed"):
        store.correct_trial(session.id, 2, 1, 1, "outcome", "aborted:experimenter",
                            reason="x", actor="AB")
    with pytest.raises(StorageError, match="needs a reason"):
        store.correct_participant("P01", "handedness", "right", reason=" ", actor="AB")
    with pytest.raises(UserError, match="not allowed"):
        store.correct_participant("P01", "handedness", "both", reason="x", actor="AB")
    log = store.audit_log("participants", p.id)
    assert log[0]["action"] == "insert" and json.loads(log[0]["new_value"])["code"] == "P01"
    (edit,) = [r for r in log if r["action"] == "update"]
    assert json.loads(edit["old_value"])["handedness"] == "right"
    assert json.loads(edit["new_value"])["handedness"] == "left"
    assert (edit["actor"], edit["reason"]) == ("AB", "misheard at intake") and edit["at"]
    trial_edits = [r for r in store.audit_log("trials") if r["action"] == "update"]
    assert {(r["field"], r["old_value"], r["new_value"]) for r in trial_edits} == {
        ("outcome", "success", "failed"), ("reason", "completed", "timeout")}
    r = study_cli("correct", f"storage.root={store.folder.parent}", "study=s1", "target=audit",
                  "participant=P01")
    assert r.returncode == 0 and "misheard at intake" in r.stdout and "video shows" in r.stdout

    c = raw(store)
    n = c.execute("SELECT COUNT(*) FROM audit_log").fetchone()[0]
    with pytest.raises(sqlite3.IntegrityError, match="append-only"):
        c.execute("UPDATE audit_log SET reason = 'nothing happened'")
    with pytest.raises(sqlite3.IntegrityError, match="append-only"):
        c.execute("DELETE FROM audit_log")
    with pytest.raises(sqlite3.IntegrityError, match="never deleted"):
        c.execute("DELETE FROM participants")
    # even a change made behind the store's back is logged
    c.execute("UPDATE sessions SET status_reason = 'poked' WHERE id = ?", (session.id,))
    last = c.execute("SELECT field, new_value, actor FROM audit_log ORDER BY id DESC").fetchone()
    assert last == ("status_reason", "poked", "unknown (no context)")
    assert c.execute("SELECT COUNT(*) FROM audit_log").fetchone()[0] == n + 1
    c.close()


def test_status_and_export(store, tmp_path):
    _, s1 = enroll_and_start(store, "S01")
    run_session(store, s1.id)
    _, s2 = enroll_and_start(store, "S02")
    for _ in range(4):
        run_trial(store, store.begin_trial(s2.id))
    st = store.status()
    (a, b) = st.participants
    assert (a.sessions[0].trials_done, a.sessions[0].trials_remaining) == (12, 0)
    assert a.sessions[0].tlx_missing == [3, 4]
    assert (b.sessions[0].trials_done, b.sessions[0].trials_remaining) == (4, 8)
    assert b.sessions[0].tlx_missing == []
    r = study_cli("status", f"storage.root={store.folder.parent}", "study=s1")
    assert r.returncode == 0
    assert "trials 4/12 done, 8 remaining" in r.stdout and "missing for block(s) 3, 4" in r.stdout

    out = tmp_path / "export"
    args = ("export", f"storage.root={store.folder.parent}", "study=s1", f"out={out}")
    r = study_cli(*args)
    assert r.returncode == 0, r.stderr
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials.columns[:len(TRIAL_COLUMNS)]) == TRIAL_COLUMNS
    assert len(trials) == 16 and set(trials["participant"]) == {"S01", "S02"}
    pq = pd.read_parquet(out / "trials.parquet")
    assert list(pq.columns) == list(trials.columns) and pq["synthetic"].dtype == bool
    assert (pq["completion_time_s"] > 0).all()
    # counts are whole numbers in both formats (nullable: a trial may have no measures)
    assert str(pq["orientation_corrections"].dtype) == "Int64"
    text = (out / "trials.csv").read_text().splitlines()
    col = text[0].split(",").index("orientation_corrections")
    assert all("." not in line.split(",")[col] for line in text[1:])
    tlx = pd.read_parquet(out / "tlx.parquet")
    assert list(tlx.columns[:len(TLX_COLUMNS)]) == TLX_COLUMNS and len(tlx) == 0
    assert len(pd.read_csv(out / "participants.csv")) == 2
    r = study_cli(*args)
    assert r.returncode == 2 and "refusing to overwrite" in r.stderr
    r = study_cli(*args, "overwrite=true", "formats=[csv]")
    assert r.returncode == 0, r.stderr


def test_metadata_and_consent_prompts():
    import io

    from study.protocol import ask_consent, ask_metadata
    from study.tlx.form import stream_prompter

    fields = seed_protocol().participant_fields
    out = io.StringIO()
    ask = stream_prompter(io.StringIO("\n".join(["", "99", "Alice", "1", "right", "1", "3"])),
                          out)
    meta = ask_metadata(fields, ask, out)
    assert meta == {"age_band": "18-24", "handedness": "right", "surgical_experience": "none",
                    "teleoperation_experience": "over_10h"}
    assert out.getvalue().count("not accepted") == 3
    assert ask_metadata(fields, stream_prompter(io.StringIO("1\n"), io.StringIO()),
                        io.StringIO()) is None
    assert ask_consent(stream_prompter(io.StringIO("yes\n"), io.StringIO()), io.StringIO())
    for text in ("y\n", "no\n", ""):
        assert not ask_consent(stream_prompter(io.StringIO(text), io.StringIO()), io.StringIO())
