"""The seed's evaluation protocol and the latency table (Tables I and II), as tidy DataFrames.

Protocol: demonstrations are split by demonstration (never by frame): ``n_test`` held out (the
seed: 14 demonstrations, 5 for testing), chosen with a seeded generator, or leave-demonstrations-
out cross-validation in ``cv_folds`` folds; either way the first seeded draw whose training part
covers every recording condition of ``stratify_by`` in its test part (:mod:`segmenter.splits`).
Everything learned (backbone, autoencoder, scaler, mixtures, label maps, autoencoder
hyperparameters) is fit on the training demonstrations of the split only; test demonstrations'
labels are read by the metrics and nothing else. Each method is scored with raw per-frame
predictions (``decoding = argmax``) and with the task-order decoders (``decoding = task_order`` or
``persistence``, see :mod:`segmenter.decoding`; clustering methods feed the task-order filter their
cluster leaves), so the effect of the task order is measured. The decoders' tables are counted on
the training demonstrations only.

:func:`evaluate` returns an :class:`Evaluation` with

``table`` (Table I, one row per method x decoding x split x fold), columns:
    preset, pretrained ("ImageNet"/"no ImageNet"), method, decoding, split ("train"/"test"),
    fold (0 for the single split), n_demos, n_frames,
    accuracy_mean, accuracy_sd (frame accuracy 0-1, mean and SD over demonstrations, ddof 1),
    edit_mean, edit_sd (segmental edit score 0-100 over demonstrations),
    f1_10, f1_25, f1_50 (F1@tau 0-100, tp/fp/fn summed over demonstrations, as MS-TCN),
    f1_10_seq_mean, f1_25_seq_mean, f1_50_seq_mean (F1 per demonstration, averaged),
    transition_precision, transition_recall (0-1, within tolerance_s, summed over demos),
    transition_delay_median_s (median predicted - true time of matched transitions),
    nmi (clusters vs labels over all frames of the split, 0-1; NaN for non-clustering methods),
    tolerance_s.
``per_demo``: one row per method x decoding x split x fold x demonstration: preset, method,
    decoding, split, fold, demo, n_frames, accuracy, edit, f1_10, f1_25, f1_50,
    transition_precision, transition_recall, n_true_transitions, n_pred_transitions.
``selection``: one row per fold and clustering method: fold, method, visual_k, kinematic_k
    (the chosen k's, ';'-separated per visual cluster), n_leaves, k.
:func:`summarize_folds` gives mean and SD over folds (columns ``<metric>_fold_mean`` and
``<metric>_fold_sd``).

:func:`latency_table` (Table II): one row per module (features, standardization, prediction,
delivery, total) plus ``bare_resnet18_forward``; columns preset, module, n_frames, p50_ms, p95_ms,
max_ms, mean_ms, ratio_to_bare_resnet18 (this row's p50 / the bare forward's p50, both measured
interleaved frame by frame in the same run), image_size, threads, machine.
"""
from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
import pandas as pd
import torch

from segmenter.config import SegmenterConfig
from segmenter.data import Demonstration, check_unique_names, validate_demonstration
from segmenter.decoding import decode, decoder_from_config
from segmenter.errors import DataError
from segmenter.features import FeaturePipeline, FeatureSet, pretrained_label
from segmenter.methods import METHODS, fit_model, predict_with_observations, resolve_methods
from segmenter.progress import FOLDS, LATENCY_FRAMES, METHODS as METHOD_FITS, SPLIT
from segmenter.progress import ProgressCallback, report
from segmenter.metrics import (edit_score, f1_at, f1_per_sequence, frame_accuracy, nmi,
                               transition_scores)
from segmenter.splits import (configured_folds, configured_split,  # noqa: F401 (re-exported)
                              cv_folds, split_demonstrations)

DECODINGS = ("argmax", "task_order", "persistence")
TAUS = (0.10, 0.25, 0.50)


@dataclass
class FittedSplit:
    """Everything fit on one split's training demonstrations."""

    cfg: SegmenterConfig
    segments: list[str]
    pipelines: dict = field(default_factory=dict)   # "main" / "unsupervised" -> FeaturePipeline
    models: dict = field(default_factory=dict)      # method -> fitted method
    decoders: dict = field(default_factory=dict)    # method -> fitted TaskOrderDecoder
    fit_seconds: dict = field(default_factory=dict)
    #: (pipeline, demonstration name) -> FeatureSet of that demonstration (features are computed
    #: once per split; labels are never part of them)
    cache: dict = field(default_factory=dict)

    def features(self, demos: Sequence[Demonstration],
                 progress: Optional[ProgressCallback] = None) -> dict[str, FeatureSet]:
        """Features of ``demos`` from each pipeline (labels are never read); ``progress``
        counts the frames not computed before."""
        out = {}
        for key, pipe in self.pipelines.items():
            todo = [d for d in demos if (key, d.name) not in self.cache]
            if todo:
                fs = pipe.transform(todo, progress)
                for i, d in enumerate(todo):
                    self.cache[(key, d.name)] = fs.subset([i])
            out[key] = _concat([self.cache[(key, d.name)] for d in demos])
        return out

    def segmenter(self, method: str, train: Sequence[Demonstration]):
        """The fitted :class:`segmenter.model.Segmenter` of ``method`` on this split (the same
        objects that were scored, not a refit): what Table II times and a study may deploy."""
        from segmenter.data import fingerprint
        from segmenter.model import Segmenter

        if method not in self.models or METHODS[method].visual_source != "main":
            raise ValueError(f"method {method!r} was not fit on the main features of this split")
        seg = Segmenter(self.cfg, method=method)
        seg.features_ = self.pipelines["main"]
        seg.model_ = self.models[method]
        seg.decoder_ = self.decoders[method]
        seg.segments_ = list(self.segments)
        seg.fingerprint_ = fingerprint(train)
        seg.train_names_ = [d.name for d in train]
        seg.fit_seconds_ = self.fit_seconds["features_main"] + self.fit_seconds[method]
        return seg

    def predict(self, demos: Sequence[Demonstration],
                progress: Optional[ProgressCallback] = None) -> dict:
        """{(method, decoding): list of (F,) arrays}, plus {(method, "leaves"): ...} for the
        clustering methods (``progress``: the feature frames computed)."""
        feats = self.features(demos, progress)
        out: dict = {}
        for name, model in self.models.items():
            for mode, preds in predict_decoded(name, model, self.decoders[name], feats,
                                               DECODINGS + ("leaves",)).items():
                out[(name, mode)] = preds
        return out


def predict_decoded(method: str, model, decoder, feats: dict, modes: Sequence[str]) -> dict:
    """{mode: list of (F,) arrays, one per demonstration} of a fitted ``method`` on ``feats``
    (:meth:`FittedSplit.features` of the demonstrations), decoded with ``decoder`` in each of
    ``modes``; mode ``"leaves"`` gives the cluster leaves of clustering methods (left out for
    the others)."""
    fs = _features_for(method, feats)
    raw, obs, _ = predict_with_observations(model, fs)
    obs_split = fs.split(obs) if obs is not None else [None] * len(fs.lengths)
    out = {}
    for mode in modes:
        if mode == "leaves":
            if obs is not None:
                out[mode] = obs_split
            continue
        dec = decoder.with_mode(mode)
        out[mode] = [decode(r, dec, o) for r, o in zip(fs.split(raw), obs_split)]
    return out


def _concat(parts: Sequence[FeatureSet]) -> FeatureSet:
    cat = lambda xs: None if xs[0] is None else np.concatenate(xs)  # noqa: E731
    return FeatureSet(cat([p.visual for p in parts]), cat([p.kinematic for p in parts]),
                      np.concatenate([p.kinematic_raw for p in parts]),
                      np.concatenate([p.elapsed for p in parts]),
                      [n for p in parts for n in p.lengths], [n for p in parts for n in p.names])


def _features_for(method: str, feats: dict) -> FeatureSet:
    spec = METHODS[method]
    fs = feats["main"]
    if spec.visual_source == "unsupervised":
        fs = fs.with_visual(feats["unsupervised"].visual)
    return fs


def fit_split(train: Sequence[Demonstration], segments: Sequence[str], cfg: SegmenterConfig,
              methods: Sequence[str], progress: Optional[ProgressCallback] = None
              ) -> FittedSplit:
    """Fit the feature pipelines and every method (and its decoder) on ``train`` only. Methods
    that need visual features are left out when ``visual.enabled`` is false. ``progress``
    (:mod:`segmenter.progress`): the pipelines' loops, then the methods fit."""
    n = len(segments)
    fitted = FittedSplit(cfg=cfg, segments=list(segments))
    def fit_pipeline(key: str, visual) -> None:
        t0 = time.perf_counter()
        pipe = FeaturePipeline(visual, cfg.autoencoder, cfg.kinematic, cfg.seed)
        fs = pipe.fit_transform(train, n, progress)
        fitted.pipelines[key] = pipe
        for i, d in enumerate(train):
            fitted.cache[(key, d.name)] = fs.subset([i])
        fitted.fit_seconds[f"features_{key}"] = time.perf_counter() - t0

    fit_pipeline("main", cfg.visual)
    methods = [m for m in methods if cfg.visual.enabled or not METHODS[m].needs_visual]
    if any(METHODS[m].visual_source == "unsupervised" for m in methods):
        from dataclasses import replace

        fit_pipeline("unsupervised", replace(cfg.visual, backbone_training="random",
                                             weights=None))
    feats = fitted.features(train)
    report(progress, METHOD_FITS, 0, len(methods))
    for i, m in enumerate(methods):
        t0 = time.perf_counter()
        fitted.models[m], fitted.decoders[m] = fit_method(m, cfg, feats, train, n, progress)
        fitted.fit_seconds[m] = time.perf_counter() - t0
        report(progress, METHOD_FITS, i + 1, len(methods))
    return fitted


def fit_method(method: str, cfg: SegmenterConfig, feats: dict, train: Sequence[Demonstration],
               n_segments: int, progress: Optional[ProgressCallback] = None):
    """Fit one method (with ``cfg.seed``) and its decoder on the training demonstrations'
    features ``feats`` (:meth:`FittedSplit.features` of ``train``): (model, decoder). Fitting
    several seeds on one split's features reuses them (``study.bench.segmenter_cv``)."""
    fs = _features_for(method, feats)
    y = np.concatenate([np.asarray(d.labels, np.int64) for d in train])
    model = fit_model(METHODS[method].build(cfg), fs, y, progress)
    return model, fit_decoder(method, model, cfg.decoder, feats, train, n_segments)


def fit_decoder(method: str, model, decoder_config, feats: dict,
                train: Sequence[Demonstration], n_segments: int):
    """The task-order decoder of a fitted ``method``, counted on its predictions (or cluster
    leaves) for the training demonstrations ``train`` and their labels; several decoder
    configs can be compared on one fitted model (``study.bench.segmenter_cv --decoders``)."""
    fs = _features_for(method, feats)
    raw, obs, n_obs = predict_with_observations(model, fs)
    return decoder_from_config(decoder_config, n_segments).fit(
        fs.split(raw), [d.labels for d in train], None if obs is None else fs.split(obs), n_obs)


def _demo_rows(demos, preds, method, mode, split, fold, preset, tol) -> list[dict]:
    rows = []
    for d, p in zip(demos, preds):
        tr = transition_scores([d.labels], [p], [d.t], tol)
        row = dict(preset=preset, method=method, decoding=mode, split=split, fold=fold,
                   demo=d.name, n_frames=d.n_frames, accuracy=frame_accuracy(d.labels, p),
                   edit=edit_score(d.labels, p))
        for tau in TAUS:
            row[f"f1_{int(tau * 100)}"] = f1_per_sequence(d.labels, p, tau)
        row.update(transition_precision=tr["precision"], transition_recall=tr["recall"],
                   n_true_transitions=tr["n_true"], n_pred_transitions=tr["n_pred"])
        rows.append(row)
    return rows


def _sd(x) -> float:
    x = np.asarray(x, float)
    return float(np.std(x, ddof=1)) if len(x) > 1 else float("nan")


def score_split(fitted: FittedSplit, demos: Sequence[Demonstration], split: str, fold: int,
                progress: Optional[ProgressCallback] = None
                ) -> tuple[list[dict], list[dict], dict]:
    """Predict ``demos`` with every fitted method and score them: (Table I rows, per-demo
    rows, predictions); ``progress``: the feature frames computed for them."""
    cfg = fitted.cfg
    tol = cfg.evaluation.tolerance_s
    preds = fitted.predict(demos, progress)
    pre = pretrained_label(cfg.visual.weights) if cfg.visual.enabled else "none"
    table, per_demo = [], []
    y_all = np.concatenate([d.labels for d in demos])
    for (method, mode), p in preds.items():
        if mode == "leaves":
            continue
        rows = _demo_rows(demos, p, method, mode, split, fold, cfg.preset, tol)
        per_demo += rows
        acc = [r["accuracy"] for r in rows]
        ed = [r["edit"] for r in rows]
        truth = [d.labels for d in demos]
        tr = transition_scores(truth, p, [d.t for d in demos], tol)
        leaves = preds.get((method, "leaves"))
        row = dict(preset=cfg.preset, pretrained=pre, method=method, decoding=mode, split=split,
                   fold=fold, n_demos=len(demos), n_frames=int(len(y_all)),
                   accuracy_mean=float(np.mean(acc)), accuracy_sd=_sd(acc),
                   edit_mean=float(np.mean(ed)), edit_sd=_sd(ed))
        for tau in TAUS:
            k = int(tau * 100)
            row[f"f1_{k}"] = f1_at(truth, p, tau)
            row[f"f1_{k}_seq_mean"] = float(np.mean([r[f"f1_{k}"] for r in rows]))
        row.update(transition_precision=tr["precision"], transition_recall=tr["recall"],
                   transition_delay_median_s=float(np.median(tr["delays"])) if tr["delays"]
                   else float("nan"),
                   nmi=nmi(y_all, np.concatenate(leaves)) if leaves is not None
                   else float("nan"),
                   tolerance_s=tol)
        table.append(row)
    return table, per_demo, preds


@dataclass
class Evaluation:
    table: pd.DataFrame
    per_demo: pd.DataFrame
    selection: pd.DataFrame
    predictions: dict          # fold -> {(method, decoding): list of arrays} on the test demos
    test_names: dict           # fold -> list of test demonstration names
    fit_seconds: dict          # fold -> {part: seconds}
    #: The first split's fitted pipelines and methods (``first_split.segmenter(method, train)``)
    first_split: Optional[FittedSplit] = None
    first_train: list = field(default_factory=list)
    first_test: list = field(default_factory=list)


def _selection_rows(fitted: FittedSplit, fold: int) -> list[dict]:
    rows = []
    for name, model in fitted.models.items():
        if not hasattr(model, "summary") or not (hasattr(model, "visual_k_")
                                                 or hasattr(model, "k_")):
            continue
        if hasattr(model, "visual_k_"):
            rows.append(dict(fold=fold, method=name, visual_k=model.visual_k_,
                             kinematic_k=";".join(map(str, model.kinematic_k_)),
                             n_leaves=model.n_leaves_, k=model.n_leaves_))
        else:
            rows.append(dict(fold=fold, method=name, visual_k=np.nan, kinematic_k="",
                             n_leaves=model.k_, k=model.k_))
    return rows


def evaluate(demos: Sequence[Demonstration], segments: Sequence[str],
             cfg: Optional[SegmenterConfig] = None, methods: Optional[Sequence[str]] = None,
             progress: Optional[ProgressCallback] = None) -> Evaluation:
    """Run the protocol of ``cfg.evaluation`` (single split, or CV when ``cv_folds`` >= 2).

    Parameters
    ----------
    demos : sequence of Demonstration
        All demonstrations (the protocol splits them).
    segments : sequence of str
        The vocabulary's segment names.
    cfg : SegmenterConfig, optional
    methods : sequence of str, optional
        Default ``cfg.evaluation.methods``; ``["all"]`` is every method.
    progress : callable, optional
        ``progress(stage, k, n)`` (:mod:`segmenter.progress`): the folds (``fold``, or
        ``split`` for the single split) and, inside each, the fits' loops, the methods and the
        feature frames of the scored demonstrations. It only observes.

    Returns
    -------
    Evaluation
    """
    cfg = cfg or SegmenterConfig()
    ev = cfg.evaluation
    methods = resolve_methods(methods if methods is not None else ev.methods)
    check_unique_names(demos)
    for d in demos:
        validate_demonstration(d, n_segments=len(segments), need_frames=cfg.visual.enabled,
                               need_labels=True)
    if ev.cv_folds >= 2:
        splits = [([demos[i] for i in tr], [demos[i] for i in te])
                  for tr, te in configured_folds(demos, ev)]
    else:
        splits = [configured_split(demos, ev)]
    table, per_demo, sel, preds, names, secs = [], [], [], {}, {}, {}
    first = None
    stage = FOLDS if ev.cv_folds >= 2 else SPLIT
    report(progress, stage, 0, len(splits))
    for fold, (train, test) in enumerate(splits):
        fitted = fit_split(train, segments, cfg, methods, progress)
        if fold == 0:
            first = (fitted, list(train), list(test))
        for split, ds in (("train", train), ("test", test)):
            t, p, pr = score_split(fitted, ds, split, fold, progress)
            table += t
            per_demo += p
        preds[fold] = pr
        names[fold] = [d.name for d in test]
        secs[fold] = dict(fitted.fit_seconds)
        sel += _selection_rows(fitted, fold)
        report(progress, stage, fold + 1, len(splits))
    return Evaluation(pd.DataFrame(table), pd.DataFrame(per_demo), pd.DataFrame(sel), preds,
                      names, secs, *first)


METRICS = ("accuracy_mean", "edit_mean", "f1_10", "f1_25", "f1_50", "transition_precision",
           "transition_recall", "nmi")


def summarize_folds(table: pd.DataFrame) -> pd.DataFrame:
    """Mean and SD over folds per preset x method x decoding x split."""
    keys = ["preset", "pretrained", "method", "decoding", "split"]
    g = table.groupby(keys, sort=False)[list(METRICS)]
    out = g.mean().add_suffix("_fold_mean").join(g.std(ddof=1).add_suffix("_fold_sd"))
    out["n_folds"] = table.groupby(keys, sort=False)["fold"].nunique()
    return out.reset_index()


def table_one(table: pd.DataFrame, decoding: str = "argmax") -> pd.DataFrame:
    """The seed's Table I shape: frame accuracy mean and SD, training and testing, per method."""
    t = table[table["decoding"] == decoding]
    return t.pivot_table(index="method", columns="split",
                         values=["accuracy_mean", "accuracy_sd"], sort=False)


# -- latency (Table II) ------------------------------------------------------------------------

def machine_description() -> str:
    """CPU model, core count, torch threads and OS: the machine named in Table II."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{cpu}; {os.cpu_count()} cores; torch {torch.__version__} with "
            f"{torch.get_num_threads()} threads; {platform.system()} {platform.release()}")


def _rows_from_seconds(sec: dict, preset: str, machine: str, image_size, threads,
                       bare: Optional[np.ndarray] = None) -> pd.DataFrame:
    rows = []
    bare_p50 = float(np.median(bare)) * 1e3 if bare is not None and len(bare) else None
    for module, x in sec.items():
        x = np.asarray(x) * 1e3
        p50 = float(np.percentile(x, 50))
        rows.append(dict(preset=preset, module=module, n_frames=len(x), p50_ms=p50,
                         p95_ms=float(np.percentile(x, 95)), max_ms=float(np.max(x)),
                         mean_ms=float(np.mean(x)),
                         ratio_to_bare_resnet18=(p50 / bare_p50) if bare_p50 and
                         module in ("features", "total") else float("nan"),
                         image_size=image_size, threads=threads, machine=machine))
    return pd.DataFrame(rows)


def latency_from_timings(timings: np.ndarray, preset: str = "", machine: Optional[str] = None
                         ) -> pd.DataFrame:
    """Table II from recorded per-frame timings (e.g. a trial file's ``seg_timings`` (F, 4),
    columns features, standardization, prediction, delivery, seconds)."""
    timings = np.asarray(timings, float)
    if timings.ndim != 2 or timings.shape[1] != 4 or len(timings) == 0:
        raise DataError(f"timings have shape {timings.shape}; expected (F >= 1, 4)")
    sec = {m: timings[:, i] for i, m in enumerate(("features", "standardization", "prediction",
                                                   "delivery"))}
    sec["total"] = timings.sum(axis=1)
    return _rows_from_seconds(sec, preset, machine or machine_description(), None,
                              torch.get_num_threads())


def latency_table(model, demos: Sequence[Demonstration], n_frames: int = 1000,
                  warmup: int = 20, delivery=None, per_frame: bool = False,
                  progress: Optional[ProgressCallback] = None):
    """Stream at least ``n_frames`` frames (cycling through ``demos``) through the online
    segmenter of a fitted :class:`segmenter.model.Segmenter` and, interleaved frame by frame,
    time a bare ResNet18 forward (``backbone.features`` on the already preprocessed frame) of the
    same backbone and image size. ``per_frame=True`` also returns the per-frame module times
    (a DataFrame with one column per module) of the same stream. ``progress("latency frame",
    k, n_frames)`` every 10 timed frames, outside the timed sections."""
    from segmenter.features import preprocess
    from segmenter.online import MODULES

    if not demos:
        raise DataError("the latency table needs at least one demonstration")
    online = model.online(delivery=delivery)
    vis = model.features_.visual_
    sec = {m: [] for m in MODULES}
    sec["total"] = []
    bare = []
    done, i_demo = -warmup, 0
    report(progress, LATENCY_FRAMES, 0, n_frames)
    while done < n_frames:
        d = demos[i_demo % len(demos)]
        i_demo += 1
        online.reset()
        for f in range(d.n_frames):
            frame = None if d.frames is None else d.frames[f]
            _, _, tm = online.step(frame, d.kinematics[f], float(d.t[f]))
            if vis is not None:
                x = preprocess(frame[None], vis.image_size)
                with torch.inference_mode():
                    t0 = time.perf_counter()
                    vis.backbone_.features(x)
                    t1 = time.perf_counter()
            if done >= 0:
                for m, v in zip(MODULES, tm.as_tuple()):
                    sec[m].append(v)
                sec["total"].append(tm.total)
                if vis is not None:
                    bare.append(t1 - t0)
            done += 1
            if done > 0 and (done % 10 == 0 or done >= n_frames):
                report(progress, LATENCY_FRAMES, done, n_frames)
            if done >= n_frames:
                break
    image_size = vis.image_size if vis is not None else None
    machine = machine_description()
    df = _rows_from_seconds(sec, model.cfg.preset, machine, image_size, torch.get_num_threads(),
                            np.asarray(bare) if bare else None)
    if bare:
        extra = _rows_from_seconds({"bare_resnet18_forward": bare}, model.cfg.preset, machine,
                                   image_size, torch.get_num_threads())
        df = pd.concat([df, extra], ignore_index=True)
    if per_frame:
        return df, pd.DataFrame({m: sec[m] for m in MODULES})
    return df
