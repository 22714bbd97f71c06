"""The report's tables as a paper uses them: one results table in the form journals print, the
full tidy statistics kept in the CSV, headers that are labels with units, counts as integers in
the tables and the CSVs, booktabs LaTeX that fits the page."""
from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from analysis import labels
from analysis.compare import analyse
from analysis.report import write_report
from analysis.results_table import format_p, results_table
from analysis.schema import validate_trials
from analysis_testdata import seed_tlx, seed_trials
from report_testdata import segmentation_inputs, validity_study

PROV = dict(protocol="seed", code_version="0123abc", segmenter_model="segmenter.pt")
#: Tidy identifiers that must never be a header a reader sees.
RAW = ("p95_ms", "frames_read", "mean_ms", "change_pct", "success_rate", "participant_mean_rate",
       "p_holm", "effect_size", "mean_diff", "ci_low", "min_d_z", "accuracy_mean",
       "activation_delay_s")


def _section(md: str, heading: str) -> str:
    start = md.index(f"## {heading}\n")
    nxt = md.find("\n## ", start + 1)
    return md[start: nxt if nxt > 0 else None]


def _header_lines(md: str) -> list[str]:
    """The header row of every Markdown table (the line above each | --- | line)."""
    lines = md.splitlines()
    return [lines[i - 1] for i, line in enumerate(lines)
            if re.fullmatch(r"\|( (:?---:?) \|)+", line)]


@pytest.fixture(scope="module")
def seed_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed") / "r"
    write_report(out, seed_trials(), seed_tlx(), PROV, segmentation_inputs())
    return out


def test_the_results_table_is_the_journal_form(seed_report):
    s = pd.read_csv(seed_report / "data" / "statistics.csv", keep_default_na=False, na_values=[""])
    v = pd.read_csv(seed_report / "data" / "participant_values.csv")
    res = results_table(s, v)
    assert list(res.columns) == ["Outcome", "unassisted M (SD)", "assisted M (SD)",
                                 "Difference [95% CI]", "t(df)", "p", "Holm p", "d_z"]
    ct = res.iloc[0]
    row = s[(s.test == "paired_t") & (s.outcome == "completion_time_s")].iloc[0]
    u = v[(v.measure == "completion_time_s") & (v.condition == "unassisted")].value
    assert ct["Outcome"] == "Completion time (s)"
    assert ct["unassisted M (SD)"] == f"{u.mean():.2f} ({u.std(ddof=1):.2f})" == "63.55 (3.78)"
    assert ct["Difference [95% CI]"] == f"{row.mean_diff:.2f} [{row.ci_low:.2f}, {row.ci_high:.2f}]"
    assert ct["t(df)"] == f"{row.statistic:.2f} (3)" and ct["d_z"] == f"{row.effect_size:.2f}"
    assert ct["p"] == format_p(row.p) and ct["Holm p"] == format_p(row.p_holm)
    # the primary family first
    assert res.iloc[1]["Outcome"] == "NASA-TLX weighted workload (WWL, 0-100)"
    assert format_p(0.0004) == "< .001" and format_p(0.0172) == ".017" and format_p(1.0) == "1.000"
    # the report shows it, not the 16-column dump; the CSV keeps every column
    stat = _section((seed_report / "report.md").read_text(), "Statistics")
    assert ("| Outcome | unassisted M (SD) | assisted M (SD) | Difference [95% CI] | t(df) | p | "
            "Holm p | d_z |" in stat)
    assert "| Completion time (s) | 63.55 (3.78) |" in stat
    assert {"p_holm", "effect_size", "ci_high", "note"} <= set(s.columns) and len(s.columns) == 19
    tex = (seed_report / "tables" / "results.tex").read_text()
    assert r"\toprule" in tex and r"$d_z$" in tex and r"Holm $p$" in tex and r"\resizebox" in tex


def test_with_more_than_two_conditions_every_row_names_its_comparison():
    t, _ = validity_study(4)
    a = analyse(validate_trials(t), None, mixed=False)
    res = results_table(a.statistics, a.values)
    assert (list(res.columns[:4])
            == ["Outcome", "Comparison", "unassisted M (SD)", "Compared M (SD)"])
    assert len(res) == 3 * 6  # completion time, success rate and the four secondary outcomes
    assert res["Comparison"].drop_duplicates().tolist() == [
        "assisted_oracle vs unassisted", "placebo vs unassisted", "wrong_target vs unassisted"]


def test_headers_are_labels_with_units_and_counts_are_integers(seed_report):
    md = (seed_report / "report.md").read_text()
    heads = " ".join(_header_lines(md))
    for raw in RAW:
        assert raw not in heads, raw
    for label in ("p95 latency (ms)", "Mean latency (ms)", "Change (%)", "Success rate (0-1)",
                  "Frames", "Accuracy (0-1)", "F1@50 (0-100)", "Transition recall (0-1)",
                  "Smallest detectable d_z"):
        assert label in heads, label
    # a mean of counts, 3 trials
    assert "| Frames read | 3 | 308.00 |" in md.replace("308.000", "308.00")
    lat = _section(md, "Segmentation")
    assert (re.search(r"\| total \| 400 \| ", lat)
            and not re.search(r"\| \d+\.0+ \|", lat.split("Online time")[1][:600]))
    assert "| unassisted | 4 | 12 | 12 | 0 | 0 |" in md  # the success table's counts
    # exported counts are integers: the closed loop's frames, the trials' drops
    per_trial = (seed_report / "data" / "closed_loop_per_trial.csv").read_text().splitlines()
    assert per_trial[1].split(",")[1] == "317" and per_trial[4].split(",")[1] == ""
    assert (pd.read_csv(seed_report / "data" / "closed_loop_per_trial.csv").frames_read.dtype
            == float)  # NaN row
    assert pd.read_csv(seed_report / "data" / "latency.csv").frames.dtype == np.int64
    # the offline and the live latency side by side, each captioned as what it is
    assert ("streaming held-out demonstrations (study evaluate)" in lat
            and "study's own assisted trials" in lat)


def test_integer_counts_and_labels():
    df = pd.DataFrame({"n": [3.0, np.nan], "frames": [317.0, 5.0], "mean": [1.5, 2.0],
                       "drops": [0.5, 1.0]})
    out = labels.integer_counts(df)
    assert str(out["n"].dtype) == "Int64" and out["frames"].dtype == np.int64
    # not whole numbers: left alone
    assert out["mean"].dtype == float and out["drops"].dtype == float
    shown = labels.present(pd.DataFrame({"p95_ms": [1.0], "assisted": [2.0]}))
    assert list(shown.columns) == ["p95 latency (ms)", "assisted"]
    assert labels.measure_heading("completion_time_s") == "Completion time (s)"
    assert labels.measure_heading("raw_tlx") == "Raw TLX (0-100)"
