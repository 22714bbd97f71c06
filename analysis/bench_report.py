"""Benchmark: the time ``write_report`` takes for a synthetic study of 200 participants x 12 trials.

Run as ``python -m analysis.bench_report [--participants N] [--out DIR] [--repeat K]``. The data
come from :func:`analysis.synthetic.synthetic_study` (seeded); the time is wall-clock time
(``time.perf_counter``) around ``write_report`` alone, into a fresh temporary folder each run, so
nothing is cached between runs. It prints one line per run and the best and median seconds. The
target is under 20 s on the project's 2-core machine.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from .report import write_report
from .synthetic import synthetic_study

TARGET_S = 20.0


def _segmentation(rng: np.random.Generator) -> dict:
    """A segmentation section of realistic size: 5 test sequences, 2000 frames of latency."""
    truth = np.repeat(np.arange(9), 60)
    pred = truth.copy()
    pred[rng.integers(0, truth.size, 40)] = rng.integers(0, 9, 40)
    lat = pd.DataFrame({"features_s": rng.normal(0.0445, 0.004, 2000).clip(0.01),
                        "standardization_s": rng.normal(2e-4, 2e-5, 2000).clip(1e-5),
                        "prediction_s": rng.normal(5e-4, 5e-5, 2000).clip(1e-5),
                        "delivery_s": rng.normal(2e-4, 2e-5, 2000).clip(1e-5)})
    acc = pd.DataFrame({"split": ["training"] * 9 + ["testing"] * 5,
                        "accuracy": np.r_[rng.normal(0.885, 0.025, 9),
                                          rng.normal(0.853, 0.016, 5)]})
    return dict(model="bench", accuracy=acc, latency=lat,
                timeline=dict(truth=truth, predicted=pred, times=np.arange(truth.size) / 10.0,
                              segments=[f"segment_{i}" for i in range(9)]))


def run(participants: int = 200, out: Path | None = None, repeat: int = 1,
        seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    trials, tlx = synthetic_study(participants, rng=rng)
    seg = _segmentation(rng)
    prov = dict(protocol="bench", code_version="bench", segmenter_model="bench")
    times = []
    for k in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            target = (out / f"run{k}") if out else Path(tmp) / "report"
            t0 = time.perf_counter()
            write_report(target, trials, tlx, prov, seg, overwrite=True)
            times.append(time.perf_counter() - t0)
        print(f"run {k + 1}: write_report for {participants} participants x "
              f"{len(trials) // participants} trials ({len(trials)} trials, "
              f"{len(tlx)} TLX forms): {times[-1]:.2f} s", flush=True)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.bench_report",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None,
                    help="keep the reports here (default: temporary)")
    args = ap.parse_args(argv)
    times = run(args.participants, args.out, args.repeat)
    best, med = min(times), statistics.median(times)
    print(f"best {best:.2f} s, median {med:.2f} s over {len(times)} run(s); target < "
          f"{TARGET_S:.0f} s: {'met' if med < TARGET_S else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
