"""Tables III and IV recomputed from the seed's rows (the "All" row computed, never copied), the
percent change, the other tables and the renderers."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis import tables
from analysis_testdata import SEED_TIME, SEED_WWL, seed_tlx, seed_trials, trial_row, values_from


def test_table_iii_all_row_is_mean_of_rows_not_the_printed_one():
    t = tables.condition_table(values_from(SEED_TIME, "completion_time_s"))
    assert list(t.columns) == ["participant", "unassisted", "assisted", "change_pct"]
    all_row = t[t.participant == "All"].iloc[0]
    assert all_row.unassisted == pytest.approx(63.55) and all_row.assisted == pytest.approx(53.75)
    # the seed's printed value is not the mean of its rows
    assert all_row.unassisted != pytest.approx(62.5)
    assert all_row.change_pct == pytest.approx(100 * (53.75 - 63.55) / 63.55)  # -15.42 %
    assert round(all_row.change_pct, 1) == -15.4
    a = t[t.participant == "A"].iloc[0]
    assert a.change_pct == pytest.approx(100 * (49.6 - 57.9) / 57.9)
    assert t.attrs["n_all"] == 4


def test_table_iv():
    t = tables.condition_table(values_from(SEED_WWL, "wwl"))
    all_row = t[t.participant == "All"].iloc[0]
    assert all_row.unassisted == pytest.approx(52.675) and all_row.assisted == pytest.approx(38.275)
    assert all_row.change_pct == pytest.approx(100 * (38.275 - 52.675) / 52.675)  # -27.3 %


def test_table_iii_from_trials():
    t = tables.completion_time_table(seed_trials())
    all_row = t[t.participant == "All"].iloc[0]
    assert all_row.unassisted == pytest.approx(63.55) and all_row.assisted == pytest.approx(53.75)


def test_all_row_averages_complete_participants_only():
    v = values_from(SEED_TIME, "completion_time_s")
    v = v[~((v.participant == "D") & (v.condition == "assisted"))]
    t = tables.condition_table(v)
    all_row = t[t.participant == "All"].iloc[0]
    assert all_row.unassisted == pytest.approx(np.mean([57.9, 65.5, 65.0]))
    assert t.attrs["n_all"] == 3
    assert np.isnan(t[t.participant == "D"].assisted.iloc[0])


def test_tlx_tables():
    f = seed_tlx()
    raw = tables.tlx_table(f, "raw_tlx")
    a = raw[raw.participant == "A"].iloc[0]
    assert a.unassisted == pytest.approx(np.mean([60, 50, 40, 30, 55, 45]))
    mental = tables.tlx_table(f, "mental")
    assert (mental[mental.participant == "All"].unassisted.iloc[0]
            == pytest.approx(np.mean([60, 65, 70, 75])))
    s = tables.tlx_summary_table(f)
    assert set(s.measure) == {"wwl", "raw_tlx", "mental", "physical", "temporal", "performance",
                              "effort", "frustration"}


def test_success_and_secondary_tables():
    t = seed_trials()
    t = pd.concat([t, pd.DataFrame([trial_row("A", 4, "assisted", 4, np.nan, outcome="failed",
                                              reason="timeout"),
                                    trial_row("B", 4, "assisted", 4, np.nan, outcome="aborted",
                                              reason="device")])],
                  ignore_index=True)
    s = tables.success_table(t).set_index("condition")
    assert (s.loc["assisted", "success"] == 12 and s.loc["assisted", "failed"] == 1
            and s.loc["assisted", "aborted"] == 1)
    assert s.loc["assisted", "success_rate"] == pytest.approx(12 / 13)
    assert s.loc["assisted", "participant_mean_rate"] == pytest.approx((0.75 + 1 + 1 + 1) / 4)
    assert s.loc["unassisted", "success_rate"] == 1.0
    assert len(tables.secondary_table(t)) == 0
    t["path_length_m"] = 0.5
    t.loc[t.condition == "assisted", "path_length_m"] = 0.4
    sec = tables.secondary_table(t)
    assert sec.set_index("condition").loc["assisted", "mean"] == pytest.approx(0.4)
    assert sec.unit.iloc[0] == "m"


def test_segmentation_tables():
    acc = pd.DataFrame({"split": ["training"] * 3 + ["testing"] * 2,
                        "accuracy": [0.9, 0.88, 0.875, 0.86, 0.846]})
    a = tables.accuracy_table(acc).set_index("split")
    assert a.loc["testing", "accuracy_mean"] == pytest.approx(0.853)
    assert a.loc["training", "accuracy_sd"] == pytest.approx(np.std([0.9, 0.88, 0.875], ddof=1))
    lat = pd.DataFrame({"features_s": [0.044, 0.045], "standardization_s": [0.0002, 0.0002],
                        "prediction_s": [0.0005, 0.0005], "delivery_s": [0.0002, 0.0002]})
    L = tables.latency_table(lat).set_index("module")
    assert L.loc["features", "mean_ms"] == pytest.approx(44.5)
    assert L.loc["total", "mean_ms"] == pytest.approx(45.4)
    long = tables.latency_long(lat)
    assert (tables.latency_table(long).set_index("module").loc["total", "mean_ms"]
            == pytest.approx(45.4))


def test_renderers(tmp_path):
    t = tables.condition_table(values_from(SEED_TIME, "completion_time_s"))
    md = tables.to_markdown(t)
    assert md.splitlines()[0] == "| participant | unassisted | assisted | change_pct |"
    assert "| All | 63.55 | 53.75 | -15.42 |" in md
    tex = tables.to_latex(t, caption="Completion time (s)", label="tab:time")
    assert r"\toprule" in tex and r"\bottomrule" in tex and r"change\_pct" in tex
    lines = tex.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("All"))
    assert lines[i - 1] == r"\midrule"
    assert r"\caption{Completion time (s)}" in tex and r"\label{tab:time}" in tex
    assert tables.latex_escape("50% & a_b") == r"50\% \& a\_b"
    p = tables.to_csv(t, tmp_path / "t.csv")
    back = pd.read_csv(p)
    assert back[back.participant == "All"].unassisted.iloc[0] == pytest.approx(63.55, abs=1e-12)
