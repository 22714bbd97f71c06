"""NASA-TLX forms into the study: checking a block can take its form now, storing a complete
form (typed at the prompt, from the synthetic response model, or one of the two entries of a
paper form), and reconciling a paper form's double data entry.

A prompt or model form counts at once (``confirmed``); a paper form is ``pending`` until its
second entry, then ``confirmed`` when both entries agree and ``mismatch`` when they do not.

Every form is of the NASA-TLX form its session's protocol declares (``protocol.tlx``, stored
with the session's config; a session stored without one has the default form), and each row
records that form (``tlx_forms.tlx_form``): a form of another one is refused before anything is
written.
"""
from __future__ import annotations

import os
import sqlite3
from pathlib import Path
from typing import Mapping, Optional

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.storage import records as R
from study.storage.database import StudyDb, now_iso, to_json, write
from study.storage.errors import StorageError
from study.storage.records import TlxResult
from study.tlx.scales import KEYS, TlxForm, compare_forms

TLX_SOURCES = ("cli", "file", "model")


def session_tlx_form(db: StudyDb, session_id: int) -> TlxFormSpec:
    """The NASA-TLX form the session's protocol declares (the default form when its stored
    config names none).

    Parameters
    ----------
    db : StudyDb
        The study.
    session_id : int
        The session.

    Returns
    -------
    TlxFormSpec
    """
    protocol = R.session_config(db, session_id).get("protocol") or {}
    return TlxFormSpec.from_mapping(protocol.get("tlx") if isinstance(protocol, dict) else None)


def study_tlx_form(db: StudyDb) -> TlxFormSpec:
    """The NASA-TLX form of the study: for an imported study its TLX table's (the form the
    import validated it against), otherwise its first session's (every session follows the
    protocol of the first); the default form while it has none."""
    from study.storage import imports

    if imports.has_import(db.conn):  # its rows were validated to be of one form
        t = imports.imported_table(db.conn, "tlx")
        if t is None or not len(t) or "tlx_form" not in t.columns:
            return DEFAULT_FORM
        return TlxFormSpec.from_id(t["tlx_form"].iloc[0])
    first = db.conn.execute("SELECT id FROM sessions ORDER BY id LIMIT 1").fetchone()
    return DEFAULT_FORM if first is None else session_tlx_form(db, int(first[0]))


def _tlx_block(db: StudyDb, session_id: int, block: int) -> sqlite3.Row:
    r = db.conn.execute("SELECT * FROM blocks WHERE session_id = ? AND block = ?",
                        (session_id, block)).fetchone()
    if r is None:
        s = R.session(db, session_id)
        raise StorageError(f"session {s.number} of {s.participant} has no block {block} "
                           f"(blocks 1-{len(s.plan['blocks'])})")
    if not r["tlx"]:
        raise StorageError(f"block {block} ({r['phase']}) takes no NASA-TLX form in this "
                           "protocol")
    return r


def check_tlx_open(db: StudyDb, session_id: int, block: int, *, source: str = "cli",
                   entry: int = 1) -> sqlite3.Row:
    """Raise :class:`StorageError` unless a form from ``source`` (entry ``entry``) can be
    added for the block now: the block takes one, its trials are done, and no conflicting
    entry exists. Returns the block row. (Checked before asking anyone 21 questions.)"""
    s = R.session(db, session_id)
    b = _tlx_block(db, session_id, block)
    done = sum(1 for k in R.final_trials(db, session_id) if k[0] == block)
    if done < b["n_trials"]:
        raise StorageError(f"{s.participant} block {block} has {b['n_trials'] - done} "
                           "trial(s) still to run; its NASA-TLX form comes after them")
    for e in R.tlx_forms(db, session_id, block):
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


def add_tlx(db: StudyDb, session_id: int, block: int, form: TlxForm, *, source: str = "cli",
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
    declared = session_tlx_form(db, session_id)
    if form.spec != declared:
        raise StorageError(f"the form is a NASA-TLX form {form.spec.id}; the session's "
                           f"protocol declares {declared.id} (protocol.tlx)")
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
    with write(db.conn, actor or entered_by, f"NASA-TLX block {block} ({source}, entry "
                                             f"{entry})"):
        b = check_tlx_open(db, session_id, block, source=source, entry=entry)
        if source == "model" and not R.session(db, session_id).synthetic:
            raise StorageError("model-generated NASA-TLX forms are for synthetic "
                               "participants only")
        status = "confirmed" if source != "file" else "pending"
        w = form.weights
        ratings = [form.ratings[k] for k in KEYS] if form.spec.per_scale else [None] * len(KEYS)
        weights = [w[k] for k in KEYS] if w is not None else [None] * len(KEYS)
        picks = to_json([p.to_dict() for p in form.picks]) if form.spec.has_picks else None
        cur = db.conn.execute(
            "INSERT INTO tlx_forms (session_id, block_id, block, entry, "
            + ", ".join(KEYS) + ", picks_json, " + ", ".join(f"w_{k}" for k in KEYS)
            + ", wwl, raw_tlx, entered_by, entered_at, source, model_output, model_json, "
            "source_file, source_sha256, status, tlx_form) VALUES ("
            + ", ".join(["?"] * (4 + 6 + 1 + 6 + 11)) + ")",
            (session_id, b["id"], block, entry, *ratings, picks, *weights, form.wwl,
             form.raw_tlx, entered_by, now_iso(), source, int(source == "model"),
             to_json(dict(model_info)) if model_info else None, src_rel, src_sha, status,
             form.spec.id))
        form_id = int(cur.lastrowid)
        status, mismatches = reconcile(db, session_id, block)
    return TlxResult(form_id, entry, status, tuple(mismatches))


def reconcile(db: StudyDb, session_id: int, block: int) -> tuple[str, list[str]]:
    """Compare double entries of a paper form; set both to confirmed or mismatch.

    Call inside a write transaction (:func:`study.storage.database.write`).

    Returns
    -------
    tuple[str, list[str]]
        The block's form status (``missing``, ``pending``, ``confirmed`` or ``mismatch``) and
        the values in which the two entries differ.
    """
    forms = R.tlx_forms(db, session_id, block)
    if not forms:
        return "missing", []
    if forms[0]["source"] != "file":
        return forms[0]["status"], []
    if len(forms) == 1:
        db.conn.execute("UPDATE tlx_forms SET status = 'pending' WHERE id = ?",
                        (forms[0]["id"],))
        return "pending", []
    mismatches = compare_forms(R.form_of(forms[0]), R.form_of(forms[1]))
    status = "mismatch" if mismatches else "confirmed"
    db.conn.execute("UPDATE tlx_forms SET status = ? WHERE session_id = ? AND block = ?",
                    (status, session_id, block))
    return status, mismatches


def tlx_mismatches(db: StudyDb, session_id: int, block: int) -> list[str]:
    """Where a paper form's two entries differ (empty with fewer than two entries)."""
    forms = R.tlx_forms(db, session_id, block)
    if len(forms) < 2:
        return []
    return compare_forms(R.form_of(forms[0]), R.form_of(forms[1]))
