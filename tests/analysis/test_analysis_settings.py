"""What the analysis decided travels as data: the settings (``AnalysisSettings``) to every
sentence, table and caption, and per fit the df used (``df_method``, ``df_fallback_reason``).
The methods text is composed for every inference x random structure x study size (too small to
fit included) and each sentence is checked against the settings and the rows; fractional df
print to two decimals; a single condition with the cell term is refused; the balanced model is
the paired t-test only while the cell variance is positive; every table prints p and values
with one formatter."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import methods, report, stats, tables, units
from analysis.brief import brief_sentences
from analysis.compare import analyse
from analysis.formatting import format_cell, format_df, format_p
from analysis.render import Table, to_html_doc
from analysis.results_table import other_tests_table, results_table
from analysis.schema import validate_trials
from analysis.settings import AnalysisSettings
from analysis_testdata import trial_row

DOCS = Path(__file__).resolve().parents[2] / "docs" / "analysis.md"


def counterbalanced(n: int, seed: int = 0) -> pd.DataFrame:
    """``n`` participants in AB/BA order, 3 trials per condition (n = 2: the cell df is 0)."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        order = ("unassisted", "assisted") if i % 2 == 0 else ("assisted", "unassisted")
        base = rng.normal(50, 5)
        for b, c in enumerate(order, 1):
            eff = -5 + rng.normal(0, 3) if c == "assisted" else 0.0
            rows += [trial_row(f"P{i}", b, c, t, base + eff + rng.normal(0, 2)) for t in (1, 2, 3)]
    return validate_trials(pd.DataFrame(rows))


def modelled(t: pd.DataFrame) -> pd.DataFrame:
    """Trials as the analysis gives them to the mixed model (session_index, order)."""
    t = units.add_trial_indices(t)
    return t.assign(order=t.participant.map(units.condition_order(t, "test")))


def _sentences(text: str) -> list[str]:
    return [s for s in text.replace("; ", ". ").split(". ") if s]


@pytest.mark.parametrize("inference,random,n", list(itertools.product(
    stats.MIXED_INFERENCE, stats.MIXED_RANDOM, (1, 2, 3, 6))))
def test_the_methods_say_what_the_settings_and_the_fits_did(inference, random, n):
    a = analyse(counterbalanced(n), None, mixed_inference=inference, mixed_random=random)
    st = a.settings
    assert (st.mixed_inference, st.mixed_random) == (inference, random)
    rows = a.statistics[a.statistics.test == "mixedlm"]
    text = methods.methods_paragraphs(counterbalanced(n), conditions=a.design["conditions"],
                                      settings=st, has_tlx=False, statistics=a.statistics,
                                      versions={"Python": "3"})[1]
    level = "participant x condition cells" if random == "participant_condition" else "trials"
    # the random structure
    if random == "participant_condition":
        assert "random intercepts per participant and per participant x condition" in text
    else:
        assert ("a random intercept per participant," in text
                and "per participant x condition" not in text)
    # the inference
    said = [s for s in _sentences(text) if "its condition effect was tested" in s]
    assert len(said) == 1
    if inference == "wald_z":
        assert "Wald z" in said[0] and "Satterthwaite" not in text and "t on the" not in said[0]
    elif inference == "containment_t":
        assert f"t on the degrees of freedom of the {level}" in said[0]
        assert "Wald" not in text and "Satterthwaite" not in text
    else:
        assert "t on Satterthwaite's degrees of freedom" in said[0] and "Wald" not in text
        # where they cannot be computed
        assert f"on the degrees of freedom of the {level}" in text
    # each fit: the df it used is a column, consistent with the settings
    for r in rows.itertuples():
        if not np.isfinite(r.mean_diff):
            assert r.df_method == "" and r.note.startswith("not fitted")
            continue
        allowed = {"wald_z": {"wald_z"}, "containment_t": {"containment"},
                   "satterthwaite_t": {"satterthwaite", "containment"}}[inference]
        assert r.df_method in allowed
        assert ((r.df_fallback_reason != "")
                == (inference == "satterthwaite_t" and r.df_method == "containment"))
        if r.df_method == "wald_z":
            assert np.isnan(r.df) and "Wald z" in r.note
        elif np.isfinite(r.p):
            assert r.note.count(f"t({format_df(r.df)})") == 1
    # what the fits did is said from the columns
    fitted = rows.mean_diff.notna()
    assert ("could not be fitted" in text) == bool((~fitted).any())
    untested = fitted & rows.p.isna()
    assert ("without a test or CI" in text) == bool(untested.any())
    fell = rows.df_fallback_reason != ""
    assert ("Satterthwaite's degrees of freedom could not be computed" in text) == bool(fell.any())
    # the tables and the brief agree with the rows' df_method
    other = other_tests_table(a.statistics)
    for cell, r in zip(other[other.Test == "Linear mixed model"].Statistic, rows.itertuples()):
        if cell:
            assert cell.startswith("z = ") == (r.df_method == "wald_z")
            if r.df_method != "wald_z":
                assert cell.startswith(f"t({format_df(r.df)}) = ")
    brief = [s for s in brief_sentences(a.statistics, a.design["comparisons"], settings=st)
             if "linear mixed model" in s]
    words = stats.RANDOM_WORDS[random]
    assert all(f"(linear mixed model, {words})" in s for s in brief)
    assert (random in report.mixed_caption(st)
            or stats.RANDOM_WORDS[random] in report.mixed_caption(st))


def test_a_two_participant_report_says_the_tests_it_ran(tmp_path):
    """The issue's case: two participants, default settings (t on the cell df, 0 here): the
    methods no longer say Wald z, and the row says no test rather than t(0)."""
    md = report.write_report(tmp_path / "r", counterbalanced(2), None, {}).read_text()
    methods_text = md[md.index("## Methods"):md.index("## Results in brief")]
    assert "Wald" not in methods_text
    assert "t on the degrees of freedom of the participant x condition cells" in methods_text
    assert "left no degrees of freedom for a t" in methods_text
    assert "t(0)" not in md
    stats_csv = pd.read_csv(tmp_path / "r" / "data" / "statistics.csv", keep_default_na=False)
    row = stats_csv[stats_csv.test == "mixedlm"].iloc[0]
    assert row.df_method == "containment" and float(row.df) == 0 and row.p == ""
    assert not hasattr(report, "_mixed_inference") and not hasattr(report, "_mixed_random")


def test_the_settings_are_frozen_and_checked():
    st = AnalysisSettings()
    with pytest.raises(Exception):
        st.mixed_random = "participant"  # type: ignore[misc]
    with pytest.raises(ValueError, match="mixed_inference='t'"):
        AnalysisSettings(mixed_inference="t")
    with pytest.raises(ValueError, match="random='slope'"):
        AnalysisSettings(mixed_random="slope")
    assert st.primary_outcomes == ("completion_time_s", "wwl")


# -- item 2: notes, docs, df printing, refusing a single condition ------------------------------

def test_where_satterthwaite_cannot_be_computed_the_note_and_columns_say_so():
    a = analyse(counterbalanced(3), None, mixed_inference="satterthwaite_t")
    r = a.statistics[a.statistics.test == "mixedlm"].iloc[0]
    assert r.df_method == "containment" and "not negative definite" in r.df_fallback_reason
    assert "boundary 0" in r.df_fallback_reason
    assert ("Satterthwaite's df could not be computed" in r.note
            and ", Satterthwaite df" not in r.note)
    assert r.df == stats.mixed_fit(modelled(counterbalanced(3))).df
    ok = analyse(counterbalanced(6), None, mixed_inference="satterthwaite_t")
    r6 = ok.statistics[ok.statistics.test == "mixedlm"].iloc[0]
    if r6.df_method == "satterthwaite":
        assert r6.df_fallback_reason == "" and f"t({format_df(r6.df)}), Satterthwaite df" in r6.note


def test_a_fractional_df_prints_to_two_decimals_and_an_integer_as_an_integer():
    assert format_df(4.497) == "4.50" and format_df(4.0) == "4" and format_df(np.nan) == ""
    base = stats.paired_ttest([1.0, 2.0, 4.0, 3.0, 7.0], [2.0, 2.5, 5.0, 5.0, 7.5],
                              outcome="completion_time_s")
    row = base.iloc[0].to_dict()
    assert "t(4) = " in stats.apa(row)
    row["df"] = 4.497
    assert "t(4.50) = " in stats.apa(row) and "t(4) = " not in stats.apa(row)
    values = pd.DataFrame([dict(participant=f"P{i}", condition=c, measure="completion_time_s",
                                value=v, n=1)
                           for i, (u, b) in enumerate(zip([1.0, 2.0, 4.0, 3.0, 7.0],
                                                          [2.0, 2.5, 5.0, 5.0, 7.5]))
                           for c, v in (("unassisted", u), ("assisted", b))])
    frac = base.assign(df=4.497)
    assert results_table(frac, values)["t(df)"].iloc[0].endswith("(4.50)")
    mixed = stats.mixed_model(modelled(counterbalanced(6)), inference="satterthwaite_t")
    mixed = mixed.assign(df=4.497, df_method="satterthwaite")
    assert other_tests_table(mixed).Statistic.iloc[0].startswith("t(4.50) = ")
    assert "t(4.50) = " in stats.apa(mixed.iloc[0], mixed_random="participant_condition")


def test_a_single_condition_with_the_cell_term_is_refused_with_its_reason():
    t = counterbalanced(4)
    one = t[t.condition == "unassisted"].assign(session_index=lambda d: range(len(d)), order="u")
    fit = stats.mixed_fit(one)
    assert isinstance(fit, str) and fit.startswith("not fitted: ") and "\n" not in fit
    assert "at least two conditions" in fit and "only unassisted" in fit
    assert not isinstance(stats.mixed_fit(one, random="participant"), str)


def _balanced(seed: int, slope_sd: float, noise: float) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(6):
        base, eff = rng.normal(50, 5), -5 + rng.normal(0, slope_sd)
        for c in ("unassisted", "assisted"):
            rows += [dict(participant=f"P{i}", condition=c, session_index=0, order="u>a",
                          completion_time_s=base + (eff if c == "assisted" else 0)
                          + rng.normal(0, noise))
                     for _ in range(4)]
    return pd.DataFrame(rows)


def test_the_balanced_model_is_the_paired_t_only_while_the_cell_variance_is_positive():
    for seed, slope_sd, noise, equal in ((0, 3.0, 1.0, True), (2, 0.1, 8.0, False)):
        df = _balanced(seed, slope_sd, noise)
        fit = stats.mixed_fit(df)
        mixed = stats.mixed_model(df).iloc[0]
        means = df.groupby(["participant", "condition"]).completion_time_s.mean().unstack()
        paired = stats.paired_ttest(means.unassisted, means.assisted).iloc[0]
        assert (fit.omega2 > 0) == equal
        assert (abs(mixed.statistic - paired.statistic) < 1e-6) == equal
    docs = " ".join(DOCS.read_text().split())
    assert "exactly the paired t-test of the participants' cell means while the participant x " \
           "condition variance is estimated above 0" in docs


# -- item 5: one formatter for every table ------------------------------------------------------

def test_every_table_prints_p_and_values_as_the_results_table_does():
    df = pd.DataFrame({"measure": ["grasp_orientation_error_rad"], "mean": [0.1234],
                       "sd": [4.27e-06], "p": [4.27e-06], "p_holm": [0.0172], "n": [4]})
    md = tables.to_markdown(df, 3)
    tex = tables.to_latex(df, digits=3)
    html = to_html_doc([Table(df, "t", 3)], "t")
    for text in (md, tex, html):
        assert "e-06" not in text and "4.27" not in text
        assert "0.123" in text and "0.000" in text and ".017" in text and "0.017" not in text
    assert "< .001" in md and "&lt; .001" in html and "$<$ .001" in tex
    assert format_cell(-0.0001, 3) == "0.000" and format_p(0.0172) == ".017"
