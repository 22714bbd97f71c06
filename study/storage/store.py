"""The study store: one SQLite database per study, ``<root>/<study>/study.sqlite``, with the trial
files beside it under ``trials/``. :class:`StudyStore` is the one object users and the verbs call;
each of its methods hands the work to the module that does that one job:

- :mod:`.database`: connecting (WAL, ``synchronous=FULL``, busy timeout), schema version and
  migrations, the audited write transaction, JSON encoding;
- :mod:`.records`: the records handed out and the plain reads;
- :mod:`.lifecycle`: enrolment, sessions, trial starts and commits, crash recovery;
- :mod:`.tlx_entry`: NASA-TLX forms and the double entry of paper forms;
- :mod:`.corrections`: audited corrections and the audit log;
- :mod:`.imports`: records imported from outside the harness (``study import``);
- :mod:`.tables`: the tidy tables for export;
- :mod:`.status`: where the study stands, as data.

Durability and concurrency: WAL journal, ``synchronous=FULL`` (a commit is on disk when it
returns), foreign keys on, CHECK constraints and triggers guarding every record, and a busy
timeout. Every write is one ``BEGIN IMMEDIATE`` transaction, so two processes writing the same
study are serialised by SQLite and each sees a consistent state. A trial row is inserted only after
its trial file has been written, synced, hashed, verified and linked into place
(``study.trialfile.write_and_verify``); a trial already recorded for the same (session, block,
trial, attempt) is refused, never overwritten.

Lifecycle of a session (what ``study run`` does with this API)::

    store = StudyStore.open(root, study)
    p = store.get_participant("P01") or store.enroll_participant("P01", ...)
    session = store.start_session("P01", plan, config=snapshot)      # plan stored first
    store.mark_aborted_in_progress(session.id)                       # on resume: crash -> aborted
    while (spec := store.begin_trial(session.id)) is not None:       # records the start
        ...run the trial, written = write_and_verify(spec.file_path, result)...
        store.commit_trial(spec, outcome, completion_time_s=..., trial_file=spec.file_path,
                           file_sha256=written.file_sha256, metrics={...})
        if spec.is_last_of_block and spec.block_tlx: store.add_tlx(session.id, spec.block, ...)
    store.finish_session(session.id)
"""
from __future__ import annotations

import os
import sqlite3
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from contracts.outcomes import Outcome
from contracts.tlx_form import TlxFormSpec
from study.protocol.schema import DEFAULT_ID_PATTERN, ParticipantField
from study.storage import corrections as _corrections
from study.storage import database as _database
from study.storage import imports as _imports
from study.storage import lifecycle as _lifecycle
from study.storage import ownership as _ownership
from study.storage import records as _records
from study.storage import status as _status
from study.storage import tables as _tables
from study.storage import tlx_entry as _tlx_entry
from study.storage.config import StorageConfig, check_study_name
from study.storage.database import DB_NAME, StudyDb, migrate, now_iso
from study.storage.errors import StorageError, TrialInProgressError
from study.storage.lifecycle import CONSENT_METHODS
from study.storage.records import TRIALS_DIR, Participant, Session, TlxResult, StartedTrial
from study.storage.status import ParticipantStatus, SessionStatus, StudyStatus
from study.storage.tables import TRIAL_METRIC_COLUMNS
from study.storage.tlx_entry import TLX_SOURCES
from study.tlx.model import BlockObservations
from study.tlx.scales import TlxForm

__all__ = ["StudyStore", "DB_NAME", "TRIALS_DIR", "CONSENT_METHODS", "TLX_SOURCES",
           "TRIAL_METRIC_COLUMNS", "StorageError", "TrialInProgressError", "now_iso", "migrate",
           "Participant", "Session", "StartedTrial", "TlxResult", "SessionStatus",
           "ParticipantStatus", "StudyStatus"]


class StudyStore:
    """One study's records. Open with :meth:`open`; one instance per process (not thread-safe)."""

    def __init__(self, conn: sqlite3.Connection, folder: Path, name: str, version: int) -> None:
        self.db = StudyDb(conn, folder, name, version)
        #: session id -> this process's owner token (:meth:`claim_session`)
        self._owned: dict[int, str] = {}

    @property
    def conn(self) -> sqlite3.Connection:
        return self.db.conn

    @property
    def folder(self) -> Path:
        return self.db.folder

    @property
    def name(self) -> str:
        return self.db.name

    @property
    def schema_version(self) -> int:
        return self.db.schema_version

    # -- opening ---------------------------------------------------------------------------------
    @classmethod
    def open(cls, root: str | os.PathLike, study: str, *, create: bool = True,
             busy_timeout_s: float = 60.0) -> "StudyStore":
        """Open (and with ``create`` make) the study ``root/study``; migrates an older schema,
        refuses a newer one.

        Only a database file created by this call is given a schema, or, with ``create``, an
        existing one with no content at all beside no trial files (what a first session killed
        before its first commit leaves, so it can be repeated); any other existing file that is
        not a study database, or is one whose tables are missing, is refused untouched
        (:func:`.database.check_existing`)."""
        check_study_name(study)
        folder = Path(root) / study
        path = folder / DB_NAME
        created = False
        if not path.exists():
            if not create:
                raise StorageError(f"no study {study!r} under {Path(root)} (no {path}); a study "
                                   "is created by its first `study run`")
            # a study's records are about people: readable by their owner only
            folder.parent.mkdir(parents=True, exist_ok=True)
            folder.mkdir(mode=0o700, exist_ok=True)
            os.chmod(folder, 0o700)
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
                created = True
            except FileExistsError:  # another process created it meanwhile
                pass
        if not created:
            _database.check_existing(path, create=create)
        conn = _database.connect(path, busy_timeout_s)
        try:
            version = migrate(conn, path)
            store = cls(conn, folder, study, version)
            _database.ensure_study_row(store.db)
            _imports.settle_staging(store.db)  # an import's staged files: published or removed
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
        return self.db.path

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "StudyStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def integrity_check(self) -> str:
        return _database.integrity_check(self.conn)

    def checkpoint(self) -> None:
        """Write the committed transactions of the ``-wal`` file into the database file."""
        _database.checkpoint(self.conn)

    # -- imported records (study import): .imports -----------------------------------------------
    @property
    def imported(self) -> bool:
        """Whether this study's records were imported (``study import``), not recorded here."""
        return _imports.has_import(self.conn)

    def import_info(self) -> Optional[dict]:
        return _imports.import_info(self.conn)

    def record_import(self, tables: Mapping[str, Any], sources: Mapping[str, Any], *,
                      actor: str) -> dict:
        """Record validated tables (name -> DataFrame, from :data:`imports.IMPORT_TABLES`; trials
        required) as this study's records, in one transaction. Refused when the study already
        has participants or an import: nothing is ever merged or replaced."""
        return _imports.record_import(self.db, tables, sources, actor=actor)

    # -- participants: .lifecycle, .records ------------------------------------------------------
    def enroll_participant(self, code: str, *, synthetic: bool = False,
                           metadata: Optional[Mapping[str, Any]] = None,
                           fields: Sequence[ParticipantField] = (),
                           consent: Optional[str] = None,
                           consent_confirmed_at: Optional[str] = None,
                           participant_index: Optional[int] = None,
                           id_pattern: str = DEFAULT_ID_PATTERN,
                           actor: str = "experimenter") -> Participant:
        """Record a participant under a pseudonymous ID, before any session
        (:func:`.lifecycle.enroll_participant`)."""
        return _lifecycle.enroll_participant(
            self.db, code, synthetic=synthetic, metadata=metadata, fields=fields,
            consent=consent, consent_confirmed_at=consent_confirmed_at,
            participant_index=participant_index, id_pattern=id_pattern, actor=actor)

    def get_participant(self, code: str) -> Optional[Participant]:
        return _records.get_participant(self.db, code)

    def participants(self) -> list[Participant]:
        return _records.participants(self.db)

    def participant_fields(self) -> list[dict]:
        """The participant fields (protocol definitions) the participants were enrolled with."""
        return _records.participant_fields(self.db)

    # -- sessions: .lifecycle, .records ----------------------------------------------------------
    def start_session(self, participant: str, plan: Mapping, *,
                      config: Optional[Mapping] = None, code_version: Optional[str] = None,
                      actor: str = "harness") -> Session:
        """Store the plan (and config snapshot, code version) as a new session, with its blocks,
        before the first trial. Refused while the participant has a running session."""
        return _lifecycle.start_session(self.db, participant, plan, config=config,
                                        code_version=code_version, actor=actor)

    def session(self, session_id: int) -> Session:
        return _records.session(self.db, session_id)

    def sessions(self, participant: Optional[str] = None) -> list[Session]:
        return _records.sessions(self.db, participant)

    def latest_session(self, participant: str) -> Optional[Session]:
        return _records.latest_session(self.db, participant)

    def find_session(self, participant: str, number: Optional[int] = None) -> Session:
        """The participant's session ``number`` (default: the latest)."""
        return _records.find_session(self.db, participant, number)

    def session_config(self, session_id: int) -> dict:
        return _records.session_config(self.db, session_id)

    def finish_session(self, session_id: int, *, actor: str = "harness") -> Session:
        """Mark a session completed; refused while planned trials remain."""
        self._require_owner(session_id)
        return _lifecycle.finish_session(self.db, session_id, actor=actor)

    def abandon_session(self, session_id: int, reason: str, *, actor: str = "experimenter"
                        ) -> Session:
        """End a running session without finishing it (its records stay), e.g. before starting
        a new session for the same participant."""
        return _lifecycle.abandon_session(self.db, session_id, reason, actor=actor)

    # -- the owner of a running session: .ownership ----------------------------------------------
    def claim_session(self, session_id: int, *, takeover: bool = False) -> str:
        """Make this process the running session's owner (:func:`.ownership.claim`); every later
        write of the session through this store checks it still is. Returns the token."""
        s = self.session(session_id)
        token = _ownership.claim(self.db, session_id,
                                 f"{s.participant}'s session {s.number}", takeover=takeover)
        self._owned[session_id] = token
        return token

    def release_session(self, session_id: int) -> None:
        """Give up the ownership taken with :meth:`claim_session`."""
        token = self._owned.pop(session_id, None)
        if token is not None:
            _ownership.release(self.db, session_id, token)

    def session_owner(self, session_id: int) -> Optional[_ownership.Owner]:
        """The session's recorded owner, or None."""
        return _ownership.owner(self.db, session_id)

    def _require_owner(self, session_id: int) -> None:
        _ownership.require_owner(self.db, session_id, self._owned.get(session_id))

    # -- trials: .lifecycle, .records ------------------------------------------------------------
    def in_progress(self, session_id: int) -> list[StartedTrial]:
        """Attempts started and never recorded (the process died during them)."""
        return _lifecycle.in_progress(self.db, session_id)

    def next_unfinished_trial(self, session_id: int) -> Optional[StartedTrial]:
        """The next planned trial without a final (success or failed) record, as the attempt to
        run next (after aborted attempts: same seed, attempt + 1); None when all are done.
        Read-only: :meth:`begin_trial` records the start."""
        return _lifecycle.next_unfinished_trial(self.db, session_id)

    def begin_trial(self, session_id: int, *, actor: str = "harness") -> Optional[StartedTrial]:
        """Record the start of the next unfinished trial and return it (None when the plan is
        done). Refused while an earlier start was never recorded: call
        :meth:`mark_aborted_in_progress` first (``resume`` does)."""
        self._require_owner(session_id)
        return _lifecycle.begin_trial(self.db, session_id, actor=actor)

    def mark_aborted_in_progress(self, session_id: int, reason: str = "crash", *,
                                 actor: str = "harness") -> list[StartedTrial]:
        """Record every started-but-unrecorded attempt of the session as aborted (``reason``),
        so the trial is run again (same seed, next attempt). Returns those attempts."""
        self._require_owner(session_id)
        return _lifecycle.mark_aborted_in_progress(self.db, session_id, reason, actor=actor)

    def commit_trial(self, spec: StartedTrial, outcome: Outcome, *,
                     completion_time_s: Optional[float] = None,
                     trial_file: Optional[str | os.PathLike] = None,
                     file_sha256: Optional[str] = None,
                     metrics: Optional[Mapping[str, Any]] = None,
                     ended_at: Optional[str] = None, why: Optional[str] = None,
                     actor: str = "harness") -> int:
        """Record a finished (or aborted) attempt begun with :meth:`begin_trial`
        (:func:`.lifecycle.commit_trial`: the trial file must already be written and synced;
        ``file_sha256`` is the checksum its writer computed, else it is hashed here)."""
        self._require_owner(spec.session_id)
        return _lifecycle.commit_trial(self.db, spec, outcome,
                                       completion_time_s=completion_time_s,
                                       trial_file=trial_file, file_sha256=file_sha256,
                                       metrics=metrics, ended_at=ended_at, why=why,
                                       actor=actor)

    def rebuild_trial(self, spec: StartedTrial, outcome: Outcome, *, started_at: str,
                      ended_at: str, completion_time_s: Optional[float], file_sha256: str,
                      metrics: Mapping[str, Any], why: str, actor: str = "harness") -> int:
        """Record an attempt whose start and row were lost with the write-ahead log, from its
        intact trial file (:func:`.lifecycle.rebuild_trial`)."""
        self._require_owner(spec.session_id)
        return _lifecycle.rebuild_trial(self.db, spec, outcome, started_at=started_at,
                                        ended_at=ended_at, completion_time_s=completion_time_s,
                                        file_sha256=file_sha256, metrics=metrics, why=why,
                                        actor=actor)

    def trials(self, session_id: int) -> list[dict]:
        return _records.trials(self.db, session_id)

    def block_observations(self, session_id: int, block: int) -> BlockObservations:
        """What the block's trials showed (final attempts), for the synthetic TLX model."""
        return _records.block_observations(self.db, session_id, block)

    # -- NASA-TLX: .tlx_entry, .records ----------------------------------------------------------
    def tlx_forms(self, session_id: int, block: Optional[int] = None) -> list[dict]:
        return _records.tlx_forms(self.db, session_id, block)

    def check_tlx_open(self, session_id: int, block: int, *, source: str = "cli",
                       entry: int = 1) -> sqlite3.Row:
        """Raise :class:`StorageError` unless a form from ``source`` (entry ``entry``) can be
        added for the block now: the block takes one, its trials are done, and no conflicting
        entry exists. Returns the block row. (Checked before asking anyone 21 questions.)"""
        return _tlx_entry.check_tlx_open(self.db, session_id, block, source=source, entry=entry)

    def add_tlx(self, session_id: int, block: int, form: TlxForm, *, source: str = "cli",
                entry: int = 1, entered_by: str, model_info: Optional[Mapping] = None,
                source_file: Optional[str | os.PathLike] = None,
                actor: Optional[str] = None) -> TlxResult:
        """Store a complete NASA-TLX form for a block that takes one (after its trials)
        (:func:`.tlx_entry.add_tlx`)."""
        self._require_owner(session_id)
        return _tlx_entry.add_tlx(self.db, session_id, block, form, source=source, entry=entry,
                                  entered_by=entered_by, model_info=model_info,
                                  source_file=source_file, actor=actor)

    def tlx_mismatches(self, session_id: int, block: int) -> list[str]:
        return _tlx_entry.tlx_mismatches(self.db, session_id, block)

    def tlx_form_spec(self, session_id: Optional[int] = None) -> TlxFormSpec:
        """The NASA-TLX form the session's protocol declares, or without ``session_id`` the
        study's (:func:`.tlx_entry.session_tlx_form`, :func:`.tlx_entry.study_tlx_form`)."""
        if session_id is None:
            return _tlx_entry.study_tlx_form(self.db)
        return _tlx_entry.session_tlx_form(self.db, session_id)

    # -- audited corrections: .corrections -------------------------------------------------------
    def correct_tlx(self, session_id: int, block: int, entry: int, field: str, value: Any, *,
                    reason: str, actor: str) -> TlxResult:
        """Change one rating, one pick or a score-only form's score of a stored form
        (:func:`.corrections.correct_tlx`)."""
        return _corrections.correct_tlx(self.db, session_id, block, entry, field, value,
                                        reason=reason, actor=actor)

    def correct_participant(self, code: str, field: str, value: Any, *, reason: str,
                            actor: str) -> Participant:
        """Change one metadata field, validated against the field definitions stored with the
        participant."""
        return _corrections.correct_participant(self.db, code, field, value, reason=reason,
                                                actor=actor)

    def correct_trial(self, session_id: int, block: int, trial: int, attempt: int, field: str,
                      value: Any, *, reason: str, actor: str) -> dict:
        """Change a trial's ``reason``, or its ``outcome`` between success and failed (value
        ``failed:timeout`` sets both). Aborted attempts were re-run, so they stay aborted."""
        return _corrections.correct_trial(self.db, session_id, block, trial, attempt, field,
                                          value, reason=reason, actor=actor)

    def audit_log(self, table: Optional[str] = None, row_id: Optional[int] = None) -> list[dict]:
        return _corrections.audit_log(self.db, table, row_id)

    # -- status: .status -------------------------------------------------------------------------
    def status(self) -> StudyStatus:
        return _status.study_status(self.db)

    # -- tidy tables: .tables --------------------------------------------------------------------
    def trials_table(self):
        """One row per recorded trial attempt (the tidy trials table of docs/design.md,
        extended); for an imported study, the imported table as it was read."""
        return _tables.trials_table(self.db)

    def tlx_table(self, *, include_unconfirmed: bool = False):
        """One row per NASA-TLX form that counts (the tidy TLX table of docs/design.md,
        extended): forms from the prompt or the model, and paper forms whose two entries agree
        (entry 1 is exported).
        ``include_unconfirmed`` lists every entry, with its status."""
        return _tables.tlx_table(self.db, include_unconfirmed=include_unconfirmed)

    def participants_table(self):
        """One row per participant: pseudonymous ID, index, synthetic flag, consent record and
        the protocol's metadata fields."""
        return _tables.participants_table(self.db)
