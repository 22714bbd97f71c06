"""Every statistic against an independent computation: scipy called directly, numpy by hand, or
numbers worked out on paper (in the comments)."""
from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from analysis import stats
from analysis.schema import STATISTICS_COLUMNS, STATISTICS_EXTRA_COLUMNS
from analysis_testdata import SEED_TIME

U = np.array([v[0] for v in SEED_TIME.values()])  # 57.9 65.5 65.0 65.8
A = np.array([v[1] for v in SEED_TIME.values()])  # 49.6 48.8 57.8 58.8


def test_columns_exact():
    for df in (stats.paired_ttest(U, A), stats.wilcoxon(U, A), stats.shapiro(U, A)):
        assert tuple(df.columns) == STATISTICS_COLUMNS + STATISTICS_EXTRA_COLUMNS + stats.DF_COLUMNS
        assert len(df) == 1


def test_paired_t_by_hand_on_seed_table_iii():
    r = stats.paired_ttest(U, A, outcome="completion_time_s", family="primary").iloc[0]
    # diffs -8.3 -16.7 -7.2 -7.0: mean -9.8; SS of deviations 64.46, SD sqrt(64.46/3)
    sd = math.sqrt(64.46 / 3)
    assert r.mean_diff == pytest.approx(-9.8)
    assert r.mean_unassisted == pytest.approx(63.55) and r.mean_assisted == pytest.approx(53.75)
    assert r.statistic == pytest.approx(-9.8 / (sd / 2))
    assert r.df == 3 and r.n == 4
    assert r.effect_size == pytest.approx(-9.8 / sd)
    assert r.effect_size == pytest.approx(r.statistic / math.sqrt(4))  # d_z = t / sqrt(n)
    assert r.effect_name == "d_z"
    ref = sps.ttest_rel(A, U)
    assert r.statistic == pytest.approx(ref.statistic) and r.p == pytest.approx(ref.pvalue)
    ci = ref.confidence_interval(0.95)
    assert (r.ci_low, r.ci_high) == pytest.approx((ci.low, ci.high))
    q = 3.182446305284263  # t(.975, 3)
    assert (r.ci_low == pytest.approx(-9.8 - q * sd / 2)
            and r.ci_high == pytest.approx(-9.8 + q * sd / 2))
    assert r.comparison == "assisted - unassisted"


def test_paired_t_degenerate_inputs():
    assert stats.paired_ttest([1.0], [2.0]).iloc[0].note == "n < 2: no test"
    r = stats.paired_ttest([1.0, 2.0, 3.0], [2.0, 3.0, 4.0]).iloc[0]
    assert np.isnan(r.p) and "all differences are equal" in r.note and r.mean_diff == 1.0
    assert stats.paired_ttest([], []).iloc[0].n == 0
    with pytest.raises(ValueError, match="differ in length"):
        stats.paired_ttest([1, 2], [1])
    with pytest.raises(ValueError, match="NaN"):
        stats.paired_ttest([1, np.nan], [1, 2])


def test_wilcoxon_min_p_at_n4():
    r = stats.wilcoxon(U, A).iloc[0]
    assert r.statistic == 0.0 and r.p == pytest.approx(0.125) and r.p == stats.wilcoxon_min_p(4)
    assert r.effect_size == -1.0 and r.effect_name == "rank_biserial"
    assert "smallest possible two-sided p is 0.125" in r.note and "exact" in r.note
    assert stats.wilcoxon_min_p(6) == 0.03125
    six = stats.wilcoxon(np.zeros(6), np.arange(1.0, 7.0)).iloc[0]
    assert six.p == pytest.approx(0.03125) and "cannot be reached" not in six.note


def _enumerated_p(d: np.ndarray) -> float:
    """Two-sided signed-rank p by enumerating every sign pattern (zeros dropped, average ranks)."""
    d = d[d != 0]
    r = sps.rankdata(np.abs(d))
    obs = r[d > 0].sum()
    null = np.array([sum(ri for ri, s in zip(r, signs) if s)
                     for signs in itertools.product([0, 1], repeat=d.size)])
    lo, hi = np.mean(null <= obs + 1e-9), np.mean(null >= obs - 1e-9)
    return min(1.0, 2 * min(lo, hi))


@pytest.mark.parametrize("d", [
    [1.0, 2.0, 3.0, 4.0, -5.0],            # W+ = 10, W- = 5: p = 2 * 10/32 = 0.625
    [0.3, -1.2, 2.5, 3.1, 4.4, 5.0, 6.2],
    [1.0, 1.0, -2.0, 3.0, 3.0, 4.0],        # ties: exact permutation
    [0.0, 1.0, 2.0, -3.0, 4.0, 5.0, 6.0],   # a zero: dropped
])
def test_wilcoxon_exact_against_enumeration(d):
    d = np.array(d)
    r = stats.wilcoxon(np.zeros(d.size), d).iloc[0]
    assert r.p == pytest.approx(_enumerated_p(d))
    nz = d[d != 0]
    rk = sps.rankdata(np.abs(nz))
    assert r.statistic == pytest.approx(min(rk[nz > 0].sum(), rk[nz < 0].sum()))
    assert r.n == d.size


def test_wilcoxon_ties_match_scipy_permutation():
    d = np.array([1.0, 1.0, -2.0, 3.0, 3.0, 4.0, -4.0, 5.0, 0.0])
    r = stats.wilcoxon(np.zeros(d.size), d).iloc[0]
    ref = sps.wilcoxon(d, method=sps.PermutationMethod(n_resamples=2 ** d.size + 1))
    assert r.p == pytest.approx(ref.pvalue) and r.statistic == pytest.approx(ref.statistic)
    assert "exact given tied ranks" in r.note and "1 zero difference(s) dropped" in r.note
    # beyond EXACT_MAX_N with ties: scipy's normal approximation (tie + continuity corrected)
    big = np.round(np.random.default_rng(2).normal(1, 3, 120))
    rb = stats.wilcoxon(np.zeros(big.size), big).iloc[0]
    refb = sps.wilcoxon(big, method="asymptotic", correction=True)
    assert rb.p == pytest.approx(refb.pvalue) and "normal approximation" in rb.note


def test_float_noise_neither_breaks_ties_nor_invents_variance():
    u = np.array([65.5, 57.9, 60.0, 70.0])
    a = np.array([48.8, 41.2, 50.0, 52.0])  # differences -16.7 (twice, unequal as floats), -10, -18
    assert (a - u)[0] != (a - u)[1]
    r = stats.wilcoxon(u, a).iloc[0]
    assert "tied" in r.note
    assert r.p == pytest.approx(_enumerated_p(np.array([-16.7, -16.7, -10.0, -18.0])))
    # every participant 14.333... lower, up to float noise: no variance, no t
    u2 = np.array([51.5, 60.1, 45.7])
    t = stats.paired_ttest(u2, u2 - 43.0 / 3).iloc[0]
    assert np.isnan(t.statistic) and "all differences are equal" in t.note
    assert np.isnan(stats.shapiro(u2, u2 - 43.0 / 3).iloc[0].p)


def test_wilcoxon_first_example_by_hand():
    r = stats.wilcoxon(np.zeros(5), np.array([1.0, 2, 3, 4, -5])).iloc[0]
    assert r.p == pytest.approx(0.625) and r.statistic == 5.0
    assert r.effect_size == pytest.approx((10 - 5) / 15)


def test_rank_biserial_by_hand():
    assert stats.rank_biserial([1, -2, 3, 4, -5]) == pytest.approx((8 - 7) / 15)
    # tied ranks 1.5, 1.5, 3
    assert stats.rank_biserial([1, -1, 2]) == pytest.approx((4.5 - 1.5) / 6)
    assert stats.rank_biserial([0, 1, 2]) == 1.0
    assert np.isnan(stats.rank_biserial([0, 0]))


def test_wilcoxon_large_n_matches_scipy():
    rng = np.random.default_rng(3)
    u, a = rng.normal(60, 5, 80), rng.normal(57, 5, 80)
    r = stats.wilcoxon(u, a).iloc[0]
    ref = sps.wilcoxon(a - u, method="asymptotic", correction=True)
    assert r.p == pytest.approx(ref.pvalue) and r.statistic == ref.statistic
    assert "normal approximation" in r.note


def test_shapiro_matches_scipy():
    rng = np.random.default_rng(1)
    u, a = rng.normal(60, 5, 12), rng.normal(55, 5, 12)
    r = stats.shapiro(u, a).iloc[0]
    ref = sps.shapiro(a - u)
    assert r.statistic == pytest.approx(ref.statistic) and r.p == pytest.approx(ref.pvalue)
    assert "n < 3" in stats.shapiro([1, 2], [2, 4]).iloc[0].note


def test_holm_by_hand_and_within_families():
    df = pd.concat([stats.paired_ttest([1, 2, 3], [2, 4, 5]) for _ in range(6)], ignore_index=True)
    df["p"] = [0.01, 0.04, 0.03, 0.2, 0.02, np.nan]
    df["family"] = ["primary"] * 4 + ["secondary"] * 2
    out = stats.holm(df)
    # primary, sorted 0.01 0.03 0.04 0.2: x4 x3 x2 x1 = 0.04 0.09 0.08 0.2, made monotone:
    # 0.04 0.09 0.09 0.2
    assert out["p_holm"].iloc[:4].tolist() == pytest.approx([0.04, 0.09, 0.09, 0.2])
    # secondary: one valid p, the NaN does not count: unchanged
    assert out["p_holm"].iloc[4] == pytest.approx(0.02) and np.isnan(out["p_holm"].iloc[5])
    assert df["p_holm"].isna().all()  # input not modified


@pytest.mark.parametrize("n, expected", [(4, 2.13), (8, 1.16), (12, 0.89), (20, 0.67)])
def test_sensitivity_power_facts(n, expected):
    assert abs(stats.sensitivity_power(n) - expected) < 0.01


def test_sensitivity_power_achieves_80_percent():
    # independent check with the noncentral t: power at the returned d_z is 0.80
    n = 10
    dz = stats.sensitivity_power(n)
    crit = sps.t.ppf(0.975, n - 1)
    nc = dz * math.sqrt(n)
    power = sps.nct.sf(crit, n - 1, nc) + sps.nct.cdf(-crit, n - 1, nc)
    assert power == pytest.approx(0.8, abs=1e-6)
    assert np.isnan(stats.sensitivity_power(1))


def _lmm_trials(n=8, seed=0, same_order=True, effect=-8.0):
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        base = rng.normal(60, 6)
        conds = (["unassisted", "assisted"] if (same_order or i % 2 == 0)
                 else ["assisted", "unassisted"])
        order = ">".join(conds)
        k = 0
        for c in conds:
            for t in range(3):
                k += 1
                y = base + (effect if c == "assisted" else 0) - 0.5 * k + rng.normal(0, 2)
                rows.append(dict(participant=f"P{i}", condition=c, session_index=k, order=order,
                                 completion_time_s=y))
    return pd.DataFrame(rows)


def test_mixed_model_equals_ols_when_design_is_identical_across_participants():
    # Every participant has the same design rows, so GLS with a random intercept equals pooled OLS
    df = _lmm_trials(same_order=True)
    r = stats.mixed_model(df, random="participant").iloc[0]
    X = np.column_stack([np.ones(len(df)), (df["condition"] == "assisted").astype(float),
                         df["session_index"] - df["session_index"].mean()])
    beta = np.linalg.lstsq(X, df["completion_time_s"].to_numpy(), rcond=None)[0]
    assert r.mean_diff == pytest.approx(beta[1], abs=1e-5)
    assert r.test == "mixedlm" and r.family == "sensitivity" and r.n == 8
    assert r.df == len(df) - 8 - 2  # between-within: trials - participants - within effects
    assert r.ci_low < r.mean_diff < r.ci_high
    assert "order term dropped" in r.note
    assert (tuple(stats.mixed_model(df).columns)
            == STATISTICS_COLUMNS + STATISTICS_EXTRA_COLUMNS + stats.DF_COLUMNS)
    # the default model's t is on the participant x condition cells: 16 cells - 8 participants -
    # 1 (with one order for all, the practice term's cell means move with the condition)
    cell = stats.mixed_model(df).iloc[0]
    assert cell.df == 16 - 8 - 1 and "(1 | participant:condition)" in cell.note


def test_mixed_model_counterbalanced_recovers_effect():
    r = stats.mixed_model(_lmm_trials(n=20, same_order=False, seed=2)).iloc[0]
    se = (r.ci_high - r.ci_low) / (2 * 1.959964)
    assert abs(r.mean_diff + 8.0) < 3 * se and r.p < 0.001  # the simulated effect, within 3 SE
    assert "C(order)" in r.note


def test_mixed_model_problems_are_notes_not_crashes():
    # condition is collinear with the practice term (one trial per condition, same order): singular
    df = pd.DataFrame(dict(participant=["a", "a", "b", "b", "c", "c"],
                           condition=["unassisted", "assisted"] * 3, session_index=[1, 2] * 3,
                           order="unassisted>assisted",
                           completion_time_s=[60.0, 50, 62, 51, 58, 49]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing may leak out
        out = stats.mixed_model(df)
    assert len(out) == 1 and np.isnan(out.iloc[0].p) and "singular" in out.iloc[0].note
    one = stats.mixed_model(df[df.participant == "a"]).iloc[0]
    assert np.isnan(one.p) and "not fitted" in one.note
    # no between-participant variance: the boundary is reported in the note
    flat = _lmm_trials(n=4, seed=1)
    flat["completion_time_s"] = np.where(flat["condition"] == "assisted", 50.0, 60.0) + \
        np.random.default_rng(1).normal(0, 1, len(flat))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = stats.mixed_model(flat).iloc[0]
    assert np.isfinite(r.mean_diff) and abs(r.mean_diff + 10) < 2
    assert "participant variance at its boundary 0" in r.note


def test_apa_sentences():
    t = stats.holm(stats.paired_ttest(U, A, outcome="completion_time_s", family="primary")).iloc[0]
    s = stats.apa(t)
    assert "t(3) = -4.23" in s and "p = .024" in s and "d_z = -2.11" in s
    assert "95% CI [-17.18, -2.42]" in s and "mean difference -9.80 s" in s
    assert "M = 53.75 s assisted vs 63.55 s unassisted" in s
    w = stats.apa(stats.wilcoxon(U, A, outcome="completion_time_s").iloc[0])
    assert "W = 0.0, p = .125" in w and "rank-biserial r = -1.00" in w and "cannot be reached" in w
    tiny = dict(t, p=0.0000123)
    assert "p < .001" in stats.apa(tiny)
    nan = stats.apa(stats.paired_ttest([1.0], [2.0], outcome="wwl").iloc[0])
    assert "not available" in nan
