"""Records gathered outside the harness, kept in the study database (``study import``).

A lab that ran its study elsewhere brings its tidy tables (the columns ``study export`` writes:
:data:`analysis.schema.TRIAL_COLUMNS`, :data:`analysis.schema.TLX_COLUMNS`, plus any extra ones)
and gets the same report, status and export as a study run here. The tables are validated
completely before anything is written (:mod:`analysis.schema`); then one transaction records the
import (sources and their SHA-256, who, when, each table's column order) and every row as a JSON
object, exactly as read, so ``study export`` of an imported study writes back the same tables.

A study holds either harness records (participants, sessions, trials) or one import, never both:
mixing the two would let a table silently combine data of different provenance. The store refuses
``study run`` into an imported study and an import into a study that has records.

This module records an import (:func:`record_import`), reads it back (:func:`import_info`,
:func:`imported_table`) and refuses harness records in an imported study
(:func:`refuse_imported`).
"""
from __future__ import annotations

import json
import math
from typing import Any, Mapping, Optional

import numpy as np

from study.storage.database import StudyDb, now_iso, to_json, write
from study.storage.errors import StorageError
from study.storage.version import code_version as _code_version

IMPORT_TABLES = ("trials", "tlx", "participants")


def _plain(v: Any) -> Any:
    """One cell as a JSON value: numpy scalars to Python, NaN/NA/None to null."""
    if v is None:
        return None
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if math.isnan(float(v)) else float(v)
    try:
        import pandas as pd

        if v is pd.NA or v is pd.NaT:
            return None
    except ImportError:  # pragma: no cover
        pass
    return v


def row_json(row: Mapping[str, Any]) -> str:
    """A table row as a JSON object (floats written exactly: ``repr`` round-trips)."""
    return json.dumps({str(k): _plain(v) for k, v in row.items()}, allow_nan=False)


def column_types(df) -> list[list[str]]:
    """``[[name, dtype], ...]`` of a table, so a column keeps its type when its values come back
    from JSON (an all-empty float column would otherwise come back as objects)."""
    return [[str(c), str(t)] for c, t in zip(df.columns, df.dtypes)]


def _restore_types(df, types: list[list[str]]):
    for name, dtype in types:
        if dtype in ("float64", "int64", "Int64", "bool"):
            try:
                df[name] = df[name].astype(dtype)
            except (TypeError, ValueError):  # e.g. a null in an int column: keep what JSON gave
                pass
    return df


def has_import(conn) -> bool:
    return conn.execute("SELECT 1 FROM imports LIMIT 1").fetchone() is not None


def import_info(conn) -> Optional[dict]:
    """The study's import (``id``, ``imported_at``, ``actor``, ``sources``, ``columns`` (table ->
    ``[[name, dtype], ...]``), ``rows`` per table), or None."""
    r = conn.execute("SELECT * FROM imports ORDER BY id LIMIT 1").fetchone()
    if r is None:
        return None
    rows = dict(conn.execute("SELECT table_name, COUNT(*) FROM imported_rows WHERE import_id = ? "
                             "GROUP BY table_name", (r["id"],)).fetchall())
    return {"id": r["id"], "imported_at": r["imported_at"], "actor": r["actor"],
            "code_version": r["code_version"], "sources": json.loads(r["sources_json"]),
            "columns": json.loads(r["columns_json"]),
            "rows": {t: int(rows.get(t, 0)) for t in IMPORT_TABLES}}


def imported_table(conn, table: str):
    """The imported rows of ``table`` as a DataFrame in the imported column order (None when
    the import has no such table)."""
    import pandas as pd

    info = import_info(conn)
    if info is None or table not in info["columns"]:
        return None
    rows = [json.loads(r[0]) for r in conn.execute(
        "SELECT row_json FROM imported_rows WHERE import_id = ? AND table_name = ? "
        "ORDER BY row_number", (info["id"], table))]
    types = info["columns"][table]
    return _restore_types(pd.DataFrame.from_records(rows, columns=[n for n, _ in types]), types)


def refuse_imported(db: StudyDb, what: str) -> None:
    """Raise :class:`StorageError` if the study holds an import: it cannot also ``what``."""
    info = import_info(db.conn)
    if info is not None:
        raise StorageError(f"study {db.name} holds records imported on "
                           f"{info['imported_at']} (study import); it cannot also {what}: "
                           "use another study=NAME for sessions run here")


def record_import(db: StudyDb, tables: Mapping[str, Any], sources: Mapping[str, Any], *,
                  actor: str) -> dict:
    """Record validated tables as this study's records, in one transaction. Refused when the
    study already has participants or an import: nothing is ever merged or replaced.

    Parameters
    ----------
    db : StudyDb
        The study.
    tables : Mapping[str, DataFrame]
        Table name (from :data:`IMPORT_TABLES`; ``trials`` required) -> the validated table.
    sources : Mapping[str, dict]
        Table name -> where it was read from (``path``, ``sha256``, ...), recorded as is.
    actor : str
        Who imports (the audit log's actor).

    Returns
    -------
    dict
        :func:`import_info` of the new import.
    """
    if "trials" not in tables:
        raise StorageError("an import needs a trials table")
    unknown = set(tables) - set(IMPORT_TABLES)
    if unknown:
        raise StorageError(f"unknown imported table(s) {', '.join(sorted(unknown))}; allowed: "
                           + ", ".join(IMPORT_TABLES))
    conn = db.conn
    with write(conn, actor, "study import: " + ", ".join(
            f"{k}={v.get('path', '?')}" for k, v in sources.items())):
        refuse_imported(db, "take a second import")
        n = conn.execute("SELECT COUNT(*) FROM participants").fetchone()[0]
        if n:
            raise StorageError(f"study {db.name} already has {n} participant(s) recorded "
                               "here; import into a new study=NAME (records are never "
                               "merged)")
        cur = conn.execute(
            "INSERT INTO imports (imported_at, actor, code_version, sources_json, "
            "columns_json) VALUES (?, ?, ?, ?, ?)",
            (now_iso(), actor, _code_version(), to_json(dict(sources)),
             to_json({k: column_types(df) for k, df in tables.items()})))
        import_id = cur.lastrowid
        for name, df in tables.items():
            conn.executemany(
                "INSERT INTO imported_rows (import_id, table_name, row_number, row_json) "
                "VALUES (?, ?, ?, ?)",
                ((import_id, name, i + 1, row_json(row))
                 for i, row in enumerate(df.to_dict(orient="records"))))
    return import_info(conn)  # type: ignore[return-value]
