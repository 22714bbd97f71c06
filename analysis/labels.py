"""What the report's tables show as headers: human labels with units, and counts as integers.

The CSV files in a report's ``data/`` keep the tidy identifiers (``p95_ms``, ``frames_read``) so
that programs can read them; the tables a person reads (Markdown, HTML, LaTeX) show the labels
of :data:`COLUMN_LABELS`. Columns that hold counts are integers in both: :func:`integer_counts`
turns a float column of whole numbers (a count that went through a missing value) back into a
nullable integer column, so it prints as ``317``, never ``317.000``.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import pandas as pd

from contracts.metrics import TRIAL_METRICS

from . import units

#: The closed-loop measures of the study's own assisted trials (``study report``), with units.
CLOSED_LOOP_LABELS: dict[str, str] = {
    "frames_read": "Frames read",
    "accuracy": "Online frame accuracy (0-1)",
    "activation_delay_s": "Activation delay (s)",
    "missed_activations": "Missed activations",
    "activations": "Activations",
    "early_activations": "Early activations",
    "false_activations": "False activations",
}

#: The segmentation metrics of ``study evaluate`` (per sequence), with their scales.
SEGMENTATION_LABELS: dict[str, str] = {
    "accuracy": "Accuracy (0-1)",
    "edit": "Edit score (0-100)",
    "f1_10": "F1@10 (0-100)",
    "f1_25": "F1@25 (0-100)",
    "f1_50": "F1@50 (0-100)",
    "transition_precision": "Transition precision (0-1)",
    "transition_recall": "Transition recall (0-1)",
}

#: Tidy identifier -> the header a reader sees. Names not listed (conditions, labels already
#: written for people) are shown as they are.
COLUMN_LABELS: dict[str, str] = {
    "item": "Item", "value": "Value",
    "participant": "Participant", "condition": "Condition", "block": "Block", "trial": "Trial",
    "attempt": "Attempt", "measure": "Measure", "reason": "Reason", "trial_file": "Trial file",
    "change_pct": "Change (%)",
    "participants": "Participants", "trials": "Trials", "success": "Successes",
    "failed": "Failures", "aborted": "Aborted", "success_rate": "Success rate (0-1)",
    "participant_mean_rate": "Mean of participants' rates (0-1)",
    "label": "Measure", "n": "n", "mean": "M", "sd": "SD",
    "alpha": "alpha", "power": "Power", "min_d_z": "Smallest detectable d_z",
    "this_study": "This study", "method": "Method", "decoding": "Decoding", "split": "Split",
    "sequences": "Sequences",
    "module": "Module", "frames": "Frames", "mean_ms": "Mean latency (ms)",
    "sd_ms": "SD (ms)", "median_ms": "Median latency (ms)", "p95_ms": "p95 latency (ms)",
}

#: Columns that hold counts wherever they appear (a report table or a tidy CSV).
COUNT_COLUMNS: frozenset[str] = frozenset(
    {"n", "participants", "trials", "success", "failed", "aborted", "sequences", "frames",
     "session", "block", "trial", "attempt", "peg_from", "peg_to", "seq", "participant_index",
     "n_frames", "n_true_transitions", "n_pred_transitions", "fold", "frames_read",
     "missed_activations", "activations", "early_activations", "false_activations", "entry"}
    | {m for m, unit in TRIAL_METRICS.items() if unit == "count"})


def measure_heading(measure: str) -> str:
    """A measure's name with its unit or scale, as a table shows it.

    Parameters
    ----------
    measure : str
        A tidy measure (``completion_time_s``, ``wwl``, ``drops``, ...).

    Returns
    -------
    str
        E.g. ``Completion time (s)``, ``Success rate (0-1)``, ``NASA-TLX weighted workload
        (WWL, 0-100)``.
    """
    label = units.measure_label(measure)
    unit = units.measure_unit(measure)
    if measure in units.TLX_MEASURES:
        return label[:-1] + ", 0-100)" if label.endswith(")") else f"{label} (0-100)"
    if measure == "success_rate":
        return f"{label} (0-1)"
    return f"{label} ({unit})" if unit else label


def integer_counts(df: pd.DataFrame, columns=None) -> pd.DataFrame:
    """A copy of ``df`` whose count columns of whole numbers are integers.

    Parameters
    ----------
    df : DataFrame
    columns : iterable of str, optional
        The columns to treat as counts (default: those of :data:`COUNT_COLUMNS` present).
        A column with a fractional value is left as it is.

    Returns
    -------
    DataFrame
        Count columns as ``int64``, or the nullable ``Int64`` where a value is missing.
    """
    out = df.copy()
    names = COUNT_COLUMNS if columns is None else set(columns)
    for c in out.columns:
        if c not in names or not pd.api.types.is_numeric_dtype(out[c]) \
                or pd.api.types.is_bool_dtype(out[c]) or pd.api.types.is_integer_dtype(out[c]):
            continue
        x = out[c].to_numpy(dtype=float, na_value=np.nan)
        ok = np.isfinite(x)
        if not np.array_equal(x[ok], np.round(x[ok])):
            continue
        out[c] = out[c].astype("int64" if ok.all() else "Int64")
    return out


def present(df: pd.DataFrame, labels: Mapping[str, str] | None = None) -> pd.DataFrame:
    """The table a reader sees: count columns as integers, headers relabelled.

    Parameters
    ----------
    df : DataFrame
        A report table with tidy column names.
    labels : mapping, optional
        Headers for this table, over :data:`COLUMN_LABELS`.

    Returns
    -------
    DataFrame
        The same rows; columns renamed (names without a label unchanged).
    """
    names = {**COLUMN_LABELS, **(labels or {})}
    return integer_counts(df).rename(columns=lambda c: names.get(c, c))


def relabel_digits(digits: int | Mapping[str, int], labels: Mapping[str, str] | None = None
                   ) -> int | dict[str, int]:
    """``digits`` keyed by tidy names, keyed by the headers :func:`present` gives instead."""
    if not isinstance(digits, Mapping):
        return digits
    names = {**COLUMN_LABELS, **(labels or {})}
    return {names.get(k, k): v for k, v in digits.items()}
