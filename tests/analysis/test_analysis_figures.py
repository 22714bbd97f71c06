"""Each figure is drawn headless and written as a non-empty PNG and PDF."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis import figures, units
from analysis_testdata import seed_tlx, seed_trials


def _check(fig, tmp_path, name):
    png, pdf, data = figures.save_figure(fig, tmp_path / name)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 1000
    assert data == png.read_bytes()


def test_paired_and_learning_curves(tmp_path):
    t = seed_trials()
    v = units.trial_values(t, "completion_time_s")
    fig = figures.paired_figure(v, "completion_time_s")
    ax = fig.axes[0]
    assert [tk.get_text() for tk in ax.get_xticklabels()] == ["unassisted", "assisted"]
    assert len(ax.collections[0].get_segments()) == 4  # one paired line per participant
    _check(fig, tmp_path, "paired")
    _check(figures.learning_curve_figure(t), tmp_path, "learning")


def test_tlx_figure(tmp_path):
    f = seed_tlx()
    v = pd.concat([units.tlx_values(f, m) for m in units.TLX_MEASURES], ignore_index=True)
    _check(figures.tlx_figure(v), tmp_path, "tlx")


def test_segmentation_timeline(tmp_path):
    truth = np.repeat(np.arange(9), 20)
    pred = np.roll(truth, 3)
    fig = figures.segmentation_timeline(truth, pred, np.arange(truth.size) * 0.1, [f"s{i}" for i in range(9)])
    assert "0.850" in fig.axes[0].get_title()  # 9 boundaries (8 + the wrap) x 3 samples: 153 of 180 agree
    _check(fig, tmp_path, "timeline")
    with pytest.raises(ValueError, match="differ in length"):
        figures.segmentation_timeline(truth, pred[:-1], np.arange(truth.size), ["a"] * 9)
    assert figures._runs(np.array([1, 1, 2, 2, 2, 1])) == [(0, 2, 1), (2, 5, 2), (5, 6, 1)]


def test_latency_figure(tmp_path):
    rng = np.random.default_rng(0)
    wide = pd.DataFrame({"features_s": rng.normal(0.0445, 0.003, 200), "prediction_s": rng.normal(5e-4, 5e-5, 200)})
    fig = figures.latency_figure(wide)
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["features", "prediction", "total"]
    _check(fig, tmp_path, "latency")
    _check(figures.latency_figure(wide.melt(var_name="module", value_name="time_s")), tmp_path, "latency_long")
