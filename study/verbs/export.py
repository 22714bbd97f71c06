"""Write the study's tidy tables (docs/design.md) as CSV and Parquet, \
readable by pandas, R and JASP:
``trials`` (one row per trial attempt), ``tlx`` (one row per NASA-TLX form that counts) and
``participants`` (pseudonymous ID, synthetic flag, consent record, metadata fields), with their
codebook beside them (``codebook.csv``, ``codebook.md``: every column's type, unit, meaning and
allowed values; see ``docs/data-dictionary.md``). In the CSV files (the tables and the codebook)
a text cell or a header that a spreadsheet would run as a formula starts with a single quote
(:func:`neutralise_formulas`); Parquet keeps the exact value. Each file is written into staging
beside it (``.NAME.stage-HOST-PID-...``) and renamed into place; staging that a killed export
left behind is removed by the next one.

    study export study=NAME [out=FOLDER] [overwrite=true] [formats=[csv]]

Existing files are never replaced unless ``overwrite=true``. The default folder is
``<storage.root>/<study>/export``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from omegaconf import MISSING

from contracts.errors import require
from study.errors import UserError
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study

FORMATS = ("csv", "parquet")
TABLES = ("trials", "tlx", "participants")


@dataclass
class ExportConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    storage: StorageConfig = MISSING
    #: Output folder (default <storage.root>/<study>/export).
    out: Optional[str] = None
    #: Replace the files of an earlier export.
    overwrite: bool = False
    #: Table formats to write: csv, parquet.
    formats: list[str] = field(default_factory=lambda: list(FORMATS))
    #: Also export NASA-TLX entries that do not count yet (pending or mismatched double entries).
    include_unconfirmed_tlx: bool = False

    def __post_init__(self) -> None:
        require_study(self.study)
        require(len(self.formats) >= 1 and set(self.formats) <= set(FORMATS), "formats",
                 list(self.formats), f"a non-empty list of {', '.join(FORMATS)}")


def register(cs) -> None:
    cs.store(name="base_export", node=ExportConfig)


def export_tables(store, out: Path, *, formats=FORMATS, overwrite: bool = False,
                  include_unconfirmed_tlx: bool = False) -> list[Path]:
    """Write the tables into ``out``; refuse (before writing anything) to replace a file."""
    from study.measures_read import trials_table

    tables = {"trials": trials_table(store),
              "tlx": store.tlx_table(include_unconfirmed=include_unconfirmed_tlx),
              "participants": store.participants_table()}
    from analysis.codebook import codebook, to_markdown

    book = codebook(store.participant_fields(),
                    columns={name: list(df.columns) for name, df in tables.items()},
                    unknown="describe" if store.imported else "raise")
    targets = [out / f"{name}.{fmt}" for name in TABLES for fmt in formats] + \
        [out / "codebook.csv", out / "codebook.md"]
    existing = [p for p in targets if p.exists()]
    if existing and not overwrite:
        raise UserError(f"refusing to overwrite {', '.join(str(p) for p in existing)} (pass "
                        "overwrite=true, or choose another out=FOLDER)")
    from analysis.output_folder import remove_stale_stages

    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    remove_stale_stages(out)
    written = []
    for name in TABLES:
        df = tables[name]
        for fmt in formats:
            written.append(_write_atomically(
                out / f"{name}.{fmt}",
                (lambda p, df=df: neutralise_formulas(df).to_csv(p, index=False))
                if fmt == "csv" else
                (lambda p, df=df: df.to_parquet(p, index=False, engine="pyarrow"))))
    written.append(_write_atomically(out / "codebook.csv",
                                     lambda p: neutralise_formulas(book).to_csv(p, index=False)))
    written.append(_write_atomically(out / "codebook.md", lambda p: p.write_text(
        f"# Codebook of study {store.name}\n\n" + to_markdown(book))))
    return written


#: A text cell starting with one of these is read as a formula by spreadsheet programs.
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def neutralise_cell(value):
    """``value`` with a single quote in front when it is text a spreadsheet would run as a
    formula (starting with one of :data:`FORMULA_START`); anything else unchanged."""
    return "'" + value if isinstance(value, str) and value.startswith(FORMULA_START) else value


def neutralise_formulas(df):
    """A copy of ``df`` whose text cells and column names that a spreadsheet would run as a
    formula (starting with ``=``, ``+``, ``-``, ``@``, tab or carriage return) start with a
    single quote, as OWASP's CSV-injection guidance advises. For the CSV files only (the tables
    and the codebook): numbers are untouched, and Parquet keeps every value and name exactly."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object or str(out[c].dtype).startswith("str"):
            out[c] = out[c].map(neutralise_cell)
    out.columns = [neutralise_cell(c) for c in out.columns]
    return out


def _write_atomically(path: Path, write) -> Path:
    """``write(tmp)`` into a staging file (0600) beside ``path``, named after this process
    (:func:`analysis.output_folder.new_stage_file`), sync it, then rename it into place."""
    from analysis.output_folder import new_stage_file

    tmp = new_stage_file(path)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def run(cfg: ExportConfig) -> list[Path]:
    out = Path(cfg.out) if cfg.out else Path(cfg.storage.root) / cfg.study / "export"
    with open_store(cfg.storage, cfg.study) as store:
        written = export_tables(store, out, formats=tuple(cfg.formats), overwrite=cfg.overwrite,
                                include_unconfirmed_tlx=cfg.include_unconfirmed_tlx)
        n_trials = len(store.trials_table())
        n_tlx = len(store.tlx_table(include_unconfirmed=cfg.include_unconfirmed_tlx))
    print(f"exported {n_trials} trial row(s) and {n_tlx} NASA-TLX row(s) to {out}: "
          + ", ".join(p.name for p in written))
    return written
