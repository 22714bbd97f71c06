"""The study database as a SQLite file: connecting, the schema version and migrations, the one
write transaction every change goes through, and the JSON and time encodings stored in it.

Durability and concurrency: WAL journal, ``synchronous=FULL`` (a commit is on disk when it
returns), foreign keys on, and a busy timeout. Every write is one ``BEGIN IMMEDIATE`` transaction
(:func:`write`), so two processes writing the same study are serialised by SQLite and each sees a
consistent state. The schema itself and its migrations are in :mod:`.schema`.
"""
from __future__ import annotations

import json
import os
import sqlite3
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator, Sequence

from study.storage import schema as S
from study.storage.errors import StorageError
from study.storage.version import code_version as _code_version

DB_NAME = "study.sqlite"


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


@dataclass(frozen=True)
class StudyDb:
    """An open study database: its connection, the study folder holding it, the study's name
    (for messages) and the schema version it was opened at. What the storage modules' functions
    take as their first argument."""

    conn: sqlite3.Connection
    folder: Path
    name: str
    schema_version: int

    @property
    def path(self) -> Path:
        return self.folder / DB_NAME


# ------------------------------------------------------------------------------------------------
# Connecting and migrating
# ------------------------------------------------------------------------------------------------
def connect(path: Path, busy_timeout_s: float) -> sqlite3.Connection:
    """Open ``path`` in autocommit mode (transactions are explicit) with rows as
    :class:`sqlite3.Row`, WAL journal, ``synchronous=FULL``, foreign keys and the busy timeout.

    Parameters
    ----------
    path : Path
        The database file (created if missing).
    busy_timeout_s : float
        How long a write waits for another process's transaction.

    Returns
    -------
    sqlite3.Connection
    """
    _refuse_read_only(path)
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


def _refuse_read_only(path: Path) -> None:
    """A study on a read-only file system cannot even be read in WAL mode (SQLite needs to
    write its ``-shm`` file): say so, naming the folder, instead of "unable to open"."""
    folder = path.parent
    try:
        read_only = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except OSError:
        return
    if read_only:
        raise StorageError(f"{folder} is on a read-only file system: a study is opened for "
                           "writing (its WAL journal); copy the study folder whole to a "
                           "writable place and use storage.root=THERE")


def schema_version(conn: sqlite3.Connection) -> int:
    """The highest applied migration (0 for an empty database)."""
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
    current = schema_version(conn)
    _refuse_newer(path, current, latest)
    if current == latest:
        return current
    conn.execute("BEGIN IMMEDIATE")
    try:
        current = schema_version(conn)  # another process may have migrated meanwhile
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


def ensure_study_row(db: StudyDb) -> None:
    """Record the study's name in a new database; refuse a database of another study."""
    row = db.conn.execute("SELECT name FROM study WHERE id = 1").fetchone()
    if row is None:
        with write(db.conn, "harness", "create study"):
            db.conn.execute("INSERT OR IGNORE INTO study (id, name, created_at, "
                            "code_version) VALUES (1, ?, ?, ?)",
                            (db.name, now_iso(), _code_version()))
        row = db.conn.execute("SELECT name FROM study WHERE id = 1").fetchone()
    if row["name"] != db.name:
        raise StorageError(f"{db.path} belongs to study {row['name']!r}, not "
                           f"{db.name!r}; refusing to mix records")


def integrity_check(conn: sqlite3.Connection) -> str:
    return str(conn.execute("PRAGMA integrity_check").fetchone()[0])


def checkpoint(conn: sqlite3.Connection) -> None:
    """Move every committed transaction from the ``-wal`` file into the database file (WAL mode
    keeps them in the ``-wal`` file until a checkpoint, so a copy of the folder without that
    file would lose them). A busy reader makes it partial; the next one completes it."""
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()


# ------------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------------
@contextmanager
def write(conn: sqlite3.Connection, actor: str, reason: str) -> Iterator[sqlite3.Connection]:
    """One write transaction (BEGIN IMMEDIATE), with the audit context set for triggers.

    Parameters
    ----------
    conn : sqlite3.Connection
        A connection from :func:`connect`, not in a transaction.
    actor, reason : str
        Who makes the change and why, as the audit log records them (both required).

    Yields
    ------
    sqlite3.Connection
        ``conn``; the transaction commits when the block ends and rolls back if it raises.
    """
    if not actor or not reason:
        raise StorageError("every change needs who made it and why")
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


def to_json(obj: Any) -> str:
    """``obj`` as the JSON stored in a ``*_json`` column: keys sorted, numpy scalars and arrays
    and paths as plain values; a non-finite number is refused (:class:`StorageError`)."""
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
