"""The report's tables, as DataFrames, and their renderers (Markdown, booktabs LaTeX, CSV).

The per-participant tables follow the seed's Table III (completion time) and Table IV (WWL): one
row per participant, one column per condition, the participant's mean of successful test trials
(or of their TLX forms), and a final "All" row. The "All" row is always computed, as the mean of the
participant means over the participants who have every condition shown; it is never copied from
anywhere (the seed's own printed Table III "All" row, 62.5 / 53.9, is not the mean of its rows,
63.55 / 53.75). ``change_pct`` is 100 x (comparison - reference) / reference, per participant and,
in the "All" row, of the two "All" means (so -15.4 for the seed's Table III).

Values stay in their units (seconds, 0-1 rates); the renderers only round for display. CSV keeps
full precision.
"""
from __future__ import annotations

from typing import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from . import units
from .formatting import format_cell
from .schema import PRIMARY_COMPARISON, REFERENCE

ALL = "All"


def condition_table(values: pd.DataFrame, *, measure: str | None = None,
                    conditions: list[str] | None = None, reference: str = REFERENCE,
                    comparison: str = PRIMARY_COMPARISON) -> pd.DataFrame:
    """Participant x condition table of a long table of participant values (units.VALUE_COLUMNS;
    ``measure`` selects one), with an "All" row and ``change_pct``. Columns: ``participant``, the
    conditions, ``change_pct`` (when both reference and comparison are present). ``attrs['n_all']``
    is the number of participants the "All" row averages."""
    v = values if measure is None else values[values["measure"] == measure]
    conditions = conditions or units.ordered_conditions(v["condition"])
    wide = v.pivot_table(index="participant", columns="condition", values="value", aggfunc="first")
    wide = wide.reindex(columns=conditions)
    wide.columns.name = None
    complete = wide.dropna()
    all_row = complete.mean() if len(complete) else pd.Series(np.nan, index=conditions)
    out = pd.concat([wide, pd.DataFrame([all_row], index=[ALL])])
    if reference in conditions and comparison in conditions:
        out["change_pct"] = 100.0 * (out[comparison] - out[reference]) / out[reference]
    out.index.name = "participant"
    out = out.reset_index()
    out.attrs["n_all"] = int(len(complete))
    return out


def completion_time_table(trials: pd.DataFrame, phase: str | None = "test", **kw) -> pd.DataFrame:
    """Table III: mean completion time (s) of successful trials per participant and condition."""
    return condition_table(units.trial_values(trials, "completion_time_s", phase), **kw)


def tlx_table(tlx: pd.DataFrame, measure: str = "wwl", **kw) -> pd.DataFrame:
    """Table IV (``measure="wwl"``), or the same for ``raw_tlx`` or one subscale."""
    return condition_table(units.tlx_values(tlx, measure), **kw)


def success_table(trials: pd.DataFrame, phase: str | None = "test") -> pd.DataFrame:
    """Per condition: participants, trials by outcome, ``success_rate`` = successes / (successes +
    failures), 0-1 (aborted trials say nothing about the condition and are left out), and
    ``participant_mean_rate``, the mean of the participants' rates."""
    df = trials if phase is None else trials[trials["phase"] == phase]
    rates = units.trial_values(trials, "success_rate", phase)
    rows = []
    for c in units.ordered_conditions(df["condition"]):
        d = df[df["condition"] == c]
        k = d["outcome"].value_counts()
        s, f, a = int(k.get("success", 0)), int(k.get("failed", 0)), int(k.get("aborted", 0))
        r = rates.loc[rates["condition"] == c, "value"]
        rows.append(dict(condition=c, participants=int(d["participant"].nunique()),
                         trials=int(len(d)), success=s, failed=f, aborted=a,
                         success_rate=s / (s + f) if s + f else np.nan,
                         participant_mean_rate=float(r.mean()) if len(r) else np.nan))
    return pd.DataFrame(rows, columns=["condition", "participants", "trials", "success", "failed",
                                       "aborted", "success_rate", "participant_mean_rate"])


def summary_table(values: pd.DataFrame, measures: list[str] | None = None) -> pd.DataFrame:
    """Per measure and condition: participants (n), mean and SD of the participant values, long
    form with columns measure, label, unit, condition, n, mean, sd."""
    measures = measures or list(dict.fromkeys(values["measure"]))
    rows = []
    for m in measures:
        v = values[values["measure"] == m]
        for c in units.ordered_conditions(v["condition"]):
            x = v.loc[v["condition"] == c, "value"].astype(float)
            rows.append(dict(measure=m, label=units.measure_label(m), unit=units.measure_unit(m),
                             condition=c, n=int(len(x)), mean=float(x.mean()) if len(x) else np.nan,
                             sd=float(x.std(ddof=1)) if len(x) > 1 else np.nan))
    return pd.DataFrame(rows, columns=["measure", "label", "unit", "condition", "n", "mean", "sd"])


def secondary_table(trials: pd.DataFrame, phase: str | None = "test") -> pd.DataFrame:
    """Secondary trial outcomes per condition (drops, regrasps, grasp orientation error, path
    length: whichever optional columns of the trials table are present; see units for which
    trials each uses). Empty (with its columns) when none is present."""
    from .schema import TRIAL_OPTIONAL_COLUMNS

    ms = [c for c in TRIAL_OPTIONAL_COLUMNS if c in trials.columns and trials[c].notna().any()]
    vals = [units.trial_values(trials, m, phase) for m in ms]
    if not vals:
        return summary_table(pd.DataFrame(columns=list(units.VALUE_COLUMNS)), [])
    return summary_table(pd.concat(vals, ignore_index=True), ms)


def tlx_summary_table(tlx: pd.DataFrame) -> pd.DataFrame:
    """WWL, raw TLX and each subscale per condition (mean, SD over participants): those the
    table's NASA-TLX form records."""
    forms, _ = units.tlx_forms(tlx)
    present = units.tlx_measures_present(tlx) or list(units.TLX_MEASURES)
    vals = [units.tlx_values(forms, m, collapse=False) for m in present]
    return summary_table(pd.concat(vals, ignore_index=True), present)


#: Per-sequence columns that are bookkeeping, not segmentation metrics.
_NOT_METRICS = ("fold", "n_frames", "n_true_transitions", "n_pred_transitions")


def accuracy_table(per_sequence: pd.DataFrame, by: str | Sequence[str] = "split") -> pd.DataFrame:
    """Segmentation accuracy like the seed's Table I: mean and SD over sequences of every numeric
    metric column (accuracy 0-1; edit and F1 0-100), per ``by`` group (e.g. training / testing,
    or method x decoding x split when several methods were scored)."""
    keys = [by] if isinstance(by, str) else list(by)
    metrics = [c for c in per_sequence.columns if c not in keys and c not in _NOT_METRICS
               and pd.api.types.is_numeric_dtype(per_sequence[c])]
    rows = []
    for g, d in per_sequence.groupby(keys, sort=False):
        g = g if isinstance(g, tuple) else (g,)
        row = {**dict(zip(keys, g)), "sequences": int(len(d))}
        for m in metrics:
            row[f"{m}_mean"] = float(d[m].mean())
            row[f"{m}_sd"] = float(d[m].std(ddof=1)) if len(d) > 1 else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def latency_long(latency: pd.DataFrame) -> pd.DataFrame:
    """Per-frame module times as long (``module``, ``time_s``). Accepts that form or a wide one
    with one numeric column per module in seconds (a ``_s`` suffix is dropped from the name)."""
    if {"module", "time_s"} <= set(latency.columns):
        return latency[["module", "time_s"]].copy()
    cols = [c for c in latency.columns
            if pd.api.types.is_numeric_dtype(latency[c]) and c != "frame"]
    long = latency[cols].melt(var_name="module", value_name="time_s")
    long["module"] = long["module"].str.removesuffix("_s")
    return long


def latency_table(latency: pd.DataFrame) -> pd.DataFrame:
    """Online time per frame by module like the seed's Table II, in milliseconds: mean, SD, median
    and 95th percentile per module, and a "total" row (the per-frame sum when the input is wide,
    else the sum of the module means)."""
    long = latency_long(latency)
    rows = []
    for m, d in long.groupby("module", sort=False):
        x = d["time_s"].to_numpy(float) * 1e3
        rows.append(dict(module=m, frames=int(x.size), mean_ms=x.mean(),
                         sd_ms=x.std(ddof=1) if x.size > 1 else np.nan,
                         median_ms=float(np.median(x)), p95_ms=float(np.percentile(x, 95))))
    wide = not ({"module", "time_s"} <= set(latency.columns))
    if wide:
        cols = [c for c in latency.columns
                if pd.api.types.is_numeric_dtype(latency[c]) and c != "frame"]
        tot = latency[cols].sum(axis=1).to_numpy(float) * 1e3
        rows.append(dict(module="total", frames=int(tot.size), mean_ms=tot.mean(),
                         sd_ms=tot.std(ddof=1) if tot.size > 1 else np.nan,
                         median_ms=float(np.median(tot)), p95_ms=float(np.percentile(tot, 95))))
    else:
        rows.append(dict(module="total", frames=pd.NA, mean_ms=sum(r["mean_ms"] for r in rows),
                         sd_ms=np.nan, median_ms=np.nan, p95_ms=np.nan))
    out = pd.DataFrame(rows,
                       columns=["module", "frames", "mean_ms", "sd_ms", "median_ms", "p95_ms"])
    out["frames"] = out["frames"].astype("Int64")
    return out


def mean_sd_table(table: pd.DataFrame, metrics: Sequence[str], labels: dict[str, str] | None = None,
                  digits: int | dict = 3) -> pd.DataFrame:
    """A table of ``<metric>_mean`` and ``<metric>_sd`` columns with one text column of "M (SD)"
    per metric, as journals print it (the caption says M (SD)); other columns are kept in front.

    Parameters
    ----------
    table : DataFrame
        E.g. :func:`accuracy_table`'s.
    metrics : sequence of str
        The metrics to show, in order (those without a ``_mean`` column are skipped).
    labels : dict, optional
        Metric -> header; default: the metric's name.
    digits : int or dict
        Decimals (per metric when a dict; 3 otherwise).

    Returns
    -------
    DataFrame
    """
    labels = labels or {}
    shown = [m for m in metrics if f"{m}_mean" in table.columns]
    keys = [c for c in table.columns if not any(c in (f"{m}_mean", f"{m}_sd") for m in shown)
            and not c.endswith(("_mean", "_sd"))]
    out = table[keys].copy()
    for m in shown:
        d = digits.get(m, 3) if isinstance(digits, dict) else digits
        mean = table[f"{m}_mean"].to_numpy(float)
        sd = (table[f"{m}_sd"].to_numpy(float) if f"{m}_sd" in table.columns
              else np.full(len(table), np.nan))
        out[labels.get(m, m)] = [
            "" if not np.isfinite(a) else f"{a:.{d}f}" + (f" ({b:.{d}f})" if np.isfinite(b) else "")
            for a, b in zip(mean, sd)]
    return out


# ----------------------------------------------------------------------------- renderers

def is_numeric_column(series: pd.Series) -> bool:
    """Whether a column is set right-aligned: numbers, or text cells that are numbers
    (``-8.13 [-10.99, -5.27]``, ``< .001``, ``57.99 (3.10)``)."""
    if pd.api.types.is_numeric_dtype(series) and not pd.api.types.is_bool_dtype(series):
        return True
    s = series.dropna().astype(str)
    s = s[s != ""]
    return len(s) > 0 and bool(s.str.match(r"[-<.\d]").all())


def _cells(df: pd.DataFrame, digits: int | dict) -> list[list[str]]:
    """Every cell as text, by :func:`analysis.formatting.format_cell` (p columns as ``< .001``,
    values with fixed decimals), for the Markdown, HTML and LaTeX renderings alike."""
    dg = (lambda c: digits.get(c, 2)) if isinstance(digits, dict) else (lambda c: digits)
    cols = [str(c) for c in df.columns]
    return [[format_cell(v, dg(c), c) for c, v in zip(cols, row)]
            for row in df.itertuples(index=False)]


def to_markdown(df: pd.DataFrame, digits: int | dict = 2) -> str:
    """A GitHub-flavoured Markdown table; numbers right-aligned, rounded to ``digits`` (an int or
    a column -> digits dict)."""
    head = [str(c) for c in df.columns]
    body = _cells(df, digits)

    def esc(s):
        return s.replace("|", "\\|")

    align = ["---:" if is_numeric_column(df[c]) else ":---" for c in df.columns]
    lines = ["| " + " | ".join(esc(h) for h in head) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(esc(x) for x in r) + " |" for r in body]
    return "\n".join(lines) + "\n"


_LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                  "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                  "^": r"\textasciicircum{}",
                  # the default (OT1) font encoding has no <, > or | in text: set them as math
                  "<": r"$<$", ">": r"$>$", "|": r"$|$"}


def latex_escape(s: str) -> str:
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in str(s))


#: What a document that inputs the report's tables needs in its preamble.
LATEX_PACKAGES: tuple[str, ...] = ("booktabs", "graphicx")
#: Most rows of one LaTeX tabular: a longer table is split into parts of at most this many rows
#: (each with the header, the parts after the first captioned "continued"), so that every part
#: fits a page.
LONG_TABLE_ROWS = 40


def to_latex(df: pd.DataFrame, caption: str | None = None, label: str | None = None,
             digits: int | dict = 2, headers: dict[str, str] | None = None) -> str:
    """A booktabs table (``\\toprule``/``\\midrule``/``\\bottomrule``) that fits the text
    width: a tabular wider than ``\\linewidth`` is scaled down to it (``\\resizebox``), a
    narrower one is left at its size. The including document needs ``\\usepackage{booktabs}``
    and ``\\usepackage{graphicx}`` (:data:`LATEX_PACKAGES`). It is wrapped in a ``table`` float
    when a caption or label is given. A table of more than :data:`LONG_TABLE_ROWS` rows (a
    large study's per-participant table) is split into parts of near-equal size, each a tabular
    of its own with the header (in a float of its own, captioned "(continued)" after the first),
    so that each fits a page. An "All" row gets a rule above.

    Parameters
    ----------
    df : DataFrame
    caption, label : str, optional
    digits : int or dict
        Decimals (per column when a dict).
    headers : dict, optional
        Column -> header as LaTeX source (e.g. ``{"d_z": "$d_z$"}``); other headers are escaped.

    Returns
    -------
    str
    """
    headers = headers or {}
    spec = "".join("r" if is_numeric_column(df[c]) else "l" for c in df.columns)
    head = " & ".join(headers.get(c, latex_escape(c)) for c in df.columns)
    note = "% needs \\usepackage{" + ",".join(LATEX_PACKAGES) + "}\n"
    rows = _cells(df, digits)
    parts = max(1, -(-len(rows) // LONG_TABLE_ROWS))
    size = -(-len(rows) // parts) if rows else 0
    chunks = [rows[i:i + size] for i in range(0, len(rows), size)] if rows else [[]]
    return note + "\n".join(
        _tabular(chunk, spec, head, caption if k == 0 or caption is None else
                 f"{caption} (continued)", label if k == 0 else None,
                 float_=caption is not None or label is not None, last=k == len(chunks) - 1)
        for k, chunk in enumerate(chunks))


def _tabular(rows: list, spec: str, head: str, caption: str | None, label: str | None, *,
             float_: bool, last: bool) -> str:
    """One tabular of :func:`to_latex`, scaled to the text width, in a float when captioned."""
    lines = [r"\resizebox{\ifdim\width>\linewidth\linewidth\else\width\fi}{!}{%",
             rf"\begin{{tabular}}{{@{{}}{spec}@{{}}}}", r"\toprule", head + r" \\", r"\midrule"]
    for row in rows:
        if row and row[0] == ALL:
            lines.append(r"\midrule")
        lines.append(" & ".join(latex_escape(x) for x in row) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}}"]
    body = "\n".join(lines)
    if not float_:
        return body + ("\n" if last else "\n\\par\\medskip\n")
    parts = [r"\begin{table}[tbp]", r"\centering"]
    if caption:
        parts.append(rf"\caption{{{latex_escape(caption)}}}")
    if label:
        parts.append(rf"\label{{{label}}}")
    return "\n".join(parts + [body, r"\end{table}"]) + "\n"


def to_csv(df: pd.DataFrame, path: str | Path) -> Path:
    """Full-precision CSV without the index; returns the path."""
    path = Path(path)
    df.to_csv(path, index=False)
    return path
