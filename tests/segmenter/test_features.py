"""Autoencoder, visual extractor, kinematic standardizer and the bad-input errors."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from segmenter.autoencoder import Autoencoder, AENet, split_groups, tune_autoencoder
from segmenter.config import AutoencoderConfig, VisualConfig
from segmenter.data import Demonstration, validate_demonstration
from segmenter.errors import DataError
from segmenter.features import (FeaturePipeline, KinematicStandardizer, VisualFeatureExtractor,
                                preprocess, random_shift)


def test_autoencoder_architecture_is_the_seeds():
    net = AENet(512, [256, 256, 448], 128)
    enc = [m.out_features for m in net.encoder if hasattr(m, "out_features")]
    dec = [m.out_features for m in net.decoder if hasattr(m, "out_features")]
    assert enc == [256, 256, 448, 128] and dec == [448, 256, 256, 512]
    assert type(net.encoder[1]).__name__ == "ReLU"


def test_autoencoder_learns_and_codes(rng):
    Z = rng.normal(size=(300, 3))
    X = np.hstack([Z, Z @ rng.normal(size=(3, 17))]).astype(np.float32)
    ae = Autoencoder(code_dim=4, hidden=(32, 32, 32), epochs=30, random_state=0).fit(X)
    assert ae.loss_curve_[-1] < 0.5 * ae.loss_curve_[0]
    assert ae.transform(X).shape == (300, 4)
    again = Autoencoder(code_dim=4, hidden=(32, 32, 32), epochs=30, random_state=0).fit(X)
    assert np.array_equal(ae.transform(X), again.transform(X))   # seeded: reproducible


def test_optuna_tuning_uses_a_demo_split(rng):
    X = rng.normal(size=(120, 8)).astype(np.float32)
    groups = np.repeat(np.arange(4), 30)
    tr, va = split_groups(groups, 0.25, np.random.default_rng(0))
    assert set(groups[va]).isdisjoint(groups[tr]) and va.sum() == 30
    best, trials = tune_autoencoder(X, groups, n_trials=2, epochs=2,
                                    base=dict(code_dim=2, hidden=(8, 8, 8)), random_state=0)
    assert len(trials) == 2 and {"lr", "batch_size", "weight_decay"} <= set(best)
    assert all(np.isfinite(t["val_mse"]) for t in trials)


def test_kinematic_standardizer_uses_training_statistics(rng):
    K = rng.normal(size=(100, 14))
    K[:, 9] = np.abs(K[:, 9])
    st = KinematicStandardizer().fit(K)
    Z = st.transform(K)
    assert np.allclose(Z.mean(0), 0, atol=1e-9) and np.allclose(Z.std(0), 1)
    other = K + 5.0
    assert np.allclose(st.transform(other)[:, 0], (other[:, 0] - K[:, 0].mean()) / K[:, 0].std())
    q = K[:1].copy()
    q2 = q.copy()
    q2[0, 9:13] *= -1          # the same orientation
    assert np.allclose(st.transform(q), st.transform(q2))
    sub = KinematicStandardizer(fields=["grip", "tip_x"]).fit(K)
    assert sub.transform(K).shape == (100, 2)
    assert np.allclose(sub.transform_one(K[3]), sub.transform(K[3:4])[0])


def test_random_shift_translates_each_image_within_the_bound():
    x = torch.zeros(40, 1, 20, 20)
    x[:, 0, 10, 10] = 1.0                       # one bright pixel in the middle
    out = random_shift(x, 0.1, np.random.default_rng(0))
    assert out.shape == x.shape
    where = [tuple(np.argwhere(o[0].numpy() == 1.0)[0]) for o in out]
    moves = np.array(where) - 10
    assert np.abs(moves).max() <= 2             # 0.1 of a 20-pixel side
    assert len(set(where)) > 5                  # images move independently
    assert all(o.sum() == 1.0 for o in out)     # a translation, nothing duplicated inside
    assert random_shift(x, 0.0, np.random.default_rng(0)) is x
    edge = torch.arange(1.0, 21.0).repeat(4, 1, 20, 1)    # columns 1..20
    shifted = random_shift(edge, 0.25, np.random.default_rng(3))
    assert shifted.min() >= 1 and shifted.max() <= 20     # filled from the edges, not zeros
    assert not torch.equal(shifted, edge)


def tiny_demo(name="d0", n=20, size=32, rng=None):
    rng = rng or np.random.default_rng(0)
    return Demonstration(name, rng.integers(0, 255, (n, size, size, 3), dtype=np.uint8),
                         rng.normal(size=(n, 14)), np.arange(n) % 3, np.arange(n) * 0.1)


def test_visual_extractor_shapes_and_frame_checks(rng):
    demo = tiny_demo(n=24)
    vx = VisualFeatureExtractor(VisualConfig(image_size=32, epochs=1, frames_per_epoch=16,
                                             batch_size=8),
                                AutoencoderConfig(code_dim=5, hidden=[16, 16, 16], epochs=2))
    vx.fit([demo.frames], [demo.labels], n_classes=3)
    assert vx.pretrained_ == "no ImageNet"
    assert vx.transform(demo.frames).shape == (24, 5)
    assert vx.backbone_features(demo.frames[:2]).shape == (2, 512)
    assert np.allclose(vx.transform_frame(demo.frames[0]), vx.transform(demo.frames[:1])[0],
                       atol=1e-4)
    with pytest.raises(DataError, match="64x64; the model was fit on 32x32"):
        vx.transform_frame(np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(DataError, match="expected \\(32, 32, 3\\)"):
        vx.transform_frame(np.zeros((32, 32, 4), np.uint8))
    with pytest.raises(DataError, match="dtype float32"):
        vx.transform_frame(np.zeros((32, 32, 3), np.float32))
    # the unsupervised variant needs no labels
    rnd = VisualFeatureExtractor(VisualConfig(image_size=32, backbone_training="random",
                                              frames_per_epoch=16),
                                 AutoencoderConfig(code_dim=5, hidden=[16, 16, 16], epochs=2))
    assert rnd.fit([demo.frames], None, n_classes=3).transform(demo.frames).shape == (24, 5)


def test_batchnorm_is_recalibrated_on_training_frames_after_training():
    """With visual.recalibrate_batchnorm the stem's batch-norm mean is the mean of its input over
    the training frames under the trained weights (not the lagging running average of training);
    without it, it is the running average."""
    demo = tiny_demo(n=24)
    ae = AutoencoderConfig(code_dim=5, hidden=[16, 16, 16], epochs=2)

    def stem_mean_gap(recalibrate: bool) -> float:
        vc = VisualConfig(image_size=32, epochs=2, frames_per_epoch=0, batch_size=8, lr=0.05,
                          recalibrate_batchnorm=recalibrate)
        net = VisualFeatureExtractor(vc, ae).fit([demo.frames], [demo.labels], 3).backbone_
        with torch.no_grad():
            stem = net.conv1(preprocess(demo.frames, 32))
        return float((net.bn1.running_mean - stem.mean(dim=(0, 2, 3))).abs().max())

    assert stem_mean_gap(True) < 1e-4
    assert stem_mean_gap(False) > 1e-2


def test_weight_averaging_makes_the_backbone_the_mean_of_the_last_steps(monkeypatch):
    """With visual.swa_fraction=0.5 the backbone's weights are the equal mean of its weights
    after each of the last half of its optimisation steps, and the default leaves the last
    step's."""
    demo = tiny_demo(n=24)
    ae = AutoencoderConfig(code_dim=5, hidden=[16, 16, 16], epochs=2)
    steps: list[torch.Tensor] = []
    step = torch.optim.Adam.step

    def recording_step(self, *args, **kwargs):
        out = step(self, *args, **kwargs)
        steps.append(self.param_groups[0]["params"][0].detach().clone())  # conv1.weight
        return out

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)

    def conv1(swa_fraction: float) -> torch.Tensor:
        steps.clear()
        vc = VisualConfig(image_size=32, epochs=2, frames_per_epoch=0, batch_size=8, lr=0.05,
                          swa_fraction=swa_fraction)
        return VisualFeatureExtractor(vc, ae).fit([demo.frames], [demo.labels],
                                                  3).backbone_.conv1.weight.detach()

    averaged = conv1(0.5)
    assert len(steps) == 6  # 2 epochs of 3 batches
    assert torch.allclose(averaged, torch.stack(steps[3:]).mean(0), atol=1e-6)
    assert not torch.allclose(averaged, steps[-1], atol=1e-4)
    assert torch.equal(conv1(0), steps[-1])


def test_bad_demonstrations_name_the_demo_and_value():
    good = tiny_demo("good")
    validate_demonstration(good, n_segments=9)
    nan = tiny_demo("nan_demo")
    nan.kinematics[4, 13] = np.nan
    with pytest.raises(DataError, match=r"'nan_demo': kinematics\[4, 13\] \(grip\) is nan"):
        validate_demonstration(nan)
    empty = Demonstration("empty", np.zeros((0, 32, 32, 3), np.uint8), np.zeros((0, 14)),
                          np.zeros(0, int), np.zeros(0))
    with pytest.raises(DataError, match="'empty' has no frames"):
        validate_demonstration(empty)
    gray = tiny_demo("gray")
    gray.frames = gray.frames[..., 0]
    with pytest.raises(DataError, match="'gray': frames have shape"):
        validate_demonstration(gray)
    with pytest.raises(DataError, match="'good': frames are 32x32; the model was fit on 64x64"):
        validate_demonstration(good, frame_shape=(64, 64))
    bad_label = tiny_demo("lab")
    bad_label.labels[2] = 12
    with pytest.raises(DataError, match="label 12 is outside"):
        validate_demonstration(bad_label, n_segments=9)
    short = tiny_demo("short")
    short.kinematics = short.kinematics[:, :10]
    with pytest.raises(DataError, match=r"'short': kinematics have shape \(20, 10\)"):
        validate_demonstration(short)
    for e in (DataError("x"),):
        assert isinstance(e, ValueError)


def test_pipeline_rejects_wrong_frame_size_at_prediction(segments):
    d = tiny_demo("train", n=24)
    pipe = FeaturePipeline(VisualConfig(image_size=32, epochs=1, frames_per_epoch=16),
                           AutoencoderConfig(code_dim=4, hidden=[8, 8, 8], epochs=1))
    pipe.fit([d], len(segments))
    big = tiny_demo("big_frames", size=48)
    with pytest.raises(DataError, match="'big_frames': frames are 48x48"):
        pipe.transform([big])
