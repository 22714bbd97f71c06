"""Gaussian-mixture building blocks: choose k by silhouette (k = 1 by BIC or a threshold), prune
empty components, and score a fitted mixture fast enough for one frame at a time.

Why a scorer of our own: ``GaussianMixture.predict`` validates its input on every call (tens of
microseconds); the online path scores one frame per call, and the batch path must give the same
argmax, so both use :class:`MixtureScorer`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from sklearn.metrics import silhouette_score
from sklearn.mixture import GaussianMixture

from segmenter.progress import VISUAL_K, ProgressCallback, report

LOG_2PI = np.log(2 * np.pi)


@dataclass
class Selection:
    """How k was chosen at one node: candidate silhouettes, the k = 1 decision, the result."""

    k: int
    k_fitted: int
    silhouettes: dict = field(default_factory=dict)
    bic_k1: Optional[float] = None
    bic_best: Optional[float] = None
    reason: str = ""
    n_frames: int = 0
    #: k -> segments its model names, for each k tried by the naming rule (``names``)
    named: dict = field(default_factory=dict)


class MixtureScorer:
    """Per-component weighted log-likelihoods of a fitted (possibly pruned) mixture."""

    def __init__(self, gmm: GaussianMixture, keep: Optional[np.ndarray] = None) -> None:
        keep = np.arange(len(gmm.weights_)) if keep is None else np.asarray(keep)
        self.covariance_type = gmm.covariance_type
        w = gmm.weights_[keep]
        self.log_weights = np.log(w / w.sum())
        self.means = gmm.means_[keep].copy()
        pc = gmm.precisions_cholesky_
        ct = self.covariance_type
        if ct == "full":
            self.prec_chol = pc[keep].copy()
            self.log_det = np.sum(np.log(np.diagonal(self.prec_chol, axis1=1, axis2=2)), axis=1)
        elif ct == "tied":
            self.prec_chol = pc.copy()
            self.log_det = np.full(len(keep), np.sum(np.log(np.diag(pc))))
        elif ct == "diag":
            self.prec_chol = pc[keep].copy()
            self.log_det = np.sum(np.log(self.prec_chol), axis=1)
        else:  # spherical
            self.prec_chol = pc[keep].copy()
            self.log_det = self.means.shape[1] * np.log(self.prec_chol)
        self.n_components = len(keep)

    @classmethod
    def single(cls, X: np.ndarray, reg_covar: float) -> "MixtureScorer":
        """One Gaussian at the mean of ``X`` with covariance ``reg_covar * I``: the model of a
        node with fewer than 2 frames, where no mixture can be fit."""
        from sklearn.mixture import GaussianMixture

        d = X.shape[1]
        g = GaussianMixture(1, covariance_type="full")
        g.weights_ = np.ones(1)
        g.means_ = X.mean(axis=0, keepdims=True)
        g.precisions_cholesky_ = np.eye(d)[None] / np.sqrt(reg_covar)
        return cls(g)

    def log_prob(self, X: np.ndarray) -> np.ndarray:
        """(N, d) -> (N, k) weighted log-likelihoods."""
        X = np.asarray(X, dtype=np.float64)
        n, d = X.shape
        k = self.n_components
        ct = self.covariance_type
        if ct == "full":
            sq = np.empty((n, k))
            for j in range(k):
                y = (X - self.means[j]) @ self.prec_chol[j]
                sq[:, j] = np.einsum("ij,ij->i", y, y)
        elif ct == "tied":
            sq = np.empty((n, k))
            for j in range(k):
                y = (X - self.means[j]) @ self.prec_chol
                sq[:, j] = np.einsum("ij,ij->i", y, y)
        elif ct == "diag":
            sq = np.empty((n, k))
            for j in range(k):
                y = (X - self.means[j]) * self.prec_chol[j]
                sq[:, j] = np.einsum("ij,ij->i", y, y)
        else:
            sq = np.empty((n, k))
            for j in range(k):
                diff = X - self.means[j]
                sq[:, j] = np.einsum("ij,ij->i", diff, diff) * self.prec_chol[j] ** 2
        return -0.5 * (d * LOG_2PI + sq) + self.log_det + self.log_weights

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.argmax(self.log_prob(X), axis=1)


def _fit(X: np.ndarray, k: int, covariance_type: str, reg_covar: float, max_iter: int,
         n_init: int, random_state: int) -> GaussianMixture:
    return GaussianMixture(n_components=k, covariance_type=covariance_type, reg_covar=reg_covar,
                           max_iter=max_iter, n_init=n_init, random_state=random_state).fit(X)


def select_and_fit(X: np.ndarray, k_min: int, k_max: int, *, covariance_type: str = "diag",
                   reg_covar: float = 1e-3, max_iter: int = 100, n_init: int = 1,
                   k1_rule: str = "bic", k1_silhouette_threshold: float = 0.1,
                   silhouette_max_samples: int = 2000, min_cluster_frames: int = 10,
                   random_state: int = 0,
                   names: Optional[Callable[["MixtureScorer"], int]] = None,
                   n_segments: int = 0, names_split_k1: bool = True,
                   progress: Optional[ProgressCallback] = None, progress_stage: str = VISUAL_K
                   ) -> tuple[MixtureScorer, Selection]:
    """Fit GMMs for k in [max(2, k_min), k_max'] and keep the best silhouette; decide k = 1.

    ``k_max'`` caps ``k_max`` at ``n // min_cluster_frames`` so every component can hold enough
    frames. Silhouette is undefined for k = 1, so where ``k_min`` is 1 the best silhouette model
    is compared with a single Gaussian: rule ``bic`` keeps k = 1 when its BIC is no worse; rule
    ``silhouette_threshold`` when the best silhouette is below ``k1_silhouette_threshold``.
    Components that no training frame falls in are pruned (``Selection.k`` is the count after
    pruning, ``k_fitted`` before).

    ``names`` (with ``n_segments``): a level whose clusters must name the task's segments. The
    candidate that the rule above prefers is kept only if ``names(scorer)``, the number of
    segments that the model built on it names, reaches ``n_segments``; otherwise the next
    candidate by silhouette is tried, and if none names them all, the first that names the most
    is kept (``Selection.named`` records each tried k's count). With ``names_split_k1`` false a
    k = 1 decision stands: the rule then picks among the k's the data supports, and never splits
    a node whose frames form one Gaussian (where leaves would be named by noise).

    ``progress`` (:mod:`segmenter.progress`) is called as ``progress(progress_stage, j, n)``
    after each of the n candidate k's is fit and scored.
    """
    X = np.asarray(X, dtype=np.float64)
    n = len(X)
    if n < 2:
        return MixtureScorer.single(X, reg_covar), Selection(
            k=1, k_fitted=1, n_frames=n, reason=f"k = 1: only {n} frame(s)")
    kw = dict(covariance_type=covariance_type, reg_covar=reg_covar, max_iter=max_iter,
              n_init=n_init, random_state=random_state)
    cap = max(1, min(k_max, n // max(min_cluster_frames, 1)))
    lo = max(2, k_min)
    sel = Selection(k=1, k_fitted=1, n_frames=n)
    candidates: dict[int, GaussianMixture] = {}
    if cap >= lo:
        rng = np.random.default_rng(random_state)
        sub = rng.choice(n, size=min(n, silhouette_max_samples), replace=False)
        report(progress, progress_stage, 0, cap - lo + 1)
        for k in range(lo, cap + 1):
            gmm = _fit(X, k, **kw)
            ls = gmm.predict(X)[sub]
            n_lab = len(np.unique(ls))
            sel.silhouettes[k] = float(silhouette_score(X[sub], ls)) \
                if 2 <= n_lab <= len(sub) - 1 else -1.0
            candidates[k] = gmm
            report(progress, progress_stage, k - lo + 1, cap - lo + 1)
    # by silhouette, best first (ties: the smaller k, as a strict ">" scan would keep)
    ranked = sorted(candidates, key=lambda k: (-sel.silhouettes[k], k))
    best_gmm = candidates[ranked[0]] if ranked else None
    best_s = sel.silhouettes[ranked[0]] if ranked else -np.inf
    if best_gmm is None:
        if k_min > 1 and n >= 2 and cap < lo:
            sel.reason = f"only {n} frames: too few for k >= {lo}, kept k = 1"
        else:
            sel.reason = "k = 1 (range or frame count allows no split)"
        gmm = _fit(X, 1, **kw)
    elif k_min <= 1:
        if k1_rule == "bic":
            g1 = _fit(X, 1, **kw)
            sel.bic_k1, sel.bic_best = float(g1.bic(X)), float(best_gmm.bic(X))
            if sel.bic_k1 <= sel.bic_best:
                gmm, sel.reason = g1, "k = 1: its BIC is no worse than the best silhouette k"
            else:
                gmm, sel.reason = best_gmm, "best silhouette; BIC rejects k = 1"
        else:
            if best_s < k1_silhouette_threshold:
                gmm = _fit(X, 1, **kw)
                sel.reason = (f"k = 1: best silhouette {best_s:.3f} < threshold "
                              f"{k1_silhouette_threshold}")
            else:
                gmm, sel.reason = best_gmm, "best silhouette above the k = 1 threshold"
    else:
        gmm, sel.reason = best_gmm, "best silhouette"
    order = [gmm] + [candidates[k] for k in ranked if candidates[k] is not gmm]
    scorer = None
    if names is not None and n_segments > 0 and (names_split_k1 or gmm.n_components > 1):
        tried = []
        for g in order:
            sc = _pruned(g, X)
            sel.named[g.n_components] = int(names(sc))
            tried.append((sel.named[g.n_components], g, sc))
            if sel.named[g.n_components] >= n_segments:
                break
        top = max(c for c, _, _ in tried)
        _, g, sc = next(t for t in tried if t[0] == top)
        if g is not gmm:
            first = gmm.n_components
            sel.reason += (f"; k = {first} names {sel.named[first]} of {n_segments} segments, "
                           f"kept k = {g.n_components}, the best by silhouette that names "
                           f"{'all' if top >= n_segments else f'the most ({top})'}")
        elif top < n_segments:
            sel.reason += f"; names {top} of {n_segments} segments, no k names more"
        gmm, scorer = g, sc
    sel.k_fitted = gmm.n_components
    scorer = scorer if scorer is not None else _pruned(gmm, X)
    sel.k = scorer.n_components
    return scorer, sel


def _pruned(gmm: GaussianMixture, X: np.ndarray) -> MixtureScorer:
    """The mixture's scorer without the components that no training frame falls in."""
    full = MixtureScorer(gmm)
    used = np.unique(full.predict(X))
    return MixtureScorer(gmm, keep=used) if len(used) < gmm.n_components else full


def majority(y: np.ndarray, n_labels: Optional[int] = None) -> int:
    """The most frequent label (ties: the smallest id)."""
    y = np.asarray(y, dtype=np.int64)
    return int(np.argmax(np.bincount(y, minlength=n_labels or 0)))


def component_labels(scorer: MixtureScorer, X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each component's label: the majority label of the training frames it assigns."""
    assign = scorer.predict(X)
    return np.array([majority(y[assign == j]) for j in range(scorer.n_components)])
