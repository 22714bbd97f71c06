"""The long loops' progress callbacks only observe: a fit or an evaluation with one is the same,
bit for bit, as without; and the calls say k of n for each stage, k = 0 first, k = n last."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from segmenter import progress as P
from segmenter.config import AutoencoderConfig
from segmenter.evaluate import evaluate, latency_table
from segmenter.model import Segmenter

from conftest import tiny_config


class Calls:
    """A callback that records its calls."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int, int]] = []

    def __call__(self, stage: str, k: int, n: int) -> None:
        self.calls.append((stage, k, n))

    def runs(self, stage: str) -> list[list[int]]:
        """The k's of each run of ``stage`` (a run starts at k = 0)."""
        out: list[list[int]] = []
        for s, k, _ in self.calls:
            if s == stage:
                if k == 0 or not out:
                    out.append([])
                out[-1].append(k)
        return out


def _state(model: Segmenter) -> dict:
    """Everything a fit learns, as arrays (the backbone's and autoencoder's weights too)."""
    vis = model.features_.visual_
    out = {f"backbone.{k}": v.numpy() for k, v in vis.backbone_.state_dict().items()}
    out.update({f"ae.{k}": v.numpy() for k, v in vis.ae_.net_.state_dict().items()})
    out.update(code_mean=vis.code_mean_, code_scale=vis.code_scale_,
               backbone_loss=np.array(vis.backbone_loss_), ae_loss=np.array(vis.ae_.loss_curve_),
               leaves=np.concatenate(model.model_.leaf_labels_),
               kin_mean=model.features_.kinematic_.mean_)
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_fit_with_progress_is_bit_identical(demos, segments):
    cfg = tiny_config(autoencoder=AutoencoderConfig(code_dim=12, hidden=[64, 64, 64], epochs=6,
                                                    tune_trials=2, tune_epochs=2))
    torch.set_num_threads(1)
    plain = Segmenter(cfg).fit(demos[:3], segments)
    calls = Calls()
    watched = Segmenter(cfg).fit(demos[:3], segments, progress=calls)
    _assert_same(_state(plain), _state(watched))
    assert plain.summary() | {"fit_seconds": 0} == watched.summary() | {"fit_seconds": 0}
    for a, b in zip(plain.predict(demos[5:]), watched.predict(demos[5:])):
        assert np.array_equal(a, b)
    assert "progress" not in vars(watched) and "progress" not in vars(watched.features_)
    n_frames = sum(d.n_frames for d in demos[:3])
    assert calls.runs(P.BACKBONE_EPOCHS) == [[0, 1, 2]]
    assert calls.runs(P.AUTOENCODER_TRIALS) == [[0, 1, 2]]
    assert calls.runs(P.AUTOENCODER_EPOCHS) == [list(range(7))]  # the final fit only
    (frames,) = calls.runs(P.FEATURE_FRAMES)
    assert frames[0] == 0 and frames[-1] == n_frames and frames == sorted(frames)
    (ks,) = calls.runs(P.VISUAL_K)
    assert ks == list(range(len(ks))) and len(ks) >= 2
    for stage, k, n in calls.calls:
        assert 0 <= k <= n, (stage, k, n)


@pytest.mark.slow
def test_evaluation_with_progress_is_identical(demos, segments):
    cfg = tiny_config()
    cfg = dataclasses.replace(cfg, evaluation=dataclasses.replace(cfg.evaluation, n_test=2))
    torch.set_num_threads(1)
    methods = ["hierarchical", "flat_gmm", "gripper_rule"]
    plain = evaluate(demos[:6], segments, cfg, methods=methods)
    calls = Calls()
    watched = evaluate(demos[:6], segments, cfg, methods=methods, progress=calls)
    cols = [c for c in plain.table.columns]
    assert plain.table[cols].equals(watched.table[cols])
    assert plain.per_demo.equals(watched.per_demo) and plain.selection.equals(watched.selection)
    assert calls.runs(P.SPLIT) == [[0, 1]]
    assert calls.runs(P.METHODS) == [[0, 1, 2, 3]]
    assert len(calls.runs(P.FLAT_K)) == 1 and len(calls.runs(P.VISUAL_K)) == 1
    test_frames = sum(d.n_frames for d in watched.first_test)
    assert calls.runs(P.FEATURE_FRAMES)[-1][-1] == test_frames  # the held-out demonstrations
    model = watched.first_split.segmenter("hierarchical", watched.first_train)
    lat = Calls()
    latency_table(model, watched.first_test, n_frames=25, progress=lat)
    assert lat.calls == [(P.LATENCY_FRAMES, k, 25) for k in (0, 10, 20, 25)]


def test_shifted_makes_one_stage_of_parts():
    calls = Calls()
    first = P.shifted(calls, "frames", 0, 10)
    second = P.shifted(calls, "frames", 4, 10)
    for part, n in ((first, 4), (second, 6)):
        for k in range(n + 1):
            part("frames", k, n)
    part("other", 1, 2)
    assert calls.calls == [("frames", k, 10) for k in range(11)] + [("other", 1, 2)]
    assert P.shifted(None, "frames", 0, 10) is None
    P.report(None, "frames", 1, 2)   # silent
    P.report(calls, "empty", 0, 0)   # a stage without steps is not reported
    assert calls.calls[-1] == ("other", 1, 2)
