"""The batched statistics (analysis.batched), study by study against the one-study references:
scipy's paired t-test, statsmodels' Holm and Wilson interval."""
import numpy as np
import pytest
import scipy.stats as sps
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.proportion import proportion_confint

from analysis import batched


def test_paired_t_is_scipys_per_study_with_missing_pairs_left_out():
    rng = np.random.default_rng(3)
    d = rng.normal(1.0, 2.0, size=(50, 7))
    d[rng.random(d.shape) < 0.15] = np.nan
    got = batched.paired_t(d, axis=1)
    for row, p, lo, hi in zip(d, got.p, got.ci_low, got.ci_high):
        x = row[~np.isnan(row)]
        if len(x) < 2:
            assert np.isnan(p)
            continue
        ref = sps.ttest_1samp(x, 0.0)
        ci = ref.confidence_interval(0.95)
        assert p == pytest.approx(ref.pvalue, rel=1e-10)
        assert (lo, hi) == pytest.approx((ci.low, ci.high), rel=1e-10)


def test_holm_is_statsmodels_per_family_with_nan_outside_it():
    rng = np.random.default_rng(4)
    p = rng.random((40, 5)) ** 3
    p[rng.random(p.shape) < 0.2] = np.nan
    got = batched.holm(p)
    for row, adj in zip(p, got):
        keep = ~np.isnan(row)
        assert np.isnan(adj[~keep]).all()
        if keep.any():
            ref = multipletests(row[keep], method="holm")[1]
            assert adj[keep] == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("hits, trials", [(0, 50), (3, 50), (25, 50), (50, 50), (7.5, 31.2)])
def test_wilson_is_statsmodels(hits, trials):
    low, high = batched.wilson(hits, trials)
    ref_low, ref_high = proportion_confint(hits, trials, alpha=0.05, method="wilson")
    rate = hits / trials
    assert float(low) == pytest.approx(min(ref_low, rate), abs=1e-12)
    assert float(high) == pytest.approx(max(ref_high, rate), abs=1e-12)
