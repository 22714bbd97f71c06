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

Trial files are optional: with ``trial_files=FOLDER`` (the folder the ``trial_file`` paths are
relative to, e.g. the exporting study's folder) each referenced file is checked against its
``file_sha256`` and copied into the study's folder (never over an existing file), so the report's
closed-loop segmentation reads them; without it the paths are kept as given.

A study holds either records from ``study run`` or one import: importing into a study that has
records, or importing twice, is refused.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Optional

from omegaconf import MISSING

if TYPE_CHECKING:  # pandas is imported where a table is read (start-up stays light)
    import pandas as pd

from contracts.files import DB_NAME
from study.errors import UserError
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
    (a participant called "NA" stays "NA"); floats are parsed to round-trip exactly."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise UserError(f"{what}={path}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        check_csv_shape(p, what)
    try:
        if suffix == ".csv":
            return pd.read_csv(p, keep_default_na=False, na_values=[""],
                               float_precision="round_trip")
        if suffix == ".parquet":
            return pd.read_parquet(p, engine="pyarrow")
    except Exception as exc:  # noqa: BLE001 - any parse failure is the user's file
        raise UserError(f"{what}={path}: cannot be read as {suffix[1:]} "
                        f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                        ) from None
    raise UserError(f"{what}={path}: unknown table format {suffix or '(no suffix)'!r}; allowed: "
                    ".csv, .parquet")


def check_csv_shape(path: Path, what: str) -> None:
    """Refuse, in one line naming the file and line, what pandas would read silently or
    misread: a file that is empty or not UTF-8 text, a header naming a column twice (pandas would
    rename it ``reason.1``), and a row with more or fewer fields than the header."""
    import csv
    import io

    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise UserError(f"{what}={path} line {line}: not UTF-8 text (byte "
                        f"0x{data[exc.start]:02x}); save the table as UTF-8 CSV") from None
    rows = csv.reader(io.StringIO(text, newline=""))
    header = next(rows, None)
    if not header or not any(h.strip() for h in header):
        raise UserError(f"{what}={path}: the file is empty (no header line)")
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise UserError(f"{what}={path} line 1: column {name!r} appears twice in the header")
        seen.add(name)
    for n, row in enumerate(rows, start=2):
        if row and len(row) != len(header):
            raise UserError(f"{what}={path} line {n} (row {n - 1}): {len(row)} fields, the "
                            f"header has {len(header)}")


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
    """Columns beyond the harness's own must be participant fields the protocol declares, with
    one of their allowed values: no names, e-mail addresses or birth dates come in."""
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
        allowed = set(fields[c].allowed)
        for i, v in enumerate(participants[c]):
            if not (pd.isna(v) or str(v) in allowed):
                raise SchemaError("participants", [(i + 1, c, (
                    f"{c} {str(v)!r} is not one of {', '.join(fields[c].allowed)}"))])


def check_participants(participants: pd.DataFrame, trials: pd.DataFrame, study: str) -> None:
    """The participants table: the columns study, participant, synthetic; one row per
    participant; every participant of the trials table present."""
    from analysis.schema import SchemaError

    missing = [c for c in ("study", "participant", "synthetic") if c not in participants.columns]
    if missing:
        raise SchemaError("participants", [(0, missing[0], f"missing column(s) "
                                            f"{', '.join(missing)}")])
    _same_study(participants, "participants", study)
    codes = participants["participant"].astype(str)
    dup = codes.duplicated()
    if dup.any():
        i = int(dup.to_numpy().nonzero()[0][0])
        raise SchemaError("participants", [(i + 1, "participant", f"participant {codes.iloc[i]!r} "
                                            "appears twice")])
    absent = sorted(set(trials["participant"].astype(str)) - set(codes))
    if absent:
        raise SchemaError("participants", [(0, "participant", f"participant(s) "
                                            f"{', '.join(absent)} have trials but no row")])


def _relative_trial_file(value: str, row: int) -> PurePosixPath:
    rel = PurePosixPath(value)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise UserError(f"trials row {row}: trial_file {value!r} must be a relative path inside "
                        "the study folder (no '..')")
    return rel


def plan_trial_files(trials: pd.DataFrame, source: Path, dest: Path
                     ) -> tuple[list[tuple[Path, Path]], int]:
    """(source, destination) of every referenced trial file still to copy, each verified against
    its ``file_sha256`` when the table has one, and how many are already in place. Raises before
    anything is copied.

    Called only for a study that holds no records: a destination that already holds the very
    same bytes was copied by an import that was stopped before its commit, and is used as it is;
    one with other content is refused (a study's files are never overwritten)."""
    import pandas as pd

    from study.trialfile import file_sha256

    if not source.is_dir():
        raise UserError(f"trial_files={source}: no such folder")
    pairs = []
    reused = 0
    sums = trials["file_sha256"] if "file_sha256" in trials.columns else None
    for i, value in enumerate(trials["trial_file"]):
        if pd.isna(value) or str(value) == "":
            continue
        rel = _relative_trial_file(str(value), i + 1)
        src, dst = source / rel, dest / rel
        if not src.is_file():
            raise UserError(f"trials row {i + 1}: trial file {src} does not exist")
        want = None if sums is None or pd.isna(sums.iloc[i]) else str(sums.iloc[i])
        if want and file_sha256(src) != want:
            raise UserError(f"trials row {i + 1}: trial file {src} does not match its "
                            f"file_sha256 {want[:12]}... (corrupt or a different file)")
        if dst.exists():
            if file_sha256(dst) == file_sha256(src):
                reused += 1
                continue
            raise UserError(f"trials row {i + 1}: {dst} already exists with other content; a "
                            "study's files are never overwritten")
        pairs.append((src, dst))
    return pairs, reused


def _copy_synced(src: Path, dst: Path) -> None:
    from study.trialfile import link_into_place

    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    shutil.copyfile(src, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    link_into_place(tmp, dst)


def run(cfg: ImportConfig) -> dict:
    from analysis.schema import TLX_FORM_COLUMN, SchemaError, validate_study
    from study.storage import StudyStore
    from study.trialfile import file_sha256

    study = require_study(cfg.study)
    paths = {"trials": cfg.trials, "tlx": cfg.tlx, "participants": cfg.participants}
    tables = {k: read_table(v, k) for k, v in paths.items() if v}
    try:
        for name, df in tables.items():
            if name != "participants":
                _same_study(df, name, study)
        tlx_form = cfg.protocol.tlx.spec()
        validate_study(tables["trials"], tables.get("tlx"), tlx_form=tlx_form)
        if "tlx" in tables and TLX_FORM_COLUMN not in tables["tlx"].columns:
            tables["tlx"] = tables["tlx"].assign(**{TLX_FORM_COLUMN: tlx_form.id})
        pattern = cfg.protocol.participant_id_pattern
        for name, df in tables.items():
            check_pseudonyms(df, name, pattern)
        if "participants" in tables:
            check_participants(tables["participants"], tables["trials"], study)
            check_participant_columns(tables["participants"], cfg.protocol)
    except SchemaError as exc:
        where = f"{paths[exc.table]} line 1 (header)" if exc.row == 0 else paths[exc.table]
        raise UserError(f"{where}: {exc}; nothing was imported") from None
    if not len(tables["trials"]):
        raise UserError(f"trials={cfg.trials}: the table has no rows; nothing was imported")

    dest = Path(cfg.storage.root) / study
    if (dest / DB_NAME).exists():
        with StudyStore.from_config(cfg.storage, study, create=False) as store:
            if store.imported or store.participants():
                raise UserError(f"study {study} already holds records ({store.db_path}); import "
                                "into a new study=NAME (records are never merged or replaced)")
    pairs, reused = plan_trial_files(tables["trials"], Path(cfg.trial_files), dest) \
        if cfg.trial_files else ([], 0)
    if reused:
        print(f"{reused} trial file(s) already in place from an import stopped before its "
              f"commit (same content): used as they are", flush=True)
    sources = {k: {"path": str(Path(v).resolve()), "sha256": file_sha256(v),
                   "rows": int(len(tables[k]))} for k, v in paths.items() if v}
    if cfg.trial_files:
        sources["trial_files"] = {"path": str(Path(cfg.trial_files).resolve()),
                                  "files": len(pairs) + reused}
    with StudyStore.from_config(cfg.storage, study, create=True) as store:
        for src, dst in pairs:  # synced and in place before the commit that refers to them
            _copy_synced(src, dst)
        info = store.record_import(tables, sources, actor=str(cfg.by))
    rows = info["rows"]
    print(f"imported into study {study}: {rows['trials']} trial row(s), {rows['tlx']} NASA-TLX "
          f"form(s), {rows['participants']} participant row(s), {len(pairs) + reused} trial "
          f"file(s) "
          f"({store.db_path})")
    return info
