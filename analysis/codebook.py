"""The codebook of the exported tables: every column of ``trials``, ``tlx`` and ``participants``
with its type, unit, meaning and allowed values, and the rules between columns.

It is the one definition of the tables: :mod:`analysis.schema` validates against it (each
column's ``dtype``, ``min``, ``max``, ``values``, ``pattern``, ``nullable`` and ``required``,
and the :class:`Rule` objects of :data:`RULES`), ``study import`` coerces what it stores to its
types, and the same entries are written beside every export (``codebook.csv``, ``codebook.md``)
and are the source of ``docs/data-dictionary.md`` (``python -m analysis.codebook``). The words in
the ``allowed`` column are rendered from the typed fields and the rules, so what the codebook
says and what the import checks cannot drift apart.
"""
from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from datetime import datetime
from typing import Callable, Iterable, Mapping, Optional

import numpy as np
import pandas as pd

from contracts.conditions import CONDITIONS, PHASES
from contracts.metrics import SECONDARY_OUTCOMES
from contracts.outcomes import KNOWN_REASONS, OUTCOMES
from contracts.tlx import SCALES as TLX_SCALES
from contracts.tlx import WEIGHTS as TLX_WEIGHTS
from contracts.tlx_form import DEFAULT_FORM, FORM_IDS

TABLES = ("trials", "tlx", "participants")
CODEBOOK_COLUMNS = ("table", "column", "type", "unit", "required_by_import", "meaning",
                    "allowed")
#: The kinds of value a column holds (:attr:`Column.dtype`).
DTYPES = ("string", "int", "float", "bool", "timestamp")

#: The column naming each row's NASA-TLX form (:mod:`contracts.tlx_form`); a table without it
#: holds forms of the default form (``weighted-step5-scales``), or, at import, the protocol's.
TLX_FORM_COLUMN = "tlx_form"
#: Bounds of the counters (session, block, trial, attempt, seq: from 1) and of the peg indices.
MAX_COUNT = 1_000_000
MAX_PEG = 63
#: The longest completion time a table may hold (a day), s.
MAX_COMPLETION_TIME_S = 86_400.0
#: The largest seed (a 64-bit signed integer).
MAX_SEED = 2 ** 63 - 1
#: Limits of an imported table: the longest cell and column name (characters) and the largest
#: file (bytes). Anything larger is refused in one line before it is parsed.
MAX_CELL_CHARS = 65_536
MAX_NAME_CHARS = 128
MAX_TABLE_BYTES = 256 * 1024 * 1024
#: A column name starting with one of these is run as a formula by spreadsheet programs.
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
#: A study's name (``study.storage.config.STUDY_NAME``).
STUDY_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}"
#: A trial file inside a study folder, as the harness names it
#: (``study.storage.records.trial_file_rel``): ``trials/<participant>/sNN-bNN-tNN-aN.trial.zip``.
TRIAL_FILE_PATTERN = (r"trials/(?P<participant>[A-Za-z0-9_-]{1,32})/"
                      r"s[0-9]{2,}-b[0-9]{2,}-t[0-9]{2,}-a[0-9]+\.trial\.zip")
#: An ISO 8601 date and time with its UTC offset (``Z`` or ``+hh:mm``), up to microseconds.
TIMESTAMP_PATTERN = (r"[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}(?:\.[0-9]{1,6})?"
                     r"(?:Z|[+-][0-9]{2}:[0-9]{2})")
_TIMESTAMP = re.compile(TIMESTAMP_PATTERN)
_TRIAL_FILE = re.compile(TRIAL_FILE_PATTERN)


@dataclass(frozen=True)
class Column:
    """One column of an exported table, and what an imported table may hold in it.

    ``type`` is the exported (Parquet) type; ``dtype`` the kind of value the validator accepts
    (one of :data:`DTYPES`: text, whole number, number, true/false, ISO 8601 timestamp) and the
    import stores; ``min``/``max`` bound a number; ``values`` lists the allowed values of a text
    column; ``pattern`` is a regular expression a text value must match whole; ``nullable``
    allows an empty cell; ``required`` makes ``study import`` require the column. ``allowed``
    (the codebook's words) is rendered from these fields, ``note`` and the column's rules unless
    given."""

    name: str
    type: str
    meaning: str
    unit: str = ""
    allowed: str = ""
    dtype: str = "string"
    min: Optional[float] = None
    max: Optional[float] = None
    values: tuple[str, ...] = ()
    pattern: str = ""
    nullable: bool = True
    required: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ValueError(f"{self.name}: dtype {self.dtype!r} is not one of {DTYPES}")

    @property
    def numeric(self) -> bool:
        return self.dtype in ("int", "float")


@dataclass(frozen=True)
class Rule:
    """A rule between columns (or rows) of a table.

    ``check(t)`` takes the validated table (text stripped, numbers as float64, flags as bool)
    and returns the rows that break the rule (a boolean array) and the one-line message of a
    row (0-based position -> text naming the value and what is allowed). The rule is checked
    when the table has every column of ``needs``; a broken rule is reported on ``column``.
    ``scope`` is ``table`` (a rule of the data, checked wherever a table is validated) or
    ``import`` (how a study folder keeps its files, checked by ``study import``)."""

    table: str
    column: str
    needs: tuple[str, ...]
    text: str
    check: Callable[[pd.DataFrame], tuple[np.ndarray, Callable[[int], str]]] = field(
        repr=False, compare=False)
    scope: str = "table"


def _one_of(values: Iterable[str]) -> str:
    return ", ".join(values)


def show(v) -> str:
    """A cell value as the user typed it: repr of the plain Python value (no numpy wrapper)."""
    return repr(v.item() if isinstance(v, np.generic) else v)


def parse_timestamp(v) -> Optional[float]:
    """An ISO 8601 date and time with its UTC offset -> POSIX seconds, or None when ``v`` is not
    one (empty, another format, a date that does not exist)."""
    if not isinstance(v, str) or not _TIMESTAMP.fullmatch(v):
        return None
    try:
        return datetime.fromisoformat(v).timestamp()
    except ValueError:
        return None


def _timestamps(s: pd.Series) -> np.ndarray:
    return np.array([np.nan if (t := parse_timestamp(v)) is None else t for v in s], dtype=float)


def trial_file_problem(value: str, participant: str) -> Optional[str]:
    """What is wrong with a ``trial_file`` for a row of ``participant`` (None when it names
    ``trials/<participant>/sNN-bNN-tNN-aN.trial.zip``, or is empty)."""
    if value == "":
        return None
    m = _TRIAL_FILE.fullmatch(value)
    if m is None:
        return "names no trial file of the study folder"
    if m.group("participant") != participant:
        return f"is in the folder of participant {m.group('participant')!r}, not the row's"
    return None


# -- rules ------------------------------------------------------------------------------------
def _rows(mask) -> np.ndarray:
    return np.asarray(mask, dtype=bool)


def _reason_of_outcome(t):
    bad = np.zeros(len(t), dtype=bool)
    for kind in ("success", "failed"):
        bad |= _rows((t["outcome"] == kind) & ~t["reason"].isin(KNOWN_REASONS[kind])
                     & (t["reason"] != ""))

    def msg(i):
        kind = t["outcome"].iloc[i]
        return (f"reason {t['reason'].iloc[i]!r} is not a reason for outcome {kind!r}; allowed: "
                f"{', '.join(KNOWN_REASONS[kind])}")
    return bad, msg


def _success_needs_time(t):
    success = _rows(t["outcome"] == "success")
    time = t["completion_time_s"].to_numpy(dtype=float)
    raw = t["completion_time_s"]

    def msg(i):
        if time[i] == 0:
            return "completion_time_s 0 is not a possible time for a success"
        return (f"completion_time_s {show(raw.iloc[i])} is missing for a success; a successful "
                "trial needs its time in seconds")
    return success & (~np.isfinite(time) | (time == 0)), msg


def _time_only_for_success(t):
    time = t["completion_time_s"].to_numpy(dtype=float)
    other = _rows(t["outcome"].isin(("failed", "aborted")))
    return other & np.isfinite(time), lambda i: (
        f"completion_time_s {time[i]:g} is given for outcome {t['outcome'].iloc[i]!r}; "
        "allowed: empty unless the outcome is success")


def _ended_after_started(t):
    start, end = _timestamps(t["started_at"]), _timestamps(t["ended_at"])
    return np.isfinite(start) & np.isfinite(end) & (end < start), lambda i: (
        f"ended_at {t['ended_at'].iloc[i]!r} is before started_at {t['started_at'].iloc[i]!r}; "
        "allowed: ended_at not before started_at")


def _sha_needs_file(t):
    sha = t["file_sha256"].map(lambda v: v is not None and v != "")
    return _rows(sha & (t["trial_file"] == "")), lambda i: (
        f"file_sha256 {t['file_sha256'].iloc[i]!r} is given without a trial_file; allowed: "
        "empty when trial_file is empty")


def _trial_file_in_study(t):
    problems = [trial_file_problem(v, p) for v, p in zip(t["trial_file"], t["participant"])]
    return np.array([p is not None for p in problems], dtype=bool), lambda i: (
        f"trial_file {t['trial_file'].iloc[i]!r} {problems[i]}; allowed: "
        f"trials/{t['participant'].iloc[i]}/sNN-bNN-tNN-aN.trial.zip (the row's participant), "
        "or empty")


def _first_rows(keys: list) -> dict:
    first: dict = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    return first


def _duplicates(key: tuple[str, ...], what: str):
    def check(t):
        keys = list(map(tuple, t[list(key)].astype(str).to_numpy()))
        first = _first_rows(keys)
        bad = np.array([first[k] != i for i, k in enumerate(keys)], dtype=bool)
        return bad, lambda i: (
            f"duplicate {what} ({', '.join(f'{c}={v}' for c, v in zip(key, keys[i]))}) "
            f"already in row {first[keys[i]] + 1}")
    return check


def _unique_trial_file(t):
    files = list(t["trial_file"])
    first = _first_rows(files)
    bad = np.array([f != "" and first[f] != i for i, f in enumerate(files)], dtype=bool)
    return bad, lambda i: (f"trial_file {files[i]!r} is already named in row {first[files[i]] + 1}"
                           "; each attempt has its own file")


def _one_per_block(column: str, allowed: tuple[str, ...]):
    """Rows whose ``column`` differs from the first row of their block; rows whose value is not
    in ``allowed`` are reported by the column's own check and take no part."""
    group = ["study", "participant", "session", "block"]

    def check(t):
        valid = t[column].isin(allowed).to_numpy()
        keys = list(map(tuple, t[group].astype(str).to_numpy()))
        first: dict = {}
        bad = np.zeros(len(t), dtype=bool)
        for i, k in enumerate(keys):
            if valid[i]:
                j = first.setdefault(k, i)
                bad[i] = t[column].iloc[i] != t[column].iloc[j]
        return bad, lambda i: (
            f"{column} {t[column].iloc[i]!r} differs from {t[column].iloc[first[keys[i]]]!r} in "
            f"row {first[keys[i]] + 1} of the same block")
    return check


def _index_per_participant(t):
    """One participant_index per participant, and no two participants with the same one."""
    idx = t["participant_index"].to_numpy(dtype=float)
    who = list(t["participant"])
    of_participant: dict = {}
    of_index: dict = {}
    bad = np.zeros(len(t), dtype=bool)
    why: dict[int, str] = {}
    for i, (p, x) in enumerate(zip(who, idx)):
        if not np.isfinite(x):
            continue
        j = of_participant.setdefault(p, i)
        k = of_index.setdefault(x, i)
        if idx[j] != x:
            bad[i], why[i] = True, (f"participant_index {x:g} differs from {idx[j]:g} in row "
                                    f"{j + 1} of participant {p!r}")
        elif who[k] != p:
            bad[i], why[i] = True, (f"participant_index {x:g} is already participant "
                                    f"{who[k]!r}'s (row {k + 1}); allowed: one index per "
                                    "participant, unique in a study")
    return bad, lambda i: why[i]


def _shown(v):
    return int(v) if isinstance(v, float) and v.is_integer() else v


def _unique(column: str, what: str):
    def check(t):
        vals = [None if v is None or (isinstance(v, float) and math.isnan(v)) else v
                for v in t[column]]
        first = _first_rows(vals)
        bad = np.array([v is not None and first[v] != i for i, v in enumerate(vals)], dtype=bool)
        return bad, lambda i: (f"{column} {_shown(vals[i])!r} appears twice (row "
                               f"{first[vals[i]] + 1}); allowed: one row per {what}")
    return check


def _model_output_is_model(t):
    src = t["source"].to_numpy(dtype=object)
    flag = t["model_output"].to_numpy(dtype=bool)
    known = np.isin(src, ("cli", "file", "model"))
    return known & (flag != (src == "model")), lambda i: (
        f"model_output {bool(flag[i])} with source {src[i]!r}; allowed: true exactly when "
        "source is model")


def _consent_of_synthetic(t):
    method = t["consent_method"].to_numpy(dtype=object)
    synthetic = t["synthetic"].to_numpy(dtype=bool)
    known = np.isin(method, CONSENT_METHODS)
    return known & (synthetic != (method == "not_applicable_synthetic")), lambda i: (
        f"consent_method {method[i]!r} for a {'synthetic' if synthetic[i] else 'person'} "
        "participant; allowed: not_applicable_synthetic exactly when synthetic is true")


def _consent_confirmed(t):
    synthetic = t["synthetic"].to_numpy(dtype=bool)
    when = t["consent_confirmed_at"].map(lambda v: v is not None and v != "").to_numpy(bool)
    return ~synthetic & ~when, lambda i: (
        "consent_confirmed_at is empty for a participant who is not synthetic; allowed: when "
        "their informed consent was confirmed")


CONSENT_METHODS = ("prompt", "command_line", "not_applicable_synthetic")
TRIAL_KEY: tuple[str, ...] = ("study", "participant", "session", "block", "trial", "attempt")
TLX_KEY: tuple[str, ...] = ("study", "participant", "block", "entry")

RULES: tuple[Rule, ...] = (
    Rule("trials", "reason", ("outcome", "reason"), "a reason of the row's outcome: "
         + "; ".join(f"{k}: {_one_of(v)}" for k, v in KNOWN_REASONS.items())
         + " (an abort may also carry a reason the experimenter typed)", _reason_of_outcome),
    Rule("trials", "completion_time_s", ("outcome", "completion_time_s"),
         "a success needs its time, above 0", _success_needs_time),
    Rule("trials", "completion_time_s", ("outcome", "completion_time_s"),
         "empty unless the outcome is success", _time_only_for_success),
    Rule("trials", "trial_file", ("participant", "trial_file"),
         "study import: trials/PARTICIPANT/sNN-bNN-tNN-aN.trial.zip, PARTICIPANT the row's own "
         "(no other folder or name, no absolute path, '..' or backslash)", _trial_file_in_study,
         scope="import"),
    Rule("trials", "trial_file", ("trial_file",), "each attempt its own file",
         _unique_trial_file),
    Rule("trials", "attempt", TRIAL_KEY, "one row per study, participant, session, block, trial "
         "and attempt", _duplicates(TRIAL_KEY, "trial")),
    Rule("trials", "condition", ("study", "participant", "session", "block", "condition"),
         "one condition per block of a session", _one_per_block("condition", CONDITIONS)),
    Rule("trials", "phase", ("study", "participant", "session", "block", "phase"),
         "one phase per block of a session", _one_per_block("phase", PHASES)),
    Rule("trials", "file_sha256", ("trial_file", "file_sha256"), "empty when trial_file is "
         "empty", _sha_needs_file),
    Rule("trials", "ended_at", ("started_at", "ended_at"), "not before started_at",
         _ended_after_started),
    Rule("trials", "participant_index", ("participant", "participant_index"),
         "one per participant, unique in a study", _index_per_participant),
    Rule("tlx", "entry", TLX_KEY, "one row per study, participant, block and entry",
         _duplicates(TLX_KEY, "form")),
    Rule("tlx", "model_output", ("source", "model_output"), "true exactly when source is model",
         _model_output_is_model),
    Rule("participants", "participant", ("participant",), "one row per participant",
         _unique("participant", "participant")),
    Rule("participants", "participant_index", ("participant_index",), "unique in a study",
         _unique("participant_index", "participant")),
    Rule("participants", "consent_method", ("synthetic", "consent_method"),
         "not_applicable_synthetic exactly when synthetic", _consent_of_synthetic),
    Rule("participants", "consent_confirmed_at", ("synthetic", "consent_confirmed_at"),
         "required unless synthetic", _consent_confirmed),
)


# -- the columns ------------------------------------------------------------------------------
def _count(name: str, meaning: str) -> Column:
    return Column(name, "Int64", meaning, unit="count", dtype="int", min=0, max=MAX_COUNT)


def _counter(name: str, meaning: str, **kw) -> Column:
    return Column(name, "int64", meaning, dtype="int", min=1, max=MAX_COUNT, nullable=False, **kw)


def _study(**kw) -> Column:
    return Column("study", "string", "the study's name", pattern=STUDY_PATTERN, nullable=False,
                  note="1-64 letters, digits, _, ., -, starting with a letter or digit", **kw)


_UTC = ("the harness writes UTC with milliseconds and a Z suffix, e.g. "
        "2026-12-22T06:13:38.863Z")
_RATING_TYPE = "int64 (float64 if continuous or score-only)"
_WEIGHT_TYPE = "int64 (float64 if not weighted per scale)"

TRIALS: tuple[Column, ...] = (
    _study(required=True),
    Column("participant", "string", "the participant's pseudonymous ID", nullable=False,
           required=True,
           note="the protocol's participant_id_pattern (default letters then digits, P01)"),
    _counter("session", "the participant's session number", required=True),
    _counter("block", "block number within the session, in the order the participant did them "
             "(after counterbalancing)", required=True),
    Column("phase", "string", "the block's phase", values=PHASES, nullable=False, required=True),
    Column("condition", "string", "the block's condition", values=CONDITIONS, nullable=False,
           required=True),
    _counter("trial", "trial number within the block", required=True),
    _counter("attempt", "attempt at that trial; an aborted attempt is followed by the next with "
             "the same seed", required=True),
    Column("peg_from", "int64", "index of the left peg the tube starts and ends on", dtype="int",
           min=0, max=MAX_PEG, nullable=False, required=True,
           note="below the protocol's n_left_pegs (0-2 in the shipped protocols)"),
    Column("peg_to", "int64", "index of the right peg the tube is carried to", dtype="int",
           min=0, max=MAX_PEG, nullable=False, required=True,
           note="below the protocol's n_right_pegs"),
    Column("outcome", "string", "how the attempt ended", values=OUTCOMES, nullable=False,
           required=True),
    Column("reason", "string", "why it ended that way", nullable=False, required=True),
    Column("completion_time_s", "float64", "from the first operator motion to the tube seated "
           "and released on its original peg, simulated time, pauses excluded; empty unless "
           "the outcome is success", unit="s", dtype="float", min=0, max=MAX_COMPLETION_TIME_S,
           required=True),
    Column("synthetic", "bool", "whether the participant is synthetic (a simulated operator)",
           dtype="bool", nullable=False, required=True),
    Column("trial_file", "string", "the trial file, relative to the study folder "
           "(trials/PARTICIPANT/sNN-bNN-tNN-aN.trial.zip); empty for an attempt aborted before "
           "its first step", required=True),
    _counter("seq", "the trial's position in the participant's session plan, across blocks (all "
             "attempts of a trial share it)", note="at most the trials in the plan"),
    Column("seed", "int64", "seed of the operator's noise for the trial, from the plan; shared "
           "by its attempts and, within a phase, by the conditions", dtype="int", min=0,
           max=MAX_SEED, nullable=False),
    Column("file_sha256", "string", "SHA-256 of the trial file when its row was committed",
           pattern="[0-9a-f]{64}", note="64 lowercase hex digits"),
    Column("started_at", "string", "when the attempt's start was recorded", dtype="timestamp",
           nullable=False, note=_UTC),
    Column("ended_at", "string", "when the attempt's row was recorded", dtype="timestamp",
           nullable=False, note=_UTC),
    Column("participant_index", "int64", "the participant's counterbalancing index",
           dtype="int", min=0, max=MAX_COUNT, nullable=False),
    _count("drops", "times the held tube ended off every peg and out of the jaws ('drop' "
           "events)"),
    _count("regrasps", "grasp attempts (jaw closings on the tube, 'grasp' or 'grasp_failed' "
           "events) after the first successful grasp of the same half of the task (segments "
           "0-4, 5-8, by the label at the event): pick-ups after a drop or to re-place the tube"),
    _count("orientation_corrections", "movements of the tool that turn it by at least 10 deg "
           "from start to end; a movement is a maximal run of 50 Hz samples with angular speed "
           "above 0.02 rad/s or tip speed above 1 mm/s (pauses up to 0.1 s bridged) in which "
           "the assistance does not override the orientation; the same for every operator"),
    _count("grasp_failures", "jaw closings that did not capture the tube ('grasp_failed' "
           "events)"),
    Column("grasp_orientation_error_rad", "float64", "mean angle between the jaws' approach "
           "axis and the tube axis over the trial's valid grasps", unit="rad", dtype="float",
           min=0, max=math.pi, note="or empty when no grasp was valid"),
    Column("path_length_m", "float64", "length of the tool tip's path (50 Hz samples)",
           unit="m", dtype="float", min=0),
    Column("idle_time_s", "float64", "time after the first motion with the tip slower than "
           "2 mm/s, the jaws slower than 0.05 rad/s and, unless the assistance turns it, the "
           "tool turning slower than 0.05 rad/s (50 Hz samples)", unit="s", dtype="float",
           min=0),
    Column("rcm_error_max_mm", "float64", "worst distance of the shaft from the trocar point",
           unit="mm", dtype="float", min=0),
    Column("assist_fraction", "float64", "fraction of the control steps in which the assistance "
           "overrode the tool's orientation (0 in unassisted and placebo trials)", unit="0-1",
           dtype="float", min=0, max=1),
)

_SCALE_MEANING = {
    "performance": "Performance rating: 0 = Good, 100 = Poor (a low number is good performance)",
}
TLX: tuple[Column, ...] = (
    _study(required=True),
    Column("participant", "string", "the participant's pseudonymous ID", nullable=False,
           required=True),
    _counter("block", "the block the form rates (a block with tlx: true)", required=True),
    Column("condition", "string", "the block's condition (never shown on the form)",
           values=CONDITIONS, nullable=False, required=True),
    *(Column(s, _RATING_TYPE, _SCALE_MEANING.get(s, f"{s.capitalize()} rating, Low (0) to High "
                                                     "(100)"),
             unit="0-100", dtype="float", min=0, max=100, required=True,
             note="on the form's grid: steps of 5 (step5), steps of 1 (step1) or any number "
             "(continuous); empty in a score-only form")
      for s in TLX_SCALES),
    *(Column(w, _WEIGHT_TYPE, f"weight of {w[2:]}: times it was picked in the 15 pairwise "
             "comparisons", unit="count", dtype="int", min=0, max=5, required=True,
             note="the six sum to 15 as 15 pairwise comparisons can; empty unless the form is "
             "weighted per scale")
      for w in TLX_WEIGHTS),
    Column("wwl", "float64", "weighted workload: sum(weight x rating) / 15, or the block's "
           "recorded WWL in a weighted score-only form", unit="0-100", dtype="float", min=0,
           max=100, required=True, note="sum(weight x rating) / 15 within 0.05; empty in a raw "
           "form"),
    Column("raw_tlx", "float64", "raw TLX: the mean of the six ratings, or the block's recorded "
           "score in a raw score-only form", unit="0-100", dtype="float", min=0, max=100,
           required=True, note="the mean of the six ratings within 0.05; empty in a weighted "
           "score-only form"),
    Column("entry", "int64", "which typing of the form: 1, or 2 for the second typing of a paper "
           "form (double data entry)", dtype="int", min=1, max=2, values=("1", "2"),
           nullable=False, required=True),
    Column("synthetic", "bool", "whether the participant is synthetic", dtype="bool",
           nullable=False, required=True),
    _counter("session", "the participant's session number"),
    Column("phase", "string", "the block's phase", values=PHASES, nullable=False),
    Column("source", "string", "how the form was taken: at the prompt, from a paper form typed "
           "into a file, or by the synthetic response model", values=("cli", "file", "model"),
           nullable=False),
    Column("model_output", "bool", "true when the synthetic NASA-TLX response model produced the "
           "form (source = model): a model's output, not a person's answers", dtype="bool",
           nullable=False),
    Column("status", "string", "whether the form counts: confirmed; pending (one paper entry so "
           "far); mismatch (its two entries differ)", values=("confirmed", "pending", "mismatch"),
           nullable=False),
    Column("entered_by", "string", "who entered it: participant, experimenter, model, or the "
           "initials given for a paper form", nullable=False),
    Column("entered_at", "string", "when it was recorded", dtype="timestamp", nullable=False,
           note=_UTC),
    Column(TLX_FORM_COLUMN, "string", "the NASA-TLX form the row was recorded in (the protocol's "
           "protocol.tlx), WEIGHTING-RESOLUTION-RECORD: weighted (15 pairwise comparisons) or raw "
           "(raw TLX); ratings in steps of 5, steps of 1 or continuous; the six ratings (scales) "
           "or only the block's score (score). A table without this column holds "
           f"{DEFAULT_FORM.id} forms", values=FORM_IDS, nullable=False,
           note="one form in a study"),
)

PARTICIPANTS: tuple[Column, ...] = (
    _study(),
    Column("participant", "string", "the participant's pseudonymous ID", nullable=False),
    Column("participant_index", "int64", "the counterbalancing index", dtype="int", min=0,
           max=MAX_COUNT, nullable=False),
    Column("synthetic", "bool", "whether the participant is synthetic", dtype="bool",
           nullable=False),
    Column("consent_method", "string", "how informed consent was confirmed",
           values=CONSENT_METHODS, nullable=False),
    Column("consent_confirmed_at", "string", "when consent was confirmed (empty for a synthetic "
           "participant)", dtype="timestamp", note=_UTC),
    Column("enrolled_at", "string", "when the participant was enrolled", dtype="timestamp",
           nullable=False, note=_UTC),
)

CODEBOOK: dict[str, tuple[Column, ...]] = {"trials": TRIALS, "tlx": TLX,
                                           "participants": PARTICIPANTS}


def participant_field_column(name: str, allowed: Iterable[str], prompt: str = "") -> Column:
    """The participants table's column of a protocol's participant field (empty, or one of its
    allowed values)."""
    allowed = tuple(str(a) for a in allowed)
    return Column(name, "string", f"participant field of the protocol: {prompt or name}",
                  allowed=_one_of(allowed), values=allowed)


def table_columns(table: str, participant_fields: Iterable = ()) -> dict[str, Column]:
    """The codebook's columns of ``table`` by name; for ``participants`` with the protocol's
    participant fields (mappings or objects with ``name``, ``allowed``, ``prompt``)."""
    out = {c.name: c for c in CODEBOOK[table]}
    if table == "participants":
        for f in participant_fields:
            get = f.get if isinstance(f, Mapping) else (lambda k, d=None, f=f: getattr(f, k, d))
            out.setdefault(get("name"), participant_field_column(
                get("name"), get("allowed"), get("prompt") or ""))
    return out


def column(table: str, name: str) -> Column:
    """One column of the codebook (``KeyError`` if it is not described)."""
    return table_columns(table)[name]


def required_columns(table: str) -> tuple[str, ...]:
    """The columns ``study import`` requires of ``table``, in the codebook's order."""
    return tuple(c.name for c in CODEBOOK[table] if c.required)


def rules(table: str, *, scopes: Iterable[str] = ("table",)) -> tuple[Rule, ...]:
    """The rules of ``table`` of the given scopes, in the order they are checked."""
    scopes = tuple(scopes)
    return tuple(r for r in RULES if r.table == table and r.scope in scopes)


def _num(x: float) -> str:
    if x == math.pi:
        return "pi"
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def allowed_words(c: Column, table: Optional[str] = None) -> str:
    """What the codebook says a column allows, in words: from its typed fields, its ``note``
    and the rules reported on it (unless the column gives ``allowed`` itself)."""
    if c.allowed:
        return c.allowed
    if c.values:
        base = _one_of(c.values)
    elif c.dtype in ("int", "float"):
        kind = "whole number" if c.dtype == "int" else "number"
        if c.min is not None and c.max is not None:
            base = f"{kind} {_num(c.min)} .. {_num(c.max)}"
        elif c.min is not None:
            base = f"{kind} >= {_num(c.min)}"
        elif c.max is not None:
            base = f"{kind} <= {_num(c.max)}"
        else:
            base = kind
    elif c.dtype == "bool":
        base = "true, false (also 1, 0, yes, no; any case)"
    elif c.dtype == "timestamp":
        base = "ISO 8601 date and time with its UTC offset (Z or +hh:mm)"
    else:
        base = "text"
    parts = [base + ("" if c.nullable or c.values else ", not empty")]
    if c.note:
        parts.append(c.note)
    parts += [r.text for r in RULES if r.table == table and r.column == c.name]
    if c.nullable and not c.values and not any("empty" in p for p in parts):
        parts.append("or empty")
    return "; ".join(parts)


def codebook(participant_fields: Iterable[Mapping] = (),
             columns: Optional[Mapping[str, Iterable[str]]] = None, *,
             unknown: str = "raise") -> pd.DataFrame:
    """The codebook as a tidy table (one row per column of an exported table).

    Parameters
    ----------
    participant_fields : iterable of mappings
        The protocol's participant fields (``name``, ``prompt``, ``allowed``): each becomes a
        row of the participants table.
    columns : mapping, optional
        ``{table: exported column names}``: keep only those columns, in that order.
    unknown : {"raise", "describe"}
        A column the codebook does not describe raises ``KeyError`` (the harness's own export
        must never write one), or, for an imported table, is listed as kept as imported.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`CODEBOOK_COLUMNS`.
    """
    described = {t: table_columns(t, participant_fields if t == "participants" else ())
                 for t in TABLES}
    rows = []
    for table in TABLES:
        names = list(described[table]) if columns is None else list(columns.get(table, ()))
        for name in names:
            c = described[table].get(name)
            if c is None and unknown == "raise":
                raise KeyError(f"{table}.{name} is not in the codebook")
            if c is None:
                c = Column(name, "as imported", "a column of the imported table, kept as it was; "
                           "not defined by the harness", allowed="as imported")
            rows.append({"table": table, "column": c.name, "type": c.type, "unit": c.unit,
                         "required_by_import": c.required, "meaning": c.meaning,
                         "allowed": allowed_words(c, table)})
    return pd.DataFrame(rows, columns=list(CODEBOOK_COLUMNS))


def to_markdown(book: pd.DataFrame) -> str:
    """The codebook as Markdown: one table per exported table."""
    out = []
    for table in TABLES:
        part = book[book.table == table]
        if part.empty:
            continue
        out += [f"## {table}", "", "| column | type | unit | import | meaning | allowed values |",
                "| --- | --- | --- | --- | --- | --- |"]
        for r in part.itertuples():
            out.append(f"| `{r.column}` | {r.type} | {r.unit} | "
                       f"{'required' if r.required_by_import else ''} | {r.meaning} | "
                       f"{r.allowed} |")
        out.append("")
    return "\n".join(out)


def data_dictionary() -> str:
    """``docs/data-dictionary.md``, generated from :data:`CODEBOOK`."""
    head = ("# Data dictionary\n\n"
            "Generated by `python -m analysis.codebook > docs/data-dictionary.md` from the "
            "codebook (`analysis/codebook.py`) that `study export` also writes beside every "
            "export (`codebook.csv`, `codebook.md`, with the study's own participant fields). "
            "`study export study=NAME` writes `trials`, `tlx` and `participants` into "
            "`studies/NAME/export/` as CSV and Parquet. `study import` requires the columns "
            "marked required and validates every column the codebook defines, when the table "
            "has it, against the allowed values below (`analysis/schema.py` checks them from "
            "the codebook's typed fields and rules), and stores each as its type: a number as "
            "a number, true/false as a flag. Other columns are kept as they are; their names, "
            "like every column name, may not be empty, hold a control character, be longer "
            f"than {MAX_NAME_CHARS} characters or start with =, +, -, @, tab or carriage "
            "return (a spreadsheet would run them as a formula). A cell is at most "
            f"{MAX_CELL_CHARS} characters and a table file at most "
            f"{MAX_TABLE_BYTES // (1024 * 1024)} MiB. Columns are extended, never renamed. "
            "Types are those of the Parquet files (`Int64`: a whole number that may be "
            "missing); in CSV an empty cell is a missing value. The analysis's secondary "
            "outcomes among the optional trial columns are "
            + ", ".join(f"`{c}`" for c in SECONDARY_OUTCOMES) + ". The tlx columns marked "
            "required are those of the default NASA-TLX form; a protocol that declares another "
            "(`protocol.tlx`) needs only the columns its form records (a per-block WWL table: "
            "`study`, `participant`, `block`, `condition`, `wwl`, `entry`, `synthetic`), and "
            "the columns it does not record stay empty. The participants "
            "table also has one column per participant field of the protocol.\n\n")
    return head + to_markdown(codebook())


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(data_dictionary())
