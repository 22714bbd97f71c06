"""The study store: one SQLite database per study, ``<root>/<study>/study.sqlite``, with the trial
files beside it under ``trials/``.

Durability and concurrency: WAL journal, ``synchronous=FULL`` (a commit is on disk when it
returns), foreign keys on, CHECK constraints and triggers guarding every record, and a busy
timeout. Every write is one ``BEGIN IMMEDIATE`` transaction, so two processes writing the same
study are serialised by SQLite and each sees a consistent state. A trial row is inserted only after
its trial file has been written, synced and renamed into place (``study.trialfile.write_trial``)
and its SHA-256 computed; a trial already recorded for the same (session, block, trial, attempt)
is refused, never overwritten.

Lifecycle of a session (what ``study run`` does with this API)::

    store = StudyStore.open(root, study)
    p = store.get_participant("P01") or store.enroll_participant("P01", ...)
    session = store.start_session("P01", plan, config=snapshot)      # plan stored first
    store.mark_aborted_in_progress(session.id)                       # on resume: crash -> aborted
    while (spec := store.begin_trial(session.id)) is not None:       # records the start
        ...run the trial, write_trial(spec.file_path, record)...
        store.commit_trial(spec, outcome, completion_time_s=..., trial_file=spec.file_path,
                           metrics={...})
        if spec.is_last_of_block and spec.block_tlx: store.add_tlx(session.id, spec.block, ...)
    store.finish_session(session.id)
"""
from __future__ import annotations

import json
import os
import re
import socket
import sqlite3
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence

import numpy as np

from study.errors import UserError
from study.outcome import KNOWN_REASONS, Outcome
from study.protocol.participants import (check_metadata, check_participant_id, fields_from_data,
                                         fields_to_data)
from study.protocol.plan import validate_plan
from study.protocol.schema import DEFAULT_ID_PATTERN, ParticipantField
from study.storage import imports as _imports
from study.storage import schema as S
from study.storage.config import StorageConfig, check_study_name
from study.storage.version import code_version as _code_version
from study.tlx.model import BlockObservations
from study.tlx.scales import KEYS, TlxError, TlxForm, compare_forms

DB_NAME = "study.sqlite"
TRIALS_DIR = "trials"
CONSENT_METHODS = ("prompt", "command_line")
TLX_SOURCES = ("cli", "file", "model")


#: Per-trial metrics (``commit_trial(metrics=...)``) exported as columns of the trials table.
TRIAL_METRIC_COLUMNS: tuple[str, ...] = (
    "drops", "regrasps", "orientation_corrections", "grasp_failures",
    "grasp_orientation_error_rad", "path_length_m", "rcm_error_max_mm", "assist_fraction")


class StorageError(UserError):
    """A refused or impossible storage operation; the message says what and why."""


class TrialInProgressError(StorageError):
    """A trial of the session was started and never recorded (a crash): resolve it first."""


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


# ------------------------------------------------------------------------------------------------
# Records handed out by the store
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Participant:
    id: int
    code: str
    index: int
    synthetic: bool
    metadata: dict
    consent_method: str
    consent_confirmed_at: Optional[str]
    enrolled_at: str


@dataclass(frozen=True)
class Session:
    id: int
    participant: str
    participant_index: int
    synthetic: bool
    number: int
    protocol: str
    study_seed: Optional[int]
    plan: dict
    code_version: str
    status: str
    started_at: str
    ended_at: Optional[str]

    @property
    def n_trials(self) -> int:
        return int(self.plan["n_trials"])

    def block(self, k: int) -> dict:
        for b in self.plan["blocks"]:
            if b["block"] == k:
                return b
        raise StorageError(f"session {self.number} of {self.participant} has no block {k} "
                           f"(blocks 1-{len(self.plan['blocks'])})")


@dataclass(frozen=True)
class TrialSpec:
    """One attempt of one planned trial: what to run and where to write its file."""

    session_id: int
    participant: str
    session_number: int
    block: int
    trial: int
    seq: int
    attempt: int
    phase: str
    condition: str
    peg_from: int
    peg_to: int
    seed: int
    n_trials: int
    block_trials: int
    block_tlx: bool
    rest_after_s: float
    file_rel: str
    study_folder: Path
    started_at: Optional[str] = None

    @property
    def file_path(self) -> Path:
        return self.study_folder / self.file_rel

    @property
    def is_last_of_block(self) -> bool:
        return self.trial == self.block_trials

    def label(self) -> str:
        return (f"{self.participant} session {self.session_number} block {self.block} trial "
                f"{self.trial} attempt {self.attempt}")


@dataclass(frozen=True)
class TlxResult:
    form_id: int
    entry: int
    status: str
    mismatches: tuple[str, ...] = ()


@dataclass
class SessionStatus:
    id: int
    number: int
    status: str
    protocol: str
    started_at: str
    ended_at: Optional[str]
    trials_total: int
    trials_done: int
    aborted_attempts: int
    in_progress: list[str] = field(default_factory=list)
    tlx_missing: list[int] = field(default_factory=list)
    tlx_unresolved: list[str] = field(default_factory=list)

    @property
    def trials_remaining(self) -> int:
        return self.trials_total - self.trials_done


@dataclass
class ParticipantStatus:
    code: str
    index: int
    synthetic: bool
    enrolled_at: str
    sessions: list[SessionStatus] = field(default_factory=list)


@dataclass
class StudyStatus:
    study: str
    path: str
    schema_version: int
    participants: list[ParticipantStatus] = field(default_factory=list)
    unreferenced_files: list[str] = field(default_factory=list)
    #: :meth:`StudyStore.import_info` of an imported study.
    imported: Optional[dict] = None

    def lines(self) -> list[str]:
        if self.imported is not None:
            imp = self.imported
            src = ", ".join(f"{k} {v.get('path', '?')}" for k, v in imp["sources"].items())
            return [f"study {self.study} ({self.path}, schema v{self.schema_version}): imported "
                    f"{imp['imported_at']} by {imp['actor']} from {src}",
                    f"  {imp['rows']['trials']} trial row(s), {imp['rows']['tlx']} NASA-TLX "
                    f"form(s), {imp['rows']['participants'] or 'no'} participant row(s); "
                    "sessions were run outside this harness"]
        n_syn = sum(p.synthetic for p in self.participants)
        out = [f"study {self.study} ({self.path}, schema v{self.schema_version}): "
               f"{len(self.participants)} participant(s), {n_syn} synthetic"]
        for p in self.participants:
            kind = "synthetic" if p.synthetic else "person"
            out.append(f"  {p.code} (index {p.index}, {kind}, enrolled {p.enrolled_at})"
                       + ("" if p.sessions else ": no session yet"))
            for s in p.sessions:
                out.append(f"    session {s.number} [{s.status}] protocol {s.protocol}: trials "
                           f"{s.trials_done}/{s.trials_total} done, {s.trials_remaining} "
                           f"remaining, {s.aborted_attempts} aborted attempt(s)")
                for t in s.in_progress:
                    out.append(f"      in progress, not recorded (crash?): {t}")
                if s.tlx_missing:
                    out.append("      NASA-TLX missing for block(s) "
                               + ", ".join(map(str, s.tlx_missing)))
                for u in s.tlx_unresolved:
                    out.append(f"      NASA-TLX unresolved: {u}")
        missing = sum(len(s.tlx_missing) for p in self.participants for s in p.sessions)
        unresolved = sum(len(s.tlx_unresolved) for p in self.participants for s in p.sessions)
        out.append(f"NASA-TLX: {missing} form(s) missing, {unresolved} double entr(ies) "
                   "unresolved")
        if self.unreferenced_files:
            out.append(f"{len(self.unreferenced_files)} trial file(s) on disk not referenced by "
                       "any record (written just before a crash): "
                       + ", ".join(self.unreferenced_files[:5])
                       + (" ..." if len(self.unreferenced_files) > 5 else ""))
        return out


# ------------------------------------------------------------------------------------------------
# Opening and migrating
# ------------------------------------------------------------------------------------------------
def _connect(path: Path, busy_timeout_s: float) -> sqlite3.Connection:
    conn = sqlite3.connect(str(path), timeout=busy_timeout_s, isolation_level=None)
    conn.row_factory = sqlite3.Row
    conn.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
    conn.execute("PRAGMA foreign_keys = ON")
    mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
    if str(mode).lower() != "wal":
        conn.close()
        raise StorageError(f"{path}: cannot switch the database to WAL mode (got {mode!r})")
    conn.execute("PRAGMA synchronous = FULL")
    return conn


def _schema_version(conn: sqlite3.Connection) -> int:
    has = conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = "
                       "'schema_version'").fetchone()
    if not has:
        return 0
    v = conn.execute("SELECT MAX(version) FROM schema_version").fetchone()[0]
    return int(v or 0)


def _check_is_study_db(conn: sqlite3.Connection, path: Path) -> None:
    n_objects = conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0]
    app_id = conn.execute("PRAGMA application_id").fetchone()[0]
    if n_objects and app_id != S.APPLICATION_ID:
        raise StorageError(f"{path} is not a study database (SQLite application_id {app_id}); "
                           "refusing to touch it")


def _refuse_newer(path: Path, version: int, latest: int) -> None:
    if version > latest:
        raise StorageError(
            f"{path} has schema version {version}, newer than this harness knows (up to "
            f"{latest}); it was written by a newer version of the harness: upgrade the harness "
            "to read it (nothing was changed)")


def migrate(conn: sqlite3.Connection, path: Path,
            migrations: Sequence[S.Migration] = S.MIGRATIONS) -> int:
    """Apply the missing migrations in order (one transaction); return the resulting version."""
    latest = migrations[-1].version
    _check_is_study_db(conn, path)
    current = _schema_version(conn)
    _refuse_newer(path, current, latest)
    if current == latest:
        return current
    conn.execute("BEGIN IMMEDIATE")
    try:
        current = _schema_version(conn)  # another process may have migrated meanwhile
        _refuse_newer(path, current, latest)
        for m in migrations:
            if m.version <= current:
                continue
            m.apply(conn)
            conn.execute("INSERT INTO schema_version (version, applied_at, description) "
                         "VALUES (?, ?, ?)", (m.version, now_iso(), m.description))
            current = m.version
        conn.execute(f"PRAGMA user_version = {int(current)}")
        conn.execute("COMMIT")
    except BaseException:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        raise
    return current


def _json(obj: Any) -> str:
    try:
        return json.dumps(obj, sort_keys=True, allow_nan=False, default=_json_default)
    except ValueError as exc:
        raise StorageError(f"cannot store a non-finite number as JSON ({exc})") from None


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON-serialisable")


# ------------------------------------------------------------------------------------------------
# The store
# ------------------------------------------------------------------------------------------------
class StudyStore:
    """One study's records. Open with :meth:`open`; one instance per process (not thread-safe)."""

    def __init__(self, conn: sqlite3.Connection, folder: Path, name: str, version: int) -> None:
        self.conn = conn
        self.folder = folder
        self.name = name
        self.schema_version = version

    # -- opening ---------------------------------------------------------------------------------
    @classmethod
    def open(cls, root: str | os.PathLike, study: str, *, create: bool = True,
             busy_timeout_s: float = 60.0) -> "StudyStore":
        """Open (and with ``create`` make) the study ``root/study``; migrates an older schema,
        refuses a newer one."""
        check_study_name(study)
        folder = Path(root) / study
        path = folder / DB_NAME
        if not path.exists():
            if not create:
                raise StorageError(f"no study {study!r} under {Path(root)} (no {path}); a study "
                                   "is created by its first `study run`")
            folder.mkdir(parents=True, exist_ok=True)
        conn = _connect(path, busy_timeout_s)
        try:
            version = migrate(conn, path)
            store = cls(conn, folder, study, version)
            store._ensure_study_row()
        except BaseException:
            conn.close()
            raise
        return store

    @classmethod
    def from_config(cls, storage: StorageConfig, study: str, *, create: bool = True
                    ) -> "StudyStore":
        return cls.open(storage.root, study, create=create, busy_timeout_s=storage.busy_timeout_s)

    @property
    def db_path(self) -> Path:
        return self.folder / DB_NAME

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "StudyStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _ensure_study_row(self) -> None:
        row = self.conn.execute("SELECT name FROM study WHERE id = 1").fetchone()
        if row is None:
            with self._write("harness", "create study"):
                self.conn.execute("INSERT OR IGNORE INTO study (id, name, created_at, "
                                  "code_version) VALUES (1, ?, ?, ?)",
                                  (self.name, now_iso(), _code_version()))
            row = self.conn.execute("SELECT name FROM study WHERE id = 1").fetchone()
        if row["name"] != self.name:
            raise StorageError(f"{self.db_path} belongs to study {row['name']!r}, not "
                               f"{self.name!r}; refusing to mix records")

    @contextmanager
    def _write(self, actor: str, reason: str) -> Iterator[sqlite3.Connection]:
        """One write transaction (BEGIN IMMEDIATE), with the audit context set for triggers."""
        if not actor or not reason:
            raise StorageError("every change needs who made it and why")
        conn = self.conn
        conn.execute("BEGIN IMMEDIATE")
        try:
            conn.execute("INSERT OR REPLACE INTO audit_context (id, change_id, actor, reason) "
                         "VALUES (1, ?, ?, ?)", (uuid.uuid4().hex, actor, reason))
            yield conn
            conn.execute("DELETE FROM audit_context")
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            raise

    # -- imported records (study import) ---------------------------------------------------------
    @property
    def imported(self) -> bool:
        """Whether this study's records were imported (``study import``), not recorded here."""
        return _imports.has_import(self.conn)

    def import_info(self) -> Optional[dict]:
        return _imports.import_info(self.conn)

    def _refuse_imported(self, what: str) -> None:
        info = _imports.import_info(self.conn)
        if info is not None:
            raise StorageError(f"study {self.name} holds records imported on "
                               f"{info['imported_at']} (study import); it cannot also {what}: "
                               "use another study=NAME for sessions run here")

    def record_import(self, tables: Mapping[str, Any], sources: Mapping[str, Any], *,
                      actor: str) -> dict:
        """Record validated tables (name -> DataFrame, from :data:`imports.IMPORT_TABLES`; trials
        required) as this study's records, in one transaction. Refused when the study already
        has participants or an import: nothing is ever merged or replaced."""
        if "trials" not in tables:
            raise StorageError("an import needs a trials table")
        unknown = set(tables) - set(_imports.IMPORT_TABLES)
        if unknown:
            raise StorageError(f"unknown imported table(s) {', '.join(sorted(unknown))}; allowed: "
                               + ", ".join(_imports.IMPORT_TABLES))
        with self._write(actor, "study import: " + ", ".join(
                f"{k}={v.get('path', '?')}" for k, v in sources.items())):
            self._refuse_imported("take a second import")
            n = self.conn.execute("SELECT COUNT(*) FROM participants").fetchone()[0]
            if n:
                raise StorageError(f"study {self.name} already has {n} participant(s) recorded "
                                   "here; import into a new study=NAME (records are never "
                                   "merged)")
            cur = self.conn.execute(
                "INSERT INTO imports (imported_at, actor, code_version, sources_json, "
                "columns_json) VALUES (?, ?, ?, ?, ?)",
                (now_iso(), actor, _code_version(), _json(dict(sources)),
                 _json({k: _imports.column_types(df) for k, df in tables.items()})))
            import_id = cur.lastrowid
            for name, df in tables.items():
                self.conn.executemany(
                    "INSERT INTO imported_rows (import_id, table_name, row_number, row_json) "
                    "VALUES (?, ?, ?, ?)",
                    ((import_id, name, i + 1, _imports.row_json(row))
                     for i, row in enumerate(df.to_dict(orient="records"))))
        return self.import_info()  # type: ignore[return-value]

    def integrity_check(self) -> str:
        return str(self.conn.execute("PRAGMA integrity_check").fetchone()[0])

    # -- participants ----------------------------------------------------------------------------
    def enroll_participant(self, code: str, *, synthetic: bool = False,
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
        with self._write(actor, f"enrol participant {code}"):
            self._refuse_imported(f"enrol participant {code}")
            if self.conn.execute("SELECT 1 FROM participants WHERE code = ?", (code,)).fetchone():
                raise StorageError(f"participant {code} is already enrolled in study {self.name}")
            if participant_index is None:
                participant_index = int(self.conn.execute(
                    "SELECT COALESCE(MAX(participant_index) + 1, 0) FROM participants"
                ).fetchone()[0])
            taken = self.conn.execute("SELECT code FROM participants WHERE participant_index = ?",
                                      (participant_index,)).fetchone()
            if taken:
                raise StorageError(f"participant index {participant_index} is already taken by "
                                   f"{taken['code']}")
            self.conn.execute(
                "INSERT INTO participants (code, participant_index, synthetic, metadata_json, "
                "fields_json, consent_method, consent_confirmed_at, enrolled_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (code, int(participant_index), int(bool(synthetic)), _json(meta),
                 _json(fields_to_data(fields)), method, confirmed_at, now_iso()))
        return self.get_participant(code)  # type: ignore[return-value]

    def get_participant(self, code: str) -> Optional[Participant]:
        r = self.conn.execute("SELECT * FROM participants WHERE code = ?", (code,)).fetchone()
        return None if r is None else self._participant(r)

    def participants(self) -> list[Participant]:
        return [self._participant(r) for r in
                self.conn.execute("SELECT * FROM participants ORDER BY participant_index")]

    @staticmethod
    def _participant(r: sqlite3.Row) -> Participant:
        return Participant(r["id"], r["code"], r["participant_index"], bool(r["synthetic"]),
                           json.loads(r["metadata_json"]), r["consent_method"],
                           r["consent_confirmed_at"], r["enrolled_at"])

    def _require_participant(self, code: str) -> Participant:
        p = self.get_participant(code)
        if p is None:
            raise StorageError(f"no participant {code!r} in study {self.name}")
        return p

    # -- sessions --------------------------------------------------------------------------------
    def start_session(self, participant: str, plan: Mapping, *,
                      config: Optional[Mapping] = None, code_version: Optional[str] = None,
                      actor: str = "harness") -> Session:
        """Store the plan (and config snapshot, code version) as a new session, with its blocks,
        before the first trial. Refused while the participant has a running session."""
        p = self._require_participant(participant)
        plan = json.loads(_json(plan))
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
        with self._write(actor, f"start session of {participant}"):
            running = self.conn.execute(
                "SELECT number FROM sessions WHERE participant_id = ? AND status = 'running'",
                (p.id,)).fetchone()
            if running:
                raise StorageError(f"participant {participant} has session {running['number']} "
                                   "still running: resume it, or abandon it first")
            number = int(self.conn.execute(
                "SELECT COALESCE(MAX(number), 0) + 1 FROM sessions WHERE participant_id = ?",
                (p.id,)).fetchone()[0])
            cur = self.conn.execute(
                "INSERT INTO sessions (participant_id, number, protocol, study_seed, config_json, "
                "plan_json, code_version, started_at, status) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'running')",
                (p.id, number, str(plan["protocol"]), plan.get("study_seed"),
                 _json(dict(config or {})), _json(plan), code_version or _code_version(),
                 now_iso()))
            sid = int(cur.lastrowid)
            for b in plan["blocks"]:
                self.conn.execute(
                    "INSERT INTO blocks (session_id, block, phase, condition, n_trials, tlx, "
                    "rest_after_s) VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (sid, b["block"], b["phase"], b["condition"], len(b["trials"]),
                     int(b["tlx"]), float(b.get("rest_after_s", 0.0))))
        return self.session(sid)

    _SESSION_SQL = ("SELECT s.*, p.code, p.participant_index, p.synthetic FROM sessions s "
                    "JOIN participants p ON p.id = s.participant_id")

    def session(self, session_id: int) -> Session:
        r = self.conn.execute(self._SESSION_SQL + " WHERE s.id = ?", (session_id,)).fetchone()
        if r is None:
            raise StorageError(f"no session with id {session_id} in study {self.name}")
        return self._session(r)

    def sessions(self, participant: Optional[str] = None) -> list[Session]:
        if participant is None:
            rows = self.conn.execute(self._SESSION_SQL + " ORDER BY p.participant_index, s.number")
        else:
            rows = self.conn.execute(self._SESSION_SQL + " WHERE p.code = ? ORDER BY s.number",
                                     (participant,))
        return [self._session(r) for r in rows]

    def latest_session(self, participant: str) -> Optional[Session]:
        s = self.sessions(participant)
        return s[-1] if s else None

    def find_session(self, participant: str, number: Optional[int] = None) -> Session:
        """The participant's session ``number`` (default: the latest)."""
        self._require_participant(participant)
        sessions = self.sessions(participant)
        if not sessions:
            raise StorageError(f"participant {participant} has no session in study {self.name}")
        if number is None:
            return sessions[-1]
        for s in sessions:
            if s.number == number:
                return s
        raise StorageError(f"participant {participant} has no session {number} (sessions "
                           f"{', '.join(str(s.number) for s in sessions)})")

    @staticmethod
    def _session(r: sqlite3.Row) -> Session:
        return Session(r["id"], r["code"], r["participant_index"], bool(r["synthetic"]),
                       r["number"], r["protocol"], r["study_seed"], json.loads(r["plan_json"]),
                       r["code_version"], r["status"], r["started_at"], r["ended_at"])

    def session_config(self, session_id: int) -> dict:
        r = self.conn.execute("SELECT config_json FROM sessions WHERE id = ?",
                              (session_id,)).fetchone()
        if r is None:
            raise StorageError(f"no session with id {session_id}")
        return json.loads(r["config_json"])

    def finish_session(self, session_id: int, *, actor: str = "harness") -> Session:
        """Mark a session completed; refused while planned trials remain."""
        s = self.session(session_id)
        with self._write(actor, f"finish session {s.number} of {s.participant}"):
            self._require_running(s)
            remaining = s.n_trials - len(self._final_trials(session_id))
            if remaining:
                raise StorageError(f"session {s.number} of {s.participant} still has "
                                   f"{remaining} trial(s) to run")
            self.conn.execute("UPDATE sessions SET status = 'completed', ended_at = ? "
                              "WHERE id = ?", (now_iso(), session_id))
        return self.session(session_id)

    def abandon_session(self, session_id: int, reason: str, *, actor: str = "experimenter"
                        ) -> Session:
        """End a running session without finishing it (its records stay), e.g. before starting
        a new session for the same participant."""
        s = self.session(session_id)
        if not reason:
            raise StorageError("abandoning a session needs a reason")
        with self._write(actor, reason):
            self._require_running(s)
            self.conn.execute("UPDATE sessions SET status = 'abandoned', ended_at = ?, "
                              "status_reason = ? WHERE id = ?", (now_iso(), reason, session_id))
        return self.session(session_id)

    def _require_running(self, s: Session) -> None:
        status = self.conn.execute("SELECT status FROM sessions WHERE id = ?",
                                   (s.id,)).fetchone()[0]
        if status != "running":
            raise StorageError(f"session {s.number} of {s.participant} is {status}, not running")

    # -- trials ----------------------------------------------------------------------------------
    def _final_trials(self, session_id: int) -> set[tuple[int, int]]:
        return {(r[0], r[1]) for r in self.conn.execute(
            "SELECT block, trial FROM trials WHERE session_id = ? AND outcome <> 'aborted'",
            (session_id,))}

    def _starts(self, session_id: int) -> list[sqlite3.Row]:
        return list(self.conn.execute(
            "SELECT st.id, b.block, st.trial, st.attempt, st.started_at, st.host, st.pid, "
            "t.id AS trial_id FROM trial_starts st JOIN blocks b ON b.id = st.block_id "
            "LEFT JOIN trials t ON t.start_id = st.id WHERE st.session_id = ? "
            "ORDER BY b.block, st.trial, st.attempt", (session_id,)))

    def _spec(self, s: Session, block: int, trial: int, attempt: int,
              started_at: Optional[str] = None) -> TrialSpec:
        b = s.block(block)
        t = b["trials"][trial - 1]
        rel = (f"{TRIALS_DIR}/{s.participant}/s{s.number:02d}-b{block:02d}-t{trial:02d}"
               f"-a{attempt}.trial.zip")
        return TrialSpec(s.id, s.participant, s.number, block, trial, t["seq"], attempt,
                         b["phase"], b["condition"], t["peg_from"], t["peg_to"], t["seed"],
                         s.n_trials, len(b["trials"]), bool(b["tlx"]),
                         float(b.get("rest_after_s", 0.0)), rel, self.folder, started_at)

    def in_progress(self, session_id: int) -> list[TrialSpec]:
        """Attempts started and never recorded (the process died during them)."""
        s = self.session(session_id)
        return [self._spec(s, r["block"], r["trial"], r["attempt"], r["started_at"])
                for r in self._starts(session_id) if r["trial_id"] is None]

    def next_unfinished_trial(self, session_id: int) -> Optional[TrialSpec]:
        """The next planned trial without a final (success or failed) record, as the attempt to
        run next (after aborted attempts: same seed, attempt + 1); None when all are done.
        Read-only: :meth:`begin_trial` records the start."""
        s = self.session(session_id)
        return self._next(s)

    def _next(self, s: Session) -> Optional[TrialSpec]:
        final = self._final_trials(s.id)
        attempts: dict[tuple[int, int], int] = {}
        for r in self._starts(s.id):
            key = (r["block"], r["trial"])
            attempts[key] = max(attempts.get(key, 0), r["attempt"])
        for b in s.plan["blocks"]:
            for t in b["trials"]:
                key = (b["block"], t["trial"])
                if key not in final:
                    return self._spec(s, key[0], key[1], attempts.get(key, 0) + 1)
        return None

    def begin_trial(self, session_id: int, *, actor: str = "harness") -> Optional[TrialSpec]:
        """Record the start of the next unfinished trial and return it (None when the plan is
        done). Refused while an earlier start was never recorded: call
        :meth:`mark_aborted_in_progress` first (``resume`` does)."""
        s = self.session(session_id)
        with self._write(actor, "begin trial"):
            self._require_running(s)
            pending = [r for r in self._starts(session_id) if r["trial_id"] is None]
            if pending:
                r = pending[0]
                raise TrialInProgressError(
                    f"{s.participant} session {s.number}: block {r['block']} trial {r['trial']} "
                    f"attempt {r['attempt']} was started at {r['started_at']} (pid {r['pid']} on "
                    f"{r['host']}) and never recorded; it is recorded as aborted when the session "
                    "resumes (mark_aborted_in_progress)")
            spec = self._next(s)
            if spec is None:
                return None
            started = now_iso()
            block_id = self._block_id(session_id, spec.block)
            self.conn.execute(
                "INSERT INTO trial_starts (session_id, block_id, trial, attempt, started_at, "
                "host, pid) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (session_id, block_id, spec.trial, spec.attempt, started, socket.gethostname(),
                 os.getpid()))
        return self._spec(s, spec.block, spec.trial, spec.attempt, started)

    def _block_id(self, session_id: int, block: int) -> int:
        r = self.conn.execute("SELECT id FROM blocks WHERE session_id = ? AND block = ?",
                              (session_id, block)).fetchone()
        if r is None:
            raise StorageError(f"session {session_id} has no block {block}")
        return int(r[0])

    def mark_aborted_in_progress(self, session_id: int, reason: str = "crash", *,
                                 actor: str = "harness") -> list[TrialSpec]:
        """Record every started-but-unrecorded attempt of the session as aborted (``reason``),
        so the trial is run again (same seed, next attempt). Returns those attempts."""
        if not reason:
            raise StorageError("an aborted trial needs a reason")
        s = self.session(session_id)
        marked = []
        with self._write(actor, f"resume: unrecorded attempts aborted ({reason})"):
            for r in self._starts(session_id):
                if r["trial_id"] is not None:
                    continue
                spec = self._spec(s, r["block"], r["trial"], r["attempt"], r["started_at"])
                self._insert_trial(spec, r["id"], r["started_at"], Outcome("aborted", reason),
                                   None, None, None, {})
                marked.append(spec)
        return marked

    def commit_trial(self, spec: TrialSpec, outcome: Outcome, *,
                     completion_time_s: Optional[float] = None,
                     trial_file: Optional[str | os.PathLike] = None,
                     metrics: Optional[Mapping[str, Any]] = None,
                     actor: str = "harness") -> int:
        """Record a finished (or aborted) attempt begun with :meth:`begin_trial`.

        ``trial_file`` (required unless aborted) must already be written and synced inside the
        study folder (``write_trial(spec.file_path, record)``); its SHA-256 is computed here and
        stored with its path relative to the study folder. ``metrics`` is what the block's TLX
        model and the report may use (``orientation_corrections``, ``drops``, ``regrasps``, ...).
        A record for the same attempt already present is refused, never replaced.
        """
        from study.trialfile import TrialFileError, file_sha256, read_manifest

        if not isinstance(outcome, Outcome):
            raise TypeError("outcome must be a study.outcome.Outcome")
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
            path = Path(trial_file)
            if not path.is_absolute():
                path = self.folder / path
            try:
                rel = path.resolve().relative_to(self.folder.resolve()).as_posix()
            except ValueError:
                raise StorageError(f"{spec.label()}: trial file {path} is outside the study "
                                   f"folder {self.folder}") from None
            if not path.is_file():
                raise StorageError(f"{spec.label()}: trial file {path} does not exist; write it "
                                   "(study.trialfile.write_trial) before committing")
            try:
                read_manifest(path)
            except TrialFileError as exc:
                raise StorageError(f"{spec.label()}: {exc}") from None
            sha = file_sha256(path)
        with self._write(actor, f"commit trial ({outcome.kind})"):
            st = self.conn.execute(
                "SELECT st.id, st.started_at FROM trial_starts st JOIN blocks b "
                "ON b.id = st.block_id WHERE b.session_id = ? AND b.block = ? AND st.trial = ? "
                "AND st.attempt = ?", (spec.session_id, spec.block, spec.trial, spec.attempt)
            ).fetchone()
            if st is None:
                raise StorageError(f"{spec.label()} was never begun (begin_trial records the "
                                   "start before the trial runs)")
            return self._insert_trial(spec, st["id"], st["started_at"], outcome,
                                      completion_time_s, rel, sha, dict(metrics or {}))

    def _insert_trial(self, spec: TrialSpec, start_id: int, started_at: str, outcome: Outcome,
                      completion_time_s: Optional[float], rel: Optional[str], sha: Optional[str],
                      metrics: dict) -> int:
        existing = self.conn.execute(
            "SELECT outcome, committed_at FROM trials WHERE session_id = ? AND block = ? AND "
            "trial = ? AND attempt = ?", (spec.session_id, spec.block, spec.trial, spec.attempt)
        ).fetchone()
        if existing:
            raise StorageError(f"{spec.label()} is already recorded ({existing['outcome']}, "
                               f"{existing['committed_at']}); refusing to overwrite it")
        status = self.conn.execute("SELECT status FROM sessions WHERE id = ?",
                                   (spec.session_id,)).fetchone()[0]
        if status != "running":
            raise StorageError(f"{spec.label()}: the session is {status}, not running")
        if (spec.block, spec.trial) in self._final_trials(spec.session_id):
            raise StorageError(f"{spec.label()}: block {spec.block} trial {spec.trial} already "
                               "has a final record")
        try:
            cur = self.conn.execute(
                "INSERT INTO trials (session_id, block_id, start_id, block, trial, seq, attempt, "
                "phase, condition, peg_from, peg_to, seed, started_at, ended_at, "
                "completion_time_s, outcome, reason, trial_file, file_sha256, metrics_json, "
                "committed_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, "
                "?, ?)",
                (spec.session_id, self._block_id(spec.session_id, spec.block), start_id,
                 spec.block, spec.trial, spec.seq, spec.attempt, spec.phase, spec.condition,
                 spec.peg_from, spec.peg_to, spec.seed, started_at, now_iso(), completion_time_s,
                 outcome.kind, outcome.reason, rel, sha, _json(metrics), now_iso()))
        except sqlite3.IntegrityError as exc:
            if "trials.trial_file" in str(exc):
                raise StorageError(f"{spec.label()}: trial file {rel} is already referenced by "
                                   "another trial") from None
            raise StorageError(f"{spec.label()}: the database refused the record ({exc})") \
                from None
        return int(cur.lastrowid)

    def trials(self, session_id: int) -> list[dict]:
        return [dict(r) for r in self.conn.execute(
            "SELECT * FROM trials WHERE session_id = ? ORDER BY seq, attempt", (session_id,))]

    def block_observations(self, session_id: int, block: int) -> BlockObservations:
        """What the block's trials showed (final attempts), for the synthetic TLX model. Reads
        ``orientation_corrections``, ``drops`` and ``regrasps`` from each trial's metrics."""
        rows = list(self.conn.execute(
            "SELECT completion_time_s, metrics_json FROM trials WHERE session_id = ? AND "
            "block = ? AND outcome <> 'aborted' ORDER BY trial", (session_id, block)))
        times = [r["completion_time_s"] for r in rows if r["completion_time_s"] is not None]
        if not rows or not times:
            raise StorageError(f"session {session_id} block {block} has no finished trial with a "
                               "completion time")
        metrics = [json.loads(r["metrics_json"]) for r in rows]

        def mean(key: str) -> float:
            return sum(float(m.get(key, 0) or 0) for m in metrics) / len(metrics)

        return BlockObservations(
            n_trials=len(rows), mean_completion_time_s=sum(times) / len(times),
            orientation_corrections_per_trial=mean("orientation_corrections"),
            drops_per_trial=mean("drops"), regrasps_per_trial=mean("regrasps"))

    # -- NASA-TLX --------------------------------------------------------------------------------
    def _tlx_block(self, session_id: int, block: int) -> sqlite3.Row:
        r = self.conn.execute("SELECT * FROM blocks WHERE session_id = ? AND block = ?",
                              (session_id, block)).fetchone()
        if r is None:
            s = self.session(session_id)
            raise StorageError(f"session {s.number} of {s.participant} has no block {block} "
                               f"(blocks 1-{len(s.plan['blocks'])})")
        if not r["tlx"]:
            raise StorageError(f"block {block} ({r['phase']}) takes no NASA-TLX form in this "
                               "protocol")
        return r

    def tlx_forms(self, session_id: int, block: Optional[int] = None) -> list[dict]:
        sql = "SELECT * FROM tlx_forms WHERE session_id = ?"
        args: list[Any] = [session_id]
        if block is not None:
            sql += " AND block = ?"
            args.append(block)
        return [dict(r) for r in self.conn.execute(sql + " ORDER BY block, entry", args)]

    @staticmethod
    def _form_of(row: Mapping) -> TlxForm:
        return TlxForm.from_parts({k: row[k] for k in KEYS}, json.loads(row["picks_json"]))

    def check_tlx_open(self, session_id: int, block: int, *, source: str = "cli",
                       entry: int = 1) -> sqlite3.Row:
        """Raise :class:`StorageError` unless a form from ``source`` (entry ``entry``) can be
        added for the block now: the block takes one, its trials are done, and no conflicting
        entry exists. Returns the block row. (Checked before asking anyone 21 questions.)"""
        s = self.session(session_id)
        b = self._tlx_block(session_id, block)
        done = sum(1 for k in self._final_trials(session_id) if k[0] == block)
        if done < b["n_trials"]:
            raise StorageError(f"{s.participant} block {block} has {b['n_trials'] - done} "
                               "trial(s) still to run; its NASA-TLX form comes after them")
        for e in self.tlx_forms(session_id, block):
            if e["source"] != "file" or source != "file":
                raise StorageError(
                    f"{s.participant} block {block} already has a NASA-TLX form (entry "
                    f"{e['entry']}, {e['source']}, {e['status']}); corrections go through "
                    "`study correct`")
            if e["entry"] == entry:
                raise StorageError(
                    f"{s.participant} block {block}: entry {entry} of the paper form is "
                    f"already recorded (by {e['entered_by']} at {e['entered_at']}); "
                    "corrections go through `study correct`")
        return b

    def add_tlx(self, session_id: int, block: int, form: TlxForm, *, source: str = "cli",
                entry: int = 1, entered_by: str, model_info: Optional[Mapping] = None,
                source_file: Optional[str | os.PathLike] = None,
                actor: Optional[str] = None) -> TlxResult:
        """Store a complete NASA-TLX form for a block that takes one (after its trials).

        ``source``: ``cli`` (typed at the prompt; counts at once), ``model`` (the synthetic
        response model; ``model_info`` holds its provenance; counts at once) or ``file`` (a paper
        form, ``entry`` 1 or 2: it counts once both entries agree). Returns the resulting status
        and, for a second entry that differs from the first, the mismatches.
        """
        if not isinstance(form, TlxForm):
            raise TypeError("form must be a study.tlx.TlxForm")
        if source not in TLX_SOURCES:
            raise StorageError(f"source={source!r}: one of {', '.join(TLX_SOURCES)}")
        if entry not in (1, 2):
            raise StorageError(f"entry={entry!r}: 1 or 2")
        if source != "file" and entry != 1:
            raise StorageError("double data entry (entry=2) is for paper forms (file=PATH)")
        if source == "model" and not model_info:
            raise StorageError("a model form needs its model provenance (model_info)")
        if source != "model" and model_info:
            raise StorageError("model_info is only for source='model'")
        if not entered_by:
            raise StorageError("who entered the form is required (entered_by)")
        src_rel = src_sha = None
        if source_file is not None:
            from study.trialfile import file_sha256

            src_rel, src_sha = str(Path(source_file).resolve()), file_sha256(source_file)
        with self._write(actor or entered_by, f"NASA-TLX block {block} ({source}, entry "
                                              f"{entry})"):
            b = self.check_tlx_open(session_id, block, source=source, entry=entry)
            if source == "model" and not self.session(session_id).synthetic:
                raise StorageError("model-generated NASA-TLX forms are for synthetic "
                                   "participants only")
            status = "confirmed" if source != "file" else "pending"
            w = form.weights
            cur = self.conn.execute(
                "INSERT INTO tlx_forms (session_id, block_id, block, entry, "
                + ", ".join(KEYS) + ", picks_json, " + ", ".join(f"w_{k}" for k in KEYS)
                + ", wwl, raw_tlx, entered_by, entered_at, source, model_output, model_json, "
                "source_file, source_sha256, status) VALUES ("
                + ", ".join(["?"] * (4 + 6 + 1 + 6 + 10)) + ")",
                (session_id, b["id"], block, entry, *(form.ratings[k] for k in KEYS),
                 _json([p.to_dict() for p in form.picks]), *(w[k] for k in KEYS), form.wwl,
                 form.raw_tlx, entered_by, now_iso(), source, int(source == "model"),
                 _json(dict(model_info)) if model_info else None, src_rel, src_sha, status))
            form_id = int(cur.lastrowid)
            status, mismatches = self._reconcile(session_id, block)
        return TlxResult(form_id, entry, status, tuple(mismatches))

    def add_model_tlx(self, session_id: int, block: int, model=None, *,
                      actor: str = "harness") -> TlxResult:
        """The synthetic response model's form for a synthetic participant's block: observations
        from the block's trials, traits from (study seed, participant index), the form from
        (study seed, participant index, block); stored as model output with its provenance."""
        from study.tlx.model import TlxResponseModel, block_rng, participant_rng

        s = self.session(session_id)
        model = model or TlxResponseModel()
        seed = s.study_seed or 0
        obs = self.block_observations(session_id, block)
        traits = model.traits(participant_rng(seed, s.participant_index))
        form, provenance = model.respond(obs, traits, block_rng(seed, s.participant_index, block))
        return self.add_tlx(session_id, block, form, source="model", model_info=provenance,
                            entered_by="model", actor=actor)

    def _reconcile(self, session_id: int, block: int) -> tuple[str, list[str]]:
        """Compare double entries of a paper form; set both to confirmed or mismatch."""
        forms = self.tlx_forms(session_id, block)
        if not forms:
            return "missing", []
        if forms[0]["source"] != "file":
            return forms[0]["status"], []
        if len(forms) == 1:
            self.conn.execute("UPDATE tlx_forms SET status = 'pending' WHERE id = ?",
                              (forms[0]["id"],))
            return "pending", []
        mismatches = compare_forms(self._form_of(forms[0]), self._form_of(forms[1]))
        status = "mismatch" if mismatches else "confirmed"
        self.conn.execute("UPDATE tlx_forms SET status = ? WHERE session_id = ? AND block = ?",
                          (status, session_id, block))
        return status, mismatches

    def tlx_mismatches(self, session_id: int, block: int) -> list[str]:
        forms = self.tlx_forms(session_id, block)
        if len(forms) < 2:
            return []
        return compare_forms(self._form_of(forms[0]), self._form_of(forms[1]))

    # -- audited corrections ---------------------------------------------------------------------
    @staticmethod
    def _check_correction(reason: str, actor: str) -> None:
        if not reason or not str(reason).strip():
            raise StorageError("a correction needs a reason (reason=...)")
        if not actor or not str(actor).strip():
            raise StorageError("a correction needs who made it (by=...)")

    def correct_tlx(self, session_id: int, block: int, entry: int, field: str, value: Any, *,
                    reason: str, actor: str) -> TlxResult:
        """Change one rating (``mental`` ... ``frustration``) or one pick (``pick7``: value is the
        chosen subscale) of a stored form. Weights, WWL and raw TLX are recomputed; the audit log
        records old and new values, who, why and when; double entries are compared again."""
        self._check_correction(reason, actor)
        s = self.session(session_id)
        with self._write(actor, reason):
            rows = [f for f in self.tlx_forms(session_id, block) if f["entry"] == entry]
            if not rows:
                raise StorageError(f"{s.participant} block {block} has no NASA-TLX entry {entry}")
            row = rows[0]
            old = self._form_of(row)
            m = re.fullmatch(r"pick[._]?(\d+)", str(field))
            try:
                if field in KEYS:
                    try:
                        v = int(value)
                    except (TypeError, ValueError):
                        raise TlxError(f"{field}: {value!r} is not a rating (0-100 in steps of "
                                       "5)") from None
                    new = old.with_rating(field, v)
                    if old.ratings[field] == new.ratings[field]:
                        raise StorageError(f"{field} is already {v}; nothing to correct")
                elif m:
                    new = old.with_pick(int(m.group(1)), str(value).strip().lower())
                    if new.picks == old.picks:
                        raise StorageError(f"{field} is already {value}; nothing to correct")
                else:
                    raise StorageError(f"field={field!r}: a NASA-TLX correction changes one of "
                                       f"{', '.join(KEYS)} or pick1..pick15")
            except TlxError as exc:
                raise StorageError(str(exc)) from None
            self.conn.execute(
                "UPDATE tlx_forms SET " + ", ".join(f"{k} = ?" for k in KEYS)
                + ", picks_json = ?, " + ", ".join(f"w_{k} = ?" for k in KEYS)
                + ", wwl = ?, raw_tlx = ? WHERE id = ?",
                (*(new.ratings[k] for k in KEYS), _json([p.to_dict() for p in new.picks]),
                 *(new.weights[k] for k in KEYS), new.wwl, new.raw_tlx, row["id"]))
            status, mismatches = self._reconcile(session_id, block)
        return TlxResult(row["id"], entry, status, tuple(mismatches))

    def correct_participant(self, code: str, field: str, value: Any, *, reason: str,
                            actor: str) -> Participant:
        """Change one metadata field, validated against the field definitions stored with the
        participant."""
        self._check_correction(reason, actor)
        with self._write(actor, reason):
            r = self.conn.execute("SELECT * FROM participants WHERE code = ?", (code,)).fetchone()
            if r is None:
                raise StorageError(f"no participant {code!r} in study {self.name}")
            fields = fields_from_data(json.loads(r["fields_json"]))
            meta = json.loads(r["metadata_json"])
            if meta.get(field) == (None if value is None else str(value)):
                raise StorageError(f"{field} is already {value!r}; nothing to correct")
            meta[field] = value
            meta = check_metadata(fields, meta, synthetic=bool(r["synthetic"]))
            self.conn.execute("UPDATE participants SET metadata_json = ? WHERE id = ?",
                              (_json(meta), r["id"]))
        return self.get_participant(code)  # type: ignore[return-value]

    def correct_trial(self, session_id: int, block: int, trial: int, attempt: int, field: str,
                      value: Any, *, reason: str, actor: str) -> dict:
        """Change a trial's ``reason``, or its ``outcome`` between success and failed (value
        ``failed:timeout`` sets both). Aborted attempts were re-run, so they stay aborted."""
        self._check_correction(reason, actor)
        with self._write(actor, reason):
            r = self.conn.execute("SELECT * FROM trials WHERE session_id = ? AND block = ? AND "
                                  "trial = ? AND attempt = ?",
                                  (session_id, block, trial, attempt)).fetchone()
            if r is None:
                raise StorageError(f"no trial record for block {block} trial {trial} attempt "
                                   f"{attempt} in session {session_id}")
            kind, why = r["outcome"], r["reason"]
            if field == "reason":
                why = str(value)
            elif field == "outcome":
                kind, _, given = str(value).partition(":")
                if given:
                    why = given
                elif kind == "success":
                    why = "completed"
                if "aborted" in (kind, r["outcome"]):
                    raise StorageError("an aborted attempt was re-run (and a re-run follows only "
                                       "an abort): aborted outcomes are never changed")
            else:
                raise StorageError(f"field={field!r}: a trial correction changes outcome or "
                                   "reason")
            try:
                Outcome(kind, why)
            except ValueError as exc:
                raise StorageError(f"{exc} (allowed failure reasons: "
                                   f"{', '.join(KNOWN_REASONS['failed'])})") from None
            if (kind, why) == (r["outcome"], r["reason"]):
                raise StorageError("the trial already has that outcome and reason; nothing to "
                                   "correct")
            try:
                self.conn.execute("UPDATE trials SET outcome = ?, reason = ? WHERE id = ?",
                                  (kind, why, r["id"]))
            except sqlite3.IntegrityError as exc:
                raise StorageError(f"the database refused the correction ({exc})") from None
            return dict(self.conn.execute("SELECT * FROM trials WHERE id = ?",
                                          (r["id"],)).fetchone())

    def audit_log(self, table: Optional[str] = None, row_id: Optional[int] = None) -> list[dict]:
        sql, args = "SELECT * FROM audit_log", []
        cond = []
        if table is not None:
            cond.append("table_name = ?")
            args.append(table)
        if row_id is not None:
            cond.append("row_id = ?")
            args.append(row_id)
        if cond:
            sql += " WHERE " + " AND ".join(cond)
        return [dict(r) for r in self.conn.execute(sql + " ORDER BY id", args)]

    # -- status ----------------------------------------------------------------------------------
    def status(self) -> StudyStatus:
        st = StudyStatus(self.name, str(self.db_path), self.schema_version,
                         imported=self.import_info())
        if st.imported is not None:
            return st
        referenced = {r[0] for r in self.conn.execute(
            "SELECT trial_file FROM trials WHERE trial_file IS NOT NULL")}
        for p in self.participants():
            ps = ParticipantStatus(p.code, p.index, p.synthetic, p.enrolled_at)
            for s in self.sessions(p.code):
                final = self._final_trials(s.id)
                aborted = self.conn.execute(
                    "SELECT COUNT(*) FROM trials WHERE session_id = ? AND outcome = 'aborted'",
                    (s.id,)).fetchone()[0]
                ss = SessionStatus(s.id, s.number, s.status, s.protocol, s.started_at,
                                   s.ended_at, s.n_trials, len(final), int(aborted))
                ss.in_progress = [f"block {r['block']} trial {r['trial']} attempt "
                                  f"{r['attempt']} (started {r['started_at']})"
                                  for r in self._starts(s.id) if r["trial_id"] is None]
                forms: dict[int, list[dict]] = {}
                for f in self.tlx_forms(s.id):
                    forms.setdefault(f["block"], []).append(f)
                for b in s.plan["blocks"]:
                    if not b["tlx"]:
                        continue
                    done = all((b["block"], t["trial"]) in final for t in b["trials"])
                    fs = forms.get(b["block"], [])
                    if not fs:
                        if done:
                            ss.tlx_missing.append(b["block"])
                        continue
                    status = fs[0]["status"]
                    if status == "pending":
                        ss.tlx_unresolved.append(
                            f"block {b['block']}: paper entry {fs[0]['entry']} only; the second "
                            "entry is missing")
                    elif status == "mismatch":
                        n = len(self.tlx_mismatches(s.id, b["block"]))
                        ss.tlx_unresolved.append(
                            f"block {b['block']}: entries 1 and 2 differ in {n} value(s)")
                ps.sessions.append(ss)
            st.participants.append(ps)
        tdir = self.folder / TRIALS_DIR
        if tdir.is_dir():
            for f in sorted(tdir.rglob("*.trial.zip")):
                rel = f.relative_to(self.folder).as_posix()
                if rel not in referenced:
                    st.unreferenced_files.append(rel)
        return st

    # -- tidy tables -----------------------------------------------------------------------------
    def trials_table(self):
        """One row per recorded trial attempt (DESIGN.md tidy trials table, extended); for an
        imported study, the imported table as it was read."""
        import pandas as pd

        imported = _imports.imported_table(self.conn, "trials")
        if imported is not None:
            return imported

        df = pd.read_sql_query(
            "SELECT ? AS study, p.code AS participant, s.number AS session, t.block, t.phase, "
            "t.condition, t.trial, t.attempt, t.peg_from, t.peg_to, t.outcome, t.reason, "
            "t.completion_time_s, p.synthetic, t.trial_file, t.seq, t.seed, t.file_sha256, "
            "t.started_at, t.ended_at, p.participant_index, t.metrics_json "
            "FROM trials t JOIN sessions s ON s.id = t.session_id "
            "JOIN participants p ON p.id = s.participant_id "
            "ORDER BY p.participant_index, s.number, t.seq, t.attempt",
            self.conn, params=(self.name,))
        # the per-trial metrics the harness records, as columns (secondary outcomes)
        metrics = [json.loads(m) if m else {} for m in df.pop("metrics_json")]
        for key in TRIAL_METRIC_COLUMNS:
            df[key] = [m.get(key) for m in metrics]
        return _typed(df, ints=("session", "block", "trial", "attempt", "peg_from", "peg_to",
                                "seq", "seed", "participant_index"),
                      floats=("completion_time_s",) + TRIAL_METRIC_COLUMNS, bools=("synthetic",))

    def tlx_table(self, *, include_unconfirmed: bool = False):
        """One row per NASA-TLX form that counts (DESIGN.md tidy TLX table, extended): forms from
        the prompt or the model, and paper forms whose two entries agree (entry 1 is exported).
        ``include_unconfirmed`` lists every entry, with its status."""
        import pandas as pd

        if self.imported:
            imported = _imports.imported_table(self.conn, "tlx")
            return imported if imported is not None else pd.DataFrame(
                columns=["study", "participant", "block", "condition"])
        where = "" if include_unconfirmed else "WHERE f.status = 'confirmed' AND f.entry = 1"
        df = pd.read_sql_query(
            "SELECT ? AS study, p.code AS participant, f.block, b.condition, "
            + ", ".join(f"f.{k}" for k in KEYS) + ", "
            + ", ".join(f"f.w_{k}" for k in KEYS)
            + ", f.wwl, f.raw_tlx, f.entry, p.synthetic, s.number AS session, b.phase, "
            "f.source, f.model_output, f.status, f.entered_by, f.entered_at "
            "FROM tlx_forms f JOIN blocks b ON b.id = f.block_id "
            "JOIN sessions s ON s.id = f.session_id JOIN participants p ON p.id = s.participant_id "
            f"{where} ORDER BY p.participant_index, s.number, f.block, f.entry",
            self.conn, params=(self.name,))
        return _typed(df, ints=("block", *KEYS, *(f"w_{k}" for k in KEYS), "entry", "session"),
                      floats=("wwl", "raw_tlx"), bools=("synthetic", "model_output"))

    def participants_table(self):
        """One row per participant: pseudonymous ID, index, synthetic flag, consent record and
        the protocol's metadata fields."""
        import pandas as pd

        if self.imported:
            imported = _imports.imported_table(self.conn, "participants")
            if imported is not None:
                return imported
            t = _imports.imported_table(self.conn, "trials")
            first = t.drop_duplicates("participant")
            return pd.DataFrame({"study": self.name, "participant": first.participant.to_numpy(),
                                 "participant_index": np.arange(len(first)),
                                 "synthetic": first.synthetic.to_numpy()})
        rows = []
        for p in self.participants():
            rows.append({"study": self.name, "participant": p.code, "participant_index": p.index,
                         "synthetic": p.synthetic, "consent_method": p.consent_method,
                         "consent_confirmed_at": p.consent_confirmed_at,
                         "enrolled_at": p.enrolled_at, **p.metadata})
        cols = ["study", "participant", "participant_index", "synthetic", "consent_method",
                "consent_confirmed_at", "enrolled_at"]
        return pd.DataFrame(rows, columns=cols + sorted({k for r in rows for k in r} - set(cols)))


def _typed(df, *, ints=(), floats=(), bools=()):
    for c in ints:
        df[c] = df[c].astype("int64")
    for c in floats:
        df[c] = df[c].astype("float64")
    for c in bools:
        df[c] = df[c].astype(bool)
    return df
