"""Baselines scored on the same split and features as the hierarchical model (Table I).

Every method has the API of :class:`segmenter.hierarchical.HierarchicalTSC`: ``fit(fs, y)`` on a
:class:`segmenter.features.FeatureSet` of training demonstrations and their (N,) labels, then
``predict(fs) -> (N,)`` segment ids; ``per_frame`` says whether a frame's prediction depends on that
frame alone (then it runs online one frame at a time) or on the demonstration so far (causal, run
per demonstration). Labels are used only to name clusters (or, for the upper bound, to train).

- :class:`LabelledGMM`: one flat GMM (k by silhouette, like each node of the hierarchy) on the
  concatenated features (``flat_gmm``), the visual features only (``visual_only``) or the
  kinematic features only (``kinematic_only``); components labelled by majority segment.
- The "visual features learned without labels" baseline is :class:`HierarchicalTSC` on visual
  features from a random, batch-norm-calibrated backbone (see :mod:`segmenter.features`).
- :class:`TransitionStateClustering`: after Krishnan et al. (IJRR 2017), kinematics only.
  Dirichlet-process mixture (``BayesianGaussianMixture``) over (k(t), k(t) - k(t-1)) gives local
  dynamic regimes; a change of regime is a candidate transition state; a second DP mixture
  clusters the transition states of all training demonstrations; clusters holding transitions of
  fewer than ``min_demo_fraction`` of the demonstrations are pruned as spurious; each kept
  cluster is named by the segment that its transitions enter. A demonstration is segmented by
  switching to that segment at each transition state that falls in a kept cluster.
- :class:`ElapsedTimePrior`: the majority segment of training frames at the same elapsed time.
- :class:`GripperRule`: the gripper's open/closed state (threshold between the two k-means centres
  of the training grip angles, no labels) counts grip phases in task order (open, closed, open,
  ...); within a phase, the majority training segment at the same time since the phase began.
- :class:`SupervisedClassifier`: multinomial logistic regression on the same standardized features,
  trained on the training frames' labels: an upper bound for per-frame methods.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression
from sklearn.mixture import BayesianGaussianMixture
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from segmenter.data import GRIP_COLUMN
from segmenter.errors import DataError, NotFittedError
from segmenter.gmm import component_labels, majority, select_and_fit
from segmenter.progress import FLAT_K, ProgressCallback

FEATURE_SETS = ("concat", "visual", "kinematic")


def _features(fs, which: str) -> np.ndarray:
    parts = {"visual": [fs.visual], "kinematic": [fs.kinematic],
             "concat": [fs.visual, fs.kinematic]}[which]
    parts = [p for p in parts if p is not None]
    if not parts or (which == "concat" and len(parts) < 2):
        raise DataError(f"features {which!r} are not available (visual or kinematic features "
                        f"are off)")
    return np.hstack(parts) if len(parts) > 1 else parts[0]


class LabelledGMM(ClassifierMixin, BaseEstimator):
    """A flat GMM (k by silhouette over [k_min, k_max]) whose components are named by the
    majority segment of their training frames. Fitted: ``scorer_``, ``labels_``, ``k_``,
    ``selection_``."""

    per_frame = True

    def __init__(self, features: str = "concat", k_min: int = 1, k_max: int = 24,
                 covariance_type: str = "diag", reg_covar: float = 1e-3, max_iter: int = 100,
                 n_init: int = 1, k1_rule: str = "bic", k1_silhouette_threshold: float = 0.1,
                 silhouette_max_samples: int = 2000, min_cluster_frames: int = 10,
                 name_every_segment: bool = True, random_state: int = 0) -> None:
        self.features = features
        self.k_min = k_min
        self.k_max = k_max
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

    def fit(self, fs, y: np.ndarray, progress: Optional[ProgressCallback] = None
            ) -> "LabelledGMM":
        """Fit the mixture on ``fs`` and name its components by ``y`` (``progress``:
        ``"flat GMM k candidate"``, :mod:`segmenter.progress`)."""
        if self.features not in FEATURE_SETS:
            raise ValueError(f"features={self.features!r}; allowed: {', '.join(FEATURE_SETS)}")
        X = _features(fs, self.features)
        y = np.asarray(y, dtype=np.int64)
        self.classes_ = np.unique(y)

        labelled: dict[int, np.ndarray] = {}  # component labels of each candidate tried

        def names(scorer) -> int:
            labelled[id(scorer)] = component_labels(scorer, X, y)
            return len(set(labelled[id(scorer)].tolist()))

        self.scorer_, self.selection_ = select_and_fit(
            X, self.k_min, self.k_max, covariance_type=self.covariance_type,
            reg_covar=self.reg_covar, max_iter=self.max_iter, n_init=self.n_init,
            k1_rule=self.k1_rule, k1_silhouette_threshold=self.k1_silhouette_threshold,
            silhouette_max_samples=self.silhouette_max_samples,
            min_cluster_frames=self.min_cluster_frames, random_state=self.random_state,
            names=names if self.name_every_segment else None, n_segments=len(self.classes_),
            progress=progress, progress_stage=FLAT_K)
        self.labels_ = labelled[id(self.scorer_)] if id(self.scorer_) in labelled else \
            component_labels(self.scorer_, X, y)
        self.k_ = self.scorer_.n_components
        return self

    def predict_leaves(self, fs) -> np.ndarray:
        if not hasattr(self, "labels_"):
            raise NotFittedError("LabelledGMM is not fitted; call fit first")
        return self.scorer_.predict(_features(fs, self.features))

    @property
    def n_observations_(self) -> int:
        return int(self.k_)

    def labels_of_leaves(self, leaves: np.ndarray) -> np.ndarray:
        return self.labels_[leaves]

    def predict(self, fs) -> np.ndarray:
        return self.labels_of_leaves(self.predict_leaves(fs))

    def summary(self) -> dict:
        return {"k": int(self.k_), "silhouettes": dict(self.selection_.silhouettes),
                "reason": self.selection_.reason}


def _deltas(K: np.ndarray, lengths) -> np.ndarray:
    out = np.zeros_like(K)
    o = np.concatenate([[0], np.cumsum(lengths)]).astype(int)
    for a, b in zip(o[:-1], o[1:]):
        out[a + 1:b] = K[a + 1:b] - K[a:b - 1]
    return out


class TransitionStateClustering(ClassifierMixin, BaseEstimator):
    """TSC after Krishnan et al. on kinematic features (see the module docstring). Fitted:
    ``regimes_``, ``transitions_`` (the two DP mixtures), ``kept_`` (kept transition clusters),
    ``cluster_labels_``, ``start_label_``, ``n_transition_states_``."""

    per_frame = False

    def __init__(self, n_regimes: int = 15, n_transition_clusters: int = 15,
                 min_demo_fraction: float = 0.5, max_iter: int = 300,
                 random_state: int = 0) -> None:
        self.n_regimes = n_regimes
        self.n_transition_clusters = n_transition_clusters
        self.min_demo_fraction = min_demo_fraction
        self.max_iter = max_iter
        self.random_state = random_state

    def _dp(self, n: int) -> BayesianGaussianMixture:
        return BayesianGaussianMixture(
            n_components=n, weight_concentration_prior_type="dirichlet_process",
            covariance_type="full", reg_covar=1e-3, max_iter=self.max_iter, init_params="kmeans",
            random_state=self.random_state)

    def _transition_states(self, fs) -> list[np.ndarray]:
        K = fs.kinematic
        Z = np.hstack([K, _deltas(K, fs.lengths)])
        r = self.regimes_.predict(Z)
        out = []
        for rr in fs.split(r):
            out.append(np.flatnonzero(np.diff(rr) != 0) + 1)
        return out

    def fit(self, fs, y: np.ndarray) -> "TransitionStateClustering":
        if fs.kinematic is None:
            raise DataError("TSC needs kinematic features")
        y = np.asarray(y, dtype=np.int64)
        self.classes_ = np.unique(y)
        K = fs.kinematic
        Z = np.hstack([K, _deltas(K, fs.lengths)])
        self.regimes_ = self._dp(min(self.n_regimes, len(Z))).fit(Z)
        offs = fs.offsets
        ts = self._transition_states(fs)
        rows = np.concatenate([offs[i] + t for i, t in enumerate(ts)]).astype(int)
        demo_of = np.concatenate([np.full(len(t), i) for i, t in enumerate(ts)]).astype(int)
        self.n_transition_states_ = len(rows)
        self.start_label_ = majority([seq[0] for seq in fs.split(y)])
        self.kept_ = np.zeros(0, int)
        self.cluster_labels_ = {}
        if len(rows) < 2:
            self.transitions_ = None
            return self
        self.transitions_ = self._dp(min(self.n_transition_clusters, len(rows))).fit(K[rows])
        c = self.transitions_.predict(K[rows])
        n_demos = len(fs.lengths)
        kept = []
        for j in np.unique(c):
            if len(np.unique(demo_of[c == j])) >= self.min_demo_fraction * n_demos:
                kept.append(int(j))
                self.cluster_labels_[int(j)] = majority(y[rows[c == j]])
        self.kept_ = np.array(kept, int)
        return self

    def predict(self, fs) -> np.ndarray:
        if not hasattr(self, "start_label_"):
            raise NotFittedError("TransitionStateClustering is not fitted; call fit first")
        out = np.full(len(fs), self.start_label_, dtype=np.int64)
        if self.transitions_ is None:
            return out
        offs = fs.offsets
        for i, t in enumerate(self._transition_states(fs)):
            a, b = offs[i], offs[i + 1]
            seq = out[a:b]
            if len(t):
                c = self.transitions_.predict(fs.kinematic[a + t])
                current, last = self.start_label_, 0
                for tt, cc in zip(t, c):
                    if int(cc) in self.cluster_labels_:
                        seq[last:tt] = current
                        current, last = self.cluster_labels_[int(cc)], tt
                seq[last:] = current
        return out

    def summary(self) -> dict:
        return {"n_transition_states": int(self.n_transition_states_),
                "kept_clusters": len(self.kept_)}


class ElapsedTimePrior(ClassifierMixin, BaseEstimator):
    """Majority training segment in each ``bin_s`` bin of elapsed time; later bins repeat the
    last one seen, gaps the one before. Fitted: ``table_`` (bin -> segment), ``n_bins_``."""

    per_frame = True

    def __init__(self, bin_s: float = 1.0) -> None:
        self.bin_s = bin_s

    def fit(self, fs, y: np.ndarray) -> "ElapsedTimePrior":
        y = np.asarray(y, dtype=np.int64)
        self.classes_ = np.unique(y)
        b = np.floor(fs.elapsed / self.bin_s).astype(int)
        self.n_bins_ = int(b.max()) + 1
        table = np.full(self.n_bins_, -1, dtype=np.int64)
        for k in np.unique(b):
            table[k] = majority(y[b == k])
        for k in range(self.n_bins_):  # fill gaps forward
            if table[k] < 0:
                table[k] = table[k - 1] if k else majority(y)
        self.table_ = table
        return self

    def predict(self, fs) -> np.ndarray:
        if not hasattr(self, "table_"):
            raise NotFittedError("ElapsedTimePrior is not fitted; call fit first")
        b = np.clip(np.floor(fs.elapsed / self.bin_s).astype(int), 0, self.n_bins_ - 1)
        return self.table_[b]


class GripperRule(ClassifierMixin, BaseEstimator):
    """Gripper state plus task order (see the module docstring). ``debounce_frames``: a change of
    grip state counts once it has lasted that many frames. Fitted: ``threshold_`` (rad),
    ``table_`` ((phase, time bin) -> segment), ``phase_labels_``, ``n_phases_``."""

    per_frame = False

    def __init__(self, bin_s: float = 1.0, debounce_frames: int = 2) -> None:
        self.bin_s = bin_s
        self.debounce_frames = debounce_frames

    def _phases(self, fs) -> tuple[np.ndarray, np.ndarray]:
        grip = fs.kinematic_raw[:, GRIP_COLUMN]
        phase = np.zeros(len(fs), dtype=np.int64)
        since = np.zeros(len(fs))
        for a, b in zip(fs.offsets[:-1], fs.offsets[1:]):
            closed = grip[a:b] < self.threshold_
            state, p, start, run = bool(closed[0]), 0, fs.elapsed[a], 0
            for i in range(b - a):
                if bool(closed[i]) != state:
                    run += 1
                    if run >= self.debounce_frames:
                        state, p = not state, p + 1
                        start = fs.elapsed[a + i - run + 1]
                        run = 0
                else:
                    run = 0
                phase[a + i] = p
                since[a + i] = fs.elapsed[a + i] - start
        return phase, since

    def fit(self, fs, y: np.ndarray) -> "GripperRule":
        y = np.asarray(y, dtype=np.int64)
        self.classes_ = np.unique(y)
        grip = fs.kinematic_raw[:, GRIP_COLUMN]
        lo, hi = np.percentile(grip, 10), np.percentile(grip, 90)
        for _ in range(50):  # 1-D two-means on the grip angle: no labels
            thr = 0.5 * (lo + hi)
            a, b = grip[grip < thr], grip[grip >= thr]
            if len(a) == 0 or len(b) == 0:
                break
            lo, hi = a.mean(), b.mean()
        self.threshold_ = float(0.5 * (lo + hi))
        phase, since = self._phases(fs)
        tb = np.floor(since / self.bin_s).astype(int)
        self.n_phases_ = int(phase.max()) + 1
        self.phase_labels_ = np.array([majority(y[phase == p]) if np.any(phase == p) else 0
                                       for p in range(self.n_phases_)])
        self.table_ = {}
        for p in range(self.n_phases_):
            m = phase == p
            for k in np.unique(tb[m]):
                self.table_[(p, int(k))] = majority(y[m & (tb == k)])
        return self

    def predict(self, fs) -> np.ndarray:
        if not hasattr(self, "table_"):
            raise NotFittedError("GripperRule is not fitted; call fit first")
        phase, since = self._phases(fs)
        phase = np.minimum(phase, self.n_phases_ - 1)
        tb = np.floor(since / self.bin_s).astype(int)
        out = np.empty(len(fs), dtype=np.int64)
        for i, (p, k) in enumerate(zip(phase, tb)):
            lab = self.table_.get((int(p), int(k)))
            if lab is None:  # past the longest training phase: that phase's last bin
                ks = [kk for (pp, kk) in self.table_ if pp == p and kk <= k]
                lab = self.table_[(int(p), max(ks))] if ks else self.phase_labels_[p]
            out[i] = lab
        return out


class SupervisedClassifier(ClassifierMixin, BaseEstimator):
    """Upper bound: logistic regression on the standardized concatenated features (or one
    modality), trained on the training frames' labels. Fitted: ``model_``."""

    per_frame = True

    def __init__(self, features: str = "concat", C: float = 1.0, max_iter: int = 2000) -> None:
        self.features = features
        self.C = C
        self.max_iter = max_iter

    def fit(self, fs, y: np.ndarray) -> "SupervisedClassifier":
        y = np.asarray(y, dtype=np.int64)
        self.classes_ = np.unique(y)
        X = _features(fs, self.features)
        if len(self.classes_) == 1:
            self.constant_ = int(self.classes_[0])
            self.model_ = None
            return self
        self.constant_ = None
        self.model_ = make_pipeline(StandardScaler(),
                                    LogisticRegression(C=self.C, max_iter=self.max_iter))
        self.model_.fit(X, y)
        return self

    def predict(self, fs) -> np.ndarray:
        if not hasattr(self, "model_"):
            raise NotFittedError("SupervisedClassifier is not fitted; call fit first")
        X = _features(fs, self.features)
        if self.model_ is None:
            return np.full(len(X), self.constant_, dtype=np.int64)
        return self.model_.predict(X).astype(np.int64)
