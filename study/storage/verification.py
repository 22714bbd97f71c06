"""Checking a study's records: the database's integrity, the audit log against the rows it
logged, and every trial file against its row (present, the recorded SHA-256, the manifest's
array checksum), with files that no row names.

Each problem is a :class:`Problem` (what was checked, the object, what is wrong); nothing here
changes the study. ``study verify`` prints them and repairs what it can
(:func:`study.storage.recovery.recover_orphans`).
"""
from __future__ import annotations

import json
import math
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from contracts.files import TRIALS_DIR
from study.storage.database import StudyDb
from study.storage.schema import AUDITED


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a study's records."""

    check: str      # database | audit | trial_file | orphan_file
    subject: str    # the table row or file concerned
    message: str


def database_problems(db: StudyDb) -> list[Problem]:
    """SQLite's integrity and foreign-key checks."""
    out = []
    for (msg,) in db.conn.execute("PRAGMA integrity_check"):
        if msg != "ok":
            out.append(Problem("database", str(db.path), str(msg)))
    for row in db.conn.execute("PRAGMA foreign_key_check"):
        out.append(Problem("database", f"{row[0]} row {row[1]}",
                           f"refers to a missing row of {row[2]}"))
    return out


def audit_problems(db: StudyDb) -> list[Problem]:
    """Every row of an audited table has its insert in the audit log, and its columns hold what
    the log's insert and later updates say they hold: a change made around the audit (its
    triggers dropped) shows here."""
    out = []
    log: dict[tuple[str, int], list[sqlite3.Row]] = {}
    for r in db.conn.execute("SELECT * FROM audit_log ORDER BY id"):
        log.setdefault((r["table_name"], r["row_id"]), []).append(r)
    tables = {r[0] for r in db.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    for table in AUDITED:
        if table not in tables:
            continue
        for row in db.conn.execute(f"SELECT * FROM {table}"):
            entries = log.get((table, row["id"]), [])
            if not entries or entries[0]["action"] != "insert":
                out.append(Problem("audit", f"{table} row {row['id']}",
                                   "no insert in the audit log"))
                continue
            expected = json.loads(entries[0]["new_value"])
            for e in entries[1:]:
                if e["action"] == "update":
                    expected[e["field"]] = e["new_value"]
            for col, want in expected.items():
                if col in row.keys() and not _same(row[col], want):
                    out.append(Problem("audit", f"{table} row {row['id']}",
                                       f"{col} is {row[col]!r}; the audit log says {want!r}"))
    return out


def _same(a, b) -> bool:
    """Equal, reals to the 15 significant digits SQLite's JSON keeps of them."""
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=1e-13, abs_tol=0.0)
    return a == b


def trial_file_problems(db: StudyDb, folder: Path) -> tuple[list[Problem], int]:
    """Every trial row's file, and every file an import brought in (against its imported row):
    present, its recorded SHA-256, its manifest's array checksum. Returns the problems and how
    many files were checked."""
    from study.storage.imports import imported_trial_files

    out = []
    n = 0
    for r in db.conn.execute("SELECT id, trial_file, file_sha256 FROM trials "
                             "WHERE trial_file IS NOT NULL ORDER BY id"):
        n += 1
        subject = f"trials row {r['id']}: {r['trial_file']}"
        problem = check_trial_file(folder / r["trial_file"], r["file_sha256"])
        if problem:
            out.append(Problem("trial_file", subject, problem))
    for row, rel, sha in imported_trial_files(db.conn):
        n += 1
        problem = check_trial_file(folder / rel, sha)
        if problem:
            out.append(Problem("trial_file", f"imported trials row {row}: {rel}", problem))
    return out, n


def check_trial_file(path: Path, sha256: Optional[str], *, arrays: bool = True
                     ) -> Optional[str]:
    """What is wrong with a recorded trial file, or None: missing, not the bytes recorded
    (``sha256``), or (with ``arrays``) arrays that do not match its manifest's checksum. With
    the recorded SHA-256 matching, the bytes are those verified when the file was written, so a
    reader may skip the arrays' check (``arrays=False``)."""
    from study.trialfile import file_sha256, read_trial

    if not path.is_file():
        return "missing"
    if sha256 is not None and file_sha256(path) != sha256:
        return "its SHA-256 differs from the one recorded when it was committed (changed)"
    if not arrays and sha256 is not None:
        return None
    try:
        read_trial(path, verify=True)
    except Exception as exc:  # noqa: BLE001 - any failure to read is the file's
        return ("unreadable or corrupt "
                f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})")
    return None


def orphan_files(db: StudyDb, folder: Path) -> list[Path]:
    """Trial files under the study's trials folder that no trial row names, recorded here or
    imported (``study import trial_files=``)."""
    from study.storage.imports import imported_trial_files

    named = {r[0] for r in db.conn.execute("SELECT trial_file FROM trials "
                                           "WHERE trial_file IS NOT NULL")}
    named |= {rel for _, rel, _ in imported_trial_files(db.conn)}
    root = folder / TRIALS_DIR
    if not root.is_dir():
        return []
    return sorted(p for p in root.rglob("*.trial.zip")
                  if p.relative_to(folder).as_posix() not in named)
