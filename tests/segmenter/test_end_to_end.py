"""Fit, predict, stream online, save and load, and evaluate on synthetic demonstrations."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from segmenter.config import VisualConfig
from segmenter.data import Demonstration
from segmenter.errors import DataError, ModelFileError, NotFittedError
from segmenter.evaluate import (evaluate, latency_from_timings, latency_table, summarize_folds,
                                table_one)
from segmenter.model import Segmenter
from segmenter.model_file import load_model, read_header, save_model
from segmenter.online import Timings

from conftest import tiny_config


def test_fit_predicts_unseen_demos(fitted, demos):
    s = fitted.summary()
    assert s["pretrained"] == "no ImageNet" and s["visual_k"] >= 1
    assert len(s["kinematic_k"]) == s["visual_k"]
    preds = fitted.predict(demos[5:])
    for d, p in zip(demos[5:], preds):
        assert p.shape == d.labels.shape and p.dtype == np.int64
        assert p.min() >= 0 and p.max() <= 8
    acc = np.mean(np.concatenate(preds) == np.concatenate([d.labels for d in demos[5:]]))
    assert acc > 0.35, acc   # far above chance (1/9) even with 32x32 frames and 2 epochs


@pytest.mark.parametrize("mode", ["task_order", "argmax", "persistence"])
def test_online_stream_equals_batch(fitted, demos, mode):
    calls = []
    online = fitted.online(delivery=lambda seg, tr: calls.append((seg, tr)), decode=mode)
    demo = demos[6]
    stream, transitions = online.run(demo)
    batch = fitted.predict([demo], decode=mode)[0]
    assert stream.tolist() == batch.tolist()
    assert [c[0] for c in calls] == stream.tolist()
    changes = [(i, (int(a), int(b))) for i, (a, b) in enumerate(zip(batch[:-1], batch[1:]), 1)
               if a != b]
    assert transitions == changes
    tm = online.last_timings[0]
    assert isinstance(tm, Timings) and tm.total == pytest.approx(sum(tm.as_tuple()))
    assert min(tm.as_tuple()) >= 0 and tm.features > 0
    online.reset()
    seg, tr, _ = online.step(demo.frames[0], demo.kinematics[0], float(demo.t[0]))
    assert seg == batch[0] and tr is None


def test_timings_match_the_harness_interface():
    names = tuple(f.name for f in dataclasses.fields(Timings))
    assert names == ("features", "standardization", "prediction", "delivery")
    interfaces = pytest.importorskip("contracts.interfaces")
    assert names == tuple(f.name for f in dataclasses.fields(interfaces.SegmenterTimings))
    with pytest.raises(dataclasses.FrozenInstanceError):
        Timings().features = 1.0


def test_online_segmenter_satisfies_the_harness_protocol(fitted):
    interfaces = pytest.importorskip("contracts.interfaces")
    assert isinstance(fitted.online(), interfaces.OnlineSegmenter)


def test_online_rejects_bad_samples(fitted, demos):
    online = fitted.online()
    d = demos[0]
    k = d.kinematics[0].copy()
    k[2] = np.nan
    with pytest.raises(DataError, match=r"kinematics at t=0.0\[2\] \(tip_z\) is nan"):
        online.step(d.frames[0], k, 0.0)
    with pytest.raises(DataError, match="64x64; the model was fit on 32x32"):
        online.step(np.zeros((64, 64, 3), np.uint8), d.kinematics[0], 0.0)
    # no frame yet: the start segment, no prediction
    online.reset()
    seg, tr, tm = online.step(None, d.kinematics[0], 0.0)
    assert seg == 0 and tr is None and tm.features < 1e-3


def test_save_and_load_give_identical_predictions(fitted, demos, config, tmp_path):
    path = save_model(fitted, tmp_path / "model.pt")
    header = read_header(path)
    assert header["format_version"] == 2 and header["fingerprint"] == fitted.fingerprint_
    assert set(header["versions"]) >= {"torch", "numpy", "scikit-learn", "python"}
    assert header["summary"]["visual_k"] == fitted.summary()["visual_k"]
    loaded = load_model(path, expected=config)
    for mode in ("task_order", "argmax"):
        a, b = fitted.predict(demos[5:], decode=mode), loaded.predict(demos[5:], decode=mode)
        assert all(np.array_equal(x, y) for x, y in zip(a, b))
    with pytest.raises(FileExistsError):
        save_model(fitted, path)


def test_model_file_errors(fitted, config, tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ModelFileError, match="is not a segmenter model file"):
        load_model(tmp_path / "notes.txt")
    import torch

    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ModelFileError, match="format 'something-else'"):
        load_model(tmp_path / "other.pt")
    with pytest.raises(ModelFileError, match="no such model file"):
        load_model(tmp_path / "missing.pt")
    path = save_model(fitted, tmp_path / "m.pt")
    other = dataclasses.replace(config, visual=dataclasses.replace(config.visual, image_size=48))
    with pytest.raises(ModelFileError) as e:
        load_model(path, expected=other)
    msg = str(e.value)
    assert "segmenter.visual.image_size: the model has 32, requested 48" in msg
    assert "\n" not in msg
    # the clustering config is not a feature config: a model loads under other clustering
    looser = dataclasses.replace(config, clustering=dataclasses.replace(config.clustering,
                                                                          visual_k_max=3))
    load_model(path, expected=looser)
    with pytest.raises(ModelFileError, match="fitted Segmenter"):
        save_model(Segmenter(config), tmp_path / "unfitted.pt")


def test_a_model_saved_before_a_config_key_existed_still_loads(fitted, config, tmp_path):
    """A model file written before visual.augment_shift, visual.lr_schedule and
    visual.recalibrate_batchnorm existed is compared as what it was fit with (the first two's
    defaults, no recalibration), not refused."""
    import torch

    obj = torch.load(save_model(fitted, tmp_path / "new.pt"), weights_only=True)
    for part in (obj["config"]["visual"], obj["feature_config"]["visual"]):
        del part["augment_shift"], part["lr_schedule"], part["recalibrate_batchnorm"]
    torch.save(obj, tmp_path / "old.pt")
    old = dataclasses.replace(config, visual=dataclasses.replace(config.visual,
                                                                 recalibrate_batchnorm=False))
    load_model(tmp_path / "old.pt", expected=old)
    with pytest.raises(ModelFileError, match=r"visual\.recalibrate_batchnorm: the model has False"):
        load_model(tmp_path / "old.pt", expected=config)
    shifted = dataclasses.replace(old, visual=dataclasses.replace(old.visual, augment_shift=0.1))
    with pytest.raises(ModelFileError, match=r"visual\.augment_shift: the model has 0\.0"):
        load_model(tmp_path / "old.pt", expected=shifted)


def test_kinematics_only_model_needs_no_frames(demos, segments):
    cfg = tiny_config(visual=VisualConfig(enabled=False))
    kin_demos = [Demonstration(d.name, None, d.kinematics, d.labels, d.t) for d in demos]
    model = Segmenter(cfg, method="kinematic_only").fit(kin_demos[:5], segments)
    stream, _ = model.online().run(kin_demos[6])
    assert stream.tolist() == model.predict([kin_demos[6]])[0].tolist()
    with pytest.raises(DataError, match="needs both visual and kinematic"):
        Segmenter(cfg, method="hierarchical").fit(kin_demos[:5], segments)


def test_fit_errors(demos, segments, config):
    with pytest.raises(NotFittedError):
        Segmenter(config).predict(demos[:1])
    with pytest.raises(DataError, match="appears twice"):
        Segmenter(config).fit([demos[0], demos[0]], segments)
    with pytest.raises(DataError, match="at least one"):
        Segmenter(config).fit([], segments)
    with pytest.raises(ValueError, match="cannot run frame by frame"):
        Segmenter(tiny_config(visual=VisualConfig(enabled=False)), method="tsc").fit(
            demos[:3], segments).online()


def test_latency_tables(fitted, demos):
    df = latency_table(fitted, demos[5:], n_frames=40, warmup=2)
    assert set(df["module"]) == {"features", "standardization", "prediction", "delivery",
                                 "total", "bare_resnet18_forward"}
    row = df.set_index("module").loc["features"]
    assert row["n_frames"] == 40 and row["p50_ms"] <= row["p95_ms"] <= row["max_ms"]
    assert row["ratio_to_bare_resnet18"] > 0 and row["image_size"] == 32
    assert isinstance(row["machine"], str) and row["machine"]
    rec = latency_from_timings(np.full((10, 4), 0.001))
    assert rec.set_index("module").loc["total", "p50_ms"] == pytest.approx(4.0)
    with pytest.raises(DataError):
        latency_from_timings(np.zeros((0, 4)))


@pytest.mark.slow
def test_evaluate_protocol_and_label_permutation(demos, segments):
    """Table I on the seed's protocol, and: permuting the TEST demonstrations' labels changes no
    test prediction of any method or decoder (nothing learned sees test labels)."""
    cfg = tiny_config()
    methods = ["hierarchical", "flat_gmm", "hierarchical_unsup_visual", "flat_gmm_unsup_visual",
               "tsc", "time_prior", "gripper_rule", "supervised"]
    ev = evaluate(demos, segments, cfg, methods=methods)
    test_names = set(ev.test_names[0])
    assert len(test_names) == 3
    assert {d.name for d in ev.first_test} == test_names
    assert test_names.isdisjoint(d.name for d in ev.first_train)
    t = ev.table
    assert set(t["split"]) == {"train", "test"} and set(t["method"]) == set(methods)
    assert set(t["decoding"]) == {"argmax", "task_order", "persistence"}
    for col in ("accuracy_mean", "accuracy_sd", "edit_mean", "f1_10", "f1_25", "f1_50",
                "transition_precision", "transition_recall", "nmi", "pretrained"):
        assert col in t.columns
    assert t["accuracy_mean"].between(0, 1).all() and t["f1_50"].between(0, 100).all()
    assert t.loc[t.method == "hierarchical", "nmi"].notna().all()
    assert t.loc[t.method == "time_prior", "nmi"].isna().all()
    assert len(ev.per_demo) == len(methods) * 3 * len(demos)
    assert "hierarchical" in set(ev.selection["method"])
    assert table_one(t).shape[0] == len(methods)

    rng = np.random.default_rng(7)
    perm = rng.permutation(9)
    permuted = [d.with_labels(perm[d.labels]) if d.name in test_names else d for d in demos]
    ev2 = evaluate(permuted, segments, cfg, methods=methods)
    assert ev2.test_names == ev.test_names
    assert ev.predictions[0].keys() == ev2.predictions[0].keys()
    for key, preds in ev.predictions[0].items():
        for a, b in zip(preds, ev2.predictions[0][key]):
            assert np.array_equal(a, b), key
    # ...while the test scores do change (the labels are read by the metrics)
    acc = lambda e: e.table.query("split == 'test'")["accuracy_mean"].to_numpy()  # noqa: E731
    assert not np.allclose(acc(ev), acc(ev2))
    # the check has power: the predictions are not constant
    hier = np.concatenate(ev.predictions[0][("hierarchical", "argmax")])
    assert len(np.unique(hier)) >= 3


@pytest.mark.slow
def test_cross_validation_summary(demos, segments):
    cfg = tiny_config(evaluation=dataclasses.replace(tiny_config().evaluation, cv_folds=2))
    ev = evaluate(demos, segments, cfg, methods=["hierarchical", "time_prior"])
    assert set(ev.table["fold"]) == {0, 1}
    assert sorted(sum(ev.test_names.values(), [])) == sorted(d.name for d in demos)
    s = summarize_folds(ev.table)
    assert {"accuracy_mean_fold_mean", "accuracy_mean_fold_sd", "n_folds"} <= set(s.columns)
    assert (s["n_folds"] == 2).all()
