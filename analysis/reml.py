"""The report's random-intercept mixed model, fitted by REML for many studies at once from
per-participant sufficient statistics (studies of unequal trial counts included).

A study drawn from a population is a set of its participants, so what a fit needs is summed over
the participants it holds. For participant ``i`` with ``m_i`` trials, design rows ``X_i`` and
outcomes ``y_i``, split into participant means and deviations from them::

    a_w = Xw' Xw      a_b = m xb xb'      c_w = Xw' yw      c_b = m xb yb
    s_w = yw' yw      s_b = m yb^2

With V_i = sigma^2 (I + gamma J) the inverse is sigma^-2 (within part + w_i between part), with
``w_i = 1 / (1 + m_i gamma)``, so a study's ``X' V0^-1 X = sum(a_w + w_i a_b)`` and the profile
REML log-likelihood is, up to a constant::

    -1/2 [(N - p) log q + sum(-log w_i) + log det(X' V0^-1 X)]

with ``q`` the GLS residual sum of squares. It is maximised over gamma >= 0 (a grid in log gamma,
the boundary gamma = 0, golden-section search), as :func:`analysis.power.reml_random_intercept`
does for balanced studies; the fixed effects are the GLS estimates at the optimum with covariance
``sigma^2 (X' V0^-1 X)^-1``, ``sigma^2 = q / (N - p)``, as statsmodels ``MixedLM`` reports them.

A column that is zero in every trial of a study (a condition-order level none of its
participants had) is left out of that study's fit, as the report leaves a term out that its
data cannot estimate. The between-within degrees of freedom of a within-participant effect are
``N - n - p_within`` (N trials, n participants, p_within fixed effects that vary within
participants: the residual degrees of freedom with a fixed effect per participant).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class MemberStats:
    """Sufficient statistics of ``y ~ X`` (random intercept) per participant.

    Attributes
    ----------
    a_w, a_b : numpy.ndarray
        (N, p, p) within- and between-participant cross products of the design.
    c_w, c_b : numpy.ndarray
        (N, p) the same with the outcome.
    s_w, s_b : numpy.ndarray
        (N,) within- and between-participant sums of squares of the outcome.
    m : numpy.ndarray
        (N,) trials per participant (0: none; such a participant adds nothing).
    names : list of str
        The design's columns.
    within : numpy.ndarray
        (p,) bool: the column varies within participants (conditions, practice).
    """

    a_w: np.ndarray
    a_b: np.ndarray
    c_w: np.ndarray
    c_b: np.ndarray
    s_w: np.ndarray
    s_b: np.ndarray
    m: np.ndarray
    names: list
    within: np.ndarray

    @property
    def size(self) -> int:
        return int(self.m.size)


def member_stats(designs: list[np.ndarray], outcomes: list[np.ndarray], names: list[str],
                 within: np.ndarray) -> MemberStats:
    """The sufficient statistics of each participant's trials.

    Parameters
    ----------
    designs : list of numpy.ndarray
        Per participant, (m_i, p) design rows (m_i may be 0).
    outcomes : list of numpy.ndarray
        Per participant, (m_i,) outcomes.
    names : list of str
    within : numpy.ndarray
        (p,) bool, see :class:`MemberStats`.

    Returns
    -------
    MemberStats
    """
    p = len(names)
    n = len(designs)
    out = dict(a_w=np.zeros((n, p, p)), a_b=np.zeros((n, p, p)), c_w=np.zeros((n, p)),
               c_b=np.zeros((n, p)), s_w=np.zeros(n), s_b=np.zeros(n), m=np.zeros(n))
    for i, (X, y) in enumerate(zip(designs, outcomes)):
        X = np.asarray(X, float).reshape(-1, p)
        y = np.asarray(y, float).ravel()
        m = len(y)
        if m == 0:
            continue
        xb, yb = X.mean(axis=0), y.mean()
        xw, yw = X - xb, y - yb
        out["a_w"][i] = xw.T @ xw
        out["a_b"][i] = m * np.outer(xb, xb)
        out["c_w"][i] = xw.T @ yw
        out["c_b"][i] = m * xb * yb
        out["s_w"][i] = yw @ yw
        out["s_b"][i] = m * yb * yb
        out["m"][i] = m
    return MemberStats(**out, names=list(names), within=np.asarray(within, bool))


@dataclass
class StudyFits:
    """REML fits of many studies.

    Attributes
    ----------
    beta, se : numpy.ndarray
        (R, p) fixed effects and standard errors (0 and NaN for a column left out).
    df_between_within : numpy.ndarray
        (R,) ``N - n - p_within``.
    trials, participants : numpy.ndarray
        (R,) trials and participants with trials in each study.
    gamma : numpy.ndarray
        (R,) random-intercept variance over residual variance at the optimum.
    """

    beta: np.ndarray
    se: np.ndarray
    df_between_within: np.ndarray
    trials: np.ndarray
    participants: np.ndarray
    gamma: np.ndarray


def fit_studies(stats: MemberStats, studies: np.ndarray, *, grid: int = 64,
                iterations: int = 40) -> StudyFits:
    """REML fit of every study, each a set of participants.

    Parameters
    ----------
    stats : MemberStats
    studies : numpy.ndarray
        (R, n) integer indices into ``stats`` (the participants of each study).
    grid, iterations : int
        Points of the log-gamma grid and golden-section steps.

    Returns
    -------
    StudyFits
    """
    idx = np.asarray(studies, dtype=np.int64)
    R = idx.shape[0]
    p = len(stats.names)
    m = stats.m[idx]                                          # (R, n)
    a_w, c_w = stats.a_w[idx].sum(axis=1), stats.c_w[idx].sum(axis=1)
    s_w = stats.s_w[idx].sum(axis=1)
    a_b, c_b, s_b = stats.a_b[idx], stats.c_b[idx], stats.s_b[idx]
    diag = np.einsum("rpp->rp", a_w + a_b.sum(axis=1))
    absent = diag <= 1e-12 * np.maximum(diag.max(axis=1, keepdims=True), 1.0)
    ridge = absent[:, :, None] * np.eye(p)[None]              # a left-out column: beta 0
    N = m.sum(axis=1)
    n_groups = (m > 0).sum(axis=1)
    p_eff = p - absent.sum(axis=1)
    dof = np.maximum(N - p_eff, 1.0)

    def profile(w):
        A = a_w + np.einsum("rn,rnpq->rpq", w, a_b) + ridge
        c = c_w + np.einsum("rn,rnp->rp", w, c_b)
        beta = np.linalg.solve(A, c[..., None])[..., 0]
        q = s_w + (w * s_b).sum(axis=1) - np.einsum("rp,rp->r", beta, c)
        logdet = np.linalg.slogdet(A)[1]
        ll = -0.5 * (dof * np.log(np.maximum(q, 1e-300)) - np.log(w).sum(axis=1) + logdet)
        return ll, beta, A, q

    def ll_at(t):
        return profile(1.0 / (1.0 + m * np.exp(t)[:, None]))[0]

    t_opt = maximise_log_ratio(ll_at, R, grid=grid, iterations=iterations)
    gamma = np.exp(t_opt)
    boundary = profile(np.ones_like(m))[0] >= ll_at(t_opt)
    gamma = np.where(boundary, 0.0, gamma)
    _, beta, A, q = profile(1.0 / (1.0 + m * gamma[:, None]))
    cov = np.linalg.inv(A) * (q / dof)[:, None, None]
    se = np.sqrt(np.maximum(np.einsum("rpp->rp", cov), 0.0))
    se = np.where(absent, np.nan, se)
    p_within = (stats.within[None, :] & ~absent).sum(axis=1)
    return StudyFits(beta=np.where(absent, 0.0, beta), se=se,
                     df_between_within=(N - n_groups - p_within).astype(float),
                     trials=N, participants=n_groups, gamma=gamma)


def maximise_log_ratio(ll_at, replicates: int, *, grid: int, iterations: int) -> np.ndarray:
    """The log variance ratio t = log(gamma) at which each replicate's profile REML likelihood
    is largest: the best point of a grid over [-12, 9], then golden-section search in the grid
    step either side of it.

    Parameters
    ----------
    ll_at : callable
        ``ll_at(t) -> (replicates,)`` log-likelihoods at ``t`` (one value per replicate).
    replicates : int
        How many fits ``ll_at`` evaluates at once.
    grid, iterations : int
        Grid points, and golden-section steps after the grid.

    Returns
    -------
    numpy.ndarray
        (replicates,) the maximising t.
    """
    t_grid = np.linspace(-12.0, 9.0, grid)
    lls = np.stack([ll_at(np.full(replicates, t)) for t in t_grid], axis=1)   # (R, grid)
    best = lls.argmax(axis=1)
    step = t_grid[1] - t_grid[0]
    lo, hi = t_grid[best] - step, t_grid[best] + step
    g = (math.sqrt(5) - 1) / 2
    for _ in range(iterations):
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        left = ll_at(a) >= ll_at(b)
        hi, lo = np.where(left, b, hi), np.where(left, lo, a)
    return (lo + hi) / 2
