"""How every number a reader sees is printed: one set of functions for the results table, the
other tables (Markdown, HTML and LaTeX alike, through :func:`format_cell`) and the APA sentences.

- p values as journals print them (:func:`format_p`): ``< .001``, ``.017``, ``1.000``, without
  the leading zero;
- values with fixed decimals (:func:`format_number`), never in scientific notation: a value
  smaller than the last decimal prints as ``0.000`` (a negative zero as ``0.000`` too);
- degrees of freedom (:func:`format_df`): an integer as an integer (``t(4)``), a fractional df
  (Satterthwaite's) to two decimals (``t(4.50)``).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

#: Columns of a table that hold p values (tidy names and the headers a reader sees).
P_COLUMNS: frozenset[str] = frozenset({"p", "p_holm", "Holm p"})


def _finite(x) -> bool:
    try:
        return x is not None and x is not pd.NA and math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def format_p(p) -> str:
    """A p value as journals print it: ``< .001``, ``.017``, ``1.000``; empty when missing."""
    if not _finite(p):
        return ""
    p = float(p)
    if p < 0.001:
        return "< .001"
    s = f"{p:.3f}"
    return s[1:] if s.startswith("0") else s


def format_number(x, digits: int = 2) -> str:
    """``x`` with ``digits`` decimals (never scientific notation; -0.00 prints as 0.00); empty
    when missing."""
    if not _finite(x):
        return ""
    s = f"{float(x):.{digits}f}"
    if s.startswith("-") and float(s) == 0:
        s = s[1:]
    return s


def format_df(df) -> str:
    """Degrees of freedom: an integer as an integer, otherwise two decimals; empty when missing."""
    if not _finite(df):
        return ""
    df = float(df)
    if abs(df - round(df)) < 1e-9:
        return str(int(round(df)))
    return f"{df:.2f}"


def format_cell(value, digits: int = 2, column: str | None = None) -> str:
    """One table cell as every renderer prints it: p columns (:data:`P_COLUMNS`) by
    :func:`format_p`, other floats by :func:`format_number`, integers as integers, flags as
    yes/no, text as it is."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if column in P_COLUMNS:
            return format_p(value)
        return format_number(value, digits)
    return str(value)
