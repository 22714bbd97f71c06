"""The report's results table, in the form journals print, built from the tidy statistics.

One row per outcome (and per comparison when a study has more than two conditions): the
outcome with its unit; M (SD) of the participant values in each condition, over the participants
with both; the difference (condition minus unassisted) with its 95% CI; t(df); the two-sided p;
the Holm-adjusted p; d_z. Cells are text, formatted once here, so the Markdown, HTML and LaTeX
renderings print the same table; the numbers at full precision stay in ``data/statistics.csv``.

:func:`other_tests_table` gives the Wilcoxon, Shapiro-Wilk and mixed-model rows in the same
compact form.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from . import units
from .formatting import format_df, format_number, format_p  # noqa: F401 (format_p: re-exported)
from .labels import measure_heading
from .schema import REFERENCE

#: Decimals of the means, SDs and differences of each measure (others: 2).
MEASURE_DIGITS: dict[str, int] = {"success_rate": 3, "grasp_orientation_error_rad": 3,
                                  "path_length_m": 3}
#: The result columns after the condition means, in order.
RESULT_COLUMNS: tuple[str, ...] = ("Difference [95% CI]", "t(df)", "p", "Holm p", "d_z")
#: LaTeX headers of the result columns (math where a journal sets it).
LATEX_HEADERS: dict[str, str] = {"t(df)": r"$t$($df$)", "p": r"$p$", "Holm p": r"Holm $p$",
                                 "d_z": r"$d_z$", "n": r"$n$"}
_TEST_NAMES = {"wilcoxon": "Wilcoxon signed-rank", "shapiro": "Shapiro-Wilk (differences)",
               "mixedlm": "Linear mixed model"}
_FAMILY_ORDER = {"primary": 0, "secondary": 1, "nonparametric": 2, "assumption": 3,
                 "sensitivity": 4}


def _num(x: float, digits: int = 2) -> str:
    return format_number(x, digits)


def _m_sd(x: np.ndarray, digits: int) -> str:
    if x.size == 0:
        return ""
    sd = x.std(ddof=1) if x.size > 1 else np.nan
    return (format_number(x.mean(), digits)
            + (f" ({format_number(sd, digits)})" if np.isfinite(sd) else ""))


def _pair_values(values: pd.DataFrame, measure: str, comparison: str, reference: str):
    wide, _ = units.paired(values, comparison, reference, measure)
    return wide[reference].to_numpy(float), wide[comparison].to_numpy(float)


def comparison_name(comparison: str) -> str:
    """``assisted - unassisted`` (the statistics table's) as ``assisted vs unassisted``."""
    return " vs ".join(part.strip() for part in str(comparison).split(" - "))


def _compared(comparison: str) -> str:
    return str(comparison).split(" - ")[0].strip()


def _ordered(rows: pd.DataFrame, conditions: list[str]) -> pd.DataFrame:
    """Primary rows first, then by comparison (in condition order) and measure order."""
    measure_order = {m: i
                     for i, m in enumerate(list(units.TRIAL_MEASURES) + list(units.TLX_MEASURES))}
    cond_order = {c: i for i, c in enumerate(conditions)}
    key = pd.DataFrame({
        "fam": rows["family"].map(_FAMILY_ORDER).fillna(9),
        "comp": rows["comparison"].map(lambda c: cond_order.get(_compared(c), 99)),
        "meas": rows["outcome"].map(lambda m: measure_order.get(m, 99)),
    }, index=rows.index)
    return rows.loc[key.sort_values(["comp", "fam", "meas"], kind="stable").index]


def results_table(statistics: pd.DataFrame, values: pd.DataFrame, *,
                  reference: str = REFERENCE) -> pd.DataFrame:
    """The paired t-tests as a journal prints them.

    Parameters
    ----------
    statistics : DataFrame
        The tidy statistics table (:func:`analysis.compare.analyse`).
    values : DataFrame
        The participant values the tests used (``units.VALUE_COLUMNS``); the M (SD) cells are
        over the participants with both conditions, as the test is.
    reference : str
        The reference condition.

    Returns
    -------
    DataFrame
        Text cells. Columns: ``Outcome``; ``Comparison`` (only with more than one comparison);
        ``<reference> M (SD)``; ``<condition> M (SD)`` (``Compared M (SD)`` with several
        comparisons); then :data:`RESULT_COLUMNS`. ``attrs['comparisons']`` lists the
        comparisons in row order.
    """
    t = statistics[statistics["test"] == "paired_t"]
    comps = list(dict.fromkeys(t["comparison"]))
    conditions = units.ordered_conditions([_compared(c) for c in comps])
    t = _ordered(t, conditions)
    several = len(comps) > 1
    ref_col = f"{reference} M (SD)"
    cmp_col = "Compared M (SD)" if several else (f"{_compared(comps[0])} M (SD)" if comps
                                                 else "Compared M (SD)")
    cols = ["Outcome"] + (["Comparison"] if several else []) + [ref_col, cmp_col, *RESULT_COLUMNS]
    rows = []
    for r in t.itertuples(index=False):
        d = MEASURE_DIGITS.get(r.outcome, 2)
        a, b = _pair_values(values, r.outcome, _compared(r.comparison), reference)
        ci = (f"{_num(r.mean_diff, d)} [{_num(r.ci_low, d)}, {_num(r.ci_high, d)}]"
              if np.isfinite(r.ci_low) else _num(r.mean_diff, d))
        row = {"Outcome": measure_heading(r.outcome), "Comparison": comparison_name(r.comparison),
               ref_col: _m_sd(a, d), cmp_col: _m_sd(b, d), "Difference [95% CI]": ci,
               "t(df)": (f"{format_number(r.statistic)} ({format_df(r.df)})"
                         if np.isfinite(r.statistic)
                          else ""),
               "p": format_p(r.p), "Holm p": format_p(r.p_holm), "d_z": _num(r.effect_size)}
        rows.append(row)
    out = pd.DataFrame(rows, columns=cols)
    out.attrs["comparisons"] = comps
    return out


def other_tests_table(statistics: pd.DataFrame) -> pd.DataFrame:
    """The Wilcoxon signed-rank, Shapiro-Wilk and mixed-model rows, compactly.

    Parameters
    ----------
    statistics : DataFrame
        The tidy statistics table.

    Returns
    -------
    DataFrame
        Text cells: ``Outcome``, ``Comparison`` (only with more than one comparison), ``Test``,
        ``n``, ``Estimate [95% CI]`` (the mixed model's fixed effect), ``Statistic``, ``p``,
        ``Holm p``, ``Effect size``.
    """
    s = statistics[statistics["test"].isin(list(_TEST_NAMES))]
    comps = list(dict.fromkeys(statistics["comparison"]))
    conditions = units.ordered_conditions([_compared(c) for c in comps])
    s = _ordered(s, conditions)
    several = len(comps) > 1
    cols = ["Outcome"] + (["Comparison"] if several else []) + [
        "Test", "n", "Estimate [95% CI]", "Statistic", "p", "Holm p", "Effect size"]
    rows = []
    for r in s.itertuples(index=False):
        d = MEASURE_DIGITS.get(r.outcome, 2)
        symbol = {"wilcoxon": "W", "shapiro": "W", "mixedlm": "z"}[r.test]
        if r.test == "mixedlm" and r.df_method in ("containment", "satterthwaite"):
            symbol = f"t({format_df(r.df)})"   # the df the fit used (its df_method)
        stat_digits = {"wilcoxon": 1, "shapiro": 3, "mixedlm": 2}[r.test]
        est = ""
        if r.test == "mixedlm" and np.isfinite(r.mean_diff):
            est = f"{_num(r.mean_diff, d)} [{_num(r.ci_low, d)}, {_num(r.ci_high, d)}]"
        effect = (f"r = {format_number(r.effect_size)}"
                  if r.test == "wilcoxon" and np.isfinite(r.effect_size)
                  else "")
        rows.append({"Outcome": measure_heading(r.outcome),
                     "Comparison": comparison_name(r.comparison),
                     "Test": _TEST_NAMES[r.test], "n": int(r.n), "Estimate [95% CI]": est,
                     "Statistic": (f"{symbol} = {format_number(r.statistic, stat_digits)}"
                                   if np.isfinite(r.statistic) else ""),
                     "p": format_p(r.p), "Holm p": format_p(r.p_holm), "Effect size": effect})
    return pd.DataFrame(rows, columns=cols)
