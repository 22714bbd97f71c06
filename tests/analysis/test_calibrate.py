"""The calibration of the primary analysis on planted populations: the vectorised tests equal the
report's own, studies are drawn as the design assigns participants, the intervals account for
studies sharing members, the between-within t holds alpha where the Wald z does not, and a
planted effect is found."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from calibrate_testdata import planted_population

from analysis import calibrate as cal
from analysis import power as pw
from analysis import reml, stats
from analysis.population import (Population, disjoint_studies, draw_studies, largest_study,
                                 population_from_tables, slot_counts)


@pytest.fixture(scope="module")
def unbalanced():
    """24 members, 3 conditions, every 7th trial failed (unequal trial counts)."""
    trials, tlx = planted_population(24, fail_every=7, seed=3)
    return trials, tlx, population_from_tables(trials, tlx)


def test_the_population_holds_each_members_pairs_and_order(unbalanced):
    trials, tlx, pop = unbalanced
    assert pop.size == 24 and pop.conditions == ["assisted_oracle", "placebo"]
    assert pop.outcomes == ["completion_time_s", "wwl"]
    assert pop.group_sizes().tolist() == [4] * 6
    assert pop.orders[0] == "unassisted>placebo>assisted_oracle"
    ok = trials[(trials.outcome == "success") & (trials.participant == "P00002")]
    means = ok.groupby("condition").completion_time_s.mean()
    d = pop.differences[("placebo", "completion_time_s")][1]
    assert d == pytest.approx(means["placebo"] - means["unassisted"])


def test_the_vectorised_mixed_model_equals_the_reports_on_unbalanced_studies(unbalanced):
    trials, _, pop = unbalanced
    studies = draw_studies(pop, 6, 3, np.random.default_rng(1))
    check = cal.check_mixed(pop, trials, studies)
    assert check["max_abs_diff_estimate"] < 1e-6 and check["max_abs_diff_p"] < 1e-6
    # and the t, with the report's degrees of freedom: each comparison its own model of its
    # two conditions (the condition's effect and practice vary within participants)
    ok = pw.mixed_trials(trials)
    for random in ("participant", "participant_condition"):
        tests = cal.mixed_tests(pop, studies)
        for c in pop.conditions:
            fits = reml.fit_studies(pop.mixed[c], studies, random=random)
            for r, members in enumerate(studies):
                sub = ok[ok.participant.isin(pop.members[members])]
                pair = sub[sub.condition.isin(["unassisted", c])]
                row = stats.mixed_model(sub, comparisons=pop.conditions, random=random)
                got = row[row.comparison == f"{c} - unassisted"].iloc[0]
                # trials - 6 participants - 2, or 12 cells - 6 participants - 2
                expected = len(pair) - 6 - 2 if random == "participant" else 12 - 6 - 2
                assert got.df == fits.df[r] == expected
                t = tests[(c, random, "containment_t")]
                assert t.p[r] == pytest.approx(got.p, abs=1e-6)
                assert t.ci_low[r] == pytest.approx(got.ci_low, abs=1e-5)


def test_paired_t_and_holm_equal_the_reports_tests(unbalanced):
    from statsmodels.stats.multitest import multipletests

    _, _, pop = unbalanced
    studies = draw_studies(pop, 5, 4, np.random.default_rng(2))
    d = pop.differences[("assisted_oracle", "completion_time_s")]
    fast = cal.paired_t(d, studies)
    for r, members in enumerate(studies):
        x = d[members]
        x = x[~np.isnan(x)]
        row = stats.paired_ttest(np.zeros_like(x), x).iloc[0]
        assert fast.p[r] == pytest.approx(row.p) and fast.ci_low[r] == pytest.approx(row.ci_low)
    p = np.array([[0.01, 0.04], [0.03, np.nan], [0.2, 0.001]])
    got = cal.holm_pairs(p)
    assert got[0] == pytest.approx(multipletests([0.01, 0.04], method="holm")[1])
    assert got[1, 0] == 0.03 and np.isnan(got[1, 1])   # a NaN does not count in the family
    assert got[2] == pytest.approx(multipletests([0.2, 0.001], method="holm")[1])


def test_studies_are_counterbalanced_with_no_member_twice(unbalanced):
    _, _, pop = unbalanced
    studies = draw_studies(pop, 9, 200, np.random.default_rng(0))
    assert studies.shape == (200, 9)
    assert all(len(set(s)) == 9 for s in studies)
    assert (pop.group[studies] == np.arange(9) % 6).all()   # k-th participant: order row k
    assert slot_counts(9, 6).tolist() == [2, 2, 2, 1, 1, 1]
    assert largest_study(pop) == 24
    split = disjoint_studies(pop, 4, np.random.default_rng(0))
    assert split.shape == (4, 4) and len(set(split.ravel())) == 16
    with pytest.raises(ValueError, match="needs 5 members of each condition order"):
        draw_studies(pop, 25, 2, np.random.default_rng(0))


def test_the_population_interval_holds_a_known_rate_where_the_binomial_does_not():
    """Planted populations of 40 members whose differences are normal with mean 0: the t-test's
    rate is exactly alpha over the superpopulation. Studies of 4 drawn from one population share
    members, so the rate varies between populations far more than the binomial interval of 300
    replicates allows; the jackknife interval holds alpha in about 95% of populations or more."""
    held, held_binomial, eff = 0, 0, []
    runs = 60
    for k in range(runs):
        rng = np.random.default_rng([k, 11])
        d = rng.standard_normal(40)
        pop = Population(np.arange(40), np.arange(40) % 4, list("abcd"), ["placebo"], ["x"],
                         {("placebo", "x"): d}, None)
        studies = draw_studies(pop, 4, 300, rng)
        hits = np.nan_to_num(cal.paired_t(d, studies).p, nan=1.0) < 0.05
        row = cal.rate_row(hits, studies, 40, np.zeros(0, bool), 0.05)
        held += row["ci_low"] <= 0.05 <= row["ci_high"]
        held_binomial += row["binomial_low"] <= 0.05 <= row["binomial_high"]
        eff.append(row["effective_replicates"])
    assert held / runs >= 0.9
    assert held_binomial < held
    assert np.median(eff) < 300


def test_containment_t_holds_alpha_where_the_wald_z_does_not():
    """Planted random-intercept data, 4 participants x 3 trials per condition, 4000 studies:
    the Wald z rejects a true null more often than alpha, the t with the between-within degrees
    of freedom does not."""
    planted = pw.MixedPilot(estimate=0, ci_low=np.nan, ci_high=np.nan, p=np.nan, intercept=60.0,
                            session=-0.2, order=1.5, tau2=36.0, sigma2=16.0, n_fam=0,
                            trials_per_condition=3, participants=4)
    design = pw.mixed_design(4, 3)
    R = 4000
    y = pw.simulate_mixed(planted, 0.0, design, R, np.random.default_rng(5))
    fits = pw.fit_replicates(y, design, random="participant")
    ratio = np.abs(fits.beta[:, 1] / fits.se[:, 1])
    df = stats.between_within_df(24, 4, 2)
    wald = (2 * sps_norm_sf(ratio) < 0.05).sum()
    bw = (2 * sps_t_sf(ratio, df) < 0.05).sum()
    assert pw.power_ci(wald, R)[1] > 0.05
    lo, hi = cal.nominal_range(0.05, R)
    assert lo <= bw / R <= hi


def sps_norm_sf(x):
    from scipy import stats as sps

    return sps.norm.sf(x)


def sps_t_sf(x, df):
    from scipy import stats as sps

    return sps.t.sf(x, df)


def test_the_reports_mixed_model_offers_both_references():
    trials, _ = planted_population(8, seed=4)
    ok = pw.mixed_trials(trials)
    z = stats.mixed_model(ok, comparisons=["placebo"], inference="wald_z",
                          random="participant").iloc[0]
    t = stats.mixed_model(ok, comparisons=["placebo"], inference="containment_t",
                          random="participant").iloc[0]
    assert z.mean_diff == pytest.approx(t.mean_diff) and z.statistic == pytest.approx(t.statistic)
    assert np.isnan(z.df) and t.df == 8 * 6 - 8 - 2 and t.p > z.p
    assert "Wald z" in z.note and f"t({int(t.df)}), between-within df" in t.note
    cell = stats.mixed_model(ok, comparisons=["placebo"]).iloc[0]      # the default model
    assert cell.df == 16 - 8 - 2 and "t(6), participant x condition cell df" in cell.note
    s = stats.mixed_model(ok, comparisons=["placebo"], inference="satterthwaite_t").iloc[0]
    assert "Satterthwaite" in s.note and 1 <= s.df <= 8 * 6 - 8 - 2
    assert f"t({int(t.df)}) = " in stats.apa(t, mixed_random="participant")
    assert "z = " in stats.apa(z, mixed_random="participant")
    with pytest.raises(ValueError, match="inference='kr' is invalid"):
        stats.mixed_model(ok, inference="kr")


def test_calibrate_study_finds_alpha_for_placebo_and_power_for_a_planted_effect():
    trials, tlx = planted_population(48, effects={"unassisted": 0.0, "placebo": 0.0,
                                                  "assisted_oracle": -6.0}, seed=7)
    res = cal.calibrate_study(trials, tlx, ns=[4, 12], replicates=400, pilots=1,
                              power_replicates=200)
    t = res.table
    assert tuple(t.columns) == cal.CALIBRATE_COLUMNS
    assert set(t.contrast) == {"placebo - unassisted", "assisted_oracle - unassisted"}
    assert set(t.outcome) == {"completion_time_s", "wwl", cal.FAMILY}
    ti = t[t.role == "type_i"]
    # within_nominal is set for tests at level alpha only (not each test under Holm): 2 paired
    # t, the Holm family, the mixed model with 2 random structures x 3 inferences; at 2 n
    assert ti.within_nominal.notna().sum() == 2 * 9
    assert set(t[t.test == "mixedlm"].random) == {"participant", "participant_condition"}
    assert set(t[t.test == "paired_t"].random) == {"none"}
    assert ti[ti.correction == "holm"].groupby("outcome").within_nominal.apply(
        lambda s: s.isna().all()).loc[["completion_time_s", "wwl"]].all()
    assert ((t.ci_low <= t.rate) & (t.rate <= t.ci_high)).all()
    assert ((t.binomial_low <= t.rate) & (t.rate <= t.binomial_high)).all()
    big = t[(t.contrast == "assisted_oracle - unassisted") & (t.test == "paired_t")
            & (t.outcome == "completion_time_s") & (t.correction == "none")]
    assert big[big.n == 12].rate.iloc[0] > 0.9
    c = res.comparison
    assert tuple(c.columns) == cal.COMPARISON_COLUMNS
    assert set(c.contrast) == {"assisted_oracle - unassisted"} and (c.pilots == 1).all()
    assert set(c.n) == {4, 12} and set(c.correction) == {"none", "holm"}
    assert res.summary["mixed_check"]["max_abs_diff_p"] < 1e-6
    again = cal.calibrate_study(trials, tlx, ns=[4, 12], replicates=400, pilots=0)
    pd.testing.assert_frame_equal(t, again.table)   # reproducible from the seed
    assert len(again.comparison) == 0


@pytest.mark.parametrize("kwargs, says", [
    (dict(ns=[1]), "n=[1] is invalid: every value must be an integer >= 2"),
    (dict(ns=[4, 30]), "a counterbalanced study holds at most 24; run more participants or drop "
                       "n=30"),
    (dict(ns=[4, 30, 40]), "at most 24; run more participants or drop n=30, 40"),
    (dict(replicates=0), "replicates=0 is invalid"),
    (dict(pilot_n=50), "pilot_n=50 is invalid: must be 2..24"),
])
def test_bad_input_is_one_line(unbalanced, kwargs, says):
    trials, tlx, _ = unbalanced
    with pytest.raises(cal.CalibrateInputError) as e:
        cal.calibrate_study(trials, tlx, **{"ns": [4], "replicates": 10, **kwargs})
    assert says in str(e.value) and "\n" not in str(e.value)


def test_a_population_without_a_contrast_is_refused():
    trials, tlx = planted_population(6, seed=1)
    only = trials[trials.condition == "unassisted"]
    with pytest.raises(cal.CalibrateInputError, match="only unassisted test trials"):
        cal.calibrate_study(only, None, ns=[2], replicates=10)
    with pytest.raises(cal.CalibrateInputError, match="no unassisted test trials"):
        cal.calibrate_study(trials[trials.condition != "unassisted"], None, ns=[2], replicates=10)
    assert math.isclose(cal.nominal_range(0.05, 1000)[0], 0.037)


def test_random_orders_draws_ignore_the_condition_order(unbalanced):
    _, _, pop = unbalanced
    t = cal.calibrate(pop, ns=[4, 24], replicates=50, draw="random_orders")
    assert set(t.n) == {4, 24} and (t.population == 24).all()
    with pytest.raises(cal.CalibrateInputError, match="draw='any' is invalid: allowed: "
                                                      "counterbalanced, random_orders"):
        cal.calibrate(pop, ns=[4], replicates=5, draw="any")


def test_a_small_population_claims_no_more_than_its_disjoint_studies(tmp_path):
    """8 members in AB/BA (as seed_placebo with participant=range(1,9)): studies of 8 are all
    the same study, studies of 4 come from two disjoint ones. A rate of 0 gets at least the
    Clopper-Pearson interval of its disjoint studies (1 - 0.025^(1/k)), never more effective
    replicates than the distinct studies drawn, and no verdict where the population cannot
    give one; the section says so."""
    from analysis.calibrate_report import write_calibration

    trials, tlx = planted_population(8, effects={"unassisted": 0.0, "placebo": 0.0}, seed=2)
    res = cal.calibrate_study(trials, tlx, ns=[4, 8], replicates=300, pilots=0)
    t = res.table
    ti = t[t.within_nominal.notna()]
    assert set(ti.verdict) <= set(cal.VERDICTS) and t[t.within_nominal.isna()].verdict.isna().all()
    assert (t.effective_replicates <= t.distinct_studies).all()
    eight = t[t.n == 8]
    assert (eight.distinct_studies == 1).all() and (eight.effective_replicates <= 1).all()
    assert (ti[ti.n == 8].verdict == "undecided").all()
    for r in t.itertuples(index=False):
        k = r.disjoint_studies
        assert k == {4: 2, 8: 1}[r.n]
        lo, hi = cal.clopper_pearson(r.rate * k, k)
        assert r.ci_low <= lo + 1e-12 and r.ci_high >= hi - 1e-12
        if r.rate == 0:
            assert r.ci_high >= 1 - 0.025 ** (1 / k) - 1e-12
    assert (ti.verdict == "undecided").all()   # 2 disjoint studies cannot rule out .10 either
    md = write_calibration(tmp_path / "cal", res).read_text()
    assert "holds alpha at n = none" not in md
    assert "undecided: the population is too small to tell at n = 4, 8" in md
    assert "2 disjoint studies of 4, 1 disjoint study of 8" in md


def test_the_interval_of_a_small_planted_population_covers_its_rate():
    """Populations of 8 members (AB/BA) with normal differences of mean 0: over the
    superpopulation the t-test's rate is alpha. The jackknife alone gives [0, 0.004] to a
    population whose every study rejects none; the interval joined with the disjoint studies'
    Clopper-Pearson interval holds alpha in nearly every population."""
    held, runs = 0, 80
    for k in range(runs):
        rng = np.random.default_rng([k, 23])
        d = rng.standard_normal(8)
        pop = Population(np.arange(8), np.arange(8) % 2, list("ab"), ["placebo"], ["x"],
                         {("placebo", "x"): d}, None)
        studies = draw_studies(pop, 4, 300, rng)
        disjoint = disjoint_studies(pop, 4, rng)
        hits = np.nan_to_num(cal.paired_t(d, studies).p, nan=1.0) < 0.05
        d_hits = np.nan_to_num(cal.paired_t(d, disjoint).p, nan=1.0) < 0.05
        row = cal.rate_row(hits, studies, 8, d_hits, 0.05)
        held += row["ci_low"] <= 0.05 <= row["ci_high"]
        assert row["effective_replicates"] <= min(row["distinct_studies"], 300)
        assert cal.verdict(row["ci_low"], row["ci_high"], 0.05) == "undecided"
    assert held / runs >= 0.95


def test_a_verdict_needs_an_interval_that_decides():
    assert cal.verdict(0.06, 0.09, 0.05) == "exceeds"
    assert cal.verdict(0.002, 0.037, 0.05) == "holds"
    assert cal.verdict(0.03, 0.07, 0.05) == "holds"
    assert cal.verdict(0.0, 0.84, 0.05) == "undecided"
    assert cal.clopper_pearson(0, 2) == pytest.approx((0.0, 1 - 0.025 ** 0.5))
