"""write_report: every file written, provenance first, exclusions explained, missing data never
fatal, and an existing report never overwritten silently."""
from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from analysis.report import write_report
from analysis.schema import SchemaError
from analysis_testdata import seed_tlx, seed_trials

PROV = dict(protocol="seed_replication", code_version="0123abc", segmenter_model="hier-gmm-7")


def _missing_data():
    t = seed_trials()
    t = t[~((t.participant == "D") & (t.condition == "assisted"))].copy()  # only one condition
    i = t.index[(t.participant == "A") & (t.phase == "test")][0]
    # an aborted trial
    t.loc[i, ["outcome", "reason", "completion_time_s"]] = ["aborted", "device", np.nan]
    f = seed_tlx()
    f = f[f.participant != "C"]                                                      # no TLX
    f = f[~((f.participant == "D") & (f.condition == "assisted"))]
    return t, f


def _segmentation():
    truth = np.repeat(np.arange(9), 10)
    return dict(model="hier-gmm-7",
                accuracy=pd.DataFrame({"split": ["training", "training", "testing"],
                                       "accuracy": [0.9, 0.87, 0.85]}),
                latency=pd.DataFrame({"features_s": [0.044, 0.046],
                                      "prediction_s": [0.0005, 0.0006]}),
                closed_loop=pd.DataFrame({"participant": ["A", "B"], "accuracy": [0.8, 0.9],
                                          "activation_delay_s": [0.2, 0.3]}),
                timeline=dict(truth=truth, predicted=np.roll(truth, 2),
                              times=np.arange(truth.size) / 10,
                              segments=[f"s{i}" for i in range(9)]))


def test_report_with_missing_data_writes_everything(tmp_path):
    t, f = _missing_data()
    out = tmp_path / "reports" / "seed"
    md_path = write_report(out, t, f, PROV, _segmentation(),
                           exclusions=[dict(participant="B", block=4, trial=3,
                                            reason="tool slipped off the arm")])
    assert md_path == out / "report.md"
    manifest = json.loads((out / "manifest.json").read_text())
    for rel in manifest["files"]:
        p = out / rel
        assert p.is_file() and p.stat().st_size > 0, rel
    names = set(manifest["files"])
    for rel in ("report.md", "report.html", "data/trials.csv", "data/tlx.csv",
                "data/statistics.csv", "data/exclusions.csv", "data/participant_values.csv",
                "data/completion_time.csv", "data/wwl.csv", "tables/completion_time.tex",
                "tables/wwl.tex", "tables/raw_tlx.tex", "tables/tlx_mental.tex",
                "figures/completion_time.png", "figures/completion_time.pdf", "figures/wwl.pdf",
                "figures/learning_curves.png", "figures/segmentation_timeline.png",
                "figures/latency.pdf", "data/segmentation_accuracy.csv", "data/latency.csv",
                "data/closed_loop.csv"):
        assert rel in names, rel
    md = md_path.read_text()
    # provenance opens the report
    head = md[:md.index("## What was excluded")]
    for word in ("seed_replication", "0123abc", "hier-gmm-7", "4 (people)"):
        assert word in head, word
    body = md[md.index("## What was excluded"):]
    assert "familiarisation trials: excluded by design" in body
    assert ("aborted: device" in body and "no NASA-TLX form" in body
            and "no value in assisted" in body)
    assert "declared: tool slipped off the arm (1 trials" in body
    # statistics CSV: the DESIGN columns, n reflects exclusions
    s = pd.read_csv(out / "data" / "statistics.csv")
    assert list(s.columns[:15]) == ["outcome", "family", "test", "n", "mean_unassisted",
                                    "mean_assisted", "mean_diff", "ci_low", "ci_high", "statistic",
                                    "df", "p", "p_holm", "effect_size", "effect_name"]
    assert s[(s.family == "primary") & (s.outcome == "completion_time_s")].n.iloc[0] == 3
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len([f for f in names if f.endswith(".png")])
    assert not re.search(r'src="(?!data:)', html)  # self-contained
    tex = (out / "tables" / "completion_time.tex").read_text()
    assert r"\toprule" in tex


def test_report_refuses_to_overwrite(tmp_path):
    t, f = seed_trials(), seed_tlx()
    out = tmp_path / "r"
    write_report(out, t, f, PROV)
    before = (out / "report.md").read_text()
    with pytest.raises(FileExistsError, match=re.escape(str(out / "report.md"))):
        write_report(out, t, f, PROV)
    assert (out / "report.md").read_text() == before
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match=re.escape(str(other))):
        write_report(other, t, f, PROV)


def test_report_overwrite_replaces_only_its_own_files(tmp_path):
    t, f = seed_trials(), seed_tlx()
    out = tmp_path / "r"
    write_report(out, t, f, PROV, _segmentation())
    assert (out / "figures" / "latency.png").exists()
    (out / "notes.txt").write_text("mine")
    write_report(out, t, None, PROV, overwrite=True)
    # files the new report does not write are gone; files that were never the report's stay
    assert (not (out / "figures" / "latency.png").exists()
            and not (out / "data" / "tlx.csv").exists())
    assert (out / "notes.txt").read_text() == "mine"
    assert "No NASA-TLX forms" in (out / "report.md").read_text()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".r.")]  # no staging folder left


def test_report_single_condition_and_bad_input(tmp_path):
    t = seed_trials()
    one = t[t.condition == "unassisted"]
    md = write_report(tmp_path / "one", one, None, {}).read_text()
    assert "No paired comparison is possible" in md and "not recorded" in md
    bad = t.copy()
    bad.loc[3, "condition"] = "semi"
    with pytest.raises(SchemaError, match="trials row 4: condition 'semi'"):
        write_report(tmp_path / "bad", bad, None, PROV)
    assert not (tmp_path / "bad").exists()


def test_report_file_in_the_way(tmp_path):
    p = tmp_path / "x"
    p.write_text("")
    with pytest.raises(FileExistsError, match="not a folder"):
        write_report(p, seed_trials(), None, PROV)
