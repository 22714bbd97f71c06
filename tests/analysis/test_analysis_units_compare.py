"""The unit of analysis (participant means of successful test trials), the exclusions it records,
and the analysis plan (families, Holm) on small studies worked out by hand."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from analysis import stats
from analysis import units
from analysis.compare import analyse, family_of
from analysis.schema import STATISTICS_COLUMNS, STATISTICS_EXTRA_COLUMNS
from analysis_testdata import SEED_TIME, seed_trials, tlx_row, trial_row


def test_participant_means_use_successful_test_trials_only(trials4):
    t = trials4.copy()
    # a failed and an aborted extra test trial with absurd times must not count
    t = pd.concat([t, pd.DataFrame([trial_row("A", 3, "unassisted", 4, 999.0, outcome="failed",
                                              reason="timeout"),
                                    trial_row("A", 3, "unassisted", 5, np.nan, outcome="aborted",
                                              reason="device")])],
                  ignore_index=True)
    v = units.trial_values(t, "completion_time_s")
    a = v[(v.participant == "A") & (v.condition == "unassisted")].iloc[0]
    # familiarisation (200 s) and the failures ignored
    assert a.value == pytest.approx(57.9) and a.n == 3
    sr = units.trial_values(t, "success_rate")
    assert (sr[(sr.participant == "A") & (sr.condition == "unassisted")].value.iloc[0]
            == pytest.approx(3 / 4))
    ex = units.trial_exclusions(t)
    assert set(ex.reason) == {"failed: timeout", "aborted: device"}
    assert ex[ex.reason == "aborted: device"].measure.iloc[0] == "all"
    with_fam = units.trial_values(t, "completion_time_s", phase=None)
    assert (with_fam[(with_fam.participant == "A") & (with_fam.condition == "unassisted")].n.iloc[0]
            == 6)


def test_pairs_exclude_participant_lacking_a_condition(trials4):
    t = trials4[~((trials4.participant == "D") & (trials4.condition == "assisted"))]
    wide, ex = units.paired(units.trial_values(t, "completion_time_s"), "assisted",
                            measure="completion_time_s")
    assert list(wide.participant) == ["A", "B", "C"]
    assert len(ex) == 1 and ex.participant.iloc[0] == "D" and ex.condition.iloc[0] == "assisted"
    assert "no value in assisted" in ex.reason.iloc[0]


def test_double_entry_forms():
    same = pd.DataFrame([tlx_row("A", 3, "unassisted", [50] * 6, entry="1"),
                         tlx_row("A", 3, "unassisted", [50] * 6, entry="2"),
                         tlx_row("B", 3, "unassisted", [50] * 6, entry="1"),
                         tlx_row("B", 3, "unassisted", [55] + [50] * 5, entry="2")])
    forms, ex = units.tlx_forms(same)
    assert list(forms.participant) == ["A"]
    assert ex.participant.tolist() == ["B"] and "disagree" in ex.reason.iloc[0]


def test_trial_indices():
    t = units.add_trial_indices(seed_trials())
    a = t[t.participant == "A"].sort_values("session_index")
    assert a.session_index.tolist() == list(range(1, 13))
    assert a[a.condition == "assisted"].condition_index.tolist() == [1, 2, 3, 4, 5, 6]
    assert units.condition_order(t).loc["A"] == "unassisted>assisted"


def test_analyse_seed_study(trials4, tlx4):
    a = analyse(trials4, tlx4)
    s = a.statistics
    assert tuple(s.columns) == STATISTICS_COLUMNS + STATISTICS_EXTRA_COLUMNS + stats.DF_COLUMNS
    prim = s[s.family == "primary"]
    assert sorted(prim.outcome) == ["completion_time_s", "wwl"] and set(prim.test) == {"paired_t"}
    ct = prim[prim.outcome == "completion_time_s"].iloc[0]
    ref = sps.ttest_rel([v[1] for v in SEED_TIME.values()], [v[0] for v in SEED_TIME.values()])
    assert ct.p == pytest.approx(ref.pvalue) and ct.n == 4
    # Holm in the primary family of two: the smaller p doubled, the larger max(p, that)
    p = np.sort(prim.p.to_numpy())
    assert (np.sort(prim.p_holm.to_numpy())
            == pytest.approx([min(1, 2 * p[0]), min(1, max(2 * p[0], p[1]))]))
    assert set(s.family) == {"primary", "secondary", "nonparametric", "assumption", "sensitivity"}
    assert (s[s.test == "wilcoxon"].family == "nonparametric").all()
    assert len(s[s.test == "mixedlm"]) == 1
    assert a.design["familiarisation_excluded"] == 24 and a.design["n_primary"] == 4
    assert a.power.loc[a.power.this_study, "min_d_z"].iloc[0] == pytest.approx(2.128, abs=0.01)
    assert (set(a.values.measure)
            >= {"completion_time_s", "success_rate", "wwl", "raw_tlx", "mental"})


def test_families():
    assert family_of("paired_t", "completion_time_s", "assisted") == "primary"
    assert family_of("paired_t", "wwl", "assisted") == "primary"
    assert family_of("paired_t", "wwl", "placebo") == "secondary"
    assert family_of("paired_t", "raw_tlx", "assisted") == "secondary"
    assert family_of("wilcoxon", "completion_time_s", "assisted") == "nonparametric"


def test_analyse_missing_data_never_raises(trials4, tlx4):
    t = trials4[~((trials4.participant == "D") & (trials4.condition == "assisted"))].copy()
    t.loc[t.index[(t.participant == "A") & (t.phase == "test")][0],
          ["outcome", "reason", "completion_time_s"]] = \
        ["aborted", "device", np.nan]
    f = tlx4[tlx4.participant != "C"]
    a = analyse(t, f)
    reasons = " | ".join(a.exclusions.reason.astype(str))
    assert ("aborted: device" in reasons and "no NASA-TLX form" in reasons
            and "no value in assisted" in reasons)
    ct = a.statistics[(a.statistics.family == "primary")
                      & (a.statistics.outcome == "completion_time_s")].iloc[0]
    wwl = a.statistics[(a.statistics.family == "primary") & (a.statistics.outcome == "wwl")].iloc[0]
    # D lacks assisted trials (its assisted form stands alone); C lacks TLX
    assert ct.n == 3 and wwl.n == 3
    one = analyse(trials4[trials4.condition == "unassisted"], None)
    assert len(one.statistics) == 0 and one.design["comparisons"] == []


def test_analyse_other_conditions_are_secondary(trials4):
    extra = seed_trials()
    extra = extra[extra.condition == "assisted"].copy()
    extra["condition"] = "placebo"
    extra["block"] += 2
    a = analyse(pd.concat([trials4, extra], ignore_index=True))
    plc = a.statistics[a.statistics.comparison == "placebo - unassisted"]
    assert len(plc) and (plc[plc.test == "paired_t"].family == "secondary").all()
    assert len(a.statistics[a.statistics.test == "mixedlm"]) == 2


def test_participant_without_test_trials_is_recorded(trials4, tlx4):
    t = trials4[~((trials4.participant == "D") & (trials4.phase == "test"))]
    a = analyse(t, tlx4[tlx4.participant != "C"])
    d = a.exclusions[a.exclusions.participant == "D"].iloc[0]
    assert d.condition == "unassisted, assisted" and d.measure == "completion_time_s, success_rate"
    c = a.exclusions[a.exclusions.participant == "C"]
    assert c.reason.tolist() == ["no NASA-TLX form"]  # once, not once per TLX measure


def test_analysis_never_imports_study_or_segmenter():
    import ast
    from pathlib import Path

    import analysis

    for path in Path(analysis.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""]
                     if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            for n in names:
                assert n.split(".")[0] not in ("study", "segmenter"), f"{path.name} imports {n}"
