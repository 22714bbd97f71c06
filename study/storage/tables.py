"""The study's records as tidy tables (pandas DataFrames with fixed column types) for export and
analysis: one row per trial attempt, per NASA-TLX form that counts, per participant. An imported
study gives back its imported tables as they were read (:mod:`.imports`)."""
from __future__ import annotations

import json

import numpy as np

from contracts.metrics import TRIAL_METRICS
from contracts.tlx_form import TlxFormSpec
from study.storage import imports as _imports
from study.storage import records as R
from study.storage.database import StudyDb
from study.tlx.scales import KEYS

#: Per-trial metrics (``commit_trial(metrics=...)``) exported as columns of the trials table.
#: The per-trial metric columns of the trials table (the contract's list).
TRIAL_METRIC_COLUMNS: tuple[str, ...] = tuple(TRIAL_METRICS)


def trials_table(db: StudyDb):
    """One row per recorded trial attempt (the tidy trials table of docs/design.md, extended); for
    an imported study, the imported table as it was read."""
    import pandas as pd

    imported = _imports.imported_table(db.conn, "trials")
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
        db.conn, params=(db.name,))
    # the per-trial metrics the harness records, as columns (secondary outcomes)
    metrics = [json.loads(m) if m else {} for m in df.pop("metrics_json")]
    for key in TRIAL_METRIC_COLUMNS:
        df[key] = [m.get(key) for m in metrics]
    counts = tuple(k for k in TRIAL_METRIC_COLUMNS if TRIAL_METRICS[k] == "count")
    return _typed(df, ints=("session", "block", "trial", "attempt", "peg_from", "peg_to",
                            "seq", "seed", "participant_index"),
                  floats=("completion_time_s",) + tuple(k for k in TRIAL_METRIC_COLUMNS
                                                        if k not in counts),
                  counts=counts, bools=("synthetic",))


def tlx_table(db: StudyDb, *, include_unconfirmed: bool = False):
    """One row per NASA-TLX form that counts (the tidy TLX table of docs/design.md, extended): forms
    from the prompt or the model, and paper forms whose two entries agree (entry 1 is exported).
    ``include_unconfirmed`` lists every entry, with its status. ``tlx_form`` names the form each
    row was recorded in; the columns that form does not have are empty."""
    import pandas as pd

    if _imports.has_import(db.conn):
        imported = _imports.imported_table(db.conn, "tlx")
        return imported if imported is not None else pd.DataFrame(
            columns=["study", "participant", "block", "condition"])
    where = "" if include_unconfirmed else "WHERE f.status = 'confirmed' AND f.entry = 1"
    df = pd.read_sql_query(
        "SELECT ? AS study, p.code AS participant, f.block, b.condition, "
        + ", ".join(f"f.{k}" for k in KEYS) + ", "
        + ", ".join(f"f.w_{k}" for k in KEYS)
        + ", f.wwl, f.raw_tlx, f.entry, p.synthetic, s.number AS session, b.phase, "
        "f.source, f.model_output, f.status, f.entered_by, f.entered_at, f.tlx_form "
        "FROM tlx_forms f JOIN blocks b ON b.id = f.block_id "
        "JOIN sessions s ON s.id = f.session_id JOIN participants p ON p.id = s.participant_id "
        f"{where} ORDER BY p.participant_index, s.number, f.block, f.entry",
        db.conn, params=(db.name,))
    # ratings are integers on a grid, weights exist only for weighted per-scale forms: a column
    # a form leaves empty, or fills with decimals, is float64 (empty cells NaN)
    specs = [TlxFormSpec.from_id(f) for f in df["tlx_form"].unique()]
    int_ratings = all(sp.per_scale and sp.integer_ratings for sp in specs)
    int_weights = all(sp.has_picks for sp in specs)
    ratings, weights = tuple(KEYS), tuple(f"w_{k}" for k in KEYS)
    return _typed(df, ints=("block", *(ratings if int_ratings else ()),
                            *(weights if int_weights else ()), "entry", "session"),
                  floats=("wwl", "raw_tlx", *(() if int_ratings else ratings),
                          *(() if int_weights else weights)),
                  bools=("synthetic", "model_output"))


def participants_table(db: StudyDb):
    """One row per participant: pseudonymous ID, index, synthetic flag, consent record and
    the protocol's metadata fields."""
    import pandas as pd

    if _imports.has_import(db.conn):
        imported = _imports.imported_table(db.conn, "participants")
        if imported is not None:
            return imported
        t = _imports.imported_table(db.conn, "trials")
        first = t.drop_duplicates("participant")
        return pd.DataFrame({"study": db.name, "participant": first.participant.to_numpy(),
                             "participant_index": np.arange(len(first)),
                             "synthetic": first.synthetic.to_numpy()})
    rows = []
    for p in R.participants(db):
        rows.append({"study": db.name, "participant": p.code, "participant_index": p.index,
                     "synthetic": p.synthetic, "consent_method": p.consent_method,
                     "consent_confirmed_at": p.consent_confirmed_at,
                     "enrolled_at": p.enrolled_at, **p.metadata})
    cols = ["study", "participant", "participant_index", "synthetic", "consent_method",
            "consent_confirmed_at", "enrolled_at"]
    return pd.DataFrame(rows, columns=cols + sorted({k for r in rows for k in r} - set(cols)))


def _typed(df, *, ints=(), floats=(), bools=(), counts=()):
    """Columns as their codebook types; ``counts`` are whole numbers that may be missing (a
    trial without measures): pandas' nullable Int64."""
    for c in ints:
        df[c] = df[c].astype("int64")
    for c in counts:
        df[c] = df[c].astype("Int64")
    for c in floats:
        df[c] = df[c].astype("float64")
    for c in bools:
        df[c] = df[c].astype(bool)
    return df
