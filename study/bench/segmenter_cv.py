"""Cross-validation benchmark of the segmenter on recorded demonstrations (the CV figures of \
docs/segmenter.md).

    python -m study.bench.segmenter_cv DEMOS [--preset fast] [--folds 3] [--gmm-seeds 0 1 2]
                                       [--methods hierarchical flat_gmm supervised]
                                       [--set visual.augment_shift=0 ...] [--out FILE.csv]
                                       [--decoders min_duration_fraction=0
                                                   min_duration_fraction=0.5]

Leave-demonstrations-out folds as ``study evaluate segmenter.evaluation.cv_folds=K`` (covering
``evaluation.stratify_by``, see :mod:`segmenter.splits`; ``--set 'evaluation.stratify_by=[]'``
gives the purely random folds): per fold the
feature pipeline (backbone, autoencoder, scalers) is fit once on the fold's training
demonstrations only; every method is then fit and its task-order decoder counted on those same
training demonstrations, once per GMM seed, and scored on the fold's held-out demonstrations
(frame accuracy with the preset's decoding, task order by default, mean over the held-out
demonstrations). Averaging over
GMM seeds separates the mixtures' own seed noise (about +-0.02 for the hierarchical model on
these recordings) from differences between methods. ``study evaluate`` reports GMM seed
``segmenter.seed`` only. ``--decoders`` scores several decoder configs (each a comma-separated
list of ``decoder.*`` overrides) on the same fitted models, a paired comparison; the CSV's
``decoder`` column names them. Each row also carries the open-loop activation measures of the
held-out demonstrations (``ACTIVATION_COLUMNS``, as :mod:`study.closed_loop` counts them in a
study's assisted trials), so a decoder change is judged by its timing as well as its accuracy.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import numpy as np
import pandas as pd

#: Per-row means over the held-out demonstrations (study.closed_loop.activation_measures, open
#: loop: the decoded segment of each held-out frame as the controller would be given it).
ACTIVATION_COLUMNS = ("activation_delay_s", "early_activations", "false_activations",
                      "missed_activations")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("demos", help="a folder written by `study demos`")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--set", nargs="*", default=[],
                    help="segmenter overrides, e.g. visual.epochs=3")
    ap.add_argument("--folds", type=int, default=3)
    ap.add_argument("--split-seed", type=int, default=0)
    ap.add_argument("--gmm-seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--methods", nargs="+", default=["hierarchical", "flat_gmm", "supervised"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", help="per fold x method x GMM seed rows as CSV")
    ap.add_argument("--decoders", nargs="+", default=[""],
                    help="decoder variants compared on the same models, each a comma-separated "
                         "list of decoder overrides, e.g. min_duration_fraction=0.5")
    a = ap.parse_args(argv)

    import torch

    from segmenter.config import load_preset
    from segmenter.evaluate import fit_decoder, fit_method, fit_split, predict_decoded
    from segmenter.methods import METHODS, resolve_methods
    from segmenter.metrics import frame_accuracy
    from segmenter.splits import configured_folds
    from study.sim.activations import activation_measures
    from study.demodata import load_demonstrations

    torch.set_num_threads(a.threads)
    cfg = load_preset(a.preset, a.set)
    variants = {v: load_preset(a.preset, a.set + [f"decoder.{o}" for o in v.split(",") if o])
                .decoder for v in a.decoders}
    methods = resolve_methods(a.methods)
    demos, segments, skipped = load_demonstrations(a.demos)
    if skipped:
        print(f"skipped (not successful): {', '.join(map(str, skipped))}")
    rows = []
    ev = replace(cfg.evaluation, split_seed=a.split_seed, min_train=2)
    for fold, (tr, te) in enumerate(configured_folds(demos, ev, a.folds)):
        train, test = [demos[i] for i in tr], [demos[i] for i in te]
        t0 = time.perf_counter()
        # The feature pipelines, fit once per fold on its training demonstrations only (one
        # method needing the unsupervised pipeline is passed so that pipeline is fit too).
        unsup = [m for m in methods if METHODS[m].visual_source == "unsupervised"][:1]
        fitted = fit_split(train, segments, cfg, unsup)
        feats_train, feats_test = fitted.features(train), fitted.features(test)
        print(f"fold {fold}: features fit in {time.perf_counter() - t0:.0f} s; held out "
              f"{', '.join(d.name for d in test)}", flush=True)
        for method in methods:
            for seed in a.gmm_seeds:
                seeded = replace(cfg, seed=seed)
                model, preset_decoder = fit_method(method, seeded, feats_train, train,
                                                   len(segments))
                for name, dc in variants.items():
                    dec = preset_decoder if not name else \
                        fit_decoder(method, model, dc, feats_train, train, len(segments))
                    preds = predict_decoded(method, model, dec, feats_test, [dc.mode])[dc.mode]
                    acc = [frame_accuracy(d.labels, p) for d, p in zip(test, preds)]
                    act = pd.DataFrame([activation_measures(d.labels, p, d.t, ev.tolerance_s)
                                        for d, p in zip(test, preds)])
                    rows.append(dict(fold=fold, method=method, decoder=name or "preset",
                                     gmm_seed=seed, accuracy_mean=float(np.mean(acc)),
                                     n_test=len(test), **{c: float(act[c].mean()) for c in
                                                          ACTIVATION_COLUMNS}))
    df = pd.DataFrame(rows)
    keys = ["method", "decoder"] if len(variants) > 1 else ["method"]
    per_fold = df.groupby(keys + ["fold"], sort=False)["accuracy_mean"].mean().unstack()
    per_fold["overall"] = per_fold.mean(axis=1)
    per_fold["gmm_seed_sd"] = df.groupby(keys + ["gmm_seed"], sort=False)[
        "accuracy_mean"].mean().groupby(level=keys, sort=False).std(ddof=0)
    print(f"\nheld-out frame accuracy, {cfg.decoder.mode} decoding, mean over GMM seeds "
          f"{a.gmm_seeds} ({a.preset} preset{', ' + ' '.join(a.set) if a.set else ''}):")
    print(per_fold.round(3).to_string())
    print(f"\nopen-loop activations per held-out demonstration (as the study's closed loop "
          f"counts them, tolerance {ev.tolerance_s} s), mean over folds and GMM seeds:")
    print(df.groupby(keys, sort=False)[list(ACTIVATION_COLUMNS)].mean().round(3).to_string())
    if a.out:
        df.to_csv(a.out, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
