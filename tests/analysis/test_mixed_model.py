"""The report's mixed model (analysis.stats.mixed_model, fitted by analysis.reml) against
statsmodels MixedLM and against the paired t-test it reduces to; the two random structures."""
from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf

from analysis import power as pw
from analysis import reml, stats
from analysis.schema import validate_trials
from analysis_testdata import trial_row

CONDITIONS = ["unassisted", "placebo", "assisted"]


def _trials(n=8, k=3, tau=6.0, omega=3.0, sigma=2.0, effect=-5.0, drop_every=0, seed=0,
            practice=-0.5):
    """Trials with a participant, a participant x condition and a residual variance; orders
    reversed for every other participant; every ``drop_every``-th trial left out."""
    rng = np.random.default_rng(seed)
    rows, t = [], 0
    for i in range(n):
        u = rng.normal(0, tau)
        order = CONDITIONS if i % 2 == 0 else CONDITIONS[::-1]
        s = 0
        for c in order:
            v = rng.normal(0, omega)
            for _ in range(k):
                s += 1
                t += 1
                if drop_every and t % drop_every == 0:
                    continue
                y = (50 + (effect if c == "assisted" else 0) + practice * s + u + v
                     + rng.normal(0, sigma))
                rows.append(dict(participant=f"P{i:02d}", condition=c, session_index=s,
                                 order=">".join(order), completion_time_s=y))
    return pd.DataFrame(rows)


def _statsmodels(df, random):
    d = df.rename(columns={"completion_time_s": "y"}).copy()
    d["session_index_c"] = d["session_index"] - d["session_index"].mean()
    vc = {"cell": "0 + C(condition)"} if random == "participant_condition" else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = smf.mixedlm("y ~ C(condition, Treatment('unassisted')) + "
                            "session_index_c + C(order)",
                            d, groups=d["participant"], re_formula="1", vc_formula=vc)
        return model.fit(reml=True, method=["lbfgs", "powell"])


@pytest.mark.parametrize("random", stats.MIXED_RANDOM)
def test_the_fit_equals_statsmodels_mixedlm(random):
    """Unbalanced trials (every 7th left out), both variances well away from 0: the same fixed
    effects and variance components as statsmodels' REML."""
    df = _trials(n=10, drop_every=7, seed=3)
    fit = stats.mixed_fit(df, random=random)
    ref = _statsmodels(df, random)
    for name, sm_name in (("C(condition)[T.assisted]",
                           "C(condition, Treatment('unassisted'))[T.assisted]"),
                          ("C(condition)[T.placebo]",
                           "C(condition, Treatment('unassisted'))[T.placebo]"),
                          ("session_index_c", "session_index_c")):
        assert fit.effect(name)[0] == pytest.approx(ref.params[sm_name], abs=2e-3)
    assert fit.sigma2 == pytest.approx(ref.scale, rel=1e-3)
    assert fit.tau2 == pytest.approx(float(np.asarray(ref.cov_re)[0, 0]), rel=1e-2)
    if random == "participant_condition":
        assert fit.omega2 == pytest.approx(float(ref.vcomp[0]), rel=1e-2)
        assert fit.df == 30 - 10 - 3          # cells - participants - (2 conditions + practice)
    else:
        assert fit.omega2 == 0 and fit.df == fit.trials - 10 - 3


def test_the_fit_is_at_least_as_likely_as_statsmodels_near_a_boundary():
    """Little participant variance: statsmodels stops short of the optimum there; the profile
    REML likelihood of this fit is at least as high as at statsmodels' estimates."""
    df = _trials(n=6, tau=0.3, omega=2.0, drop_every=8, seed=4)
    ref = _statsmodels(df, "participant_condition")
    ok = df
    levels = CONDITIONS[:1] + sorted(CONDITIONS[1:])
    members = sorted(ok.participant.unique())
    orders = sorted(ok.order.unique())
    designs, ys, cells = [], [], []
    s = ok.session_index - ok.session_index.mean()
    for m in members:
        g = ok[ok.participant == m]
        designs.append(np.column_stack([np.ones(len(g))]
                                       + [(g.condition == c).to_numpy(float) for c in levels[1:]]
                                       + [s[g.index].to_numpy(),
                                          (g.order == orders[1]).to_numpy(float)]))
        ys.append(g.completion_time_s.to_numpy())
        cells.append(g.condition.map({c: k for k, c in enumerate(levels)}).to_numpy())
    st = reml.member_stats(designs, ys, ["i", "a", "p", "s", "o"], np.array([0, 1, 1, 1, 0], bool),
                           cells=cells, n_cells=3)
    g = reml._Gathered(st, np.arange(len(members))[None])
    fit = reml.fit_studies(st, np.arange(len(members))[None], random="participant_condition")
    ours = g.profile(fit.gamma, fit.omega)[0][0]
    theirs = g.profile(np.array([float(np.asarray(ref.cov_re)[0, 0]) / ref.scale]),
                       np.array([float(ref.vcomp[0]) / ref.scale]))[0][0]
    assert ours >= theirs - 1e-9


def test_with_a_cell_term_the_balanced_model_is_the_paired_t_test():
    """Two conditions, the same trials per cell, no practice or order term: the model with a
    participant x condition intercept tests the condition on (n - 1) degrees of freedom and
    gives the paired t-test of the participants' cell means; the random-intercept model tests it
    against the trial-level residual instead."""
    df = _trials(n=6, k=4, seed=5, practice=0.0)
    df = df[df.condition != "placebo"].assign(session_index=1, order="any")
    row = stats.mixed_model(df, random="participant_condition").iloc[0]
    means = df.groupby(["participant", "condition"]).completion_time_s.mean().unstack()
    paired = stats.paired_ttest(means["unassisted"].to_numpy(),
                                means["assisted"].to_numpy()).iloc[0]
    assert row.df == paired.df == 5
    assert row.mean_diff == pytest.approx(paired.mean_diff, abs=1e-9)
    assert row.p == pytest.approx(paired.p, rel=1e-5)
    assert row.ci_low == pytest.approx(paired.ci_low, rel=1e-5)
    narrow = stats.mixed_model(df, random="participant").iloc[0]
    assert narrow.df == len(df) - 6 - 1 and narrow.p < row.p


def test_the_vectorised_balanced_statistics_equal_the_per_member_ones():
    design = pw.mixed_design(5, 3, 2)
    y = np.random.default_rng(1).normal(50, 5, (4, 5, 6))
    fast = reml.balanced_stats(y, design.X, design.cells, 2, design.names, design.within())
    for r in range(4):
        slow = reml.member_stats(list(design.X), list(y[r]), design.names, design.within(),
                                 cells=list(design.cells), n_cells=2)
        for f in ("a_w", "c_w", "s_w", "m", "x_sum", "y_sum"):
            assert np.allclose(getattr(fast, f)[r * 5:(r + 1) * 5], getattr(slow, f))


def test_power_simulates_the_cell_variance_it_fits():
    """A pilot fitted with the participant x condition term carries its variance, and studies
    simulated from it are analysed with the same model (the check against the report's own fit
    holds)."""
    df = _trials(n=12, k=3, seed=6, tau=5.0, omega=4.0)
    df = df[df.condition != "placebo"]
    rows = []
    for _, g in df.groupby("participant"):
        for block, (c, h) in enumerate(sorted(g.groupby("condition"),
                                              key=lambda x: x[1].session_index.min())):
            for j, t in enumerate(h.completion_time_s):
                rows.append(trial_row(h.participant.iloc[0], block + 1, c, j + 1, float(t)))
    pilot = pw.mixed_pilot(validate_trials(pd.DataFrame(rows)), random="participant_condition")
    assert pilot.random == "participant_condition" and pilot.omega2 > 1.0
    check = pw.check_mixed(pilot, pilot.estimate, pw.mixed_design(6, 3, 0),
                           np.random.default_rng(2), replicates=3)
    assert check["max_abs_diff_estimate"] < 1e-8 and check["max_abs_diff_p"] < 1e-6


def test_an_unknown_random_structure_is_one_line():
    with pytest.raises(ValueError, match="random='slope' is invalid: allowed: participant, "
                                         "participant_condition"):
        stats.mixed_model(_trials(n=3), random="slope")


def test_satterthwaites_df_is_the_between_within_df_of_a_balanced_random_intercept_model():
    """Balanced and counterbalanced, a within-participant contrast's variance depends on the
    residual variance alone, so Satterthwaite's df is that variance's REML df: trials -
    participants - within-participant fixed effects."""
    df = _trials(n=6, k=3, seed=8)
    df = df[df.condition != "placebo"]
    row = stats.mixed_model(df, random="participant", inference="satterthwaite_t").iloc[0]
    assert "Satterthwaite" in row.note
    assert row.df == pytest.approx(len(df) - 6 - 2, rel=1e-3)
    cell = stats.mixed_model(df, inference="satterthwaite_t").iloc[0]
    assert 1 <= cell.df <= len(df) - 6 - 2
