"""``study power``: sample size from a pilot by simulation of the report's own primary analysis.

The Monte Carlo is checked against closed forms (statsmodels' t-test power), against the report's
own test functions replicate by replicate, and on planted data whose effect and variance
components are known."""
from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.power import TTestPower

from analysis import power as pw
from analysis import stats
from analysis.schema import validate_tlx, validate_trials
from analysis_testdata import seed_tlx, seed_trials, trial_row



def _binomial_se(p: float, n: int) -> float:
    return math.sqrt(p * (1 - p) / n)


# -- the paired t-test ----------------------------------------------------------------------------

def test_vectorised_p_equals_the_reports_paired_ttest():
    rng = np.random.default_rng(1)
    d = pw.draw_differences(np.array([-5.0, -10.0]), np.array([4.0, 8.0]), -0.4, 7, 6, rng)
    p = pw.ttest_p(d)
    for r in range(6):
        for j in range(2):
            row = stats.paired_ttest(np.zeros(7), d[r, :, j]).iloc[0]
            assert p[r, j] == pytest.approx(row["p"], rel=1e-12)


def test_vectorised_holm_equals_multipletests():
    p = np.random.default_rng(2).uniform(size=(50, 3)) ** 3
    h = pw.holm_p(p)
    for r in range(50):
        np.testing.assert_allclose(h[r], multipletests(p[r], method="holm")[1], rtol=1e-12)


@pytest.mark.parametrize("d_z, n", [(0.5, 10), (1.0, 6), (1.5, 4)])
def test_monte_carlo_power_equals_the_analytic_power(d_z, n):
    replicates = 4000
    hits = pw.paired_power([d_z * 3.0], [3.0], 0.0, n, replicates, np.random.default_rng(n), 0.05)
    analytic = TTestPower().power(effect_size=d_z, nobs=n, alpha=0.05)
    assert abs(hits["none"][0] / replicates - analytic) < 4 * _binomial_se(analytic, replicates)


def test_holm_over_two_independent_null_outcomes_keeps_the_familywise_rate():
    replicates = 4000
    d = pw.draw_differences(np.zeros(2), np.ones(2), 0.0, 10, replicates, np.random.default_rng(3))
    p = pw.ttest_p(d)
    fwer = float((pw.holm_p(p) < 0.05).any(axis=1).mean())
    assert fwer < 0.05 + 4 * _binomial_se(0.05, replicates)
    assert (p < 0.05).any(axis=1).mean() > 0.08   # uncorrected: about 1 - 0.95^2


def test_wilcoxon_cannot_reach_alpha_at_n_4():
    w = pw.wilcoxon_floor([4, 5, 6])
    assert w["min_p"].tolist() == [0.125, 0.0625, 0.03125]
    assert w["can_reach_alpha"].tolist() == [False, False, True]


def test_effect_parsing_and_ci_bound():
    assert pw.parse_effect("-5") == pw.Effect(-5.0, False, "-5")
    assert pw.parse_effect("-10%").resolve(60.0) == pytest.approx(-6.0)
    with pytest.raises(pw.PowerInputError, match="nonzero"):
        pw.parse_effect("0")
    with pytest.raises(pw.PowerInputError, match="effect='x'"):
        pw.parse_effect("x")
    assert pw.ci_bound_nearer_zero(-17.2, -2.4) == -2.4
    assert pw.ci_bound_nearer_zero(-3.0, 1.0) == 0.0


def test_the_pilot_is_read_as_the_report_reads_it():
    trials, tlx = validate_trials(seed_trials()), validate_tlx(seed_tlx())
    pilots = pw.paired_pilots(trials, tlx)
    ct = pilots["completion_time_s"]
    assert ct.n == 4 and ct.estimate == pytest.approx(-9.8)
    assert ct.diffs.to_dict() == pytest.approx({"A": -8.3, "B": -16.7, "C": -7.2, "D": -7.0})
    assert list(pilots) == ["completion_time_s", "wwl"]
    with pytest.raises(pw.PowerInputError, match="outcomes='wwl'"):
        pw.check_outcomes(["wwl"], pw.paired_pilots(trials, None))
    with pytest.raises(pw.PowerInputError, match="sign differs"):
        pw.given_effects(pw.parse_effect("5%"), pilots, ["completion_time_s", "wwl"])
    with pytest.raises(pw.PowerInputError, match="one outcome's unit"):
        pw.given_effects(pw.parse_effect("-5"), pilots, ["completion_time_s", "wwl"])


def test_a_pilot_of_one_participant_is_refused():
    trials = validate_trials(seed_trials({"A": (57.9, 49.6)}))
    with pytest.raises(pw.PowerInputError, match="1 participant"):
        pw.paired_pilots(trials, None)


# -- the mixed model ------------------------------------------------------------------------------

def _planted_trials(n=30, k=10, effect=-8.0, tau=6.0, sigma=4.0, seed=0) -> pd.DataFrame:
    """A pilot with known fixed effects and variance components, as a tidy trials table."""
    planted = pw.MixedPilot(estimate=effect, ci_low=np.nan, ci_high=np.nan, p=np.nan,
                            intercept=60.0, session=-0.2, order=1.5, tau2=tau ** 2,
                            sigma2=sigma ** 2, n_fam=0, trials_per_condition=k, participants=n)
    design = pw.mixed_design(n, k, 0)
    y = pw.simulate_mixed(planted, effect, design, 1, np.random.default_rng(seed))[0].ravel()
    rows = []
    for (i, r), t in zip(design.frame.iterrows(), y):
        block = 1 if (i % (2 * k)) < k else 2
        rows.append(trial_row(r["participant"], block, r["condition"], i % k + 1, float(t)))
    return validate_trials(pd.DataFrame(rows))


def test_the_vectorised_fit_equals_the_reports_mixed_model():
    planted = pw.mixed_pilot(_planted_trials(n=8, k=3))
    check = pw.check_mixed(planted, -3.0, pw.mixed_design(6, 3, 2), np.random.default_rng(4),
                           replicates=4)
    assert check["max_abs_diff_estimate"] < 1e-8
    assert check["max_abs_diff_p"] < 1e-4


def test_the_mixed_pilot_recovers_planted_components():
    fit = pw.mixed_pilot(_planted_trials())
    assert fit.estimate == pytest.approx(-8.0, abs=1.0)
    assert math.sqrt(fit.sigma2) == pytest.approx(4.0, rel=0.15)
    assert math.sqrt(fit.tau2) == pytest.approx(6.0, rel=0.5)
    assert fit.session == pytest.approx(-0.2, abs=0.15)


def _mixed_power(pilot, effect, n, k, replicates, seed, inference="containment_t"):
    design = pw.mixed_design(n, k, pilot.n_fam)
    y = pw.simulate_mixed(pilot, effect, design, replicates, np.random.default_rng(seed))
    return float((pw.mixed_p(y, design, inference, pilot.random) < 0.05).mean())


def test_mixed_power_recovers_planted_effects():
    """Large planted effect: power near 1; a moderate one: the normal-theory power of the
    within-participant contrast (SE = sigma sqrt(2 / (n k)) in a balanced, counterbalanced
    design); zero: alpha within the binomial interval, with enough participants."""
    pilot = pw.mixed_pilot(_planted_trials(), random="participant")
    sigma = math.sqrt(pilot.sigma2)
    n, k, replicates = 12, 5, 400
    se = sigma * math.sqrt(2 / (n * k))
    assert _mixed_power(pilot, -8.0, n, k, 200, 1) > 0.99
    moderate = -1.96 * se                           # power 0.5 by normal theory
    assert (abs(_mixed_power(pilot, moderate, n, k, replicates, 2) - 0.5)
            < 4 * _binomial_se(0.5, replicates))
    null = _mixed_power(pilot, 0.0, 40, 10, 200, 3)
    assert abs(null - 0.05) < 4 * _binomial_se(0.05, 200)


def test_wald_z_is_anticonservative_with_few_participants():
    """At 4 participants and 3 trials per condition the random-intercept model's Wald z rejects
    a true null more often than alpha (about 7% at alpha = 5%), which is why the report's mixed
    model uses a t (tests/analysis/test_calibrate.py)."""
    pilot = pw.mixed_pilot(_planted_trials(), random="participant")
    replicates = 4000
    rate = _mixed_power(pilot, 0.0, 4, 3, replicates, 5, inference="wald_z")
    low = pw.power_ci(int(rate * replicates), replicates)[1]
    assert low > 0.05


def test_power_study_on_the_seed_pilot():
    trials, tlx = validate_trials(seed_trials()), validate_tlx(seed_tlx())
    res = pw.power_study(trials, tlx, ns=[4, 8], replicates=400, mixed_ns=[4, 8],
                         trials_per_condition=[3], mixed_replicates=40, effect="-10%")
    t = res.table
    assert tuple(t.columns) == pw.POWER_COLUMNS
    assert set(t["effect_source"]) == {"pilot", "ci_bound", "given"}
    assert set(t["correction"]) == {"none", "holm"}
    assert set(t["model"]) == {"paired_t", "mixedlm"}
    given = t[(t["effect_source"] == "given") & (t["outcome"] == "completion_time_s")]
    assert given["effect"].iloc[0] == pytest.approx(-6.355)
    assert ((t["power_ci_low"] <= t["power"]) & (t["power"] <= t["power_ci_high"])).all()
    paired = t[t["model"] == "paired_t"].pivot_table(index=["outcome", "n", "effect_source"],
                                                     columns="correction", values="power")
    assert (paired["holm"] <= paired["none"]).all()
    again = pw.power_study(trials, tlx, ns=[4, 8], replicates=400, mixed_ns=[4, 8],
                           trials_per_condition=[3], mixed_replicates=40, effect="-10%")
    pd.testing.assert_frame_equal(t, again.table)


def test_a_raw_tlx_pilot_plans_for_its_raw_tlx():
    """The report's primary workload outcome follows the NASA-TLX form (raw TLX for a raw
    form), and so does the power analysis of a pilot recorded with it."""
    tlx = seed_tlx()
    tlx["tlx_form"] = "raw-step5-scales"
    tlx = validate_tlx(tlx.drop(columns=[c for c in tlx.columns if c.startswith("w_")] + ["wwl"]))
    trials = validate_trials(seed_trials())
    assert pw.primary_measures(tlx) == ("completion_time_s", "raw_tlx")
    res = pw.power_study(trials, tlx, ns=[4, 8], replicates=200, mixed=False)
    assert set(res.table["outcome"]) == {"completion_time_s", "raw_tlx"}
    assert res.pilot["primary_family"] == ["completion_time_s", "raw_tlx"]
    with pytest.raises(pw.PowerInputError, match="the pilot has no wwl values"):
        pw.power_study(trials, tlx, ns=[4], replicates=10, mixed=False, outcomes=["wwl"])


def _tiny_synthetic_pilot():
    """2 synthetic participants, their NASA-TLX forms the response model's output."""
    trials = seed_trials({"A": (57.9, 49.6), "B": (65.5, 48.8)})
    trials["synthetic"] = True
    tlx = seed_tlx(("A", "B"))
    tlx["synthetic"], tlx["source"], tlx["model_output"] = True, "model", True
    return validate_trials(trials), validate_tlx(tlx)


def test_a_tiny_synthetic_pilot_says_what_its_figure_rests_on(tmp_path):
    """A 2-participant synthetic pilot reaches "80% at n = 4": the result carries, as data, the
    pilot's size, each d_z's CI and the power at its bound nearer zero, and that WWL is model
    output; power.md says so where the figures are."""
    from analysis.power_report import write_power

    trials, tlx = _tiny_synthetic_pilot()
    res = pw.power_study(trials, tlx, ns=[4, 6, 8], replicates=400, mixed=False)
    b = res.basis
    assert isinstance(b, pw.PilotBasis)
    assert (b.participants, b.synthetic_participants, b.small, b.warn) == (2, 2, True, True)
    by = {o.outcome: o for o in b.outcomes}
    assert set(by) == {"completion_time_s", "wwl"}
    ct, wwl = by["completion_time_s"], by["wwl"]
    assert not ct.model_output and wwl.model_output
    for o in b.outcomes:
        assert o.pilot_n == 2 and o.d_z_ci_low < o.d_z < o.d_z_ci_high
        row = res.smallest[(res.smallest.outcome == o.outcome) & (res.smallest.model == "paired_t")
                           & (res.smallest.correction == "holm")
                           & (res.smallest.effect_source == "pilot")].iloc[0]
        assert o.n_for_80 == row.n_for_80 and o.power_n == o.n_for_80
    assert ct.d_z_bound == 0 and ct.power_at_bound == pytest.approx(0.05)   # the CI crosses 0
    assert wwl.d_z_bound == pytest.approx(wwl.d_z_ci_high) and wwl.power_at_bound < 0.8
    assert res.pilot["basis"]["outcomes"]["wwl"]["model_output"] is True
    md = write_power(tmp_path / "power", res).read_text()
    assert "What the figures rest on: a pilot of 2 participants (fewer than 10" in md
    assert "Every participant of the pilot is synthetic" in md
    assert f"at the pilot's d_z = {ct.d_z:.2f} from 2 pairs, whose 95% CI is" in md
    assert "output of the synthetic NASA-TLX response model, not measurements" in md


def test_the_d_z_interval_and_exact_power():
    lo, hi = pw.d_z_ci(0.5, 200)
    se = math.sqrt(1 / 200 + 0.5 ** 2 / (2 * 200))
    assert (lo == pytest.approx(0.5 - 1.96 * se, abs=0.01)
            and hi == pytest.approx(0.5 + 1.96 * se, abs=0.01))
    assert (pw.exact_paired_power(1.0, 6)
            == pytest.approx(TTestPower().power(1.0, 6, 0.05), rel=1e-6))
    assert pw.exact_paired_power(0.0, 6) == pytest.approx(0.05)


# -- the CLI --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pilot_root(tmp_path_factory):
    """A 4-participant pilot recorded by the harness: completion times 40 + seq, 3 s shorter
    when assisted, with seeded noise; model NASA-TLX forms."""
    from harness_helpers import enroll_and_start, run_trial
    from study.storage import StudyStore
    from study.session.model_forms import model_form

    root = tmp_path_factory.mktemp("lab") / "studies"
    rng = np.random.default_rng(0)
    with StudyStore.open(root, "pilot") as store:
        for code in ("S01", "S02", "S03", "S04"):
            _, session = enroll_and_start(store, code)
            while (spec := store.begin_trial(session.id)) is not None:
                t = (40.0 + spec.seq + rng.normal(0, 2)
                     - (3.0 if spec.condition == "assisted" else 0))
                run_trial(store, spec, time_s=t)
            for b in session.plan["blocks"]:
                if b["tlx"]:
                    model_form(store, session.id, b["block"])
            store.finish_session(session.id)
    return root


def test_study_power_end_to_end(pilot_root, tmp_path):
    from harness_helpers import study_cli

    r = study_cli("power", f"storage.root={pilot_root}", "study=pilot", "replicates=500",
                  "mixed_replicates=20", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "reports" / "pilot" / "power"
    t = pd.read_csv(out / "power.csv")
    assert tuple(t.columns) == pw.POWER_COLUMNS
    assert set(t["outcome"]) == {"completion_time_s", "wwl"}
    assert set(t["effect_source"]) >= {"pilot", "ci_bound"}
    assert len(t[t["model"] == "paired_t"]) == 2 * 2 * 2 * 19
    assert len(t[t["model"] == "mixedlm"]) == 2 * 6 * 3
    for f in ("power.md", "power_curve.png", "power_curve.pdf", "wilcoxon.csv", "smallest_n.csv"):
        assert (out / f).is_file(), f
    assert "power: paired t (pilot)" in r.stdout
    # the console says what the figures rest on: a small pilot, model NASA-TLX forms
    assert "warning: these figures rest on a pilot of 4 participants" in r.stdout
    assert "fewer than 10: a rough guide, not a plan" in r.stdout
    assert "wwl: pilot d_z " in r.stdout and "response-model output, not measurements" in r.stdout
    md = (out / "power.md").read_text()
    assert "What the figures rest on: a pilot of 4 participants" in md
    meta = json.loads((out / "power.json").read_text())
    assert meta["basis"]["participants"] == 4 and meta["basis"]["warn"] is True
    again = study_cli("power", f"storage.root={pilot_root}", "study=pilot", cwd=tmp_path)
    assert again.returncode == 2 and "overwrite=true" in again.stderr

    # the report includes the section, and keeps power/ when it is replaced
    for extra in ([], ["overwrite=true"]):
        r = study_cli("report", f"storage.root={pilot_root}", "study=pilot", *extra, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    md = (tmp_path / "reports" / "pilot" / "report.md").read_text()
    assert "Sample size (simulated from this study as a pilot)" in md
    assert "](power/power_curve.png)" in md
    assert "Sample size (simulated" in (tmp_path / "reports" / "pilot" / "report.html").read_text()
    assert (out / "power.csv").is_file()


@pytest.mark.parametrize("arg, says", [("n=[1]", "n=[1] is invalid"),
                                       ("replicates=0", "replicates=0 is invalid"),
                                       ("effect=0", "nonzero")])
def test_study_power_bad_input_is_one_line_and_writes_nothing(pilot_root, tmp_path, arg, says):
    from harness_helpers import study_cli

    r = study_cli("power", f"storage.root={pilot_root}", "study=pilot", arg, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert says in r.stderr
    assert not (tmp_path / "reports").exists()


def test_study_power_refuses_an_effect_against_the_pilot(pilot_root, tmp_path):
    from harness_helpers import study_cli

    r = study_cli("power", f"storage.root={pilot_root}", "study=pilot", "effect=10%", "mixed=false",
                  cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "sign differs" in r.stderr, r.stderr
    assert not (tmp_path / "reports").exists()
