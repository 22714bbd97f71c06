"""The report where a study is unusual: a protocol that familiarises only some conditions (the
learning curves keep every test trial out of the familiarisation band), no offline evaluation
(the live latency is captioned as the study's own trials), and a study whose every trial failed
(a sentence instead of an empty table or plot, and no warning)."""
from __future__ import annotations

import warnings

import numpy as np

from analysis import figures
from analysis.report import write_report
from analysis.schema import validate_trials
from analysis_testdata import seed_trials
from report_testdata import segmentation_inputs, validity_study


def _band_and_points(fig):
    ax = fig.axes[0]
    (band,) = ax.patches
    lo, hi = band.get_x(), band.get_x() + band.get_width()
    points = {ln.get_label(): np.asarray(ln.get_xdata(), float) for ln in ax.get_lines()}
    return lo, hi, points


def test_learning_curves_keep_test_trials_out_of_the_familiarisation_band():
    t, _ = validity_study(4)
    lo, hi, points = _band_and_points(figures.learning_curve_figure(validate_trials(t)).figure)
    assert set(points) == {"unassisted", "placebo", "assisted_oracle", "wrong_target"}
    for cond, x in points.items():
        inside = x[(x > lo) & (x < hi)]
        # only unassisted was familiarised: its 2 familiarisation trials, and nothing else, in the
        # band
        assert inside.tolist() == ([-1.0, 0.0] if cond == "unassisted" else []), cond
        assert x[x > hi].tolist() == [1.0, 2.0, 3.0], cond
    pos = figures.learning_positions(validate_trials(t))
    assert (pos.loc[pos.phase == "test", "learning_x"] >= 1).all()
    assert (pos.loc[pos.phase == "familiarisation", "learning_x"] <= 0).all()


def test_live_latency_without_an_evaluation_is_captioned_as_the_studys_trials(tmp_path):
    seg = segmentation_inputs()
    live_only = {k: seg[k] for k in ("closed_loop", "live_latency")}
    md = write_report(tmp_path / "live", seed_trials(), None, {}, live_only,
                      mixed=False).read_text()
    assert "streaming held-out demonstrations" not in md
    assert "in the study's own assisted trials (the segmenter ran beside the simulation); no " \
           "offline evaluation (study evaluate) was found" in md
    assert "figures/live_latency.png" in md and "data/latency.csv" not in md


def test_a_study_where_every_trial_failed_says_so_without_empty_tables_or_warnings(tmp_path):
    t, f = validity_study(4, fail_all=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        md = write_report(tmp_path / "r", t, f, {}).read_text()
    section = md[md.index("## Completion time"): md.index("## Success rate")]
    assert ("No successful trial in the analysed phase, so no completion times: no table or figure"
            in section)
    assert "|" not in section and "![" not in section  # no table, no figure
    assert not (tmp_path / "r" / "figures" / "completion_time.png").exists()
    assert not (tmp_path / "r" / "figures" / "learning_curves.png").exists()
    # the success table says what happened
    assert "| unassisted | 4 | 12 | 0 | 12 | 0 | 0.000 |" in md
    # the brief's mixed-model lines, not available, still name their comparisons
    brief = md[md.index("## Results in brief"): md.index("## Completion time")]
    mixed = [line for line in brief.splitlines() if line.startswith("- ") and "mixed model" in line]
    assert [m[2:].split(",")[0] for m in mixed] == ["assisted_oracle vs unassisted",
                                                    "placebo vs unassisted",
                                                    "wrong_target vs unassisted"]
