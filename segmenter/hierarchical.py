"""The seed's hierarchical transition state clustering (section III.F, Fig. 4).

Reading of the paper used here ("frames as states, sub-clusters labelled"): every frame of a
training demonstration is a state (k(t), v(t)). A Gaussian mixture is fit on the visual features
of all training frames (top level, C_v); inside each visual cluster a Gaussian mixture is fit on
the standardized kinematic features of the frames assigned to it (C_i^k). The number of components
at every node is chosen by silhouette score over a configured, capped range; k = 1 is allowed and
decided without a silhouette (BIC against the best silhouette model, or a silhouette threshold;
see :func:`segmenter.gmm.select_and_fit`). Components no training frame falls in are pruned.
Each leaf (visual cluster, kinematic sub-cluster) is labelled with the segment that dominates its
training frames, so a transition is predicted wherever consecutive frames fall in leaves with
different labels. The clustering itself never sees labels; only the leaf labelling does, and only
the training demonstrations'.

With ``name_every_segment`` (default) a level must be able to name the segments it holds: the
visual level every segment of the training labels (through the leaves built under it), each
kinematic level every segment with at least ``min_cluster_frames`` frames in its visual cluster
(unless the k = 1 rule finds no structure there); where the silhouette's k does not, the next k
by silhouette is tried
(:func:`segmenter.gmm.select_and_fit`).

Prediction of a frame: the visual cluster of highest posterior, then the sub-cluster of highest
posterior within it, then that leaf's label: one frame at a time, so it runs online.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from segmenter.errors import DataError, NotFittedError
from segmenter.gmm import component_labels, select_and_fit
from segmenter.progress import VISUAL_K, ProgressCallback


class HierarchicalTSC(ClassifierMixin, BaseEstimator):
    """Visual GMM, then a kinematic GMM per visual cluster; leaves labelled by majority segment.

    ``fit(fs, y)``: ``fs`` a :class:`segmenter.features.FeatureSet` (visual and kinematic
    features), ``y`` (N,) segment ids. ``predict(fs) -> (N,)`` segment ids,
    ``predict_leaves(fs) -> (N,)`` leaf ids (for NMI). Fitted: ``visual_`` (scorer), ``kinematic_``
    (one scorer per visual cluster), ``leaf_labels_`` (per visual cluster, an array of segment
    ids), ``leaf_offset_``, ``n_leaves_``, ``visual_k_``, ``kinematic_k_`` (list),
    ``selection_`` (how each node's k was chosen).
    """

    per_frame = True

    def __init__(self, visual_k_min: int = 1, visual_k_max: int = 20, kinematic_k_min: int = 1,
                 kinematic_k_max: int = 4, covariance_type: str = "diag",
                 reg_covar: float = 1e-3, max_iter: int = 100, n_init: int = 1,
                 k1_rule: str = "bic", k1_silhouette_threshold: float = 0.1,
                 silhouette_max_samples: int = 2000, min_cluster_frames: int = 10,
                 name_every_segment: bool = True, random_state: int = 0,
                 kinematic_covariance_type: Optional[str] = None) -> None:
        self.visual_k_min = visual_k_min
        self.visual_k_max = visual_k_max
        self.kinematic_k_min = kinematic_k_min
        self.kinematic_k_max = kinematic_k_max
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.n_init = n_init
        self.k1_rule = k1_rule
        self.k1_silhouette_threshold = k1_silhouette_threshold
        self.silhouette_max_samples = silhouette_max_samples
        self.min_cluster_frames = min_cluster_frames
        self.name_every_segment = name_every_segment
        self.random_state = random_state
        self.kinematic_covariance_type = kinematic_covariance_type

    def _kw(self) -> dict:
        return dict(covariance_type=self.covariance_type, reg_covar=self.reg_covar,
                    max_iter=self.max_iter, n_init=self.n_init, k1_rule=self.k1_rule,
                    k1_silhouette_threshold=self.k1_silhouette_threshold,
                    silhouette_max_samples=self.silhouette_max_samples,
                    min_cluster_frames=self.min_cluster_frames, random_state=self.random_state)

    @staticmethod
    def _inputs(fs) -> tuple[np.ndarray, np.ndarray]:
        if fs.visual is None or fs.kinematic is None:
            raise DataError("the hierarchical model needs both visual and kinematic features "
                            "(segmenter.visual.enabled and segmenter.kinematic.enabled)")
        return fs.visual, fs.kinematic

    def fit(self, fs, y: np.ndarray, progress: Optional[ProgressCallback] = None
            ) -> "HierarchicalTSC":
        """Fit the visual and kinematic mixtures and label the leaves.

        Parameters
        ----------
        fs : FeatureSet
            Training features (visual and kinematic).
        y : (N,) int array
            Segment ids of the training frames.
        progress : callable, optional
            ``progress("visual k candidate", j, n)`` after each visual candidate
            (:mod:`segmenter.progress`).

        Returns
        -------
        HierarchicalTSC
            ``self``, fitted.
        """
        V, K = self._inputs(fs)
        y = np.asarray(y, dtype=np.int64)
        if len(y) != len(V):
            raise DataError(f"{len(y)} labels for {len(V)} frames")
        self.classes_ = np.unique(y)
        levels: dict[int, tuple] = {}  # kinematic level built for each visual candidate tried

        def names(top_scorer) -> int:
            levels[id(top_scorer)] = self._kinematic_level(top_scorer, V, K, y)
            return len(set(np.concatenate(levels[id(top_scorer)][1]).tolist()))

        self.visual_, top = select_and_fit(
            V, self.visual_k_min, self.visual_k_max, **self._kw(),
            names=names if self.name_every_segment else None, n_segments=len(self.classes_),
            progress=progress, progress_stage=VISUAL_K)
        self.kinematic_, self.leaf_labels_, subs = levels.get(id(self.visual_)) or \
            self._kinematic_level(self.visual_, V, K, y)
        self.leaf_offset_ = np.concatenate(
            [[0], np.cumsum([s.n_components for s in self.kinematic_])]).astype(int)
        self.n_leaves_ = int(self.leaf_offset_[-1])
        self.visual_k_ = top.k
        self.kinematic_k_ = [s.k for s in subs]
        self.selection_: dict[str, object] = {"visual": top, "kinematic": subs}
        return self

    def _kinematic_level(self, top, V: np.ndarray, K: np.ndarray, y: np.ndarray
                         ) -> tuple[list, list, list]:
        """Inside each cluster of the visual scorer ``top``: a kinematic mixture, its leaves'
        majority labels, and how its k was chosen."""
        top_assign = top.predict(V)
        scorers, labels, subs = [], [], []
        for c in range(top.n_components):
            idx = np.flatnonzero(top_assign == c)
            kw = dict(self._kw())
            if self.kinematic_covariance_type is not None:
                kw["covariance_type"] = self.kinematic_covariance_type
            if self.name_every_segment:
                kw.update(self._naming_rule(K[idx], y[idx]))
            scorer, sel = select_and_fit(K[idx], self.kinematic_k_min, self.kinematic_k_max, **kw)
            scorers.append(scorer)
            labels.append(component_labels(scorer, K[idx], y[idx]))
            subs.append(sel)
        return scorers, labels, subs

    def _naming_rule(self, K: np.ndarray, y: np.ndarray) -> dict:
        """The naming rule inside one visual cluster: its kinematic mixture should name every
        segment that holds at least ``min_cluster_frames`` of the cluster's training frames
        (enough for a component of its own). A visual cluster that mixes segments (the tool
        seen alike in grasp, transport and place) otherwise keeps the silhouette's coarse k, and
        the segments its leaves do not name can never be predicted there. A k = 1 decision
        stands (kinematics with no structure there): splitting it would name leaves by noise."""
        held = np.bincount(y)
        need = set(np.flatnonzero(held >= max(self.min_cluster_frames, 1)).tolist())

        def names(scorer) -> int:
            return len(set(component_labels(scorer, K, y).tolist()) & need)

        return {"names": names, "n_segments": len(need), "names_split_k1": False}

    def _check(self) -> None:
        if not hasattr(self, "leaf_labels_"):
            raise NotFittedError("HierarchicalTSC is not fitted; call fit first")

    def predict_leaves(self, fs) -> np.ndarray:
        self._check()
        V, K = self._inputs(fs)
        top = self.visual_.predict(V)
        leaves = np.empty(len(V), dtype=np.int64)
        for c in np.unique(top):
            idx = np.flatnonzero(top == c)
            leaves[idx] = self.leaf_offset_[c] + self.kinematic_[c].predict(K[idx])
        return leaves

    @property
    def n_observations_(self) -> int:
        return self.n_leaves_

    def labels_of_leaves(self, leaves: np.ndarray) -> np.ndarray:
        return np.concatenate(self.leaf_labels_)[leaves]

    def predict(self, fs) -> np.ndarray:
        return self.labels_of_leaves(self.predict_leaves(fs))

    def summary(self) -> dict:
        """Chosen k's: the visual k and each visual cluster's kinematic k, and the leaf labels."""
        self._check()
        return {"visual_k": self.visual_k_, "kinematic_k": list(self.kinematic_k_),
                "n_leaves": self.n_leaves_,
                "leaf_labels": [lab.tolist() for lab in self.leaf_labels_],
                "visual_silhouettes": dict(self.selection_["visual"].silhouettes),
                "visual_reason": self.selection_["visual"].reason}

    @classmethod
    def from_config(cls, cc, random_state: int = 0) -> "HierarchicalTSC":
        return cls(visual_k_min=cc.visual_k_min, visual_k_max=cc.visual_k_max,
                   kinematic_k_min=cc.kinematic_k_min, kinematic_k_max=cc.kinematic_k_max,
                   covariance_type=cc.covariance_type, reg_covar=cc.reg_covar,
                   max_iter=cc.max_iter, n_init=cc.n_init, k1_rule=cc.k1_rule,
                   k1_silhouette_threshold=cc.k1_silhouette_threshold,
                   silhouette_max_samples=cc.silhouette_max_samples,
                   min_cluster_frames=cc.min_cluster_frames,
                   name_every_segment=cc.name_every_segment, random_state=random_state,
                   kinematic_covariance_type=cc.kinematic_covariance_type)
