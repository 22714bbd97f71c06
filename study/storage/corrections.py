"""Audited corrections of stored records (one NASA-TLX value, one participant metadata field,
one trial's outcome or reason) and the audit log that records every change.

Each correction needs who makes it and why; the schema's triggers write the old and new value
with them to ``audit_log`` (:mod:`.schema`), which nothing can change or delete.
"""
from __future__ import annotations

import json
import re
import sqlite3
from typing import Any, Optional

from contracts.errors import ConfigError
from contracts.outcomes import KNOWN_REASONS, Outcome
from contracts.text import REASON_MAX, WHO_MAX, check_text
from study.protocol.participants import check_metadata, fields_from_data
from study.storage import records as R
from study.storage.database import StudyDb, to_json, write
from study.storage.errors import StorageError
from study.storage.records import Participant, TlxResult
from study.storage.tlx_entry import reconcile
from study.tlx.scales import KEYS, TlxError


def _check_correction(reason: str, actor: str) -> None:
    if not reason or not str(reason).strip():
        raise StorageError("a correction needs a reason (reason=...)")
    if not actor or not str(actor).strip():
        raise StorageError("a correction needs who made it (by=...)")
    try:  # the verb checks these too; a library caller gets the same one line
        check_text("reason", reason, REASON_MAX)
        check_text("by", actor, WHO_MAX)
    except ConfigError as exc:
        raise StorageError(str(exc)) from None


def correct_tlx(db: StudyDb, session_id: int, block: int, entry: int, field: str, value: Any,
                *, reason: str, actor: str) -> TlxResult:
    """Change one rating (``mental`` ... ``frustration``), one pick (``pick7``: value is the
    chosen subscale) or, for a score-only form, the score (``wwl`` or ``raw_tlx``) of a stored
    form, checked against the form the row records. Weights, WWL and raw TLX are recomputed; the
    audit log records old and new values, who, why and when; double entries are compared
    again."""
    _check_correction(reason, actor)
    s = R.session(db, session_id)
    with write(db.conn, actor, reason):
        rows = [f for f in R.tlx_forms(db, session_id, block) if f["entry"] == entry]
        if not rows:
            raise StorageError(f"{s.participant} block {block} has no NASA-TLX entry {entry}")
        row = rows[0]
        old = R.form_of(row)
        spec = old.spec
        m = re.fullmatch(r"pick[._]?(\d+)", str(field))
        try:
            if field in KEYS and spec.per_scale:
                v = _typed_number(value)
                if v is None:
                    raise TlxError(f"{field}: {value!r} is not a rating ({spec.rating_rule})")
                new = old.with_rating(field, v)
                if old.ratings[field] == new.ratings[field]:
                    raise StorageError(f"{field} is already {value}; nothing to correct")
            elif m and spec.has_picks:
                new = old.with_pick(int(m.group(1)), str(value).strip().lower())
                if new.picks == old.picks:
                    raise StorageError(f"{field} is already {value}; nothing to correct")
            elif field == spec.workload_measure and not spec.per_scale:
                v = _typed_number(value)
                new = old.with_score(value if v is None else v)
                if new.score == old.score:
                    raise StorageError(f"{field} is already {value}; nothing to correct")
            else:
                fields = (f"{', '.join(KEYS)}" + (" or pick1..pick15" if spec.has_picks else "")
                          if spec.per_scale else spec.workload_measure)
                raise StorageError(f"field={field!r}: a correction of this NASA-TLX form "
                                   f"({spec.id}) changes {fields}")
        except TlxError as exc:
            raise StorageError(str(exc)) from None
        ratings = [new.ratings[k] if spec.per_scale else None for k in KEYS]
        weights = [None if new.weights is None else new.weights[k] for k in KEYS]
        db.conn.execute(
            "UPDATE tlx_forms SET " + ", ".join(f"{k} = ?" for k in KEYS)
            + ", picks_json = ?, " + ", ".join(f"w_{k} = ?" for k in KEYS)
            + ", wwl = ?, raw_tlx = ? WHERE id = ?",
            (*ratings, to_json([p.to_dict() for p in new.picks]) if spec.has_picks else None,
             *weights, new.wwl, new.raw_tlx, row["id"]))
        status, mismatches = reconcile(db, session_id, block)
    return TlxResult(row["id"], entry, status, tuple(mismatches))


def _typed_number(value: Any):
    """A value given on the command line as the number it spells (int when whole), or None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return int(value) if float(value).is_integer() else float(value)
    try:
        x = float(str(value).strip())
    except ValueError:
        return None
    return int(x) if x.is_integer() else x


def correct_participant(db: StudyDb, code: str, field: str, value: Any, *, reason: str,
                        actor: str) -> Participant:
    """Change one metadata field, validated against the field definitions stored with the
    participant."""
    _check_correction(reason, actor)
    with write(db.conn, actor, reason):
        r = db.conn.execute("SELECT * FROM participants WHERE code = ?", (code,)).fetchone()
        if r is None:
            raise StorageError(f"no participant {code!r} in study {db.name}")
        fields = fields_from_data(json.loads(r["fields_json"]))
        meta = json.loads(r["metadata_json"])
        if meta.get(field) == (None if value is None else str(value)):
            raise StorageError(f"{field} is already {value!r}; nothing to correct")
        meta[field] = value
        meta = check_metadata(fields, meta, synthetic=bool(r["synthetic"]))
        db.conn.execute("UPDATE participants SET metadata_json = ? WHERE id = ?",
                        (to_json(meta), r["id"]))
    return R.get_participant(db, code)  # type: ignore[return-value]


def correct_trial(db: StudyDb, session_id: int, block: int, trial: int, attempt: int,
                  field: str, value: Any, *, reason: str, actor: str) -> dict:
    """Change a trial's ``reason``, or its ``outcome`` between success and failed (value
    ``failed:timeout`` sets both). Aborted attempts were re-run, so they stay aborted.

    Returns
    -------
    dict
        The corrected ``trials`` row.
    """
    _check_correction(reason, actor)
    try:  # a trial's reason is free text too (an abort's, typed)
        check_text("value", str(value), REASON_MAX)
    except ConfigError as exc:
        raise StorageError(str(exc)) from None
    conn = db.conn
    with write(conn, actor, reason):
        r = conn.execute("SELECT * FROM trials WHERE session_id = ? AND block = ? AND "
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
            conn.execute("UPDATE trials SET outcome = ?, reason = ? WHERE id = ?",
                         (kind, why, r["id"]))
        except sqlite3.IntegrityError as exc:
            raise StorageError(f"the database refused the correction ({exc})") from None
        return dict(conn.execute("SELECT * FROM trials WHERE id = ?",
                                 (r["id"],)).fetchone())


def audit_log(db: StudyDb, table: Optional[str] = None, row_id: Optional[int] = None
              ) -> list[dict]:
    """The audit log's entries, oldest first, optionally of one table and one row."""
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
    return [dict(r) for r in db.conn.execute(sql + " ORDER BY id", args)]
