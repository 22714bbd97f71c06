"""The tidy tables (``docs/design.md``, "Contracts"), as constants, and their validators.

Export, import and analysis share these tables, so their column names live in one place and are
never renamed silently. Every column's type, range, allowed values and the rules between columns
come from the codebook (:mod:`analysis.codebook`); the validators here check a table against it
and back ``study import``: a table is checked completely before anything is accepted, and the
first bad row (the lowest row number with any problem) is reported in one line that names the
row, the column, the value and what is allowed. The validators return a canonical copy (strings
as ``str``, integers as ``int64``, flags as ``bool``) and never modify their input;
:func:`stored_types` gives the copy ``study import`` stores (each codebook column as its type,
everything else as read).

Row numbers count data rows from 1 in the order of the DataFrame, so "row N" is line N + 1 of a
CSV file that has a header line.
"""
from __future__ import annotations

import unicodedata
from dataclasses import dataclass
from typing import Iterable

import numpy as np
import pandas as pd

from analysis.codebook import (FORMULA_START, MAX_CELL_CHARS, MAX_COMPLETION_TIME_S,  # noqa: F401
                               MAX_COUNT, MAX_NAME_CHARS, MAX_PEG, TLX_FORM_COLUMN, TLX_KEY,
                               TRIAL_KEY, Column, allowed_words, parse_timestamp,
                               required_columns, rules, show, table_columns)
from contracts.conditions import CONDITIONS, PHASES, PRIMARY_COMPARISON, REFERENCE  # noqa: F401
from contracts.metrics import SECONDARY_OUTCOMES, TRIAL_METRICS
from contracts.outcomes import KNOWN_REASONS, OUTCOMES  # noqa: F401
from contracts.tlx import SCALES as TLX_SCALES
from contracts.tlx import WEIGHTS as TLX_WEIGHTS
from contracts.tlx_form import DEFAULT_FORM, FORMS_ALLOWED, TlxFormDescription, TlxFormSpec


#: The columns a trials table must have (the codebook's required ones, in its order).
TRIAL_COLUMNS: tuple[str, ...] = required_columns("trials")
#: Optional per-trial secondary outcomes (name -> unit): the analysis's secondary outcomes among
#: the optional columns. Counts are non-negative integers; the others are non-negative floats (SI
#: units). Like every column of the codebook, they are checked when a table has them.
TRIAL_OPTIONAL_COLUMNS: dict[str, str] = {c: TRIAL_METRICS[c] for c in SECONDARY_OUTCOMES}

#: The columns a NASA-TLX table of the default form must have (the codebook's required ones).
TLX_COLUMNS: tuple[str, ...] = required_columns("tlx")
#: Tolerance for a stored WWL or raw TLX against the one computed from ratings and weights; 0.05
#: accepts values rounded to one decimal, as paper forms transcribed elsewhere often are.
TLX_TOLERANCE = 0.05

STATISTICS_COLUMNS: tuple[str, ...] = (
    "outcome", "family", "test", "n", "mean_unassisted", "mean_assisted", "mean_diff",
    "ci_low", "ci_high", "statistic", "df", "p", "p_holm", "effect_size", "effect_name",
)
#: Extension columns of the statistics table: ``comparison`` names the two conditions compared
#: ("assisted - unassisted"; ``mean_assisted`` holds the mean of the first), ``note`` says what a
#: reader must know to interpret the row (method used, why a value is missing).
STATISTICS_EXTRA_COLUMNS: tuple[str, ...] = ("comparison", "note")

_TRIAL_STR = ("study", "participant", "phase", "condition", "outcome", "reason")
_TRIAL_INT = ("session", "block", "trial", "attempt")
_TLX_STR = ("study", "participant", "condition")
#: Entries of a NASA-TLX form: 1, or 2 for the second typing of a paper form.
TLX_ENTRIES = ("1", "2")


class SchemaError(ValueError):
    """A table does not follow its schema. ``str(err)`` is one line naming the first bad row;
    ``problems`` holds every problem found as ``(row, column, message)``, rows from 1."""

    def __init__(self, table: str, problems: list[tuple[int, str, str]]):
        self.table = table
        self.problems = sorted(problems, key=lambda p: p[0])
        row, column, message = self.problems[0]
        self.row, self.column = row, column
        more = len(self.problems) - 1
        suffix = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
        where = f"{table} row {row}" if row > 0 else table
        super().__init__(f"{where}: {message}{suffix}")


@dataclass
class _Checker:
    """Collects problems as (row, column-order, column, message) while a table is checked."""

    table: str
    columns: tuple[str, ...]

    def __post_init__(self) -> None:
        self.problems: list[tuple[int, int, str, str]] = []

    def flag(self, bad: np.ndarray | pd.Series, column: str, message) -> None:
        """Record a problem on every row where ``bad`` is true; ``message(i)`` words it for
        position i (0-based)."""
        positions = np.flatnonzero(np.asarray(bad, dtype=bool))
        order = self.columns.index(column) if column in self.columns else len(self.columns)
        for i in positions[:50]:  # enough to report; the count of the rest is kept below
            self.problems.append((int(i) + 1, order, column, message(int(i))))
        if len(positions) > 50:
            self.problems.extend((int(i) + 1, order, column, "") for i in positions[50:])

    def raise_if_any(self) -> None:
        if self.problems:
            ordered = sorted(self.problems, key=lambda p: (p[0], p[1]))
            raise SchemaError(self.table, [(r, c, m) for r, _, c, m in ordered])


def column_name_problem(name) -> str | None:
    """What is wrong with a column name, or None: a name must be text, not empty, at most
    :data:`MAX_NAME_CHARS` characters, without control characters, and must not start with
    what a spreadsheet runs as a formula (:data:`FORMULA_START`)."""
    if not isinstance(name, str):
        return f"column name {name!r} is not text"
    if not name.strip():
        return f"column name {name!r} is empty"
    if len(name) > MAX_NAME_CHARS:
        return (f"column name {name[:20]!r}... is {len(name)} characters long; allowed: at most "
                f"{MAX_NAME_CHARS}")
    if name.startswith(FORMULA_START):
        return (f"column name {name!r} starts with {name[0]!r}, which a spreadsheet runs as a "
                "formula; allowed: a name not starting with =, +, -, @, tab or carriage return")
    bad = next((ch for ch in name if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp")), None)
    if bad is not None:
        return (f"column name {name!r} holds the control character U+{ord(bad):04X}; allowed: "
                "printable characters")
    return None


def check_column_names(names: Iterable, table: str) -> None:
    """Raise :class:`SchemaError` (on the header, row 0) for the first bad column name
    (:func:`column_name_problem`)."""
    for name in names:
        problem = column_name_problem(name)
        if problem:
            raise SchemaError(table, [(0, str(name), problem)])


def _require_columns(df: pd.DataFrame, required: tuple[str, ...], table: str) -> None:
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"{table}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise SchemaError(table, [(0, missing[0], f"missing column(s) {', '.join(missing)}; "
                                                   f"required: {', '.join(required)}")])
    dup = df.columns[df.columns.duplicated()].tolist()
    if dup:
        raise SchemaError(table, [(0, dup[0], f"duplicate column(s) {', '.join(map(str, dup))}")])


_show = show


def _missing(s: pd.Series) -> np.ndarray:
    return s.isna().to_numpy()


def _text(ck: _Checker, df: pd.DataFrame, column: str, allowed: tuple[str, ...] | None = None,
          required: bool = True, pattern: str = "", words: str = "") -> pd.Series:
    """A text column as ``str``; flags missing or blank values, values not in ``allowed`` and
    values that do not match ``pattern`` (whole) with ``words`` as what is allowed."""
    import re

    raw = df[column]
    miss = _missing(raw)
    as_str = pd.Series([None if m else str(v).strip() for v, m in zip(raw.astype(object), miss)],
                       index=raw.index, dtype=object)
    blank = np.array([v is None or v == "" for v in as_str], dtype=bool)
    if required:
        ck.flag(blank, column, lambda i: f"{column} is empty; a value is required")
    if allowed is not None:
        bad = np.array([v is not None and v != "" and v not in allowed for v in as_str], dtype=bool)
        ck.flag(bad, column,
                lambda i: f"{column} {as_str.iloc[i]!r} is not one of {', '.join(allowed)}")
    if pattern:
        rx = re.compile(pattern)
        bad = np.array([v is not None and v != "" and rx.fullmatch(v) is None for v in as_str],
                       dtype=bool)
        ck.flag(bad, column, lambda i: f"{column} {as_str.iloc[i]!r} is not allowed; allowed: "
                                       f"{words or pattern}")
    return as_str.astype(object).where(~blank, None if not required else "")


def _number(ck: _Checker, df: pd.DataFrame, column: str, *, integer: bool = False,
            low: float | None = None, high: float | None = None, required: bool = True,
            words: str = "") -> pd.Series:
    """A numeric column as float64; flags non-numbers, missing values, non-integers and values
    outside [low, high]."""
    raw = df[column]
    num = pd.to_numeric(raw, errors="coerce").astype("float64")
    miss = _missing(raw)
    not_num = (~miss) & num.isna().to_numpy()
    kind = "a whole number" if integer else "a number"
    also = f"; allowed: {words}" if words else ""
    ck.flag(not_num, column, lambda i: f"{column} {_show(raw.iloc[i])} is not a number{also}")
    if required:
        ck.flag(miss, column, lambda i: f"{column} is empty; {kind} is required{also}")
    vals = num.to_numpy()
    ok = np.isfinite(vals)
    ck.flag((~miss) & (~not_num) & ~ok & ~np.isnan(vals), column,
            lambda i: f"{column} {_show(raw.iloc[i])} is not finite{also}")
    if integer:
        finite = np.where(ok, vals, 0.0)
        frac = ok & (np.abs(finite - np.round(finite)) > 1e-9)
        ck.flag(frac, column, lambda i: f"{column} {_show(raw.iloc[i])} is not a whole number"
                                        f"{also}")
    if low is not None:
        ck.flag(ok & (vals < low), column,
                lambda i: f"{column} {_show(raw.iloc[i])} is below {_num(low)}"
                          f"{_range(low, high)}")
    if high is not None:
        ck.flag(ok & (vals > high), column,
                lambda i: f"{column} {_show(raw.iloc[i])} is above {_num(high)}"
                          f"{_range(low, high)}")
    return num


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _range(low, high) -> str:
    if low is not None and high is not None:
        return f"; allowed: {_num(low)} to {_num(high)}"
    if low is not None:
        return f"; allowed: {_num(low)} or more"
    if high is not None:
        return f"; allowed: {_num(high)} or less"
    return ""


def _timestamp(ck: _Checker, df: pd.DataFrame, column: str, required: bool = True) -> pd.Series:
    """An ISO 8601 date-and-time column (with its UTC offset) as stripped ``str`` (None where
    empty); flags other values, and missing ones when ``required``."""
    raw = df[column]
    miss = _missing(raw)
    as_str = pd.Series([None if m else (v.strip() if isinstance(v, str) else v)
                        for v, m in zip(raw.astype(object), miss)], index=raw.index, dtype=object)
    blank = np.array([v is None or v == "" for v in as_str], dtype=bool)
    if required:
        ck.flag(blank, column, lambda i: f"{column} is empty; a value is required")
    bad = ~blank & np.array([parse_timestamp(v) is None for v in as_str], dtype=bool)
    ck.flag(bad, column, lambda i: (
        f"{column} {_show(raw.iloc[i])} is not an ISO 8601 date and time with its UTC offset; "
        "allowed: e.g. 2026-12-22T06:13:38.863Z or 2026-12-22T07:13:38+01:00"))
    return as_str.where(~blank, None)


_TRUE = {"true", "1", "yes"}
_FALSE = {"false", "0", "no"}


def _parse_flag(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if v is None or (isinstance(v, float) and np.isnan(v)) or v is pd.NA:
        return None
    if isinstance(v, (int, np.integer, float, np.floating)) and float(v) in (0.0, 1.0):
        return bool(v)
    s = str(v).strip().lower()
    return True if s in _TRUE else False if s in _FALSE else None


def parse_flags(values: pd.Series) -> pd.Series:
    """True/false values as the tables allow them (bools, 0/1, the words true/false and yes/no in
    any case) -> True, False, or None where a value is none of these."""
    return values.astype(object).map(_parse_flag)


def _flag(ck: _Checker, df: pd.DataFrame, column: str) -> pd.Series:
    """A true/false column as bool; accepts bools, 0/1 and the words true/false (any case)."""
    raw = df[column]
    parsed = parse_flags(raw)
    bad = parsed.isna().to_numpy()
    ck.flag(bad, column, lambda i: f"{column} {_show(raw.iloc[i])} is not true or false")
    return parsed.fillna(False).astype(bool)


def _column(ck: _Checker, df: pd.DataFrame, c: Column, table: str) -> pd.Series:
    """One column checked against its codebook entry; returns its canonical values."""
    if c.dtype in ("int", "float"):
        return _number(ck, df, c.name, integer=c.dtype == "int", low=c.min, high=c.max,
                       required=not c.nullable, words=allowed_words(c, table))
    if c.dtype == "bool":
        return _flag(ck, df, c.name)
    if c.dtype == "timestamp":
        return _timestamp(ck, df, c.name, required=not c.nullable)
    return _text(ck, df, c.name, c.values or None, required=not c.nullable, pattern=c.pattern,
                 words=allowed_words(c, table))


def _check_codebook(ck: _Checker, df: pd.DataFrame, out: pd.DataFrame, table: str, *,
                    skip: Iterable[str] = (), fields: Iterable = ()) -> None:
    """Check every column of ``df`` the codebook defines (but those in ``skip``, which the
    caller checks) and put its canonical values into ``out``."""
    skip = set(skip)
    for name, c in table_columns(table, fields).items():
        if name in df.columns and name not in skip:
            out[name] = _column(ck, df, c, table)


def _check_rules(ck: _Checker, out: pd.DataFrame, table: str, scopes: Iterable[str]) -> None:
    """The codebook's rules of ``table`` on the canonical table, each where it has every
    column the rule needs."""
    for r in rules(table, scopes=scopes):
        if all(c in out.columns for c in r.needs):
            bad, message = r.check(out)
            ck.flag(bad, r.column, message)


def _cells(ck: _Checker, df: pd.DataFrame) -> None:
    """No text cell longer than :data:`MAX_CELL_CHARS` (CSV files are checked as they are read;
    this holds for any DataFrame)."""
    for c in df.columns:
        s = df[c]
        if s.dtype == object or str(s.dtype).startswith(("str", "string")):
            lengths = s.map(lambda v: len(v) if isinstance(v, str) else 0).to_numpy()
            ck.flag(lengths > MAX_CELL_CHARS, str(c), lambda i, c=c, lengths=lengths: (
                f"{c}: the cell is {lengths[i]} characters long; allowed: at most "
                f"{MAX_CELL_CHARS}"))


def validate_trials(trials: pd.DataFrame, *, table: str = "trials",
                    study_files: bool = False) -> pd.DataFrame:
    """Check a trials table completely and return a canonical copy, or raise :class:`SchemaError`
    (a ``ValueError``) naming the first bad row.

    Checks every column of the codebook (:data:`analysis.codebook.TRIALS`) the table has: the
    required ones present; conditions, phases and outcomes from their vocabularies; whole
    session, block, trial, attempt, seq and peg numbers in range; a completion time 0-86400 s;
    a true/false ``synthetic``; ISO 8601 timestamps; the metrics in their units' ranges; and the
    codebook's rules: a reason of the outcome, a completion time for every success and for
    nothing else, ``ended_at`` not before ``started_at``, one participant_index per participant,
    no duplicate ``TRIAL_KEY`` or trial file, one condition and one phase per block of a session.
    ``study_files`` adds the rules of a study folder (``trial_file`` names
    ``trials/<participant>/sNN-bNN-tNN-aN.trial.zip``), as ``study import`` checks them. Other
    extra columns are kept unchanged.
    """
    _require_columns(trials, TRIAL_COLUMNS, table)
    df = trials.reset_index(drop=True)
    ck = _Checker(table, tuple(table_columns("trials")))
    out = df.copy()
    _cells(ck, df)
    _check_codebook(ck, df, out, "trials", skip=("trial_file",))
    tf = df["trial_file"]
    out["trial_file"] = tf.astype(object).where(~tf.isna(), "").map(str)
    _check_rules(ck, out, "trials", ("table", "import") if study_files else ("table",))
    ck.raise_if_any()
    for c in _TRIAL_INT + ("peg_from", "peg_to"):
        out[c] = out[c].astype("int64")
    for c in _TRIAL_STR + ("trial_file",):
        out[c] = out[c].astype(str)
    return out


def validate_participants(participants: pd.DataFrame, *, fields: Iterable = (),
                          table: str = "participants") -> pd.DataFrame:
    """Check a participants table against the codebook (:data:`analysis.codebook.PARTICIPANTS`
    and the protocol's participant ``fields``: each column the table has) and its rules (one row
    per participant and per participant_index; consent ``not_applicable_synthetic`` exactly for a
    synthetic participant, a person's consent confirmed); return a canonical copy or raise
    :class:`SchemaError`."""
    if not isinstance(participants, pd.DataFrame):
        raise TypeError(f"{table}: expected a pandas DataFrame, got "
                        f"{type(participants).__name__}")
    df = participants.reset_index(drop=True)
    ck = _Checker(table, tuple(table_columns("participants", fields)))
    out = df.copy()
    _cells(ck, df)
    _check_codebook(ck, df, out, "participants", fields=fields)
    _check_rules(ck, out, "participants", ("table",))
    ck.raise_if_any()
    return out


def stored_types(df: pd.DataFrame, table: str, *, fields: Iterable = ()) -> pd.DataFrame:
    """A validated table as ``study import`` stores it: each column the codebook defines as its
    type (text and timestamps stripped; a number held as text becomes a number, ``int64``, or
    ``Int64`` with empty cells, for whole-number columns; true/false words become ``bool``),
    numbers already numeric and every other column exactly as read, so export then import
    round-trips a table unchanged."""
    out = df.copy()
    for name, c in table_columns(table, fields).items():
        if name not in out.columns:
            continue
        s = out[name]
        numeric = pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)
        if c.dtype in ("int", "float") and not numeric:
            num = pd.to_numeric(s.astype(object).map(_strip), errors="raise")
            if c.dtype == "float":
                num = num.astype("float64")
            elif not pd.api.types.is_integer_dtype(num):  # whole numbers (validated), or empty
                num = num.astype("int64") if not num.isna().any() else num.astype("Int64")
            out[name] = num
        elif c.dtype == "bool" and not pd.api.types.is_bool_dtype(s):
            out[name] = parse_flags(s).astype(bool)
        elif c.dtype in ("string", "timestamp") and not numeric:
            padded = s.map(lambda v: isinstance(v, str) and v != v.strip()).astype(bool)
            if padded.any():
                out.loc[padded, name] = s[padded].map(_strip)
    return out


def _strip(v):
    return v.strip() if isinstance(v, str) else v


def _tournament_possible(weights: np.ndarray) -> bool:
    """Whether six tallies can come from the 15 pairwise comparisons of NASA-TLX (Landau's theorem
    on tournament score sequences: the k smallest sum to at least k(k-1)/2, all six to 15)."""
    s = np.sort(weights)
    return bool(all(s[:k].sum() >= k * (k - 1) // 2 for k in range(1, 7)) and s.sum() == 15)


def tlx_scores(ratings: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """WWL = sum(weight x rating) / 15 and raw TLX = mean rating, row by row (Hart & Staveland)."""
    ratings = np.asarray(ratings, dtype=float)
    weights = np.asarray(weights, dtype=float)
    return (ratings * weights).sum(axis=-1) / 15.0, ratings.mean(axis=-1)


def tlx_required_columns(form: TlxFormSpec = DEFAULT_FORM) -> tuple[str, ...]:
    """The columns a TLX table of ``form`` must have: :data:`TLX_COLUMNS` for the default form;
    no weights or ``wwl`` for the raw TLX; for a score-only form no ratings, weights or the other
    score (``wwl`` when weighted, ``raw_tlx`` when raw)."""
    if form.per_scale and form.weighted:
        return TLX_COLUMNS
    if form.per_scale:
        scores: tuple[str, ...] = TLX_SCALES + ("raw_tlx",)
    else:
        scores = (form.workload_measure,)
    return ("study", "participant", "block", "condition") + scores + ("entry", "synthetic")


def _table_form(tlx: pd.DataFrame, table: str, form: TlxFormSpec | None) -> TlxFormSpec:
    """The one NASA-TLX form of a table's rows: its ``tlx_form`` column (every row the same,
    ``form`` when given), or, without the column, ``form`` or the default."""
    if TLX_FORM_COLUMN not in getattr(tlx, "columns", ()):
        return form or DEFAULT_FORM
    values = [None if pd.isna(v) else str(v).strip() for v in tlx[TLX_FORM_COLUMN].astype(object)]
    problems = []
    found: TlxFormSpec | None = form
    first_row = 0
    for i, v in enumerate(values):
        try:
            spec = TlxFormSpec.from_id(v) if v else None
        except ValueError:
            spec = None
        if spec is None:
            problems.append((i + 1, TLX_FORM_COLUMN, f"{TLX_FORM_COLUMN} {v!r} is not a NASA-TLX "
                             f"form; allowed: {FORMS_ALLOWED}"))
        elif found is None:
            found, first_row = spec, i + 1
        elif spec != found:
            where = (f"the protocol's NASA-TLX form {found.id!r} (protocol.tlx)" if form
                     else f"{found.id!r} in row {first_row}; a study's forms are of one "
                          "NASA-TLX form")
            problems.append((i + 1, TLX_FORM_COLUMN, f"{TLX_FORM_COLUMN} {v!r} is not {where}"))
    if problems:
        raise SchemaError(table, problems)
    return found or DEFAULT_FORM


def tlx_form_of(tlx: pd.DataFrame | None) -> TlxFormSpec:
    """The NASA-TLX form a TLX table's rows were recorded in.

    Parameters
    ----------
    tlx : DataFrame or None
        A tidy TLX table (its ``tlx_form`` column, when it has one, names the form of every row).

    Returns
    -------
    TlxFormSpec
        The table's one form; the default (``weighted-step5-scales``) for a table without the
        column, or with no table. A table mixing forms raises :class:`SchemaError`.
    """
    return DEFAULT_FORM if tlx is None else _table_form(tlx, "tlx", None)


def describe_tlx_form(tlx: pd.DataFrame | None) -> TlxFormDescription:
    """What a report says about the NASA-TLX form its workload figures come from: the form of
    the TLX table (:func:`tlx_form_of`) in words.

    Parameters
    ----------
    tlx : DataFrame or None
        A tidy TLX table.

    Returns
    -------
    TlxFormDescription
        ``form``, ``resolution``, ``weighting``, ``record``, ``workload_measure`` (``wwl`` or
        ``raw_tlx``), ``workload_name`` and a methods ``sentence``.
    """
    return tlx_form_of(tlx).description()


def _absent(ck: _Checker, df: pd.DataFrame, columns, why: str) -> None:
    """Flag values in ``columns`` (those the table has) that the form does not record."""
    for c in columns:
        if c in df.columns:
            ck.flag(~_missing(df[c]), c, lambda i, c=c: (
                f"{c} {_show(df[c].iloc[i])} has no place in this form: {why}"))


#: The TLX columns whose values the table's NASA-TLX form decides (:func:`validate_tlx`).
_FORM_COLUMNS = TLX_SCALES + TLX_WEIGHTS + ("wwl", "raw_tlx", "entry", TLX_FORM_COLUMN)


def validate_tlx(tlx: pd.DataFrame, *, table: str = "tlx", tolerance: float = TLX_TOLERANCE,
                 form: TlxFormSpec | None = None) -> pd.DataFrame:
    """Check a NASA-TLX table completely and return a canonical copy, or raise
    :class:`SchemaError` naming the first bad row.

    The rows are checked against their NASA-TLX form (:mod:`contracts.tlx_form`): ``form``, the
    protocol's, when given (a ``tlx_form`` column must then name it on every row); otherwise the
    table's ``tlx_form`` column (one form for all rows), or the default form without one.

    Checks: the columns of :func:`tlx_required_columns`; a known condition; ratings 0-100 on the
    form's grid (steps of 5, steps of 1, or any number); for a weighted per-scale form weights
    whole numbers 0-5 summing to 15 that 15 pairwise comparisons can produce and ``wwl`` equal to
    sum(w x r) / 15; ``raw_tlx`` equal to the mean rating (per-scale forms) within ``tolerance``;
    for a score-only form its score (``wwl`` or ``raw_tlx``) 0-100; no value in a column the form
    does not record; a non-empty ``entry``; and every other column of the codebook
    (:data:`analysis.codebook.TLX`) the table has, with its rules (no duplicate ``TLX_KEY``;
    ``model_output`` exactly when ``source`` is ``model``).

    Returns
    -------
    DataFrame
        The canonical copy, with every column of ``TLX_COLUMNS`` (those the form does not record
        empty) and ``tlx_form``.
    """
    if not isinstance(tlx, pd.DataFrame):
        raise TypeError(f"{table}: expected a pandas DataFrame, got {type(tlx).__name__}")
    spec = _table_form(tlx, table, form)
    _require_columns(tlx, tlx_required_columns(spec), table)
    df = tlx.reset_index(drop=True)
    book = table_columns("tlx")
    ck = _Checker(table, tuple(book))
    out = df.copy()
    _cells(ck, df)
    # the form decides the ratings, weights, scores and entry (below); the rest as the codebook
    _check_codebook(ck, df, out, "tlx", skip=_FORM_COLUMNS)
    n = len(df)
    nan = np.full(n, np.nan)
    if spec.per_scale:
        ratings = np.column_stack([_number(ck, df, s, low=book[s].min, high=book[s].max)
                                   .to_numpy() for s in TLX_SCALES]) if n else np.zeros((0, 6))
        _on_grid(ck, df, ratings, spec)
    else:
        _absent(ck, df, TLX_SCALES, f"the form {spec.id} records only the block's "
                f"{spec.workload_name} (protocol.tlx.record=scales takes the six ratings)")
        ratings = np.full((n, len(TLX_SCALES)), np.nan)
    for j, s in enumerate(TLX_SCALES):
        out[s] = ratings[:, j]
    if spec.has_picks:
        weights = np.column_stack([_number(ck, df, w, integer=True, low=book[w].min,
                                           high=book[w].max).to_numpy()
                                   for w in TLX_WEIGHTS]) if n else np.zeros((0, 6))
        _tournament(ck, weights)
    else:
        _absent(ck, df, TLX_WEIGHTS, f"the form {spec.id} has no pairwise comparisons")
        weights = np.full((n, len(TLX_WEIGHTS)), np.nan)
    for j, w in enumerate(TLX_WEIGHTS):
        out[w] = weights[:, j]
    wwl_calc, raw_calc = tlx_scores(ratings, weights)
    for col, calc in (("wwl", wwl_calc), ("raw_tlx", raw_calc)):
        recorded = (col == "wwl" and spec.weighted) or (col == "raw_tlx"
                                                        and (spec.per_scale or not spec.weighted))
        if not recorded:
            _absent(ck, df, (col,), f"the form {spec.id} records no {col}")
            out[col] = nan
            continue
        stored = _number(ck, df, col, low=book[col].min, high=book[col].max).to_numpy()
        if spec.per_scale:
            bad = (np.isfinite(stored) & np.isfinite(calc)
                   & (np.abs(stored - calc) > tolerance + 1e-9))
            rule = "sum(w x r) / 15" if col == "wwl" else "the mean of the six ratings"
            ck.flag(bad, col, lambda i, col=col, calc=calc, stored=stored, rule=rule: (
                f"{col} {stored[i]:g} does not match {rule} = {calc[i]:.3f}"))
        out[col] = stored
    out["entry"] = _entry(ck, df)
    _check_rules(ck, out, "tlx", ("table",))
    ck.raise_if_any()
    out["block"] = out["block"].astype("int64")
    if spec.has_picks:
        for w in TLX_WEIGHTS:
            out[w] = out[w].astype("int64")
    for c in _TLX_STR + ("entry",):
        out[c] = out[c].astype(str)
    out[TLX_FORM_COLUMN] = spec.id
    return out


def _on_grid(ck: _Checker, df: pd.DataFrame, ratings: np.ndarray, spec: TlxFormSpec) -> None:
    """Flag ratings in range but off the form's grid (a multiple of 5, a whole number)."""
    if spec.step is None:
        return
    for j, s in enumerate(TLX_SCALES):
        r = ratings[:, j]
        inside = np.isfinite(r) & (r >= 0) & (r <= 100)
        off = inside & (np.abs(r / spec.step - np.round(r / spec.step)) > 1e-9)
        what = f"a multiple of {spec.step}" if spec.step > 1 else "a whole number"
        ck.flag(off, s, lambda i, s=s, what=what: (
            f"{s} {_show(df[s].iloc[i])} is not {what}; ratings are {spec.rating_rule}"))


def _tournament(ck: _Checker, weights: np.ndarray) -> None:
    """Flag weights that do not sum to 15 or that no 15 pairwise comparisons can produce."""
    complete_w = np.isfinite(weights).all(axis=1)
    wsum = np.where(complete_w, np.nansum(weights, axis=1), np.nan)
    ck.flag(complete_w & (wsum != 15), "w_frustration",
            lambda i: f"weights sum to {wsum[i]:g}, not 15 (w_mental ... w_frustration)")
    feasible = np.array([(not complete_w[i]) or wsum[i] != 15 or _tournament_possible(weights[i])
                         for i in range(len(weights))], dtype=bool)
    ck.flag(~feasible, "w_frustration",
            lambda i: f"weights {weights[i].astype(int).tolist()} cannot come from 15 pairwise "
                      "comparisons (two scales cannot both win all their pairs)")


def _entry(ck: _Checker, df: pd.DataFrame) -> pd.Series:
    """The form's entry as text, ``1`` or ``2`` (a whole number written 1.0 counts as 1)."""
    num = pd.to_numeric(df["entry"], errors="coerce")
    as_text = df["entry"].astype(object).where(
        num.isna(), num.map(lambda v: str(int(v)) if np.isfinite(v) and v == int(v) else str(v)))
    fake = pd.DataFrame({"entry": as_text})
    return _text(ck, fake, "entry", TLX_ENTRIES)


def validate_study(trials: pd.DataFrame, tlx: pd.DataFrame | None = None, *,
                   tlx_form: TlxFormSpec | None = None, study_files: bool = False
                   ) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """Validate both tables, then check that every TLX form belongs to a block of the trials table
    with the same condition. ``tlx_form``: the protocol's NASA-TLX form, which every TLX row must
    follow (see :func:`validate_tlx`). Returns the canonical copies; raises on the first problem,
    so nothing is accepted unless everything is. ``study_files``: also the rules of a study
    folder's files (see :func:`validate_trials`)."""
    t = validate_trials(trials, study_files=study_files)
    if tlx is None:
        return t, None
    f = validate_tlx(tlx, form=tlx_form)
    blocks = (t[["study", "participant", "block", "condition"]].drop_duplicates()
              .groupby(["study", "participant", "block"])["condition"].agg(lambda s: set(s)))
    problems = []
    for i, row in enumerate(f.itertuples(index=False)):
        conds = blocks.get((row.study, row.participant, row.block))
        if conds is None:
            problems.append((i + 1, "block", f"form for participant {row.participant!r} block "
                                             f"{row.block} has no trials in that block"))
        elif row.condition not in conds:
            problems.append((i + 1, "condition", f"condition {row.condition!r} differs from the "
                             f"block's trials ({', '.join(sorted(conds))})"))
    if problems:
        raise SchemaError("tlx", problems)
    return t, f


def empty_statistics() -> pd.DataFrame:
    """A statistics table with no rows and every column, so callers can rely on the columns."""
    return pd.DataFrame({c: pd.Series(dtype="float64"
                                      if c not in ("outcome", "family", "test", "effect_name",
                                                   "comparison", "note")
                                      else "str")
                         for c in STATISTICS_COLUMNS + STATISTICS_EXTRA_COLUMNS})
