"""Bring a study run outside this harness in: ``study import study=NAME trials=FILE [tlx=FILE]
[participants=FILE] [trial_files=FOLDER]``.

The files are tidy tables in exactly the columns ``study export`` writes (CSV or Parquet, by
suffix; extra columns are kept). Everything is validated before anything is written: an unknown
condition, a duplicate trial, an out-of-range rating, a WWL that does not match the ratings and
weights, a row of another study, a TLX form without its block, each give one line naming the file,
the row (row N is line N + 1 of a CSV file) and what is allowed, and nothing is imported.

The NASA-TLX rows are checked against the form the protocol declares (``protocol.tlx``:
resolution, weighted or raw, the six ratings or only each block's score): a rating off its grid,
comparisons in a raw TLX, ratings in a score-only form or a ``tlx_form`` cell naming another form
are refused. The columns a form does not record may be left out (a per-block WWL table needs
``study, participant, block, condition, wwl, entry, synthetic``). A TLX table without a
``tlx_form`` column is recorded with one naming the declared form, so the study says which form
its scores came from. Then the
rows are recorded in the study's database in one transaction (``study.storage.imports``), so
``study report``, ``study status`` and ``study export`` work on the study as on one run here, and
export then import round-trips a study unchanged.

Every column the codebook defines (:mod:`analysis.codebook`: its type, range, allowed values,
and the rules between columns such as ``ended_at`` not before ``started_at`` or a completion time
for every success and nothing else) is checked, and stored as its type (a number given as text is
stored as a number). Column names must be printable text that a spreadsheet would not run as a
formula; a cell is at most ``MAX_CELL_CHARS`` characters and a file at most ``MAX_TABLE_BYTES``.

``trial_file`` names ``trials/<participant>/sNN-bNN-tNN-aN.trial.zip`` of the row's participant,
or nothing. Trial files are optional: with ``trial_files=FOLDER`` (the folder the ``trial_file``
paths are relative to, e.g. the exporting study's folder) each referenced file is
``FOLDER/trial_file``, a regular file (not a symbolic link) that stays inside FOLDER once links
are resolved, checked against its ``file_sha256`` and copied into the study's folder (never over
an existing file), so the report's closed-loop segmentation reads them; without it the paths are
kept as given.

All or nothing, files included: the files are copied into a staging folder inside the study
folder, the rows are committed in one transaction, then the files are linked into place
(:mod:`study.storage.imports`). An import killed before its commit leaves nothing that counts:
the next run removes its staging folder and treats the study as empty, so the import is simply
run again; one killed after its commit has its files published by the next open of the study
(``study verify``, or the next ``study import``, which then refuses the second import).

A study holds either records from ``study run`` or one import: importing into a study that has
records, or importing twice, is refused.
"""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Optional

from omegaconf import MISSING

if TYPE_CHECKING:  # pandas is imported where a table is read (start-up stays light)
    import pandas as pd

from contracts.files import DB_NAME
from study.errors import UserError
from study.faults import kill_point
from study.protocol.schema import ProtocolConfig
from study.storage.config import StorageConfig
from study.verbs._records import require_study


@dataclass
class ImportConfig:
    #: The study the records are imported into (a new one: records are never merged).
    study: Optional[str] = None
    storage: StorageConfig = MISSING
    #: The trials table (required): one row per trial attempt.
    trials: Optional[str] = None
    #: The NASA-TLX table (optional): one row per form.
    tlx: Optional[str] = None
    #: The participants table (optional; without it participants come from the trials table).
    participants: Optional[str] = None
    #: Folder the trial_file paths are relative to; the files are verified and copied in.
    trial_files: Optional[str] = None
    #: Who imports (recorded with the import and in the audit log).
    by: str = "experimenter"
    #: The study's protocol: its participant ID pattern (pseudonyms only), the participant
    #: fields a participants table may carry beyond the harness's own columns, and the NASA-TLX
    #: form its TLX rows follow (protocol.tlx).
    protocol: ProtocolConfig = MISSING

    def __post_init__(self) -> None:
        require_study(self.study)
        from contracts.errors import require

        require(bool(self.trials), "trials", self.trials,
                 "required: trials=FILE (a .csv or .parquet table as study export writes)")
        require(bool(str(self.by).strip()), "by", self.by, "must name who imports")
        from study.protocol.participants import WHO_ALLOWED, is_who

        require(is_who(self.by), "by", self.by, WHO_ALLOWED)


def register(cs) -> None:
    cs.store(name="base_import", node=ImportConfig)


def read_table(path: str | os.PathLike, what: str) -> pd.DataFrame:
    """A CSV or Parquet table as written by ``study export``. Only an empty CSV cell is missing
    (a participant called "NA" stays "NA"); floats are parsed to round-trip exactly. A file
    larger than ``MAX_TABLE_BYTES``, a bad column name, a cell longer than ``MAX_CELL_CHARS`` or
    a Parquet column of other than numbers, flags or text is refused in one line."""
    import pandas as pd

    from analysis.codebook import MAX_TABLE_BYTES
    from analysis.schema import SchemaError, check_column_names

    p = Path(path)
    if not p.is_file():
        raise UserError(f"{what}={path}: no such file")
    size = p.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise UserError(f"{what}={path}: the file is {size} bytes; allowed: a table of at most "
                        f"{MAX_TABLE_BYTES} bytes ({MAX_TABLE_BYTES // (1024 * 1024)} MiB)")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        check_csv_shape(p, what)
    try:
        if suffix == ".csv":
            return pd.read_csv(p, keep_default_na=False, na_values=[""],
                               float_precision="round_trip")
        if suffix == ".parquet":
            df = pd.read_parquet(p, engine="pyarrow")
    except Exception as exc:  # noqa: BLE001 - any parse failure is the user's file
        raise UserError(f"{what}={path}: cannot be read as {suffix[1:]} "
                        f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                        ) from None
    if suffix != ".parquet":
        raise UserError(f"{what}={path}: unknown table format {suffix or '(no suffix)'!r}; "
                        "allowed: .csv, .parquet")
    try:
        check_column_names(df.columns, what)
    except SchemaError as exc:
        raise UserError(f"{what}={path} (header): {exc}; nothing was imported") from None
    check_parquet_cells(df, p, what)
    return df


def check_parquet_cells(df: pd.DataFrame, path: Path, what: str) -> None:
    """Every column holds numbers, flags or text (no dates, lists, maps or bytes: a table
    study export writes holds none), and no text cell is longer than ``MAX_CELL_CHARS``."""
    import numpy as np
    import pandas as pd

    from analysis.codebook import MAX_CELL_CHARS

    for c in df.columns:
        s = df[c]
        if pd.api.types.is_numeric_dtype(s) or pd.api.types.is_bool_dtype(s):
            continue
        plain = (pd.api.types.is_object_dtype(s) or pd.api.types.is_string_dtype(s)) and \
            not isinstance(s.dtype, pd.CategoricalDtype)
        for i, v in enumerate(s.to_numpy(dtype=object)):
            if v is None or v is pd.NA or v is pd.NaT or (isinstance(v, float) and v != v):
                continue
            if not plain or not isinstance(v, (str, bool, int, float, np.generic)) or \
                    isinstance(v, (np.datetime64, np.timedelta64)):
                raise UserError(f"{what}={path}: {what} row {i + 1}: column {c!r} holds a "
                                f"{type(v).__name__} ({str(s.dtype)}); allowed: numbers, "
                                "true/false or text (write a time as ISO 8601 text); nothing "
                                "was imported")
            if isinstance(v, str) and len(v) > MAX_CELL_CHARS:
                raise UserError(f"{what}={path}: {what} row {i + 1}: column {c!r}: the cell "
                                f"{v[:20]!r}... is {len(v)} characters long; allowed: at most "
                                f"{MAX_CELL_CHARS}; nothing was imported")


def check_csv_shape(path: Path, what: str) -> None:
    """Refuse, in one line naming the file and line, what pandas would read silently or
    misread: a file that is empty or not UTF-8 text, a bad column name (empty, a control
    character, a spreadsheet formula: :func:`analysis.schema.column_name_problem`), a header
    naming a column twice (pandas would rename it ``reason.1``), a line the CSV reader cannot
    parse, a row with more or fewer fields than the header and a cell longer than
    ``MAX_CELL_CHARS``."""
    import csv
    import io

    from analysis.codebook import MAX_CELL_CHARS, MAX_TABLE_BYTES
    from analysis.schema import column_name_problem

    # the reader's own limit is the largest file: a longer cell is named below, with its column
    csv.field_size_limit(MAX_TABLE_BYTES)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise UserError(f"{what}={path} line {line}: not UTF-8 text (byte "
                        f"0x{data[exc.start]:02x}); save the table as UTF-8 CSV") from None
    rows = csv.reader(io.StringIO(text, newline=""))
    n = 1
    try:
        header = next(rows, None)
        if not header or not any(h.strip() for h in header):
            raise UserError(f"{what}={path}: the file is empty (no header line)")
        seen: set[str] = set()
        for name in header:
            problem = column_name_problem(name)
            if problem:
                raise UserError(f"{what}={path} line 1 (header): {problem}; nothing was imported")
            if name in seen:
                raise UserError(f"{what}={path} line 1: column {name!r} appears twice in the "
                                "header")
            seen.add(name)
        for n, row in enumerate(rows, start=2):
            if row and len(row) != len(header):
                raise UserError(f"{what}={path} line {n} (row {n - 1}): {len(row)} fields, the "
                                f"header has {len(header)}")
            for name, cell in zip(header, row):
                if len(cell) > MAX_CELL_CHARS:
                    raise UserError(
                        f"{what}={path} line {n} (row {n - 1}): column {name!r}: the cell "
                        f"{cell[:20]!r}... is {len(cell)} characters long; allowed: at most "
                        f"{MAX_CELL_CHARS}; nothing was imported")
    except csv.Error as exc:
        raise UserError(f"{what}={path} line {rows.line_num} (row {max(rows.line_num - 1, 0)}): "
                        f"not a CSV line ({exc}); allowed: comma-separated fields, quoted with "
                        "\" where they hold commas, quotes or line breaks") from None


def _same_study(df: pd.DataFrame, table: str, study: str) -> None:
    from analysis.schema import SchemaError

    if "study" not in df.columns:
        return  # the validators name the missing column
    bad = [i for i, v in enumerate(df["study"].astype(str)) if v != study]
    if bad:
        raise SchemaError(table, [(i + 1, "study", f"study {str(df['study'].iloc[i])!r} is not "
                                  f"study={study} (import a study's rows under its own name)")
                                  for i in bad])


#: The participants table's own columns (as ``study export`` writes them).
PARTICIPANT_COLUMNS = ("study", "participant", "participant_index", "synthetic", "consent_method",
                       "consent_confirmed_at", "enrolled_at")


def check_pseudonyms(df: pd.DataFrame, table: str, pattern: str) -> None:
    """Every participant ID is a pseudonym matching the protocol's ``participant_id_pattern``."""
    import re

    from analysis.schema import SchemaError
    from study.protocol.participants import ID_CHARSET

    if "participant" not in df.columns:
        return  # the validators name the missing column
    bad = [(i + 1, "participant", f"participant {v!r} is not a pseudonymous ID: it must match "
            f"{pattern} (for example P01); never a name")
           for i, v in enumerate(df["participant"].astype(str))
           if not (ID_CHARSET.match(v) and re.fullmatch(pattern, v))]
    if bad:
        raise SchemaError(table, bad)


def check_participant_columns(participants: pd.DataFrame, protocol: ProtocolConfig) -> None:
    """Columns beyond the harness's own must be participant fields the protocol declares (their
    values are checked with the codebook's, :func:`analysis.schema.validate_participants`): no
    names, e-mail addresses or birth dates come in."""
    from analysis.schema import SchemaError

    fields = {f.name: f for f in protocol.participant_fields}
    for c in participants.columns:
        if c in PARTICIPANT_COLUMNS:
            continue
        if c not in fields:
            raise SchemaError("participants", [(0, c, (
                f"column {c!r} is not a participant field of protocol {protocol.name!r} "
                f"(fields: {', '.join(fields) or 'none'}); the harness stores nothing else "
                f"about a person"))])


def check_participants(participants: pd.DataFrame, trials: pd.DataFrame, study: str) -> None:
    """The participants table: the columns study, participant, synthetic; every participant of
    the trials table present (one row per participant is a rule of the codebook)."""
    from analysis.schema import SchemaError

    missing = [c for c in ("study", "participant", "synthetic") if c not in participants.columns]
    if missing:
        raise SchemaError("participants", [(0, missing[0], f"missing column(s) "
                                            f"{', '.join(missing)}")])
    _same_study(participants, "participants", study)
    codes = participants["participant"].astype(str)
    absent = sorted(set(trials["participant"].astype(str)) - set(codes))
    if absent:
        raise SchemaError("participants", [(0, "participant", f"participant(s) "
                                            f"{', '.join(absent)} have trials but no row")])


def check_trial_sources(trials: pd.DataFrame, source: Path, dest: Path, where: str
                        ) -> list[tuple[Path, str, Optional[str]]]:
    """``(source file, trial_file, file_sha256 or None)`` of every referenced trial file, each
    ``source/trial_file``: a regular file, not a symbolic link, inside ``source`` once links are
    resolved, with its ``file_sha256`` when the table has one. Raises (one line) before anything
    is written. ``trial_file`` itself was checked by the codebook's rule (the harness's name in
    the row's participant's folder)."""
    import pandas as pd

    from study.trialfile import file_sha256

    if not source.is_dir():
        raise UserError(f"trial_files={source}: no such folder")
    root = source.resolve()
    if _is_within(root, Path(dest).resolve()):
        raise UserError(f"trial_files={source} is inside the study folder {dest} the import "
                        "writes into; allowed: the folder of another study or export")
    sums = trials["file_sha256"] if "file_sha256" in trials.columns else None
    out = []
    for i, value in enumerate(trials["trial_file"]):
        if pd.isna(value) or str(value) == "":
            continue
        rel = str(value)
        src = source / rel
        head = f"{where}: trials row {i + 1}: trial_file {rel!r}:"
        if src.is_symlink():
            raise UserError(f"{head} {src} is a symbolic link; allowed: a regular file inside "
                            f"trial_files={source}; nothing was imported")
        if not src.is_file():
            raise UserError(f"{head} trial file {src} does not exist; nothing was imported")
        if not _is_within(src.resolve(), root):
            raise UserError(f"{head} {src} resolves to {src.resolve()}, outside trial_files="
                            f"{source}; allowed: a file inside it; nothing was imported")
        want = None if sums is None or pd.isna(sums.iloc[i]) or str(sums.iloc[i]) == "" \
            else str(sums.iloc[i]).strip()
        if want and file_sha256(src) != want:
            raise UserError(f"{head} trial file {src} does not match its file_sha256 "
                            f"{want[:12]}... (corrupt or a different file); nothing was imported")
        out.append((src, rel, want))
    return out


def _is_within(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
        return True
    except ValueError:
        return False


def files_to_stage(files: list[tuple[Path, str, Optional[str]]], dest: Path, where: str
                   ) -> tuple[list[tuple[Path, str, Optional[str]]], int]:
    """The files still to copy, and how many are already in place. Called for a study that holds
    no records, under its import lock: a regular file already at a row's path with the very same
    bytes is what an earlier version's import stopped before its commit left, and is used as it
    is; anything else there is refused (a study's files are never overwritten)."""
    from study.trialfile import file_sha256

    todo, reused = [], 0
    for i, (src, rel, want) in enumerate(files):
        dst = dest / rel
        if not os.path.lexists(dst):
            todo.append((src, rel, want))
        elif dst.is_file() and not dst.is_symlink() and file_sha256(dst) == file_sha256(src):
            reused += 1
        else:
            raise UserError(f"{where}: trial_file {rel!r}: {dst} already exists with other "
                            "content; a study's files are never overwritten; nothing was "
                            "imported")
    return todo, reused


def run(cfg: ImportConfig) -> dict:
    from analysis.schema import (TLX_FORM_COLUMN, SchemaError, stored_types,
                                 validate_participants, validate_study)
    from study.trialfile import file_sha256

    study = require_study(cfg.study)
    paths = {"trials": cfg.trials, "tlx": cfg.tlx, "participants": cfg.participants}
    tables = {k: read_table(v, k) for k, v in paths.items() if v}
    fields = list(cfg.protocol.participant_fields)
    try:
        for name, df in tables.items():
            if name != "participants":
                _same_study(df, name, study)
        # a name instead of a pseudonym is refused first (before any message repeats it)
        pattern = cfg.protocol.participant_id_pattern
        for name, df in tables.items():
            check_pseudonyms(df, name, pattern)
        tlx_form = cfg.protocol.tlx.spec()
        validate_study(tables["trials"], tables.get("tlx"), tlx_form=tlx_form, study_files=True)
        if "tlx" in tables and TLX_FORM_COLUMN not in tables["tlx"].columns:
            tables["tlx"] = tables["tlx"].assign(**{TLX_FORM_COLUMN: tlx_form.id})
        if "participants" in tables:
            check_participants(tables["participants"], tables["trials"], study)
            check_participant_columns(tables["participants"], cfg.protocol)
            validate_participants(tables["participants"], fields=fields)
    except SchemaError as exc:
        where = f"{paths[exc.table]} line 1 (header)" if exc.row == 0 else paths[exc.table]
        raise UserError(f"{where}: {exc}; nothing was imported") from None
    if not len(tables["trials"]):
        raise UserError(f"trials={cfg.trials}: the table has no rows; nothing was imported")
    # stored as the codebook's types: a number given as text is stored (and exported) as one
    tables = {k: stored_types(df, k, fields=fields) for k, df in tables.items()}

    dest = Path(cfg.storage.root) / study
    files = check_trial_sources(tables["trials"], Path(cfg.trial_files), dest, str(cfg.trials)) \
        if cfg.trial_files else []
    sources = {k: {"path": str(Path(v).resolve()), "sha256": file_sha256(v),
                   "rows": int(len(tables[k]))} for k, v in paths.items() if v}
    if cfg.trial_files:
        sources["trial_files"] = {"path": str(Path(cfg.trial_files).resolve()),
                                  "files": len(files)}
    made = not dest.exists()
    if made:  # a study's records are about people: readable by their owner only
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.mkdir(mode=0o700, exist_ok=True)
        os.chmod(dest, 0o700)
    try:
        info, db_path, reused = _import_locked(cfg, study, dest, tables, sources, files)
    except BaseException:
        if made:  # refused before anything was written: the folder goes again
            with contextlib.suppress(OSError):
                dest.rmdir()
        raise
    if reused:
        print(f"{reused} trial file(s) already in place from an import stopped before its "
              f"commit (same content): used as they are", flush=True)
    rows = info["rows"]
    print(f"imported into study {study}: {rows['trials']} trial row(s), {rows['tlx']} NASA-TLX "
          f"form(s), {rows['participants']} participant row(s), {len(files)} trial file(s) "
          f"({db_path})")
    return info


def _import_locked(cfg: ImportConfig, study: str, dest: Path, tables: dict, sources: dict,
                   files: list) -> tuple[dict, Path, int]:
    """Under the study folder's import lock: settle what an earlier import left, refuse a study
    with records, stage the files, commit the rows, publish the files."""
    from study.storage import StudyStore
    from study.storage.imports import (discard_staging, import_lock, publish_staged,
                                       remove_leftover_temporaries, settle_staging,
                                       stage_trial_files)

    with import_lock(dest, study):
        if (dest / DB_NAME).exists():
            with StudyStore.from_config(cfg.storage, study, create=True) as store:
                settle_staging(store.db, locked=True)  # a killed import's files: theirs
                if store.imported or store.participants():
                    raise UserError(f"study {study} already holds records ({store.db_path}); "
                                    "import into a new study=NAME (records are never merged or "
                                    "replaced)")
        else:
            discard_staging(dest)
        # no records: what a killed import left is not part of the study
        remove_leftover_temporaries(dest)
        committed = False
        try:
            todo, reused = files_to_stage(files, dest, str(cfg.trials))
            stage_trial_files(dest, todo)
            kill_point("import_files_copied")
            with StudyStore.from_config(cfg.storage, study, create=True) as store:
                info = store.record_import(tables, sources, actor=str(cfg.by))
                committed = True
                kill_point("import_committed")
                publish_staged(store.db)
                db_path = store.db_path
        except BaseException:
            if not committed:  # nothing counts: the staged copies go
                with contextlib.suppress(OSError):
                    discard_staging(dest)
            raise
    return info, db_path, reused
