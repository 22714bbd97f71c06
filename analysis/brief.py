"""The report's "Results in brief": one sentence per result, each naming its comparison.

For every condition compared with the reference (``assisted vs unassisted``; under the validity
protocol ``placebo vs unassisted``, ``assisted_oracle vs unassisted``, ``wrong_target vs
unassisted``): the paired t-tests on completion time and workload, the mixed model of
completion times, and the Wilcoxon signed-rank tests on the same two measures, as APA-style
sentences with exact numbers (:func:`analysis.stats.apa`).
"""
from __future__ import annotations

import pandas as pd

from contracts.metrics import PRIMARY_MEASURES

from . import stats, units
from .results_table import comparison_name
from .schema import PRIMARY_COMPARISON, REFERENCE
from .settings import AnalysisSettings

#: The measures the brief reports, in order: the primary outcomes.
BRIEF_MEASURES: tuple[str, ...] = PRIMARY_MEASURES


def _label(comparison: str, measure: str) -> str:
    label = units.measure_label(measure)
    if len(label) > 1 and label[1].islower():
        label = label[0].lower() + label[1:]
    return f"{comparison_name(comparison)}, {label}"


def brief_sentences(statistics: pd.DataFrame, comparisons: list[str], *,
                    reference: str = REFERENCE, measures=BRIEF_MEASURES,
                    settings: AnalysisSettings | None = None) -> list[str]:
    """The results in brief, per comparison.

    Parameters
    ----------
    statistics : DataFrame
        The tidy statistics table.
    comparisons : list of str
        The compared conditions, in order (``design['comparisons']``).
    reference : str
        The reference condition.
    measures : sequence of str
        The measures whose t-test and Wilcoxon test are given.
    settings : AnalysisSettings, optional
        What the analysis ran with (default its defaults): the mixed model's sentence names
        its random structure.

    Returns
    -------
    list of str
        Sentences, each starting with its comparison (``assisted_oracle vs unassisted, ...``).
    """
    settings = settings or AnalysisSettings()
    out = []
    for comp in comparisons:
        label = f"{comp} - {reference}"
        rows = statistics[statistics["comparison"] == label]
        picks = ([("paired_t", m) for m in measures] + [("mixedlm", "completion_time_s")]
                 + [("wilcoxon", m) for m in measures])
        for test, measure in picks:
            r = rows[(rows["test"] == test) & (rows["outcome"] == measure)]
            for row in r.itertuples(index=False):
                out.append(stats.apa(row._asdict(), label=_label(label, measure),
                                     mixed_random=settings.mixed_random))
    return out


def families_sentence(comparisons: list[str], *, reference: str = REFERENCE,
                      workload: str = "WWL") -> str:
    """Which Holm family the brief's t-tests belong to, and the sign of the differences
    (``workload``: the primary workload outcome in words, ``WWL`` or ``raw TLX``)."""
    sign = "differences are condition minus unassisted, so a negative difference means lower " \
           "with that condition."
    if PRIMARY_COMPARISON in comparisons:
        text = ("Primary family (Holm-corrected): the paired t-tests on completion time and "
                f"{workload}, {PRIMARY_COMPARISON} vs {reference}")
        others = [c for c in comparisons if c != PRIMARY_COMPARISON]
        if others:
            text += (f"; the same tests of {', '.join(others)} vs {reference} are in the "
                     "secondary family")
        return text + "; " + sign
    return ("This study has no assisted condition, so its primary family is empty: the paired "
            f"t-tests on completion time and {workload} of every comparison are Holm-corrected "
            "within the secondary family (every paired t-test); " + sign)
