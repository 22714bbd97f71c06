"""A session's lifecycle as the store records it: enrol the participant, store the plan as a new
session, record each trial's start and then its outcome, recover attempts a crash left
unrecorded, and finish or abandon the session.

A trial row is inserted only after its trial file has been written, synced, hashed, verified
and linked into place (``study.trialfile.write_and_verify``, whose SHA-256 :func:`commit_trial`
stores); a trial already recorded for the same (session, block, trial, attempt) is refused, never
overwritten.
"""
from __future__ import annotations

import json
import os
import socket
import sqlite3
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from contracts.outcomes import Outcome
from study.protocol.participants import check_metadata, check_participant_id, fields_to_data
from study.protocol.plan import validate_plan
from study.protocol.schema import DEFAULT_ID_PATTERN, ParticipantField
from study.storage import records as R
from study.storage.database import StudyDb, now_iso, to_json, write
from study.storage.errors import StorageError, TrialInProgressError
from study.storage.imports import refuse_imported
from study.storage.records import Participant, Session, StartedTrial
from study.storage.version import code_version as _code_version

CONSENT_METHODS = ("prompt", "command_line")


# ------------------------------------------------------------------------------------------------
# Participants and sessions
# ------------------------------------------------------------------------------------------------
def enroll_participant(db: StudyDb, code: str, *, synthetic: bool = False,
                       metadata: Optional[Mapping[str, Any]] = None,
                       fields: Sequence[ParticipantField] = (),
                       consent: Optional[str] = None,
                       consent_confirmed_at: Optional[str] = None,
                       participant_index: Optional[int] = None,
                       id_pattern: str = DEFAULT_ID_PATTERN,
                       actor: str = "experimenter") -> Participant:
    """Record a participant under a pseudonymous ID, before any session.

    ``fields`` are the protocol's field definitions; ``metadata`` is validated against them
    (a person must give every required field; synthetic participants may omit them). A person
    needs ``consent`` = ``'prompt'`` (the experimenter confirmed at a prompt) or
    ``'command_line'`` (``consent=confirmed``), recorded with the time. ``participant_index``
    (counterbalancing) defaults to the next free index.
    """
    check_participant_id(code, id_pattern)
    meta = check_metadata(fields, dict(metadata or {}), synthetic=synthetic)
    if synthetic:
        method, confirmed_at = "not_applicable_synthetic", None
    else:
        if consent not in CONSENT_METHODS:
            raise StorageError(f"participant {code}: informed consent must be confirmed "
                               "before anything is recorded (at the prompt, or "
                               "consent=confirmed on the command line)")
        method, confirmed_at = consent, consent_confirmed_at or now_iso()
    conn = db.conn
    with write(conn, actor, f"enrol participant {code}"):
        refuse_imported(db, f"enrol participant {code}")
        if conn.execute("SELECT 1 FROM participants WHERE code = ?", (code,)).fetchone():
            raise StorageError(f"participant {code} is already enrolled in study {db.name}")
        if participant_index is None:
            participant_index = int(conn.execute(
                "SELECT COALESCE(MAX(participant_index) + 1, 0) FROM participants"
            ).fetchone()[0])
        taken = conn.execute("SELECT code FROM participants WHERE participant_index = ?",
                             (participant_index,)).fetchone()
        if taken:
            raise StorageError(f"participant index {participant_index} is already taken by "
                               f"{taken['code']}")
        conn.execute(
            "INSERT INTO participants (code, participant_index, synthetic, metadata_json, "
            "fields_json, consent_method, consent_confirmed_at, enrolled_at) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (code, int(participant_index), int(bool(synthetic)), to_json(meta),
             to_json(fields_to_data(fields)), method, confirmed_at, now_iso()))
    return R.get_participant(db, code)  # type: ignore[return-value]


def start_session(db: StudyDb, participant: str, plan: Mapping, *,
                  config: Optional[Mapping] = None, code_version: Optional[str] = None,
                  actor: str = "harness") -> Session:
    """Store the plan (and config snapshot, code version) as a new session, with its blocks,
    before the first trial. Refused while the participant has a running session."""
    p = R.require_participant(db, participant)
    plan = json.loads(to_json(plan))
    try:
        validate_plan(plan)
    except ValueError as exc:
        raise StorageError(str(exc)) from None
    if plan.get("participant") not in (None, participant):
        raise StorageError(f"the plan is for participant {plan['participant']!r}, not "
                           f"{participant!r}")
    if plan["participant_index"] != p.index:
        raise StorageError(f"the plan was derived for participant index "
                           f"{plan['participant_index']}, but {participant} has index "
                           f"{p.index}")
    conn = db.conn
    with write(conn, actor, f"start session of {participant}"):
        running = conn.execute(
            "SELECT number FROM sessions WHERE participant_id = ? AND status = 'running'",
            (p.id,)).fetchone()
        if running:
            raise StorageError(f"participant {participant} has session {running['number']} "
                               "still running: resume it, or abandon it first")
        number = int(conn.execute(
            "SELECT COALESCE(MAX(number), 0) + 1 FROM sessions WHERE participant_id = ?",
            (p.id,)).fetchone()[0])
        cur = conn.execute(
            "INSERT INTO sessions (participant_id, number, protocol, study_seed, config_json, "
            "plan_json, code_version, started_at, status) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'running')",
            (p.id, number, str(plan["protocol"]), plan.get("study_seed"),
             to_json(dict(config or {})), to_json(plan), code_version or _code_version(),
             now_iso()))
        sid = int(cur.lastrowid)
        for b in plan["blocks"]:
            conn.execute(
                "INSERT INTO blocks (session_id, block, phase, condition, n_trials, tlx, "
                "rest_after_s) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (sid, b["block"], b["phase"], b["condition"], len(b["trials"]),
                 int(b["tlx"]), float(b.get("rest_after_s", 0.0))))
    return R.session(db, sid)


def require_running(db: StudyDb, s: Session) -> None:
    """Raise :class:`StorageError` unless the session is running now (re-read, not ``s``)."""
    status = db.conn.execute("SELECT status FROM sessions WHERE id = ?",
                             (s.id,)).fetchone()[0]
    if status != "running":
        raise StorageError(f"session {s.number} of {s.participant} is {status}, not running")


def finish_session(db: StudyDb, session_id: int, *, actor: str = "harness") -> Session:
    """Mark a session completed; refused while planned trials remain."""
    s = R.session(db, session_id)
    with write(db.conn, actor, f"finish session {s.number} of {s.participant}"):
        require_running(db, s)
        remaining = s.n_trials - len(R.final_trials(db, session_id))
        if remaining:
            raise StorageError(f"session {s.number} of {s.participant} still has "
                               f"{remaining} trial(s) to run")
        db.conn.execute("UPDATE sessions SET status = 'completed', ended_at = ? "
                        "WHERE id = ?", (now_iso(), session_id))
    return R.session(db, session_id)


def abandon_session(db: StudyDb, session_id: int, reason: str, *, actor: str = "experimenter"
                    ) -> Session:
    """End a running session without finishing it (its records stay), e.g. before starting
    a new session for the same participant."""
    s = R.session(db, session_id)
    if not reason:
        raise StorageError("abandoning a session needs a reason")
    with write(db.conn, actor, reason):
        require_running(db, s)
        db.conn.execute("UPDATE sessions SET status = 'abandoned', ended_at = ?, "
                        "status_reason = ? WHERE id = ?", (now_iso(), reason, session_id))
    return R.session(db, session_id)


# ------------------------------------------------------------------------------------------------
# Trials
# ------------------------------------------------------------------------------------------------
def in_progress(db: StudyDb, session_id: int) -> list[StartedTrial]:
    """Attempts started and never recorded (the process died during them)."""
    s = R.session(db, session_id)
    return [R.trial_spec(db, s, r["block"], r["trial"], r["attempt"], r["started_at"])
            for r in R.starts(db, session_id) if r["trial_id"] is None]


def next_unfinished_trial(db: StudyDb, session_id: int) -> Optional[StartedTrial]:
    """The next planned trial without a final (success or failed) record, as the attempt to
    run next (after aborted attempts: same seed, attempt + 1); None when all are done.
    Read-only: :func:`begin_trial` records the start."""
    return _next(db, R.session(db, session_id))


def _next(db: StudyDb, s: Session) -> Optional[StartedTrial]:
    final = R.final_trials(db, s.id)
    attempts: dict[tuple[int, int], int] = {}
    for r in R.starts(db, s.id):
        key = (r["block"], r["trial"])
        attempts[key] = max(attempts.get(key, 0), r["attempt"])
    for b in s.plan["blocks"]:
        for t in b["trials"]:
            key = (b["block"], t["trial"])
            if key not in final:
                attempt = attempts.get(key, 0) + 1
                spec = R.trial_spec(db, s, key[0], key[1], attempt)
                # a file no row names (an unrecoverable one, kept for ``study verify`` to
                # report) is never overwritten: the attempt takes the next free name
                while spec.file_path.exists():
                    attempt += 1
                    spec = R.trial_spec(db, s, key[0], key[1], attempt)
                return spec
    return None


def begin_trial(db: StudyDb, session_id: int, *, actor: str = "harness"
                ) -> Optional[StartedTrial]:
    """Record the start of the next unfinished trial and return it (None when the plan is
    done). Refused while an earlier start was never recorded: call
    :func:`mark_aborted_in_progress` first (``resume`` does)."""
    s = R.session(db, session_id)
    with write(db.conn, actor, "begin trial"):
        require_running(db, s)
        pending = [r for r in R.starts(db, session_id) if r["trial_id"] is None]
        if pending:
            r = pending[0]
            raise TrialInProgressError(
                f"{s.participant} session {s.number}: block {r['block']} trial {r['trial']} "
                f"attempt {r['attempt']} was started at {r['started_at']} (pid {r['pid']} on "
                f"{r['host']}) and never recorded; it is recorded as aborted when the session "
                "resumes (mark_aborted_in_progress)")
        spec = _next(db, s)
        if spec is None:
            return None
        started = now_iso()
        block_id = R.block_id(db, session_id, spec.block)
        db.conn.execute(
            "INSERT INTO trial_starts (session_id, block_id, trial, attempt, started_at, "
            "host, pid) VALUES (?, ?, ?, ?, ?, ?, ?)",
            (session_id, block_id, spec.trial, spec.attempt, started, socket.gethostname(),
             os.getpid()))
    return R.trial_spec(db, s, spec.block, spec.trial, spec.attempt, started)


def mark_aborted_in_progress(db: StudyDb, session_id: int, reason: str = "crash", *,
                             actor: str = "harness") -> list[StartedTrial]:
    """Record every started-but-unrecorded attempt of the session as aborted (``reason``),
    so the trial is run again (same seed, next attempt). Returns those attempts."""
    if not reason:
        raise StorageError("an aborted trial needs a reason")
    s = R.session(db, session_id)
    marked = []
    with write(db.conn, actor, f"resume: unrecorded attempts aborted ({reason})"):
        for r in R.starts(db, session_id):
            if r["trial_id"] is not None:
                continue
            spec = R.trial_spec(db, s, r["block"], r["trial"], r["attempt"], r["started_at"])
            _insert_trial(db, spec, r["id"], r["started_at"], Outcome("aborted", reason),
                          None, None, None, {})
            marked.append(spec)
    return marked


def commit_trial(db: StudyDb, spec: StartedTrial, outcome: Outcome, *,
                 completion_time_s: Optional[float] = None,
                 trial_file: Optional[str | os.PathLike] = None,
                 file_sha256: Optional[str] = None,
                 metrics: Optional[Mapping[str, Any]] = None,
                 ended_at: Optional[str] = None,
                 why: Optional[str] = None,
                 actor: str = "harness") -> int:
    """Record a finished (or aborted) attempt begun with :func:`begin_trial`.

    ``trial_file`` (required unless aborted) must already be written and synced inside the
    study folder; ``file_sha256`` is its SHA-256 as its writer computed it
    (``study.trialfile.write_and_verify(spec.file_path, result).file_sha256``, which also
    verified the file), stored with its path relative to the study folder. Without
    ``file_sha256`` the file is opened, checked as a trial file and hashed here. ``metrics``
    is what the block's TLX model and the report may use (``orientation_corrections``,
    ``drops``, ``regrasps``, ``closed_loop``, ...). ``ended_at`` is when the trial ended
    (default: now; a recovery gives the file's time); ``why`` the audit log's reason (default
    ``commit trial (OUTCOME)``).
    A record for the same attempt already present is refused, never replaced.

    Returns
    -------
    int
        The new trial row's id.
    """
    completion_time_s, rel, sha = _checked_record(db, spec, outcome, completion_time_s,
                                                  trial_file, file_sha256)
    with write(db.conn, actor, why or f"commit trial ({outcome.kind})"):
        st = db.conn.execute(
            "SELECT st.id, st.started_at FROM trial_starts st JOIN blocks b "
            "ON b.id = st.block_id WHERE b.session_id = ? AND b.block = ? AND st.trial = ? "
            "AND st.attempt = ?", (spec.session_id, spec.block, spec.trial, spec.attempt)
        ).fetchone()
        if st is None:
            raise StorageError(f"{spec.label()} was never begun (begin_trial records the "
                               "start before the trial runs)")
        return _insert_trial(db, spec, st["id"], st["started_at"], outcome,
                             completion_time_s, rel, sha, dict(metrics or {}), ended_at)


def rebuild_trial(db: StudyDb, spec: StartedTrial, outcome: Outcome, *, started_at: str,
                  ended_at: str, completion_time_s: Optional[float], file_sha256: str,
                  metrics: Mapping[str, Any], why: str, actor: str = "harness") -> int:
    """Record an attempt whose start and row were both lost (the write-ahead log was lost after
    its trial file was written): its start and its row from the file, in one transaction.

    Parameters
    ----------
    spec : StartedTrial
        The attempt its file's name and manifest name (``study.storage.recovery``).
    started_at, ended_at : str
        ISO times as the file shows them (written time less the trial's wall time).
    file_sha256 : str
        The SHA-256 of the intact file.
    why : str
        The audit log's reason.

    Returns
    -------
    int
        The new trial row's id.
    """
    completion_time_s, rel, sha = _checked_record(db, spec, outcome, completion_time_s,
                                                  spec.file_rel, file_sha256)
    with write(db.conn, actor, why):
        require_running(db, R.session(db, spec.session_id))
        exists = db.conn.execute(
            "SELECT 1 FROM trial_starts st JOIN blocks b ON b.id = st.block_id WHERE "
            "b.session_id = ? AND b.block = ? AND st.trial = ? AND st.attempt = ?",
            (spec.session_id, spec.block, spec.trial, spec.attempt)).fetchone()
        if exists:
            raise StorageError(f"{spec.label()}: its start is recorded; it is committed, not "
                               "rebuilt")
        cur = db.conn.execute(
            "INSERT INTO trial_starts (session_id, block_id, trial, attempt, started_at, "
            "host, pid) VALUES (?, ?, ?, ?, ?, NULL, NULL)",
            (spec.session_id, R.block_id(db, spec.session_id, spec.block), spec.trial,
             spec.attempt, started_at))
        return _insert_trial(db, spec, int(cur.lastrowid), started_at, outcome,
                             completion_time_s, rel, sha, dict(metrics), ended_at)


def _checked_record(db: StudyDb, spec: StartedTrial, outcome: Outcome,
                    completion_time_s: Optional[float],
                    trial_file: Optional[str | os.PathLike], file_sha256: Optional[str]):
    """The completion time, the file's path relative to the study folder and its SHA-256 of a
    record about to be committed, each checked (the file inside the study folder, present, a
    trial file)."""
    from study.trialfile import TrialFileError, read_manifest
    from study.trialfile import file_sha256 as hash_file

    if not isinstance(outcome, Outcome):
        raise TypeError("outcome must be a contracts.outcomes.Outcome")
    if completion_time_s is not None:
        completion_time_s = float(completion_time_s)
        if not (completion_time_s >= 0 and completion_time_s < float("inf")):
            raise StorageError(f"{spec.label()}: completion_time_s={completion_time_s!r} "
                               "must be finite and >= 0")
    if outcome.is_success and completion_time_s is None:
        raise StorageError(f"{spec.label()}: a success needs its completion time")
    rel = sha = None
    if trial_file is None:
        if outcome.kind != "aborted":
            raise StorageError(f"{spec.label()}: a {outcome.kind} trial needs its trial file")
    else:
        folder = db.folder
        path = Path(trial_file)
        if not path.is_absolute():
            path = folder / path
        try:
            rel = path.resolve().relative_to(folder.resolve()).as_posix()
        except ValueError:
            raise StorageError(f"{spec.label()}: trial file {path} is outside the study "
                               f"folder {folder}") from None
        if not path.is_file():
            raise StorageError(f"{spec.label()}: trial file {path} does not exist; write it "
                               "(study.trialfile.write_trial) before committing")
        if file_sha256 is not None:
            sha = file_sha256
        else:
            try:
                read_manifest(path)
            except TrialFileError as exc:
                raise StorageError(f"{spec.label()}: {exc}") from None
            sha = hash_file(path)
    return completion_time_s, rel, sha


def _insert_trial(db: StudyDb, spec: StartedTrial, start_id: int, started_at: str,
                  outcome: Outcome, completion_time_s: Optional[float], rel: Optional[str],
                  sha: Optional[str], metrics: dict, ended_at: Optional[str] = None) -> int:
    conn = db.conn
    existing = conn.execute(
        "SELECT outcome, committed_at FROM trials WHERE session_id = ? AND block = ? AND "
        "trial = ? AND attempt = ?", (spec.session_id, spec.block, spec.trial, spec.attempt)
    ).fetchone()
    if existing:
        raise StorageError(f"{spec.label()} is already recorded ({existing['outcome']}, "
                           f"{existing['committed_at']}); refusing to overwrite it")
    status = conn.execute("SELECT status FROM sessions WHERE id = ?",
                          (spec.session_id,)).fetchone()[0]
    if status != "running":
        raise StorageError(f"{spec.label()}: the session is {status}, not running")
    if (spec.block, spec.trial) in R.final_trials(db, spec.session_id):
        raise StorageError(f"{spec.label()}: block {spec.block} trial {spec.trial} already "
                           "has a final record")
    try:
        cur = conn.execute(
            "INSERT INTO trials (session_id, block_id, start_id, block, trial, seq, attempt, "
            "phase, condition, peg_from, peg_to, seed, started_at, ended_at, "
            "completion_time_s, outcome, reason, trial_file, file_sha256, metrics_json, "
            "committed_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, "
            "?, ?)",
            (spec.session_id, R.block_id(db, spec.session_id, spec.block), start_id,
             spec.block, spec.trial, spec.seq, spec.attempt, spec.phase, spec.condition,
             spec.peg_from, spec.peg_to, spec.seed, started_at, ended_at or now_iso(),
             completion_time_s,
             outcome.kind, outcome.reason, rel, sha, to_json(metrics), now_iso()))
    except sqlite3.IntegrityError as exc:
        if "trials.trial_file" in str(exc):
            raise StorageError(f"{spec.label()}: trial file {rel} is already referenced by "
                               "another trial") from None
        raise StorageError(f"{spec.label()}: the database refused the record ({exc})") \
            from None
    return int(cur.lastrowid)
