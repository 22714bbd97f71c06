"""The study database as a SQLite file: connecting, the schema version and migrations, the one
write transaction every change goes through, and the JSON and time encodings stored in it.

Durability and concurrency: WAL journal, ``synchronous=FULL`` (a commit is on disk when it
returns), foreign keys on, and a busy timeout. Every write is one ``BEGIN IMMEDIATE`` transaction
(:func:`write`), so two processes writing the same study are serialised by SQLite and each sees a
consistent state. The schema itself and its migrations are in :mod:`.schema`.

An existing file is given a schema only when it has no content at all (:func:`check_existing`):
one that is not SQLite, a SQLite database of another application, or a study database whose
tables are missing is refused as it is, byte for byte, before anything connects to it in WAL mode
(which would rewrite its header). What decides is the file's 100-byte header (the SQLite magic,
``application_id``, schema cookie), or, while a ``-wal`` file holds frames the header may not yet
reflect, a read-only query.

Those bytes are read only while this process holds no connection to the file. Closing a file
descriptor drops every POSIX lock the process holds on that file, SQLite's included ("How To
Corrupt An SQLite Database File", section 2.2): another process could then take the database
as unused, checkpoint and remove its ``-wal`` while this one still reads through its wal-index,
and the database reads as malformed. :func:`connect` registers each connection it opens until it
is closed, and every connection the harness opens is closed explicitly (a ``sqlite3``
connection used as a context manager is only committed, and left to the garbage collector).
"""
from __future__ import annotations

import json
import os
import sqlite3
import threading
import uuid
from contextlib import contextmanager
from functools import lru_cache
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
#: This process's connections to each study database (its real path), until they are closed.
_OPEN: dict[str, list[sqlite3.Connection]] = {}
_OPEN_LOCK = threading.Lock()


def _is_open(conn: sqlite3.Connection) -> bool:
    try:
        conn.total_changes
    except sqlite3.ProgrammingError:   # closed
        return False
    return True


def has_open_connection(path: Path) -> bool:
    """Whether this process has a connection (from :func:`connect`) to ``path`` still open."""
    key = os.path.realpath(path)
    with _OPEN_LOCK:
        live = [c for c in _OPEN.get(key, []) if _is_open(c)]
        if live:
            _OPEN[key] = live
        else:
            _OPEN.pop(key, None)
        return bool(live)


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
    with _OPEN_LOCK:
        _OPEN.setdefault(os.path.realpath(path), []).append(conn)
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


#: The first 16 bytes of every SQLite database file.
SQLITE_MAGIC = b"SQLite format 3\x00"
#: What :func:`inspect_file` finds: a study database, or a file with no content at all.
STUDY, BLANK = "study", "blank"


def inspect_file(path: Path) -> str:
    """What the existing database file ``path`` is, found without changing it or creating a
    ``-wal`` or ``-shm`` file beside it.

    Returns
    -------
    str
        :data:`STUDY` (SQLite with the study's ``application_id``; its tables are checked once
        connected, :func:`migrate`) or :data:`BLANK` (no content: zero bytes, or SQLite's header
        with no schema, ``application_id`` 0 and ``user_version`` 0, what connecting to an empty
        file in WAL mode writes).

    Raises
    ------
    StorageError
        The file is not SQLite, or is SQLite of another application.
    """
    if has_open_connection(path):
        return STUDY   # checked when this process first opened it; reading it would unlock it
    try:
        with open(path, "rb") as fh:
            header = fh.read(100)
        wal = path.with_name(path.name + "-wal")
        wal_frames = wal.is_file() and wal.stat().st_size > 0
    except OSError as exc:
        raise StorageError(f"{path}: cannot read the study database ({exc.strerror or exc})"
                           ) from None
    if not header and not wal_frames:
        return BLANK
    if header and (len(header) < 100 or not header.startswith(SQLITE_MAGIC)):
        raise StorageError(f"{path} is not a SQLite database (its first bytes are not SQLite's "
                           "header): the study database is damaged or was replaced; refusing "
                           "to touch it (nothing was changed)")
    if wal_frames:  # committed transactions the header may not reflect yet: ask SQLite
        app_id, user_version, cookie = _read_only_header(path)
    else:
        app_id, user_version, cookie = (int.from_bytes(header[i:i + 4], "big")
                                        for i in (68, 60, 40))
    if app_id == S.APPLICATION_ID:
        return STUDY
    if app_id == 0 and user_version == 0 and cookie == 0:
        return BLANK
    raise StorageError(f"{path} is not a study database (SQLite application_id {app_id}, "
                       f"expected {S.APPLICATION_ID}); refusing to touch it (nothing was "
                       "changed)")


def holds_records(path: Path) -> bool:
    """Whether the study database file ``path`` exists and is not blank. A blank file is a study
    another process is creating (a ``--multirun``'s first jobs, before the first gives it its
    schema) or one whose first session was killed before its schema: nothing is stored yet.
    Raises :class:`StorageError` for a file that is not a study database (:func:`inspect_file`).
    """
    return path.is_file() and inspect_file(path) != BLANK


def _read_only_header(path: Path) -> tuple[int, int, int]:
    """``application_id``, ``user_version`` and the schema cookie as SQLite reads them (with
    the ``-wal`` file's frames), on a read-only connection."""
    try:
        conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
        try:
            return tuple(int(conn.execute(f"PRAGMA {name}").fetchone()[0])
                         for name in ("application_id", "user_version", "schema_version"))
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise StorageError(f"{path} is not a readable SQLite database ({exc}): the study "
                           "database is damaged; refusing to touch it (nothing was changed)"
                           ) from None


def check_existing(path: Path, *, create: bool) -> None:
    """Refuse an existing database file that must not be given a schema, before connecting.

    A study database passes (its tables are checked by :func:`migrate`). A file with no content
    (:data:`BLANK`) is what a first ``study run`` killed between creating the file and
    committing its schema leaves: with ``create`` it is treated as new, so that run can be
    repeated, unless trial files lie beside it (their records would be in it: refused); without
    ``create`` (the verbs that only read or change records) it is refused, as it holds no
    records. Anything else is refused (:func:`inspect_file`). Nothing is changed.
    """
    from contracts.files import TRIALS_DIR

    _refuse_read_only(path)
    if inspect_file(path) != BLANK:
        return
    if not create:
        raise StorageError(f"{path} holds no study records (the file is empty: a first session "
                           "stopped before it stored anything?); nothing was changed")
    trials = path.parent / TRIALS_DIR
    if trials.is_dir() and any(p.is_file() for p in trials.rglob("*")):
        raise StorageError(f"{path} is empty but {trials} holds trial files: their records are "
                           "not in this database; refusing to start the study over on them "
                           "(nothing was changed)")


@lru_cache(maxsize=None)
def _expected_tables(version: int) -> frozenset[str]:
    """The tables of a study database at schema ``version`` (the harness's migrations up to it,
    replayed in memory)."""
    conn = sqlite3.connect(":memory:", isolation_level=None)
    try:
        for m in S.MIGRATIONS:
            if m.version <= version:
                m.apply(conn)
        return frozenset(r[0] for r in conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'"))
    finally:
        conn.close()


def _check_is_study_db(conn: sqlite3.Connection, path: Path,
                       migrations: Sequence[S.Migration]) -> None:
    """A database without any schema object is new; one with objects must be a study database
    with the tables of its schema version (plus the ``schema_version`` table itself)."""
    n_objects = conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0]
    if not n_objects:
        return
    app_id = conn.execute("PRAGMA application_id").fetchone()[0]
    if app_id != S.APPLICATION_ID:
        raise StorageError(f"{path} is not a study database (SQLite application_id {app_id}); "
                           "refusing to touch it")
    version = schema_version(conn)
    if not version:
        expected = {"schema_version", "study"}
    elif version > migrations[-1].version:  # newer than this harness: refused as such
        expected = set()
    else:
        expected = _expected_tables(min(version, S.LATEST_VERSION)) | {"schema_version"}
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    missing = sorted(expected - tables)
    if missing:
        raise StorageError(f"{path} is a damaged study database: its table(s) "
                           f"{', '.join(missing)} are missing; refusing to touch it (nothing was "
                           "changed; restore the file from a backup)")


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
    _check_is_study_db(conn, path, migrations)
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
