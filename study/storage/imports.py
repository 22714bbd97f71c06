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

Trial files come in all or nothing, with the rows. ``study import`` holds the study folder's
import lock (:func:`import_lock`), copies the files into a staging folder inside the study
folder (:data:`STAGING_DIR`, :func:`stage_trial_files`), commits the rows in one transaction,
and then publishes the files: each is hard-linked from staging into place and the folders are
synced (:func:`publish_staged`). The commit is the point of truth: a staging folder beside a
committed import holds files its rows name, and the next open of the study, or the next
``study import`` or ``study verify``, finishes publishing them; a staging folder without a
committed import is what a killed import left, and is removed (:func:`settle_staging`). A staging
folder is only ever the study's own ``.import-staging``, never a folder a user named.

This module records an import (:func:`record_import`), reads it back (:func:`import_info`,
:func:`imported_table`, :func:`imported_trial_files`), stages and publishes its trial files,
and refuses harness records in an imported study (:func:`refuse_imported`).
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Optional

import numpy as np

from study.storage.database import StudyDb, now_iso, to_json, write
from study.storage.errors import StorageError
from study.storage.version import code_version as _code_version

IMPORT_TABLES = ("trials", "tlx", "participants")
#: The folder inside a study folder where ``study import`` stages the trial files it copies
#: until its rows are committed (a name no study, participant or verb output can have).
STAGING_DIR = ".import-staging"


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


# -- trial files: staged, published after the commit --------------------------------------------
def imported_trial_files(conn) -> list[tuple[int, str, Optional[str]]]:
    """``(row number, trial_file, file_sha256 or None)`` of every imported trials row whose file
    the import brought into the study folder (``study import trial_files=``); empty for a study
    without an import, or an import that kept the rows' paths without their files."""
    info = import_info(conn)
    if info is None or "trial_files" not in info["sources"]:
        return []
    rows = conn.execute(
        "SELECT row_number, json_extract(row_json, '$.trial_file'), "
        "json_extract(row_json, '$.file_sha256') FROM imported_rows "
        "WHERE import_id = ? AND table_name = 'trials' ORDER BY row_number", (info["id"],))
    return [(int(n), str(f), str(h) if h else None) for n, f, h in rows
            if isinstance(f, str) and f]


def _try_lock(folder: Path) -> Optional[int]:
    """An exclusive ``flock`` on the study folder (the import lock), or None while another
    process holds it. The operating system releases it when the process ends or dies."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return None
        raise
    return fd


@contextlib.contextmanager
def import_lock(folder: Path, study: str) -> Iterator[None]:
    """Hold the study folder's import lock (the folder must exist): one ``study import`` at a
    time, and no open of the study settles a staging folder while an import owns it."""
    fd = _try_lock(folder)
    if fd is None:
        raise StorageError(f"another study import into study {study} is running ({folder}); "
                           "wait for it to end")
    try:
        yield
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _mkdirs(folder: Path, rel_dir: Path) -> list[Path]:
    """Create ``folder/rel_dir`` (0700) part by part; returns the parents of the folders made
    (to be synced)."""
    made, here = [], folder
    for part in rel_dir.parts:
        here = here / part
        if not here.is_dir():
            here.mkdir(mode=0o700)
            made.append(here.parent)
    return made


def discard_staging(folder: Path) -> bool:
    """Remove the study folder's staging folder (what an import killed before its commit left);
    True when there was one."""
    staging = Path(folder) / STAGING_DIR
    if not os.path.lexists(staging):
        return False
    if staging.is_symlink() or not staging.is_dir():
        staging.unlink()
    else:
        shutil.rmtree(staging)
    _fsync_dir(Path(folder))
    return True


def remove_leftover_temporaries(folder: Path) -> int:
    """Remove the temporary files (``.NAME.PID.tmp``) under the trials folder of a study that
    holds no records: what an interrupted copy left. Returns how many."""
    from contracts.files import TRIALS_DIR

    root = Path(folder) / TRIALS_DIR
    if not root.is_dir():
        return 0
    stale = [p for p in root.rglob(".*.tmp") if p.is_file() and not p.is_symlink()]
    for p in stale:
        p.unlink()
    for d in {p.parent for p in stale}:
        _fsync_dir(d)
    return len(stale)


def stage_trial_files(folder: Path, files: Iterable[tuple[Path, str, Optional[str]]]) -> int:
    """Copy each ``(source, trial_file, sha256)`` to ``STAGING_DIR/trial_file`` inside the study
    folder, file and folders synced, 0600. The source is opened without following a symbolic
    link and must be a regular file; the bytes copied must have ``sha256`` when one is given (the
    file did not change since it was checked). Returns how many files were staged."""
    staging = Path(folder) / STAGING_DIR
    dirs: set[Path] = set()
    n = 0
    for src, rel, want in files:
        dst = staging / rel
        dirs.update(_mkdirs(Path(folder), dst.parent.relative_to(folder)))
        dirs.add(dst.parent)
        src_fd = os.open(src, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        try:
            import stat

            if not stat.S_ISREG(os.fstat(src_fd).st_mode):
                raise StorageError(f"trial file {src} is not a regular file")
            h = hashlib.sha256()
            out_fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            try:
                while chunk := os.read(src_fd, 1 << 20):
                    h.update(chunk)
                    view = memoryview(chunk)
                    while view:
                        view = view[os.write(out_fd, view):]
                os.fsync(out_fd)
            finally:
                os.close(out_fd)
        finally:
            os.close(src_fd)
        if want and h.hexdigest() != want:
            raise StorageError(f"trial file {src} changed while it was copied (its SHA-256 is no "
                               f"longer {want[:12]}...)")
        n += 1
    for d in sorted(dirs, key=lambda p: len(p.parts), reverse=True):
        _fsync_dir(d)
    return n


def publish_staged(db: StudyDb) -> int:
    """Finish a committed import: hard-link every staged file its rows name into place (a file
    already in place is left as it is), sync the folders, then remove the staging folder.
    Idempotent; returns how many files were linked."""
    folder = Path(db.folder)
    staging = folder / STAGING_DIR
    if not os.path.lexists(staging):
        return 0
    dirs: set[Path] = set()
    n = 0
    for _, rel, _ in imported_trial_files(db.conn):
        staged, final = staging / rel, folder / rel
        if os.path.lexists(final) or not staged.is_file() or staged.is_symlink():
            continue
        dirs.update(_mkdirs(folder, final.parent.relative_to(folder)))
        os.link(staged, final)
        dirs.add(final.parent)
        n += 1
    for d in sorted(dirs, key=lambda p: len(p.parts), reverse=True):
        _fsync_dir(d)
    discard_staging(folder)
    return n


def settle_staging(db: StudyDb, *, locked: bool = False) -> Optional[str]:
    """What an import that did not finish left in the study folder, settled: with a committed
    import its staged files are published (:func:`publish_staged`); without one the staging
    folder is removed. Called on every open of the study; ``locked``: the caller holds the
    import lock (``study import``), otherwise nothing is done while another process holds it.
    Returns ``"published"``, ``"discarded"`` or None (nothing to do)."""
    folder = Path(db.folder)
    if not os.path.lexists(folder / STAGING_DIR):
        return None
    fd = None if locked else _try_lock(folder)
    if fd is None and not locked:
        return None  # an import is running: the staging folder is its own
    try:
        if has_import(db.conn):
            publish_staged(db)
            return "published"
        discard_staging(folder)
        return "discarded"
    finally:
        if fd is not None:
            os.close(fd)
