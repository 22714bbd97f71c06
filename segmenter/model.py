"""The fitted segmenter as one object: feature pipeline + method + decoder settings.

:class:`Segmenter` is what ``study fit`` trains and saves (:mod:`segmenter.model_file`) and what
the online segmenter wraps. It takes demonstrations (:class:`segmenter.data.Demonstration`) and the
vocabulary's segment names; everything it learns comes from the demonstrations passed to ``fit``.
"""
from __future__ import annotations

import time
from typing import Optional, Sequence

import numpy as np
from sklearn.base import BaseEstimator

from segmenter.config import SegmenterConfig
from segmenter.data import Demonstration, check_unique_names, fingerprint, validate_demonstration
from segmenter.decoding import TaskOrderDecoder, decode, decoder_from_config
from segmenter.errors import DataError, NotFittedError
from segmenter.features import FeaturePipeline, FeatureSet
from segmenter.methods import METHODS, fit_model, predict_with_observations
from segmenter.progress import ProgressCallback


class Segmenter(BaseEstimator):
    """``Segmenter(config, method="hierarchical").fit(demos, segments)``.

    ``predict(demos, decode=None) -> list[(F,) int arrays]``: per-frame segment ids per
    demonstration, decoded with ``config.decoder.mode`` (or ``decode="argmax"|"task_order"|
    "persistence"``). Fitted: ``features_`` (:class:`FeaturePipeline`), ``model_`` (the method),
    ``decoder_`` (:class:`TaskOrderDecoder` fitted on training predictions), ``segments_``,
    ``fingerprint_`` (SHA-256 of the training arrays), ``train_names_``, ``fit_seconds_``.
    """

    def __init__(self, config: Optional[SegmenterConfig] = None,
                 method: str = "hierarchical") -> None:
        self.config = config
        self.method = method

    @property
    def cfg(self) -> SegmenterConfig:
        return self.config or SegmenterConfig()

    def fit(self, demos: Sequence[Demonstration], segments: Sequence[str],
            progress: Optional[ProgressCallback] = None) -> "Segmenter":
        """Fit the features, the method and the decoder on the training demonstrations.

        Parameters
        ----------
        demos : sequence of Demonstration
            Training demonstrations, with labels (and frames when visual features are on).
        segments : sequence of str
            The vocabulary's segment names, in id order.
        progress : callable, optional
            ``progress(stage, k, n)`` of the long loops (backbone and autoencoder epochs,
            feature frames, k candidates; :mod:`segmenter.progress`). It only observes: the fit
            is the same with or without it.

        Returns
        -------
        Segmenter
            ``self``, fitted.
        """
        cfg = self.cfg
        if self.method not in METHODS:
            raise ValueError(f"method={self.method!r}; allowed: {', '.join(METHODS)}")
        spec = METHODS[self.method]
        if spec.visual_source != "main":
            raise ValueError(f"method {self.method!r} is scored by segmenter.evaluate only "
                             f"(it needs a second, unsupervised visual pipeline)")
        if not demos:
            raise DataError("fit needs at least one training demonstration; got none")
        check_unique_names(demos)
        n = len(segments)
        for d in demos:
            validate_demonstration(d, n_segments=n, need_frames=cfg.visual.enabled,
                                   need_labels=True)
        t0 = time.perf_counter()
        self.features_ = FeaturePipeline(cfg.visual, cfg.autoencoder, cfg.kinematic, cfg.seed)
        fs = self.features_.fit_transform(demos, n, progress)
        y = np.concatenate([np.asarray(d.labels, np.int64) for d in demos])
        self.model_ = fit_model(spec.build(cfg), fs, y, progress)
        raw, obs, n_obs = predict_with_observations(self.model_, fs)
        self.decoder_ = decoder_from_config(cfg.decoder, n).fit(
            fs.split(raw), [d.labels for d in demos],
            None if obs is None else fs.split(obs), n_obs)
        self.segments_ = list(segments)
        self.fingerprint_ = fingerprint(demos)
        self.train_names_ = [d.name for d in demos]
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def _check(self) -> None:
        if not hasattr(self, "model_"):
            raise NotFittedError("Segmenter is not fitted; call fit or load a model file")

    def transform(self, demos: Sequence[Demonstration]) -> FeatureSet:
        self._check()
        return self.features_.transform(demos)

    def decoder(self, mode: Optional[str] = None) -> TaskOrderDecoder:
        """A fresh decoder (fitted on the training demonstrations) with ``mode`` or the
        config's."""
        self._check()
        return self.decoder_.with_mode(mode or self.cfg.decoder.mode)

    def predict_features(self, fs: FeatureSet, decode_mode: Optional[str] = None
                         ) -> list[np.ndarray]:
        raw, obs, _ = predict_with_observations(self.model_, fs)
        dec = self.decoder(decode_mode)
        obs_split = fs.split(obs) if obs is not None else [None] * len(fs.lengths)
        return [decode(r, dec, o) for r, o in zip(fs.split(raw), obs_split)]

    def predict(self, demos: Sequence[Demonstration], decode: Optional[str] = None
                ) -> list[np.ndarray]:
        return self.predict_features(self.transform(demos), decode)

    def summary(self) -> dict:
        self._check()
        out = {"method": self.method, "preset": self.cfg.preset,
               "pretrained": ("ImageNet" if self.cfg.visual.weights else "no ImageNet")
               if self.cfg.visual.enabled else "none",
               "n_train": len(self.train_names_), "fit_seconds": self.fit_seconds_}
        if hasattr(self.model_, "summary"):
            out.update(self.model_.summary())
        return out

    def online(self, delivery=None, decode: Optional[str] = None):
        """An :class:`segmenter.online.OnlineSegmenter` over this model."""
        from segmenter.online import OnlineSegmenter

        return OnlineSegmenter(self, delivery=delivery, decode=decode)
