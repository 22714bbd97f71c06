"""The benchmark script runs end to end on a tiny setting and writes its CSV files."""
from __future__ import annotations

import pandas as pd

from segmenter.bench import main


def test_bench_smoke(tmp_path, capsys):
    sets = ["visual.epochs=0", "visual.frames_per_epoch=50", "autoencoder.epochs=1",
            "evaluation.n_test=2", "clustering.visual_k_max=3", "clustering.kinematic_k_max=2"]
    argv = ["--preset", "fast", "--n", "4", "--image-size", "32", "--hz", "2",
            "--duration-scale", "0.5", "--methods", "hierarchical", "time_prior",
            "--latency-presets", "fast", "--latency-frames", "5", "--out", str(tmp_path)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    table = pd.read_csv(tmp_path / "table1_fast.csv")
    assert set(table["method"]) == {"hierarchical", "time_prior"}
    lat = pd.read_csv(tmp_path / "table2_latency.csv")
    assert "bare_resnet18_forward" in set(lat["module"])
    assert "Table I" in capsys.readouterr().out
