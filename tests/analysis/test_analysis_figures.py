"""Each figure is drawn headless and written as a non-empty PNG and PDF."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from matplotlib.container import ErrorbarContainer
from scipy import stats as sps

from analysis import figures, stats, units
from analysis_testdata import SEED_TIME, seed_tlx, seed_trials, values_from


def _check(fig, tmp_path, name):
    png, pdf, data = figures.save_figure(fig, tmp_path / name)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 1000
    assert data == png.read_bytes()


def _intervals(ax) -> list[tuple[float, float, float]]:
    """(x, low, high) of every error bar drawn on ``ax``."""
    out = []
    for c in ax.containers:
        if isinstance(c, ErrorbarContainer) and c.lines[2]:
            (x0, y0), (_, y1) = c.lines[2][0].get_segments()[0]
            out.append((float(x0), float(min(y0, y1)), float(max(y0, y1))))
    return out


def test_paired_and_learning_curves(tmp_path):
    t = seed_trials()
    v = units.trial_values(t, "completion_time_s")
    drawn = figures.paired_figure(v, "completion_time_s")
    fig = drawn.figure
    ax = fig.axes[1]
    assert [tk.get_text() for tk in ax.get_xticklabels()] == ["unassisted", "assisted"]
    assert len(ax.collections[0].get_segments()) == 4  # one paired line per participant
    _check(fig, tmp_path, "paired")
    _check(figures.learning_curve_figure(t).figure, tmp_path, "learning")


def test_the_headline_panel_shows_each_participants_difference_with_the_paired_t_ci():
    v = values_from(SEED_TIME, "completion_time_s")
    drawn = figures.paired_figure(v, "completion_time_s")
    ax_d, ax_v = drawn.figure.axes
    d = np.array([a - u for u, a in SEED_TIME.values()])
    points = np.sort(ax_d.collections[0].get_offsets()[:, 1])
    assert points.tolist() == pytest.approx(np.sort(d).tolist())       # one point per participant
    row = stats.paired_ttest([u for u, _ in SEED_TIME.values()],
                             [a for _, a in SEED_TIME.values()]).iloc[0]
    (_, low, high), = _intervals(ax_d)
    assert (low, high) == pytest.approx((row.ci_low, row.ci_high))      # the paired t-test's CI
    # the conditions' intervals are within-participant (Cousineau 2005 with Morey 2008's correction)
    wide = np.array(list(SEED_TIME.values()))
    norm = wide - wide.mean(axis=1, keepdims=True) + wide.mean()
    half = sps.t.ppf(0.975, 3) * norm.std(axis=0, ddof=1) / 2 * np.sqrt(2)
    got = sorted(_intervals(ax_v))
    for (x, lo, hi), h, m in zip(got, half, wide.mean(axis=0)):
        assert (lo, hi) == pytest.approx((m - h, m + h))
    assert half == pytest.approx(np.full(2, row.ci_high - row.ci_low) / 2 / np.sqrt(2))
    assert "paired t-test" in drawn.caption and "within-participant 95% CIs" in drawn.caption
    assert "Cousineau" in drawn.caption and "Morey" in drawn.caption and not drawn.clipped


def test_axes_stay_within_the_measures_range_and_a_cut_interval_is_marked():
    # two participants: the t(1) intervals are wide; the time axis stays at 0 and above
    v = values_from({"A": (57.9, 49.6), "B": (65.5, 20.0)}, "completion_time_s")
    drawn = figures.paired_figure(v, "completion_time_s")
    ax_v = drawn.figure.axes[1]
    assert ax_v.get_ylim()[0] >= 0
    for _, lo, _ in _intervals(ax_v):
        assert lo >= 0
    if drawn.clipped:
        assert "cut at its bound" in drawn.caption and "arrow" in drawn.caption
    # WWL near the top of its 0-100 scale: the axis is 0-100 and the cut interval is marked
    w = values_from({"A": (96.0, 60.0), "B": (99.0, 62.0), "C": (80.0, 70.0)}, "wwl")
    drawn = figures.paired_figure(w, "wwl")
    ax_d, ax_v = drawn.figure.axes
    assert ax_v.get_ylim() == (0.0, 100.0)
    assert all(0 <= lo and hi <= 100 for _, lo, hi in _intervals(ax_v))
    assert -100 <= ax_d.get_ylim()[0] and ax_d.get_ylim()[1] <= 100
    assert [c.bound for c in drawn.clipped] == [100.0]
    assert "unassisted (at 100)" in drawn.caption and "marked with an arrow" in drawn.caption
    arrows = [ln for ln in ax_v.get_lines() if ln.get_marker() == "^"]
    assert len(arrows) == 1 and arrows[0].get_ydata()[0] == 100.0


def test_tlx_figure(tmp_path):
    f = seed_tlx()
    v = pd.concat([units.tlx_values(f, m) for m in units.TLX_MEASURES], ignore_index=True)
    drawn = figures.tlx_figure(v)
    _check(drawn.figure, tmp_path, "tlx")
    ax = drawn.figure.axes[0]
    assert ax.get_ylim() == (0.0, 100.0)
    assert all(0 <= lo and hi <= 100 for _, lo, hi in _intervals(ax))
    assert "within-participant 95% CIs" in drawn.caption
    # ratings at the top of the scale: an interval cut at 100 is marked and named
    top = v.copy()
    top.loc[(top.measure == "mental") & (top.condition == "unassisted"),
            "value"] = [100.0, 100.0, 70.0, 100.0]
    drawn = figures.tlx_figure(top)
    assert any("mental, unassisted" == c.what and c.bound == 100 for c in drawn.clipped)
    assert "mental, unassisted (at 100)" in drawn.caption


def test_learning_curves_stay_at_zero_and_above():
    t = seed_trials({"A": (57.9, 49.6), "B": (65.5, 10.0)}, familiarisation=False)
    drawn = figures.learning_curve_figure(t)
    assert drawn.figure.axes[0].get_ylim()[0] >= 0
    assert [c.bound for c in drawn.clipped] == [0.0, 0.0, 0.0][:len(drawn.clipped)]
    assert drawn.clipped and "cut at its bound" in drawn.caption


def test_segmentation_timeline(tmp_path):
    truth = np.repeat(np.arange(9), 20)
    pred = np.roll(truth, 3)
    fig = figures.segmentation_timeline(truth, pred, np.arange(truth.size) * 0.1,
                                        [f"s{i}" for i in range(9)])
    # 9 boundaries (8 + the wrap) x 3 samples: 153 of 180 agree
    assert "0.850" in fig.axes[0].get_title()
    _check(fig, tmp_path, "timeline")
    with pytest.raises(ValueError, match="differ in length"):
        figures.segmentation_timeline(truth, pred[:-1], np.arange(truth.size), ["a"] * 9)
    assert figures._runs(np.array([1, 1, 2, 2, 2, 1])) == [(0, 2, 1), (2, 5, 2), (5, 6, 1)]


def test_latency_figure(tmp_path):
    rng = np.random.default_rng(0)
    wide = pd.DataFrame({"features_s": rng.normal(0.0445, 0.003, 200),
                         "prediction_s": rng.normal(5e-4, 5e-5, 200)})
    fig = figures.latency_figure(wide)
    assert ([t.get_text() for t in fig.axes[0].get_yticklabels()]
            == ["features", "prediction", "total"])
    _check(fig, tmp_path, "latency")
    _check(figures.latency_figure(wide.melt(var_name="module", value_name="time_s")), tmp_path,
           "latency_long")
