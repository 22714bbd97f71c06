"""Per-frame features: visual (uint8 frame -> 128-d code) and kinematic (standardized fields).

Visual (section III.C-D of the seed): the frame is resized to ``image_size`` and normalised with
ImageNet statistics, ResNet18 gives a 512-d pooled feature and the autoencoder reduces it to 128-d.
The seed fine-tunes an ImageNet ResNet18. No ImageNet weights exist on this machine, so without
``visual.weights`` the backbone is trained from scratch on the TRAINING demonstrations' frames with
their segment labels as supervision (results are labelled "no ImageNet"); with weights it is
fine-tuned the same way ("ImageNet"). ``backbone_training="random"`` is the baseline whose visual
features are learned without labels: a seeded random backbone whose batch-norm statistics come from
the training frames, then the autoencoder (itself unsupervised). The 128-d codes are standardized
with the training codes' mean and SD
(the silhouette that chooses k is Euclidean, so unscaled codes let a few dimensions decide).

Kinematic: the configured fields, quaternion sign made canonical (w >= 0), standardized with
training mean and SD only.

:class:`FeatureSet` carries the features of several demonstrations, concatenated, with their
lengths: the form every method in :mod:`segmenter.hierarchical` and :mod:`segmenter.baselines`
fits and predicts on.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np
import torch
from sklearn.base import BaseEstimator, TransformerMixin
from torch import nn

from segmenter._torch_utils import batch_orders, seeded_torch
from segmenter.autoencoder import Autoencoder, tune_autoencoder
from segmenter.config import AutoencoderConfig, KinematicConfig, VisualConfig
from segmenter.data import (KINEMATIC_FIELDS, Demonstration, validate_demonstration,
                            validate_frame)
from segmenter.errors import DataError, NotFittedError
from segmenter.progress import (BACKBONE_EPOCHS, BATCHNORM_FRAMES, FEATURE_FRAMES,
                                ProgressCallback, report, shifted)
from segmenter.resnet import IMAGENET_MEAN, IMAGENET_STD, resnet18

_MEAN = torch.tensor(IMAGENET_MEAN, dtype=torch.float32).view(1, 3, 1, 1) * 255.0
_STD = torch.tensor(IMAGENET_STD, dtype=torch.float32).view(1, 3, 1, 1) * 255.0


def preprocess(frames: np.ndarray, image_size: int) -> torch.Tensor:
    """(N, H, W, 3) uint8 -> (N, 3, S, S) float32, resized (bilinear, antialiased) and
    ImageNet-normalised. Frames already S x S are not resampled.

    The resize runs on the uint8 tensor in channels-last layout (the NHWC array seen as NCHW),
    torch's fast path: about 6x faster than resizing floats, so preprocessing stays a small part
    of feature extraction even for the small presets."""
    x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2)
    if x.shape[-2:] != (image_size, image_size):
        x = nn.functional.interpolate(x, size=(image_size, image_size), mode="bilinear",
                                      align_corners=False, antialias=True)
    return (x.float() - _MEAN) / _STD


def random_shift(x: torch.Tensor, max_shift: float, rng: np.random.Generator) -> torch.Tensor:
    """Translate each image of a (N, C, S, S) batch by a random whole number of pixels, up to
    ``max_shift`` of its side in each direction, filling with replicated edge pixels.

    Optional training augmentation for the supervised backbone (``visual.augment_shift``): it
    asks the backbone to recognise what the tool is doing wherever it is in the frame. It fixed
    one cross-validation fold where the backbone generalised badly to unseen operators, but did
    not help across datasets, so it is off by default (README)."""
    p = int(round(max_shift * x.shape[-1]))
    if p == 0 or len(x) == 0:
        return x
    s_h, s_w = x.shape[-2:]
    padded = nn.functional.pad(x, (p, p, p, p), mode="replicate")
    offsets = rng.integers(0, 2 * p + 1, size=(len(x), 2))
    return torch.stack([padded[i, :, dy:dy + s_h, dx:dx + s_w]
                        for i, (dy, dx) in enumerate(offsets)])


def pretrained_label(weights: Optional[str]) -> str:
    return "ImageNet" if weights else "no ImageNet"


class VisualFeatureExtractor(TransformerMixin, BaseEstimator):
    """uint8 frames -> ``code_dim`` visual codes (ResNet18 backbone + autoencoder), standardized
    with the training codes' mean and SD.

    ``fit(frames_list, labels_list, n_classes, groups=None)`` takes one (F, H, W, 3) uint8 array
    and one (F,) label array per training demonstration. Fitted attributes: ``backbone_``
    (ResNet18, eval mode), ``ae_`` (:class:`Autoencoder`), ``frame_shape_`` (H, W),
    ``pretrained_`` ("ImageNet" / "no ImageNet"), ``backbone_loss_`` (per epoch),
    ``code_mean_``/``code_scale_`` (code standardization),
    ``ae_params_`` and ``tuning_trials_`` (Optuna, when tuned).
    """

    def __init__(self, visual: Optional[VisualConfig] = None,
                 autoencoder: Optional[AutoencoderConfig] = None, random_state: int = 0) -> None:
        self.visual = visual
        self.autoencoder = autoencoder
        self.random_state = random_state

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, frames_list: Sequence[np.ndarray], labels_list: Optional[Sequence[np.ndarray]],
            n_classes: int, progress: Optional[ProgressCallback] = None
            ) -> "VisualFeatureExtractor":
        """Fit on the training demonstrations' frames (and labels, for the supervised backbone).

        Parameters
        ----------
        frames_list : sequence of (F, H, W, 3) uint8 arrays
            One per training demonstration.
        labels_list : sequence of (F,) int arrays or None
            Their segment labels (needed by the supervised backbone).
        n_classes : int
            Number of segments.
        progress : callable, optional
            ``progress(stage, k, n)`` (:mod:`segmenter.progress`): backbone epochs, batch-norm
            frames, feature frames, autoencoder tuning trials and epochs.

        Returns
        -------
        VisualFeatureExtractor
            ``self``, fitted.
        """
        vc = self.visual or VisualConfig()
        ac = self.autoencoder or AutoencoderConfig()
        if not frames_list:
            raise DataError("visual features need at least one training demonstration")
        self.frame_shape_ = tuple(int(s) for s in frames_list[0].shape[1:3])
        for i, fr in enumerate(frames_list):
            if tuple(fr.shape[1:3]) != self.frame_shape_:
                raise DataError(f"training demonstration {i}: frames are "
                                f"{fr.shape[1]}x{fr.shape[2]}, the first one's are "
                                f"{self.frame_shape_[0]}x{self.frame_shape_[1]}; all training "
                                f"frames must have one size")
        frames = np.concatenate(list(frames_list))
        groups = np.concatenate([np.full(len(f), i) for i, f in enumerate(frames_list)])
        rng = np.random.default_rng(self.random_state)
        self.pretrained_ = pretrained_label(vc.weights)
        with seeded_torch(self.random_state):
            net = resnet18(vc.weights, num_classes=max(int(n_classes), 1))
        self.backbone_loss_: list[float] = []
        if vc.backbone_training == "supervised" and vc.epochs > 0:
            if labels_list is None:
                raise DataError("supervised backbone training needs segment labels")
            y = np.concatenate([np.asarray(lab, dtype=np.int64) for lab in labels_list])
            self._train_supervised(net, frames, y, vc, rng, progress)
            if vc.recalibrate_batchnorm:
                self._calibrate_batchnorm(net, frames, vc, rng, progress)
        elif vc.backbone_training == "random":
            self._calibrate_batchnorm(net, frames, vc, rng, progress)
        net.eval()
        self.backbone_ = net
        feats = self._backbone_features(frames, progress=progress)
        self.ae_params_ = dict(code_dim=ac.code_dim, hidden=tuple(ac.hidden), lr=ac.lr,
                               epochs=ac.epochs, batch_size=ac.batch_size,
                               weight_decay=ac.weight_decay)
        self.tuning_trials_: list[dict] = []
        if ac.tune_trials > 0:
            best, self.tuning_trials_ = tune_autoencoder(
                feats, groups, n_trials=ac.tune_trials, epochs=ac.tune_epochs,
                val_fraction=ac.val_fraction, base=self.ae_params_,
                random_state=self.random_state, progress=progress)
            best["epochs"] = ac.epochs
            self.ae_params_ = best
        self.ae_ = Autoencoder(**self.ae_params_, random_state=self.random_state).fit(
            feats, progress=progress)
        codes = self.ae_.transform(feats)
        # Codes are standardized with training statistics, as the kinematic features are: the
        # silhouette score is Euclidean, and without this a few high-variance code dimensions
        # decide k (on the synthetic benchmark: k = 2 instead of 10 at the visual level).
        self.code_mean_ = codes.mean(axis=0)
        self.code_scale_ = np.where(codes.std(axis=0) > 1e-12, codes.std(axis=0), 1.0)
        self._fit_codes = (codes - self.code_mean_) / self.code_scale_  # for fit_transform only
        return self

    def fit_transform(self, frames_list, labels_list=None, n_classes: int = 1,
                      progress: Optional[ProgressCallback] = None) -> np.ndarray:
        """``fit`` then the training frames' codes, reusing the backbone pass of ``fit``."""
        self.fit(frames_list, labels_list, n_classes, progress)
        codes = self._fit_codes
        del self._fit_codes  # never pickled with the model
        return codes

    def _train_supervised(self, net: nn.Module, frames: np.ndarray, y: np.ndarray,
                          vc: VisualConfig, rng: np.random.Generator,
                          progress: Optional[ProgressCallback] = None) -> None:
        opt = torch.optim.Adam(net.parameters(), lr=vc.lr)
        net.train()
        n = len(frames)
        per_epoch = n if vc.frames_per_epoch == 0 else min(n, vc.frames_per_epoch)
        yt = torch.from_numpy(y)
        steps = vc.epochs * -(-per_epoch // vc.batch_size)  # batches per epoch, rounded up
        schedule = None
        if vc.lr_schedule == "onecycle" and steps > 0:
            schedule = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=vc.lr, total_steps=steps,
                                                           pct_start=0.15)
        # stochastic weight averaging over the last vc.swa_fraction of the steps
        first_averaged = steps - int(round(vc.swa_fraction * steps)) if vc.swa_fraction else None
        average, step = None, 0
        report(progress, BACKBONE_EPOCHS, 0, vc.epochs)
        for epoch in range(vc.epochs):
            idx_epoch = rng.choice(n, size=per_epoch, replace=False)
            total = 0.0
            for b in batch_orders(per_epoch, vc.batch_size, rng):
                idx = np.sort(idx_epoch[b])
                if len(idx) < 2:  # batch norm needs two samples in training mode
                    continue
                x = random_shift(preprocess(frames[idx], vc.image_size), vc.augment_shift, rng)
                loss = nn.functional.cross_entropy(net(x), yt[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                if schedule is not None:
                    schedule.step()
                if first_averaged is not None and step >= first_averaged:
                    if average is None:
                        average = torch.optim.swa_utils.AveragedModel(net)
                    average.update_parameters(net)
                step += 1
                total += loss.item() * len(idx)
            self.backbone_loss_.append(total / per_epoch)
            report(progress, BACKBONE_EPOCHS, epoch + 1, vc.epochs)
        if average is not None:  # the average becomes the backbone; batch norm is recalibrated
            with torch.no_grad():
                for mine, averaged in zip(net.parameters(), average.module.parameters()):
                    mine.copy_(averaged)

    def _calibrate_batchnorm(self, net: nn.Module, frames: np.ndarray, vc: VisualConfig,
                             rng: np.random.Generator,
                             progress: Optional[ProgressCallback] = None) -> None:
        """Batch-norm running statistics from ``frames_per_epoch`` training frames (cumulative
        average), no labels, weights unchanged: the statistics of the random-backbone baseline,
        and the recalibration after supervised training (``visual.recalibrate_batchnorm``)."""
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.reset_running_stats()
                m.momentum = None
        n = len(frames)
        per = n if vc.frames_per_epoch == 0 else min(n, vc.frames_per_epoch)
        idx_all = np.sort(rng.choice(n, size=per, replace=False))
        net.train()
        report(progress, BATCHNORM_FRAMES, 0, per)
        with torch.no_grad():
            for start in range(0, per, max(vc.batch_size, 2)):
                idx = idx_all[start:start + max(vc.batch_size, 2)]
                if len(idx) >= 2:
                    net.features(preprocess(frames[idx], vc.image_size))
                report(progress, BATCHNORM_FRAMES, start + len(idx), per)

    # -- transforming --------------------------------------------------------------------------
    def _check(self) -> None:
        if not hasattr(self, "ae_"):
            raise NotFittedError("VisualFeatureExtractor is not fitted; call fit first")

    @property
    def image_size(self) -> int:
        return (self.visual or VisualConfig()).image_size

    def _backbone_features(self, frames: np.ndarray, batch: int = 64,
                           progress: Optional[ProgressCallback] = None) -> np.ndarray:
        out = []
        report(progress, FEATURE_FRAMES, 0, len(frames))
        with torch.inference_mode():
            for s in range(0, len(frames), batch):
                out.append(self.backbone_.features(preprocess(frames[s:s + batch],
                                                              self.image_size)).numpy())
                report(progress, FEATURE_FRAMES, min(s + batch, len(frames)), len(frames))
        return np.concatenate(out) if out else np.zeros((0, 512), np.float32)

    def backbone_features(self, frames: np.ndarray) -> np.ndarray:
        """(F, H, W, 3) uint8 -> (F, 512) pooled ResNet18 features."""
        self._check()
        return self._backbone_features(frames)

    def transform(self, frames: np.ndarray, progress: Optional[ProgressCallback] = None
                  ) -> np.ndarray:
        """(F, H, W, 3) uint8 -> (F, code_dim) float64 codes (``progress``: feature frames)."""
        self._check()
        if len(frames) == 0:
            return np.zeros((0, self.ae_.code_dim))
        if tuple(frames.shape[1:3]) != self.frame_shape_:
            raise DataError(f"frames are {frames.shape[1]}x{frames.shape[2]}; the model was fit "
                            f"on {self.frame_shape_[0]}x{self.frame_shape_[1]} frames")
        return (self.ae_.transform(self._backbone_features(frames, progress=progress))
                - self.code_mean_) / self.code_scale_

    def transform_frame(self, frame: np.ndarray) -> np.ndarray:
        """Online path: one (H, W, 3) uint8 frame -> (code_dim,) code, without batching."""
        self._check()
        validate_frame(frame, self.frame_shape_)
        with torch.inference_mode():
            x = preprocess(frame[None], self.image_size)
            code = self.ae_.encode_tensor(self.backbone_.features(x))
        return (code.numpy()[0].astype(np.float64) - self.code_mean_) / self.code_scale_


class KinematicStandardizer(TransformerMixin, BaseEstimator):
    """Select kinematic fields, make the quaternion's sign canonical, standardize with training
    statistics. Fitted: ``mean_``, ``scale_`` (SD, 1 where a field is constant), ``columns_``."""

    def __init__(self, fields: Optional[Sequence[str]] = None,
                 canonical_quaternion: bool = True) -> None:
        self.fields = fields
        self.canonical_quaternion = canonical_quaternion

    def _select(self, K: np.ndarray) -> np.ndarray:
        K = np.array(K, dtype=np.float64, copy=True, ndmin=2)
        if self.canonical_quaternion:
            q = slice(KINEMATIC_FIELDS.index("quat_w"), KINEMATIC_FIELDS.index("quat_z") + 1)
            flip = K[:, q.start] < 0
            K[flip, q] *= -1.0
        return K[:, self.columns_]

    def fit(self, K: np.ndarray, y=None) -> "KinematicStandardizer":
        fields = list(self.fields) if self.fields is not None else list(KINEMATIC_FIELDS)
        self.columns_ = np.array([KINEMATIC_FIELDS.index(f) for f in fields])
        X = self._select(K)
        self.mean_ = X.mean(axis=0)
        sd = X.std(axis=0)
        self.scale_ = np.where(sd > 1e-12, sd, 1.0)
        return self

    def transform(self, K: np.ndarray) -> np.ndarray:
        if not hasattr(self, "mean_"):
            raise NotFittedError("KinematicStandardizer is not fitted; call fit first")
        return (self._select(K) - self.mean_) / self.scale_

    def transform_one(self, k: np.ndarray) -> np.ndarray:
        """Online path: (14,) -> (n_fields,)."""
        return self.transform(k[None])[0]


@dataclass
class FeatureSet:
    """Features of several demonstrations, rows concatenated in demonstration order.

    ``visual`` (N, dv) or None, ``kinematic`` (N, dk) standardized, ``kinematic_raw`` (N, 14),
    ``elapsed`` (N,) seconds since each demonstration's first frame, ``lengths`` frames per
    demonstration, ``names`` their names.
    """

    visual: Optional[np.ndarray]
    kinematic: Optional[np.ndarray]
    kinematic_raw: np.ndarray
    elapsed: np.ndarray
    lengths: list[int]
    names: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(sum(self.lengths))

    @property
    def groups(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.lengths)), self.lengths)

    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths)]).astype(int)

    def split(self, values: np.ndarray) -> list[np.ndarray]:
        """Cut a per-row array into one array per demonstration."""
        o = self.offsets
        return [values[o[i]:o[i + 1]] for i in range(len(self.lengths))]

    def with_visual(self, visual: Optional[np.ndarray]) -> "FeatureSet":
        return replace(self, visual=visual)

    def subset(self, index: Sequence[int]) -> "FeatureSet":
        o = self.offsets
        rows = np.concatenate([np.arange(o[i], o[i + 1]) for i in index]) if len(index) else \
            np.zeros(0, int)
        pick = lambda a: None if a is None else a[rows]  # noqa: E731
        return FeatureSet(pick(self.visual), pick(self.kinematic), self.kinematic_raw[rows],
                          self.elapsed[rows], [self.lengths[i] for i in index],
                          [self.names[i] for i in index] if self.names else [])

    @staticmethod
    def one(visual: Optional[np.ndarray], kinematic: Optional[np.ndarray],
            kinematic_raw: np.ndarray, elapsed: float) -> "FeatureSet":
        """A single-frame set (online prediction)."""
        return FeatureSet(None if visual is None else visual[None],
                          None if kinematic is None else kinematic[None],
                          kinematic_raw[None], np.array([elapsed], float), [1], [])


class FeaturePipeline(BaseEstimator):
    """Fits and applies the visual extractor and the kinematic standardizer on demonstrations.

    ``fit(demos, n_segments)`` uses the TRAINING demonstrations only (their labels supervise the
    backbone when ``visual.backbone_training="supervised"``); ``transform(demos)`` never reads
    labels. Fitted: ``visual_`` (or None when visual features are off), ``kinematic_``.
    """

    def __init__(self, visual: Optional[VisualConfig] = None,
                 autoencoder: Optional[AutoencoderConfig] = None,
                 kinematic: Optional[KinematicConfig] = None, random_state: int = 0) -> None:
        self.visual = visual
        self.autoencoder = autoencoder
        self.kinematic = kinematic
        self.random_state = random_state

    @property
    def uses_frames(self) -> bool:
        return (self.visual or VisualConfig()).enabled

    def fit(self, demos: Sequence[Demonstration], n_segments: int,
            progress: Optional[ProgressCallback] = None) -> "FeaturePipeline":
        self.fit_transform(demos, n_segments, progress)
        return self

    def fit_transform(self, demos: Sequence[Demonstration], n_segments: int,
                      progress: Optional[ProgressCallback] = None) -> FeatureSet:
        """Fit on ``demos`` and return their features (one backbone pass over the frames).

        Parameters
        ----------
        demos : sequence of Demonstration
            The training demonstrations (with labels).
        n_segments : int
            Number of segments of the vocabulary.
        progress : callable, optional
            ``progress(stage, k, n)`` of the visual extractor's loops (:mod:`segmenter.progress`).

        Returns
        -------
        FeatureSet
            The training demonstrations' features.
        """
        kc = self.kinematic or KinematicConfig()
        for d in demos:
            validate_demonstration(d, n_segments=n_segments, need_frames=self.uses_frames,
                                   need_labels=True)
        vis = None
        if self.uses_frames:
            self.visual_ = VisualFeatureExtractor(self.visual, self.autoencoder,
                                                  self.random_state)
            vis = self.visual_.fit_transform([d.frames for d in demos],
                                             [d.labels for d in demos], n_segments, progress)
        else:
            self.visual_ = None
        raw = np.concatenate([np.asarray(d.kinematics, np.float64) for d in demos])
        self.kinematic_ = KinematicStandardizer(kc.fields, kc.canonical_quaternion).fit(raw)
        self.kinematic_enabled_ = kc.enabled
        kin = self.kinematic_.transform(raw) if kc.enabled else None
        return FeatureSet(vis, kin, raw, np.concatenate([d.elapsed for d in demos]),
                          [d.n_frames for d in demos], [d.name for d in demos])

    @property
    def frame_shape_(self) -> Optional[tuple[int, int]]:
        return None if self.visual_ is None else self.visual_.frame_shape_

    def transform(self, demos: Sequence[Demonstration],
                  progress: Optional[ProgressCallback] = None) -> FeatureSet:
        """The features of ``demos`` (labels are never read); ``progress`` counts the frames
        of all of them through the backbone (``feature frames``)."""
        if not hasattr(self, "kinematic_"):
            raise NotFittedError("FeaturePipeline is not fitted; call fit first")
        for d in demos:
            validate_demonstration(d, need_frames=self.uses_frames,
                                   frame_shape=self.frame_shape_)
        raw = np.concatenate([np.asarray(d.kinematics, np.float64) for d in demos])
        vis = None
        if self.visual_ is not None:
            total = sum(len(d.frames) for d in demos)
            done = np.concatenate([[0], np.cumsum([len(d.frames) for d in demos])])
            vis = np.concatenate([
                self.visual_.transform(d.frames, shifted(progress, FEATURE_FRAMES, int(done[i]),
                                                         total))
                for i, d in enumerate(demos)])
        kin = self.kinematic_.transform(raw) if self.kinematic_enabled_ else None
        return FeatureSet(vis, kin, raw, np.concatenate([d.elapsed for d in demos]),
                          [d.n_frames for d in demos], [d.name for d in demos])
