"""The registry of segmentation methods by name, built from a :class:`SegmenterConfig`.

One name per Table I row. ``visual_source`` says which visual features a method reads: ``main``
(the configured backbone: supervised, or ImageNet) or ``unsupervised`` (a random, batch-norm
calibrated backbone + autoencoder, learned without labels).
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable, Optional

from segmenter.baselines import (ElapsedTimePrior, GripperRule, LabelledGMM, SupervisedClassifier,
                                 TransitionStateClustering)
from segmenter.config import SegmenterConfig
from segmenter.hierarchical import HierarchicalTSC
from segmenter.progress import ProgressCallback


@dataclass(frozen=True)
class MethodSpec:
    name: str
    build: Callable[[SegmenterConfig], object]
    needs_visual: bool
    visual_source: str = "main"
    description: str = ""


def _flat(features: str, k_max_key: str = "flat_k_max"):
    def build(cfg: SegmenterConfig) -> LabelledGMM:
        cc = cfg.clustering
        return LabelledGMM(features=features, k_min=1, k_max=getattr(cc, k_max_key),
                           covariance_type=cc.covariance_type, reg_covar=cc.reg_covar,
                           max_iter=cc.max_iter, n_init=cc.n_init, k1_rule=cc.k1_rule,
                           k1_silhouette_threshold=cc.k1_silhouette_threshold,
                           silhouette_max_samples=cc.silhouette_max_samples,
                           min_cluster_frames=cc.min_cluster_frames,
                           name_every_segment=cc.name_every_segment, random_state=cfg.seed)
    return build


METHODS: dict[str, MethodSpec] = {m.name: m for m in [
    MethodSpec("hierarchical", lambda c: HierarchicalTSC.from_config(c.clustering, c.seed), True,
               description="the seed: visual GMM, then kinematic GMM per visual cluster"),
    MethodSpec("flat_gmm", _flat("concat"), True,
               description="one GMM on concatenated visual + kinematic features"),
    MethodSpec("kinematic_only", _flat("kinematic"), False,
               description="one GMM on kinematic features"),
    MethodSpec("visual_only", _flat("visual"), True, description="one GMM on visual features"),
    MethodSpec("hierarchical_unsup_visual",
               lambda c: HierarchicalTSC.from_config(c.clustering, c.seed), True, "unsupervised",
               description="the seed's clustering on visual features learned without labels"),
    MethodSpec("flat_gmm_unsup_visual", _flat("concat"), True, "unsupervised",
               description="one GMM on visual features learned without labels + kinematic "
                           "features (the flat pair of hierarchical_unsup_visual)"),
    MethodSpec("tsc", lambda c: TransitionStateClustering(random_state=c.seed), False,
               description="Transition State Clustering (Krishnan et al.), DP mixtures"),
    MethodSpec("time_prior", lambda c: ElapsedTimePrior(), False,
               description="majority segment at the same elapsed time"),
    MethodSpec("gripper_rule", lambda c: GripperRule(), False,
               description="gripper open/closed phases in task order, plus time in phase"),
    MethodSpec("supervised", lambda c: SupervisedClassifier(), True,
               description="logistic regression on the same features (upper bound)"),
]}


def resolve_methods(names) -> list[str]:
    """``["all"]`` -> every method; unknown names -> ValueError listing the allowed ones."""
    names = list(names)
    if names == ["all"] or not names:
        return list(METHODS)
    bad = [n for n in names if n not in METHODS]
    if bad:
        from segmenter.errors import SegmenterConfigError

        raise SegmenterConfigError(f"segmenter.evaluation.methods={names!r} is invalid: unknown "
                                   f"{bad}; allowed: all, {', '.join(METHODS)}")
    return names


def fit_model(model, fs, y, progress: Optional[ProgressCallback] = None):
    """``model.fit(fs, y)``, passing ``progress`` on to the methods whose ``fit`` reports it
    (the mixtures' k candidates); the fitted model.

    Parameters
    ----------
    model : estimator
        A method built from :data:`METHODS`.
    fs : FeatureSet
        Training features.
    y : (N,) int array
        Training labels.
    progress : callable, optional
        ``progress(stage, k, n)`` (:mod:`segmenter.progress`).
    """
    if progress is not None and "progress" in inspect.signature(model.fit).parameters:
        return model.fit(fs, y, progress=progress)
    return model.fit(fs, y)


def predict_with_observations(model, fs):
    """(per-frame segment ids, observation symbols or None, number of symbols or None): the
    observations are the cluster leaves of a clustering method, what the task-order decoder's
    emission table is counted over."""
    if hasattr(model, "predict_leaves"):
        leaves = model.predict_leaves(fs)
        return model.labels_of_leaves(leaves), leaves, model.n_observations_
    return model.predict(fs), None, None
