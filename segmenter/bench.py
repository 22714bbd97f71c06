"""Benchmark: Table I and Table II of a preset on synthetic demonstrations, as CSV and text.

    python -m segmenter.bench --preset fast --n 14 --out reports/segmenter-bench
    python -m segmenter.bench --preset fast --skip-eval --latency-presets paper fast

Synthetic demonstrations (:mod:`segmenter.synthetic`) stand in for ``study demos`` recordings
here; the ``study evaluate`` verb runs the same :func:`segmenter.evaluate.evaluate` on recorded
demonstrations. ``--latency-untrained`` times models whose backbone is not trained (the time of a
forward pass does not depend on the weights), which makes comparing presets cheap; say so when
quoting such figures.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import pandas as pd
import torch

from segmenter.config import load_preset
from segmenter.evaluate import evaluate, latency_table, summarize_folds, table_one
from segmenter.model import Segmenter
from segmenter.splits import configured_split
from segmenter.synthetic import SEGMENTS, make_demonstrations

COLUMNS = ["method", "decoding", "split", "accuracy_mean", "accuracy_sd", "edit_mean", "f1_10",
           "f1_25", "f1_50", "transition_precision", "transition_recall", "nmi"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--set", action="append", default=[], help="override, e.g. visual.epochs=1")
    ap.add_argument("--n", type=int, default=14)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--image-size", type=int, default=224, help="rendered frame size")
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--duration-scale", type=float, default=2.0)
    ap.add_argument("--p-drop", type=float, default=0.1)
    ap.add_argument("--methods", nargs="*", default=None)
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument("--latency-presets", nargs="*", default=None)
    ap.add_argument("--latency-frames", type=int, default=1000)
    ap.add_argument("--latency-untrained", action="store_true")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    out = Path(a.out) if a.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 40)
    cfg = load_preset(a.preset, a.set)
    t0 = time.perf_counter()
    demos = make_demonstrations(a.n, a.seed, image_size=a.image_size, frame_hz=a.hz,
                                duration_scale=a.duration_scale, p_drop=a.p_drop)
    print(f"{a.n} synthetic demonstrations, {sum(d.n_frames for d in demos)} frames "
          f"{a.image_size}x{a.image_size} at {a.hz} Hz ({time.perf_counter() - t0:.1f} s)")
    if not a.skip_eval:
        t0 = time.perf_counter()
        ev = evaluate(demos, SEGMENTS, cfg, methods=a.methods)
        wall = time.perf_counter() - t0
        print(f"\nTable I, preset {cfg.preset} ({ev.table['pretrained'].iloc[0]}), "
              f"evaluation wall time {wall:.0f} s; fit seconds per part: "
              f"{json.dumps({k: round(v, 1) for k, v in ev.fit_seconds[0].items()})}")
        print(ev.table[COLUMNS].round(3).to_string(index=False))
        print("\nframe accuracy, argmax and task_order decoding:")
        print(table_one(ev.table, "argmax").round(3).to_string())
        print(table_one(ev.table, "task_order").round(3).to_string())
        if cfg.evaluation.cv_folds >= 2:
            folds = summarize_folds(ev.table)
            cols = ["method", "decoding", "split", "n_folds", "accuracy_mean_fold_mean",
                    "accuracy_mean_fold_sd", "edit_mean_fold_mean", "f1_25_fold_mean"]
            print(f"\n{cfg.evaluation.cv_folds}-fold cross-validation, mean and SD over folds:")
            print(folds[cols].round(3).to_string(index=False))
            if out:
                folds.to_csv(out / f"table1_{cfg.preset}_folds.csv", index=False)
        print("\nchosen k:")
        print(ev.selection.to_string(index=False))
        if out:
            ev.table.to_csv(out / f"table1_{cfg.preset}.csv", index=False)
            ev.per_demo.to_csv(out / f"table1_{cfg.preset}_per_demo.csv", index=False)
            ev.selection.to_csv(out / f"selection_{cfg.preset}.csv", index=False)
    if a.latency_presets is not None:
        train, test = configured_split(demos, cfg.evaluation)
        frames = []
        for name in (a.latency_presets or [cfg.preset]):
            pc = load_preset(name, a.set if name == a.preset else [])
            if a.latency_untrained:
                pc = dataclasses.replace(
                    pc, visual=dataclasses.replace(pc.visual, epochs=0),
                    autoencoder=dataclasses.replace(pc.autoencoder, epochs=1, tune_trials=0))
            t0 = time.perf_counter()
            model = Segmenter(pc).fit(train, SEGMENTS)
            print(f"\nfit {name}: {time.perf_counter() - t0:.0f} s; {model.summary()}")
            df = latency_table(model, test, n_frames=a.latency_frames)
            frames.append(df)
            print(df.drop(columns=["machine"]).round(3).to_string(index=False))
        lat = pd.concat(frames, ignore_index=True)
        print(f"\nmachine: {lat['machine'].iloc[0]}")
        tot = lat[lat.module == "total"].set_index("preset")["p95_ms"]
        if len(tot) > 1:
            print("total p95 ratios to the first preset:",
                  {k: round(float(v / tot.iloc[0]), 3) for k, v in tot.items()})
        if out:
            lat.to_csv(out / "table2_latency.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
