"""The report benchmark runs and measures real time; the synthetic study it uses is valid."""
from __future__ import annotations

import numpy as np
import pytest

from analysis import bench_report
from analysis.schema import validate_study
from analysis.synthetic import synthetic_study


def test_synthetic_study_is_valid_and_sized():
    t, f = synthetic_study(10, rng=np.random.default_rng(4))
    t, f = validate_study(t, f)
    assert len(t) == 10 * 12 and len(f) == 10 * 2
    assert set(t.phase) == {"familiarisation", "test"}


def test_bench_small(capsys):
    times = bench_report.run(participants=12, repeat=1)
    assert len(times) == 1 and 0 < times[0] < 60
    assert "write_report for 12 participants x 12 trials" in capsys.readouterr().out


@pytest.mark.slow
def test_bench_200_reports_its_figure_against_the_target(capsys):
    assert bench_report.main(["--repeat", "1"]) == 0
    out = capsys.readouterr().out
    # the figure and whether it meets its target are the benchmark's output, not asserted here
    assert "200 participants x 12 trials" in out and "target < 20 s: " in out
