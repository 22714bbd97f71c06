"""Evaluate the segmenter as the paper does, and better: ``study evaluate study=NAME demos=DIR``.

The seed's protocol by default: ``segmenter.evaluation.n_test`` (5) demonstrations held out; or
leave-demonstrations-out cross-validation with ``segmenter.evaluation.cv_folds=K``. Everything
learned is fit on the training demonstrations only. Writes into ``<storage.root>/<study>/
evaluation/`` (refusing to replace an earlier evaluation unless ``overwrite=true``):

- ``table1.csv``: one row per method x decoding x split (x fold): frame accuracy mean and SD over
  demonstrations (0-1), edit score (0-100), F1@{10,25,50} (0-100, tp/fp/fn summed over sequences
  as MS-TCN; ``*_seq_mean`` averages per sequence), transition precision/recall within
  ``tolerance_s``, NMI of clusters against labels;
- ``per_sequence.csv``: the same per demonstration; ``selection.csv``: the chosen k's;
- ``latency.csv`` (Table II): p50/p95/max per module over ``latency_frames`` online frames, the
  machine, and the ratio of feature extraction to a bare ResNet18 forward pass in the same run;
  ``online_latency.csv``: the per-frame module times;
- ``timeline.json``: one held-out demonstration, truth and prediction (the report's Fig. 5);
- ``summary.json``.

Progress (the split or folds, and inside them the fits' epochs, frames, k candidates and
methods, then the latency frames: k of n, elapsed, time left) shows as bars on a terminal and
as a plain line every few seconds otherwise; ``quiet=true`` turns it off.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from omegaconf import MISSING

from contracts.errors import require
from study.errors import UserError
from study.storage.config import StorageConfig, check_study_name

from contracts.files import EvaluationFiles as EF
from contracts.files import evaluation_dir, model_file


@dataclass
class EvaluateConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    #: Folder of demonstrations (trial files from ``study demos``).
    demos: str = "demos"
    segmenter: Any = MISSING
    storage: StorageConfig = MISSING
    #: Methods to compare (``all``: the seed's method and every baseline).
    methods: Optional[list[str]] = None
    #: Replace an earlier evaluation (and, with ``deploy=true``, the study's model).
    overwrite: bool = False
    #: Torch threads.
    threads: int = 2
    #: Also save the evaluated seed's-method model (trained on the split's training
    #: demonstrations only) as the study's ``segmenter.pt``, so the model that drives assisted
    #: trials is exactly the one Table I scored (what ``study main`` does). An existing model is
    #: replaced only with ``overwrite=true``.
    deploy: bool = False
    #: No progress display (bars on a terminal, a line every few seconds otherwise).
    quiet: bool = False

    def __post_init__(self) -> None:
        require(bool(self.study), "study", self.study, "required: study=NAME")
        check_study_name(self.study)


def register(cs) -> None:
    cs.store(name="base_evaluate", node=EvaluateConfig)


def run(cfg: EvaluateConfig) -> Path:
    import numpy as np
    import pandas as pd
    import torch

    from segmenter import Segmenter, SegmenterError
    from segmenter.evaluate import evaluate, latency_table, table_one
    from segmenter.splits import configured_split
    from study.demodata import load_demonstrations
    from study.progress import Reporter

    torch.set_num_threads(cfg.threads)
    out = evaluation_dir(cfg.storage.root, cfg.study)
    if out.exists() and any(out.iterdir()) and not cfg.overwrite:
        raise UserError(f"{out} holds an earlier evaluation; pass overwrite=true to replace it")
    model_path = model_file(cfg.storage.root, cfg.study)
    if cfg.deploy and model_path.exists() and not cfg.overwrite:
        raise UserError(f"{model_path} exists; pass overwrite=true to replace the study's model "
                        "with the evaluated one")
    demos, segments, skipped = load_demonstrations(cfg.demos, frames=cfg.segmenter.visual.enabled)
    ev = cfg.segmenter.evaluation
    t0 = time.perf_counter()
    methods = list(cfg.methods if cfg.methods is not None else ev.methods)
    if methods not in (["all"], []) and "hierarchical" not in methods:
        methods.insert(0, "hierarchical")  # Table II times the very model Table I scored
    with Reporter("evaluate", quiet=cfg.quiet) as rep:
        progress = rep.callback()
        try:
            result = evaluate(demos, segments, cfg.segmenter, methods=methods, progress=progress)
            if ev.cv_folds >= 2:  # Table II on the seed's split, trained on its training part
                train, test = configured_split(demos, ev)
                model = Segmenter(cfg.segmenter, method="hierarchical").fit(train, segments,
                                                                            progress=progress)
            else:
                train, test = result.first_train, result.first_test
                model = result.first_split.segmenter("hierarchical", train)
        except (SegmenterError, ValueError) as exc:
            raise UserError(str(exc).splitlines()[0]) from None
        eval_s = time.perf_counter() - t0
        latency, per_frame = latency_table(model, test, n_frames=ev.latency_frames,
                                           per_frame=True, progress=progress)
    stage = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    result.table.to_csv(stage / EF.TABLE1, index=False)
    result.per_demo.to_csv(stage / EF.PER_SEQUENCE, index=False)
    result.selection.to_csv(stage / EF.SELECTION, index=False)
    latency.to_csv(stage / EF.LATENCY, index=False)
    per_frame.to_csv(stage / EF.ONLINE_LATENCY, index=False)
    pred = model.predict([test[0]])[0]
    (stage / EF.TIMELINE).write_text(json.dumps({
        "title": f"{test[0].name} (held out), hierarchical, {model.cfg.decoder.mode} decoding",
        "truth": np.asarray(test[0].labels).tolist(), "predicted": np.asarray(pred).tolist(),
        "times": np.asarray(test[0].t).tolist(), "segments": segments}))
    summary = {"model": f"hierarchical, {cfg.segmenter.preset} preset",
               "n_demos": len(demos), "n_test": ev.n_test, "cv_folds": ev.cv_folds,
               "stratify_by": list(ev.stratify_by), "tolerance_s": ev.tolerance_s,
               "conditions": {d.name: d.conditions for d in demos},
               "skipped": skipped, "test_demonstrations": [d.name for d in test],
               "evaluation_wall_s": eval_s, "fit_seconds": result.fit_seconds}
    (stage / EF.SUMMARY).write_text(json.dumps(summary, indent=1, default=str))
    if out.exists():
        shutil.rmtree(out)
    os.replace(stage, out)
    if cfg.deploy:
        from study.verbs.fit import save_study_model

        save_study_model(model, model_path, demos_folder=cfg.demos,
                         fit_wall_s=model.fit_seconds_, deployed_from="study evaluate (the "
                         "seed's split: training demonstrations only)")
        print(f"deployed the evaluated model as {model_path}", flush=True)
    decoding = cfg.segmenter.decoder.mode
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(f"Table I, frame accuracy ({decoding} decoding; every decoding is in table1.csv; "
              f"CV: mean over folds):")
        print(table_one(result.table, decoding).round(3).to_string())
        print(latency.drop(columns=["machine"]).round(3).to_string(index=False))
        print(f"machine: {latency['machine'].iloc[0]}")
    print(f"evaluation written to {out}/ in {eval_s:.0f} s", flush=True)
    return out
