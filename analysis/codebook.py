"""The codebook of the exported tables: every column of ``trials``, ``tlx`` and ``participants``
with its type, unit, meaning and allowed values.

It is written beside every export (``codebook.csv``, ``codebook.md``) and is the source of
``docs/data-dictionary.md`` (``python -m analysis.codebook``). The required columns are the same
constants the import validates against (:mod:`analysis.schema`), and a test checks that every
column a real export holds is described here, so the codebook, the import and the export cannot
drift apart.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Iterable, Mapping, Optional

import pandas as pd

from contracts.outcomes import KNOWN_REASONS
from contracts.tlx_form import DEFAULT_FORM, FORM_IDS
from analysis.schema import (CONDITIONS, OUTCOMES, PHASES, TLX_COLUMNS, TLX_FORM_COLUMN,
                             TLX_SCALES, TLX_WEIGHTS, TRIAL_COLUMNS, TRIAL_OPTIONAL_COLUMNS)

TABLES = ("trials", "tlx", "participants")
CODEBOOK_COLUMNS = ("table", "column", "type", "unit", "required_by_import", "meaning",
                    "allowed")


@dataclass(frozen=True)
class Column:
    """One column of an exported table."""

    name: str
    type: str
    meaning: str
    unit: str = ""
    allowed: str = ""


def _one_of(values: Iterable[str]) -> str:
    return ", ".join(values)


_REASONS = "; ".join(f"{k}: {_one_of(v)}" for k, v in KNOWN_REASONS.items()) + \
    " (an abort may also carry a reason the experimenter typed)"
_UTC = "ISO 8601, UTC, milliseconds, Z suffix"
_RATING_TYPE = "int64 (float64 if continuous or score-only)"
_WEIGHT_TYPE = "int64 (float64 if not weighted per scale)"

TRIALS: tuple[Column, ...] = (
    Column("study", "string", "the study's name",
           allowed="1-64 letters, digits, _, ., -, starting with a letter or digit"),
    Column("participant", "string", "the participant's pseudonymous ID",
           allowed="the protocol's participant_id_pattern (default letters then digits, P01)"),
    Column("session", "int64", "the participant's session number", allowed=">= 1"),
    Column("block", "int64", "block number within the session, in the order the participant "
           "did them (after counterbalancing)", allowed=">= 1"),
    Column("phase", "string", "the block's phase", allowed=_one_of(PHASES)),
    Column("condition", "string", "the block's condition", allowed=_one_of(CONDITIONS)),
    Column("trial", "int64", "trial number within the block", allowed=">= 1"),
    Column("attempt", "int64", "attempt at that trial; an aborted attempt is followed by the "
           "next with the same seed", allowed=">= 1"),
    Column("peg_from", "int64", "index of the left peg the tube starts and ends on",
           allowed="0 .. n_left_pegs - 1 (0-2 in the shipped protocols)"),
    Column("peg_to", "int64", "index of the right peg the tube is carried to",
           allowed="0 .. n_right_pegs - 1"),
    Column("outcome", "string", "how the attempt ended", allowed=_one_of(OUTCOMES)),
    Column("reason", "string", "why it ended that way", allowed=_REASONS),
    Column("completion_time_s", "float64", "from the first operator motion to the tube seated "
           "and released on its original peg, simulated time, pauses excluded; empty unless "
           "the outcome is success", unit="s", allowed="> 0 or empty"),
    Column("synthetic", "bool", "whether the participant is synthetic (a simulated operator)",
           allowed="true, false"),
    Column("trial_file", "string", "the trial file, relative to the study folder "
           "(trials/PARTICIPANT/sNN-bNN-tNN-aN.trial.zip); empty for an attempt aborted before "
           "its first step"),
    Column("seq", "int64", "the trial's position in the participant's session plan, across "
           "blocks (all attempts of a trial share it)", allowed="1 .. trials in the plan"),
    Column("seed", "int64", "seed of the operator's noise for the trial, from the plan; shared "
           "by its attempts and, within a phase, by the conditions", allowed=">= 0"),
    Column("file_sha256", "string", "SHA-256 of the trial file when its row was committed",
           allowed="64 hex digits, or empty"),
    Column("started_at", "string", "when the attempt's start was recorded", allowed=_UTC),
    Column("ended_at", "string", "when the attempt's row was recorded", allowed=_UTC),
    Column("participant_index", "int64", "the participant's counterbalancing index",
           allowed=">= 0, unique in a study"),
    Column("drops", "Int64", "times the held tube ended off every peg and out of the jaws "
           "('drop' events)", unit="count", allowed="whole number >= 0, or empty"),
    Column("regrasps", "Int64", "grasp attempts (jaw closings on the tube, 'grasp' or "
           "'grasp_failed' events) after the first successful grasp of the same half of the "
           "task (segments 0-4, 5-8, by the label at the event): pick-ups after a drop or to "
           "re-place the tube", unit="count", allowed="whole number >= 0, or empty"),
    Column("orientation_corrections", "Int64", "movements of the tool that turn it by at "
           "least 10 deg from start to end; a movement is a maximal run of 50 Hz samples with "
           "angular speed above 0.02 rad/s or tip speed above 1 mm/s (pauses up to 0.1 s "
           "bridged) in which the assistance does not override the orientation; the same for "
           "every operator", unit="count", allowed="whole number >= 0, or empty"),
    Column("grasp_failures", "Int64", "jaw closings that did not capture the tube "
           "('grasp_failed' events)", unit="count", allowed="whole number >= 0, or empty"),
    Column("grasp_orientation_error_rad", "float64", "mean angle between the jaws' approach "
           "axis and the tube axis over the trial's valid grasps", unit="rad",
           allowed=">= 0, or empty when no grasp was valid"),
    Column("path_length_m", "float64", "length of the tool tip's path (50 Hz samples)",
           unit="m", allowed=">= 0, or empty"),
    Column("idle_time_s", "float64", "time after the first motion with the tip slower than "
           "2 mm/s, the jaws slower than 0.05 rad/s and, unless the assistance turns it, the "
           "tool turning slower than 0.05 rad/s (50 Hz samples)", unit="s",
           allowed=">= 0, or empty"),
    Column("rcm_error_max_mm", "float64", "worst distance of the shaft from the trocar point",
           unit="mm", allowed=">= 0, or empty"),
    Column("assist_fraction", "float64", "fraction of the control steps in which the assistance "
           "overrode the tool's orientation (0 in unassisted and placebo trials)", unit="0-1",
           allowed="0 .. 1, or empty"),
)

_SCALE_MEANING = {
    "performance": "Performance rating: 0 = Good, 100 = Poor (a low number is good performance)",
}
TLX: tuple[Column, ...] = (
    Column("study", "string", "the study's name"),
    Column("participant", "string", "the participant's pseudonymous ID"),
    Column("block", "int64", "the block the form rates (a block with tlx: true)",
           allowed=">= 1"),
    Column("condition", "string", "the block's condition (never shown on the form)",
           allowed=_one_of(CONDITIONS)),
    *(Column(s, _RATING_TYPE, _SCALE_MEANING.get(s, f"{s.capitalize()} rating, Low (0) to High "
                                                     "(100)"),
             unit="0-100", allowed="0 .. 100 on the form's grid: steps of 5 (step5), steps of 1 "
             "(step1) or any number (continuous); empty in a score-only form")
      for s in TLX_SCALES),
    *(Column(w, _WEIGHT_TYPE, f"weight of {w[2:]}: times it was picked in the 15 pairwise "
             "comparisons", unit="count", allowed="0 .. 5; the six sum to 15; empty unless the "
             "form is weighted per scale")
      for w in TLX_WEIGHTS),
    Column("wwl", "float64", "weighted workload: sum(weight x rating) / 15, or the block's "
           "recorded WWL in a weighted score-only form", unit="0-100",
           allowed="0 .. 100; empty in a raw form"),
    Column("raw_tlx", "float64", "raw TLX: the mean of the six ratings, or the block's recorded "
           "score in a raw score-only form", unit="0-100",
           allowed="0 .. 100; empty in a weighted score-only form"),
    Column("entry", "int64", "which typing of the form: 1, or 2 for the second typing of a paper "
           "form (double data entry)", allowed="1, 2"),
    Column("synthetic", "bool", "whether the participant is synthetic", allowed="true, false"),
    Column("session", "int64", "the participant's session number", allowed=">= 1"),
    Column("phase", "string", "the block's phase", allowed=_one_of(PHASES)),
    Column("source", "string", "how the form was taken: at the prompt, from a paper form typed "
           "into a file, or by the synthetic response model", allowed="cli, file, model"),
    Column("model_output", "bool", "true when the synthetic NASA-TLX response model produced the "
           "form (source = model): a model's output, not a person's answers",
           allowed="true, false"),
    Column("status", "string", "whether the form counts: confirmed; pending (one paper entry so "
           "far); mismatch (its two entries differ)", allowed="confirmed, pending, mismatch"),
    Column("entered_by", "string", "who entered it: participant, experimenter, model, or the "
           "initials given for a paper form"),
    Column("entered_at", "string", "when it was recorded", allowed=_UTC),
    Column(TLX_FORM_COLUMN, "string", "the NASA-TLX form the row was recorded in (the protocol's "
           "protocol.tlx), WEIGHTING-RESOLUTION-RECORD: weighted (15 pairwise comparisons) or raw "
           "(raw TLX); ratings in steps of 5, steps of 1 or continuous; the six ratings (scales) "
           "or only the block's score (score). A table without this column holds "
           f"{DEFAULT_FORM.id} forms", allowed=_one_of(FORM_IDS)),
)

PARTICIPANTS: tuple[Column, ...] = (
    Column("study", "string", "the study's name"),
    Column("participant", "string", "the participant's pseudonymous ID"),
    Column("participant_index", "int64", "the counterbalancing index", allowed=">= 0"),
    Column("synthetic", "bool", "whether the participant is synthetic", allowed="true, false"),
    Column("consent_method", "string", "how informed consent was confirmed",
           allowed="prompt, command_line, not_applicable_synthetic"),
    Column("consent_confirmed_at", "string", "when consent was confirmed (empty for a synthetic "
           "participant)", allowed=_UTC),
    Column("enrolled_at", "string", "when the participant was enrolled", allowed=_UTC),
)

CODEBOOK: dict[str, tuple[Column, ...]] = {"trials": TRIALS, "tlx": TLX,
                                           "participants": PARTICIPANTS}
_REQUIRED = {"trials": set(TRIAL_COLUMNS), "tlx": set(TLX_COLUMNS), "participants": set()}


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
    described = {t: {c.name: c for c in cols} for t, cols in CODEBOOK.items()}
    for f in participant_fields:
        described["participants"].setdefault(f["name"], Column(
            f["name"], "string", f"participant field of the protocol: {f.get('prompt') or f['name']}",
            allowed=_one_of(f["allowed"])))
    rows = []
    for table in TABLES:
        names = list(described[table]) if columns is None else list(columns.get(table, ()))
        for name in names:
            c = described[table].get(name)
            if c is None and unknown == "raise":
                raise KeyError(f"{table}.{name} is not in the codebook")
            if c is None:
                c = Column(name, "as imported", "a column of the imported table, kept as it was; "
                           "not defined by the harness")
            rows.append({"table": table, "column": c.name, "type": c.type, "unit": c.unit,
                         "required_by_import": name in _REQUIRED[table], "meaning": c.meaning,
                         "allowed": c.allowed})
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
            "`studies/NAME/export/` as CSV and Parquet; `study import` requires the columns "
            "marked required and checks them (`analysis/schema.py`); other columns are kept as "
            "they are. Columns are extended, never renamed. Types are those of the Parquet "
            "files (`Int64`: a whole number that may be missing); in CSV an empty cell is a missing "
            "value. The optional trial columns that "
            "`study import` checks when present are "
            + ", ".join(f"`{c}`" for c in TRIAL_OPTIONAL_COLUMNS) + ". The tlx columns marked "
            "required are those of the default NASA-TLX form; a protocol that declares another "
            "(`protocol.tlx`) needs only the columns its form records (a per-block WWL table: "
            "`study`, `participant`, `block`, `condition`, `wwl`, `entry`, `synthetic`), and "
            "the columns it does not record stay empty. The participants "
            "table also has one column per participant field of the protocol.\n\n")
    return head + to_markdown(codebook())


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(data_dictionary())
