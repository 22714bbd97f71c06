"""The records the store hands out (participants, sessions, planned trial attempts, NASA-TLX
results), built from database rows, and the plain reads that return them: no write here.

The name of an attempt's trial file (:func:`trial_file_rel`, under :data:`TRIALS_DIR` beside the
database) is decided here, once, and carried by its :class:`StartedTrial`.
"""
from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

from contracts.tlx_form import TlxFormSpec
from study.storage.database import StudyDb
from study.storage.errors import StorageError
from study.tlx.model import BlockObservations
from study.tlx.scales import KEYS, TlxForm

TRIALS_DIR = "trials"


# ------------------------------------------------------------------------------------------------
# Records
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
class StartedTrial:
    """A started trial: one attempt of one planned trial, what to run and where to write its
    file (``StudyStore.begin_trial``)."""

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

    @property
    def trial_id(self) -> str:
        """The attempt's ID as its trial file's manifest carries it (``P01-s1-b2-t3-a1``)."""
        return (f"{self.participant}-s{self.session_number}-b{self.block}-t{self.trial}"
                f"-a{self.attempt}")

    def label(self) -> str:
        return (f"{self.participant} session {self.session_number} block {self.block} trial "
                f"{self.trial} attempt {self.attempt}")


@dataclass(frozen=True)
class TlxResult:
    form_id: int
    entry: int
    status: str
    mismatches: tuple[str, ...] = ()


# ------------------------------------------------------------------------------------------------
# Rows -> records
# ------------------------------------------------------------------------------------------------
def participant_from_row(r: sqlite3.Row) -> Participant:
    return Participant(r["id"], r["code"], r["participant_index"], bool(r["synthetic"]),
                       json.loads(r["metadata_json"]), r["consent_method"],
                       r["consent_confirmed_at"], r["enrolled_at"])


def session_from_row(r: sqlite3.Row) -> Session:
    """A row of :data:`SESSION_SQL` as a :class:`Session`."""
    return Session(r["id"], r["code"], r["participant_index"], bool(r["synthetic"]),
                   r["number"], r["protocol"], r["study_seed"], json.loads(r["plan_json"]),
                   r["code_version"], r["status"], r["started_at"], r["ended_at"])


def form_of(row: Mapping) -> TlxForm:
    """A ``tlx_forms`` row as the :class:`TlxForm` it stores, of the form the row records
    (ratings and picks, or the block's score)."""
    spec = TlxFormSpec.from_id(row["tlx_form"])
    if not spec.per_scale:
        return TlxForm.score_only(row[spec.workload_measure], spec)
    picks = json.loads(row["picks_json"]) if row["picks_json"] else []
    return TlxForm.from_parts({k: row[k] for k in KEYS}, picks, spec=spec)


def trial_file_rel(s: Session, block: int, trial: int, attempt: int) -> str:
    """The trial file of an attempt, relative to the study folder:
    ``trials/<participant>/sNN-bNN-tNN-aN.trial.zip``."""
    return (f"{TRIALS_DIR}/{s.participant}/s{s.number:02d}-b{block:02d}-t{trial:02d}"
            f"-a{attempt}.trial.zip")


def trial_spec(db: StudyDb, s: Session, block: int, trial: int, attempt: int,
               started_at: Optional[str] = None) -> StartedTrial:
    """Attempt ``attempt`` of planned trial ``trial`` of ``block`` in session ``s``.

    Parameters
    ----------
    db : StudyDb
        The study (its folder is where the trial file goes).
    s : Session
        The session whose plan holds the trial.
    block, trial, attempt : int
        Which attempt (block and trial numbered from 1 as in the plan).
    started_at : str, optional
        When the attempt's start was recorded, if it was.

    Returns
    -------
    StartedTrial
    """
    b = s.block(block)
    t = b["trials"][trial - 1]
    return StartedTrial(s.id, s.participant, s.number, block, trial, t["seq"], attempt,
                     b["phase"], b["condition"], t["peg_from"], t["peg_to"], t["seed"],
                     s.n_trials, len(b["trials"]), bool(b["tlx"]),
                     float(b.get("rest_after_s", 0.0)), trial_file_rel(s, block, trial, attempt),
                     db.folder, started_at)


# ------------------------------------------------------------------------------------------------
# Participants
# ------------------------------------------------------------------------------------------------
def get_participant(db: StudyDb, code: str) -> Optional[Participant]:
    r = db.conn.execute("SELECT * FROM participants WHERE code = ?", (code,)).fetchone()
    return None if r is None else participant_from_row(r)


def participants(db: StudyDb) -> list[Participant]:
    return [participant_from_row(r) for r in
            db.conn.execute("SELECT * FROM participants ORDER BY participant_index")]


def participant_fields(db: StudyDb) -> list[dict]:
    """The protocol's participant fields the study's participants were enrolled with
    (``name``, ``prompt``, ``allowed``, ``required``), each once, by name."""
    out: dict[str, dict] = {}
    for (fields_json,) in db.conn.execute("SELECT fields_json FROM participants ORDER BY id"):
        for f in json.loads(fields_json):
            out.setdefault(f["name"], f)
    return [out[k] for k in sorted(out)]


def require_participant(db: StudyDb, code: str) -> Participant:
    p = get_participant(db, code)
    if p is None:
        raise StorageError(f"no participant {code!r} in study {db.name}")
    return p


# ------------------------------------------------------------------------------------------------
# Sessions
# ------------------------------------------------------------------------------------------------
SESSION_SQL = ("SELECT s.*, p.code, p.participant_index, p.synthetic FROM sessions s "
               "JOIN participants p ON p.id = s.participant_id")


def session(db: StudyDb, session_id: int) -> Session:
    r = db.conn.execute(SESSION_SQL + " WHERE s.id = ?", (session_id,)).fetchone()
    if r is None:
        raise StorageError(f"no session with id {session_id} in study {db.name}")
    return session_from_row(r)


def sessions(db: StudyDb, participant: Optional[str] = None) -> list[Session]:
    if participant is None:
        rows = db.conn.execute(SESSION_SQL + " ORDER BY p.participant_index, s.number")
    else:
        rows = db.conn.execute(SESSION_SQL + " WHERE p.code = ? ORDER BY s.number",
                               (participant,))
    return [session_from_row(r) for r in rows]


def latest_session(db: StudyDb, participant: str) -> Optional[Session]:
    s = sessions(db, participant)
    return s[-1] if s else None


def find_session(db: StudyDb, participant: str, number: Optional[int] = None) -> Session:
    """The participant's session ``number`` (default: the latest)."""
    require_participant(db, participant)
    found = sessions(db, participant)
    if not found:
        raise StorageError(f"participant {participant} has no session in study {db.name}")
    if number is None:
        return found[-1]
    for s in found:
        if s.number == number:
            return s
    raise StorageError(f"participant {participant} has no session {number} (sessions "
                       f"{', '.join(str(s.number) for s in found)})")


def session_config(db: StudyDb, session_id: int) -> dict:
    r = db.conn.execute("SELECT config_json FROM sessions WHERE id = ?",
                        (session_id,)).fetchone()
    if r is None:
        raise StorageError(f"no session with id {session_id}")
    return json.loads(r["config_json"])


def block_id(db: StudyDb, session_id: int, block: int) -> int:
    r = db.conn.execute("SELECT id FROM blocks WHERE session_id = ? AND block = ?",
                        (session_id, block)).fetchone()
    if r is None:
        raise StorageError(f"session {session_id} has no block {block}")
    return int(r[0])


# ------------------------------------------------------------------------------------------------
# Trials
# ------------------------------------------------------------------------------------------------
def final_trials(db: StudyDb, session_id: int) -> set[tuple[int, int]]:
    """(block, trial) of every planned trial with a final (success or failed) record."""
    return {(r[0], r[1]) for r in db.conn.execute(
        "SELECT block, trial FROM trials WHERE session_id = ? AND outcome <> 'aborted'",
        (session_id,))}


def starts(db: StudyDb, session_id: int) -> list[sqlite3.Row]:
    """Every recorded trial start of the session, with ``trial_id`` None for a start never
    recorded (a crash), in plan order."""
    return list(db.conn.execute(
        "SELECT st.id, b.block, st.trial, st.attempt, st.started_at, st.host, st.pid, "
        "t.id AS trial_id FROM trial_starts st JOIN blocks b ON b.id = st.block_id "
        "LEFT JOIN trials t ON t.start_id = st.id WHERE st.session_id = ? "
        "ORDER BY b.block, st.trial, st.attempt", (session_id,)))


def trials(db: StudyDb, session_id: int) -> list[dict]:
    return [dict(r) for r in db.conn.execute(
        "SELECT * FROM trials WHERE session_id = ? ORDER BY seq, attempt", (session_id,))]


def block_observations(db: StudyDb, session_id: int, block: int) -> BlockObservations:
    """What the block's trials showed (final attempts), for the synthetic TLX model. Reads
    ``orientation_corrections``, ``drops`` and ``regrasps`` from each trial's metrics."""
    rows = list(db.conn.execute(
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


# ------------------------------------------------------------------------------------------------
# NASA-TLX rows
# ------------------------------------------------------------------------------------------------
def tlx_forms(db: StudyDb, session_id: int, block: Optional[int] = None) -> list[dict]:
    sql = "SELECT * FROM tlx_forms WHERE session_id = ?"
    args: list[Any] = [session_id]
    if block is not None:
        sql += " AND block = ?"
        args.append(block)
    return [dict(r) for r in db.conn.execute(sql + " ORDER BY block, entry", args)]
