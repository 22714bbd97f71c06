"""The report's mixed model, fitted by REML for many studies at once from per-participant
sufficient statistics (studies of unequal trial counts included).

Two random structures (:data:`RANDOM_EFFECTS`), for ``y = X beta + u_i + v_ic + e``:

- ``participant``: a random intercept per participant ``u_i`` (variance ``gamma sigma^2``);
- ``participant_condition``: that, plus a random intercept per participant x condition cell
  ``v_ic`` (variance ``omega sigma^2``), so that the effect of a condition may differ between
  participants (in lme4's notation ``(1 | participant) + (1 | participant:condition)``).

A study drawn from a population is a set of its participants, so what a fit needs is summed over
the participants it holds. For participant ``i`` and cell ``c`` (a condition) with ``m_c`` trials,
design rows ``X_c`` and outcomes ``y_c``, split into cell means and deviations from them, the
model's ``V_i = sigma^2 (I + omega sum_c J_c + gamma J)`` has, with ``w_c = 1 / (1 + m_c omega)``,
``g = sum_c w_c m_c xb_c``, ``h = sum_c w_c m_c`` and ``f = gamma / (1 + gamma h)``::

    X' V0^-1 X = Xw' Xw + sum_c w_c m_c xb_c xb_c' - f g g'
    log det V0 = sum_c -log w_c + log(1 + gamma h)

(``V0 = V / sigma^2``; ``X' V0^-1 y`` and ``y' V0^-1 y`` alike), so a study's profile REML
log-likelihood is, up to a constant::

    -1/2 [(N - p) log q + sum_i log det V0_i + log det(sum_i X_i' V0_i^-1 X_i)]

with ``q`` the GLS residual sum of squares. It is maximised over the log variance ratios (one
for ``participant``: a grid then golden-section search; two for ``participant_condition``: a
grid then a compass search), each ratio's boundary 0 included; the fixed effects are the GLS
estimates at the optimum with covariance ``sigma^2 (X' V0^-1 X)^-1``, ``sigma^2 = q / (N - p)``,
as statsmodels ``MixedLM`` reports them.

A column that is zero in every trial of a study (a condition-order level none of its
participants had) is left out of that study's fit, as the report leaves a term out that its
data cannot estimate.

Degrees of freedom of a within-participant effect (:func:`within_df`): the residual degrees of
freedom, with a fixed effect per participant, at the level where the model tests a condition:
the trials for ``participant`` (``N - n - p_within``, the between-within df), the participant x
condition cells for ``participant_condition`` (cells - n - the rank of the within-participant
columns' cell means; for a balanced design with conditions only, ``(n - 1)(k - 1)``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The random structures of the report's mixed model (see the module docstring).
RANDOM_EFFECTS: tuple[str, ...] = ("participant", "participant_condition")
#: Log variance ratios searched, as the bounds of the grid (exp(-12): no variance).
LOG_RATIO_RANGE = (-12.0, 9.0)


@dataclass
class MemberStats:
    """Sufficient statistics of ``y ~ X`` per participant and cell (condition).

    Attributes
    ----------
    a_w : numpy.ndarray
        (N, p, p) within-cell cross products of the design, summed over the member's cells.
    c_w : numpy.ndarray
        (N, p) the same with the outcome.
    s_w : numpy.ndarray
        (N,) within-cell sums of squares of the outcome.
    m : numpy.ndarray
        (N, K) trials per cell (0: none; such a cell adds nothing).
    x_sum : numpy.ndarray
        (N, K, p) the design's sums per cell.
    y_sum : numpy.ndarray
        (N, K) the outcome's sums per cell.
    names : list of str
        The design's columns.
    within : numpy.ndarray
        (p,) bool: the column varies within participants (conditions, practice).
    """

    a_w: np.ndarray
    c_w: np.ndarray
    s_w: np.ndarray
    m: np.ndarray
    x_sum: np.ndarray
    y_sum: np.ndarray
    names: list
    within: np.ndarray

    @property
    def size(self) -> int:
        return int(self.m.shape[0])



def _between_parts(m: np.ndarray, x_sum: np.ndarray, y_sum: np.ndarray):
    """Per cell ``m xb xb'``, ``m xb yb`` and ``m yb^2`` (0 for an empty cell), from the cells'
    counts ``m`` (..., K) and sums ``x_sum`` (..., K, p), ``y_sum`` (..., K)."""
    inv = np.where(m > 0, 1.0 / np.maximum(m, 1e-300), 0.0)
    xx = x_sum[..., :, None] * x_sum[..., None, :] * inv[..., None, None]
    xy = x_sum * (y_sum * inv)[..., None]
    yy = y_sum ** 2 * inv
    return xx, xy, yy


def member_stats(designs: list[np.ndarray], outcomes: list[np.ndarray], names: list[str],
                 within: np.ndarray, cells: list[np.ndarray] | None = None,
                 n_cells: int = 1) -> MemberStats:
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
    cells : list of numpy.ndarray, optional
        Per participant, (m_i,) each trial's cell (its condition) as an integer in
        ``[0, n_cells)``; None: one cell per participant.
    n_cells : int
        Cells per participant.

    Returns
    -------
    MemberStats
    """
    p = len(names)
    n = len(designs)
    K = int(n_cells)
    out = dict(a_w=np.zeros((n, p, p)), c_w=np.zeros((n, p)), s_w=np.zeros(n),
               m=np.zeros((n, K)), x_sum=np.zeros((n, K, p)), y_sum=np.zeros((n, K)))
    for i, (X, y) in enumerate(zip(designs, outcomes)):
        X = np.asarray(X, float).reshape(-1, p)
        y = np.asarray(y, float).ravel()
        cell = np.zeros(len(y), np.int64) if cells is None else np.asarray(cells[i], np.int64)
        for c in np.unique(cell):
            sel = cell == c
            Xc, yc = X[sel], y[sel]
            xb, yb = Xc.mean(axis=0), yc.mean()
            xw, yw = Xc - xb, yc - yb
            out["a_w"][i] += xw.T @ xw
            out["c_w"][i] += xw.T @ yw
            out["s_w"][i] += yw @ yw
            out["m"][i, c] = len(yc)
            out["x_sum"][i, c] = Xc.sum(axis=0)
            out["y_sum"][i, c] = yc.sum()
    return MemberStats(**out, names=list(names), within=np.asarray(within, bool))


def balanced_stats(y: np.ndarray, X: np.ndarray, cells: np.ndarray, n_cells: int,
                   names: list[str], within: np.ndarray) -> MemberStats:
    """:func:`member_stats` of ``R`` simulated studies that share one design, vectorised: member
    ``r * n + i`` is participant ``i`` of replicate ``r``.

    Parameters
    ----------
    y : numpy.ndarray
        (R, n, m) outcomes.
    X : numpy.ndarray
        (n, m, p) the design, shared by the replicates.
    cells : numpy.ndarray
        (n, m) each trial's cell, integers in ``[0, n_cells)``.
    n_cells : int
    names : list of str
    within : numpy.ndarray

    Returns
    -------
    MemberStats
    """
    R, n, _ = y.shape
    p = X.shape[2]
    onehot = (cells[..., None] == np.arange(n_cells)).astype(float)        # (n, m, K)
    m = onehot.sum(axis=1)                                                 # (n, K)
    x_sum = np.einsum("nmk,nmp->nkp", onehot, X)
    y_sum = np.einsum("nmk,rnm->rnk", onehot, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.where(m > 0, 1.0 / np.maximum(m, 1e-300), 0.0)
    x_cell = np.einsum("nmk,nkp->nmp", onehot, x_sum * inv[..., None])     # each trial's cell mean
    y_cell = np.einsum("nmk,rnk->rnm", onehot, y_sum * inv)
    xw = X - x_cell
    yw = y - y_cell
    a_w = np.einsum("nmp,nmq->npq", xw, xw)
    c_w = np.einsum("nmp,rnm->rnp", xw, yw)
    s_w = (yw ** 2).sum(axis=2)
    return MemberStats(a_w=np.broadcast_to(a_w, (R, n, p, p)).reshape(R * n, p, p),
                       c_w=c_w.reshape(R * n, p), s_w=s_w.reshape(R * n),
                       m=np.broadcast_to(m, (R, n, n_cells)).reshape(R * n, n_cells),
                       x_sum=np.broadcast_to(x_sum, (R, n, n_cells, p)).reshape(R * n, n_cells, p),
                       y_sum=y_sum.reshape(R * n, n_cells), names=list(names),
                       within=np.asarray(within, bool))


@dataclass
class StudyFits:
    """REML fits of many studies.

    Attributes
    ----------
    beta, se : numpy.ndarray
        (R, p) fixed effects and standard errors (0 and NaN for a column left out).
    df : numpy.ndarray
        (R,) degrees of freedom of a within-participant effect (:func:`within_df`).
    trials, participants, cells : numpy.ndarray
        (R,) trials, participants with trials and non-empty participant x condition cells.
    gamma, omega : numpy.ndarray
        (R,) the participant's and the participant x condition cell's variance over the residual
        variance at the optimum (omega 0 for ``random="participant"``).
    sigma2 : numpy.ndarray
        (R,) the residual variance.
    df_satterthwaite : numpy.ndarray
        (R, p) Satterthwaite's degrees of freedom of each fixed effect (:func:`satterthwaite_df`);
        where they cannot be computed, ``df`` (the containment df) stands in, and
        ``satterthwaite_fallback`` says why.
    random : str
        The random structure fitted.
    satterthwaite_fallback : numpy.ndarray
        (R, p) integer codes of :data:`SATTERTHWAITE_FALLBACK`: 0 where ``df_satterthwaite`` is
        Satterthwaite's, else why the containment df stands in.
    """

    beta: np.ndarray
    se: np.ndarray
    df: np.ndarray
    trials: np.ndarray
    participants: np.ndarray
    cells: np.ndarray
    gamma: np.ndarray
    omega: np.ndarray
    sigma2: np.ndarray
    df_satterthwaite: np.ndarray
    random: str = RANDOM_EFFECTS[0]
    satterthwaite_fallback: np.ndarray | None = None


def check_random(random: str) -> str:
    """``random`` if it is one of :data:`RANDOM_EFFECTS`, else a one-line ValueError."""
    if random not in RANDOM_EFFECTS:
        raise ValueError(f"random={random!r} is invalid: allowed: {', '.join(RANDOM_EFFECTS)}")
    return random


def fit_studies(stats: MemberStats, studies: np.ndarray, *, random: str = RANDOM_EFFECTS[0],
                grid: int = 64, iterations: int = 40, chunk: int = 250) -> StudyFits:
    """REML fit of every study, each a set of participants.

    Parameters
    ----------
    stats : MemberStats
    studies : numpy.ndarray
        (R, n) integer indices into ``stats`` (the participants of each study).
    random : {"participant", "participant_condition"}
        The random structure (:data:`RANDOM_EFFECTS`).
    grid, iterations : int
        For ``participant``: points of the log-ratio grid and golden-section steps. For
        ``participant_condition`` the grid is 12 x 12 and the compass search takes at most
        ``4 * iterations`` rounds.
    chunk : int
        Studies fitted together (bounds the memory).

    Returns
    -------
    StudyFits
    """
    check_random(random)
    idx = np.asarray(studies, dtype=np.int64)
    parts = [_fit_chunk(stats, idx[s:s + chunk], random, grid, iterations)
             for s in range(0, idx.shape[0], chunk)]
    if not parts:
        p = len(stats.names)
        empty = np.zeros((0,))
        return StudyFits(np.zeros((0, p)), np.zeros((0, p)), empty, empty, empty, empty, empty,
                         empty, empty, np.zeros((0, p)), random, np.zeros((0, p), np.int64))
    fields = ("beta", "se", "df", "trials", "participants", "cells", "gamma", "omega", "sigma2",
              "df_satterthwaite", "satterthwaite_fallback")
    return StudyFits(**{f: np.concatenate([getattr(x, f) for x in parts]) for f in fields},
                     random=random)


class _Gathered:
    """One chunk of studies' statistics, gathered from their members."""

    def __init__(self, stats: MemberStats, idx: np.ndarray):
        self.m = stats.m[idx]                                   # (R, n, K)
        self.x_sum, self.y_sum = stats.x_sum[idx], stats.y_sum[idx]
        self.xx, self.xy, self.yy = _between_parts(self.m, self.x_sum, self.y_sum)
        R, n, K, p = self.x_sum.shape
        self.xx_flat = self.xx.reshape(R, n * K, p * p)
        self.xy_flat = self.xy.reshape(R, n * K, p)
        self.a_w = stats.a_w[idx].sum(axis=1)
        self.c_w = stats.c_w[idx].sum(axis=1)
        self.s_w = stats.s_w[idx].sum(axis=1)
        # omega = 0: every w_c is 1 and these are constant
        self.a0 = self.a_w + self.xx.sum(axis=(1, 2))
        self.c0 = self.c_w + self.xy.sum(axis=(1, 2))
        self.s0 = self.s_w + self.yy.sum(axis=(1, 2))
        self.gx0, self.gy0, self.h0 = (self.x_sum.sum(axis=2), self.y_sum.sum(axis=2),
                                       self.m.sum(axis=2))
        p = stats.a_w.shape[1]
        diag = np.einsum("rpp->rp", self.a0)
        self.absent = diag <= 1e-12 * np.maximum(diag.max(axis=1, keepdims=True), 1.0)
        self.ridge = self.absent[:, :, None] * np.eye(p)[None]  # a left-out column: beta 0
        self.N = self.m.sum(axis=(1, 2))
        self.n_groups = (self.h0 > 0).sum(axis=1)
        self.n_cells = (self.m > 0).sum(axis=(1, 2))
        self.dof_fixed = p - self.absent.sum(axis=1)
        self.dof = np.maximum(self.N - self.dof_fixed, 1.0)

    def parts(self, gamma: np.ndarray, omega: np.ndarray):
        """GLS coefficients, X'V0^-1X, q, log det V0 and log det X'V0^-1X at the ratios."""
        if np.all(omega == 0):
            A, c, s = self.a0, self.c0, self.s0
            gx, gy, h = self.gx0, self.gy0, self.h0
            logdet_v = np.zeros(len(gamma))
        else:
            w = 1.0 / (1.0 + self.m * omega[:, None, None])
            wf = w.reshape(len(w), 1, -1)                            # (R, 1, n K)
            A = self.a_w + (wf @ self.xx_flat).reshape(self.a_w.shape)
            c = self.c_w + (wf @ self.xy_flat)[:, 0]
            s = self.s_w + (w * self.yy).sum(axis=(1, 2))
            gx = _sum_cells(w[..., None] * self.x_sum)
            gy, h = _sum_cells(w * self.y_sum), _sum_cells(w * self.m)
            logdet_v = -np.log(w).reshape(len(w), -1).sum(axis=1)
        f = gamma[:, None] / (1.0 + gamma[:, None] * h)
        fgx = gx * f[..., None]
        A = A - np.swapaxes(fgx, 1, 2) @ gx + self.ridge
        c = c - ((f * gy)[:, None, :] @ gx)[:, 0]
        s = s - (f * gy * gy).sum(axis=1)
        logdet_v = logdet_v + np.log1p(gamma[:, None] * h).sum(axis=1)
        beta = np.linalg.solve(A, c[..., None])[..., 0]
        q = s - np.einsum("rp,rp->r", beta, c)
        return beta, A, q, logdet_v, np.linalg.slogdet(A)[1]

    def profile(self, gamma: np.ndarray, omega: np.ndarray):
        """Profile REML log-likelihood at the ratios, GLS coefficients, X'V0^-1X and q."""
        beta, A, q, logdet_v, logdet = self.parts(gamma, omega)
        ll = -0.5 * (self.dof * np.log(np.maximum(q, 1e-300)) + logdet_v + logdet)
        return ll, beta, A, q

    def restricted_ll(self, variances: np.ndarray) -> np.ndarray:
        """REML log-likelihood (up to a constant) at the variances (R, 3): residual,
        participant, participant x condition."""
        s2 = variances[:, 0]
        beta, A, q, logdet_v, logdet = self.parts(variances[:, 1] / s2, variances[:, 2] / s2)
        p_eff = self.dof_fixed
        return -0.5 * ((self.N - p_eff) * np.log(s2) + logdet_v + logdet + q / s2)

    def fixed_variances(self, variances: np.ndarray) -> np.ndarray:
        """The fixed effects' variances (R, p) at the variances (R, 3)."""
        s2 = variances[:, 0]
        _, A, _, _, _ = self.parts(variances[:, 1] / s2, variances[:, 2] / s2)
        return np.einsum("rpp->rp", np.linalg.inv(A)) * s2[:, None]


def _sum_cells(a: np.ndarray) -> np.ndarray:
    """``a.sum(axis=2)`` over the few cells, as a loop (numpy reduces a short axis slowly)."""
    out = a[:, :, 0]
    for k in range(1, a.shape[2]):
        out = out + a[:, :, k]
    return out


def _fit_chunk(stats: MemberStats, idx: np.ndarray, random: str, grid: int,
               iterations: int) -> StudyFits:
    g = _Gathered(stats, idx)
    R = idx.shape[0]
    zero = np.zeros(R)
    if random == "participant":
        t = maximise_log_ratio(lambda t: g.profile(np.exp(t), zero)[0], R, grid=grid,
                               iterations=iterations)
        gamma, omega = np.exp(t), zero
    else:
        t1, t2 = maximise_two_log_ratios(lambda a, b: g.profile(np.exp(a), np.exp(b))[0], R,
                                         iterations=4 * iterations)
        gamma, omega = np.exp(t1), np.exp(t2)
    # each ratio's boundary (no such variance), where it is at least as likely
    best = g.profile(gamma, omega)[0]
    for which in ("gamma", "omega"):
        trial = (zero, omega) if which == "gamma" else (gamma, zero)
        ll = g.profile(*trial)[0]
        take = ll >= best
        if which == "gamma":
            gamma = np.where(take, 0.0, gamma)
        else:
            omega = np.where(take, 0.0, omega)
        best = np.where(take, ll, best)
    _, beta, A, q = g.profile(gamma, omega)
    cov = np.linalg.inv(A) * (q / g.dof)[:, None, None]
    se = np.sqrt(np.maximum(np.einsum("rpp->rp", cov), 0.0))
    se = np.where(g.absent, np.nan, se)
    df = within_df(g, stats.within, random)
    sigma2 = q / g.dof
    with np.errstate(all="ignore"):
        sat, why = _satterthwaite(g, gamma, omega, sigma2, random)
    ok = np.isfinite(sat) & (sat > 0)
    why = np.where(ok, 0, np.where(why == 0, 4, why))
    sat = np.where(ok, np.minimum(sat, g.dof[:, None]), df[:, None])
    return StudyFits(beta=np.where(g.absent, 0.0, beta), se=se, df=df, trials=g.N,
                     participants=g.n_groups, cells=g.n_cells, gamma=gamma, omega=omega,
                     sigma2=sigma2, df_satterthwaite=np.where(g.absent, np.nan, sat),
                     random=random, satterthwaite_fallback=np.where(g.absent, 0, why))


def satterthwaite_df(g: _Gathered, gamma: np.ndarray, omega: np.ndarray, sigma2: np.ndarray,
                     random: str) -> np.ndarray:
    """Satterthwaite's degrees of freedom of every fixed effect, as lmerTest computes them:
    ``2 phi^2 / (grad' C grad)`` with ``phi`` the effect's variance as a function of the
    variance parameters (residual, participant and, for ``participant_condition``, the cell's),
    ``grad`` its gradient and ``C`` the inverse of the REML log-likelihood's negative Hessian in
    those parameters, both by central differences at the estimate (steps of 1e-4 of each
    variance, or of the residual variance for a smaller one; a variance at its boundary 0 is
    differenced on both sides). NaN where the Hessian is not negative definite.

    Returns
    -------
    numpy.ndarray
        (R, p) degrees of freedom.
    """
    with np.errstate(all="ignore"):
        return _satterthwaite(g, gamma, omega, sigma2, random)[0]


#: Why Satterthwaite's df of a fit could not be computed (:attr:`StudyFits.satterthwaite_fallback`
#: codes; 0: computed). The containment df (:func:`within_df`) is used instead.
SATTERTHWAITE_FALLBACK: dict[int, str] = {
    0: "",
    1: "no residual variance (the model fits the trials exactly)",
    2: "the REML likelihood's Hessian in the variances is not finite",
    3: "the REML likelihood's Hessian in the variances is not negative definite",
    4: "the effect's variance does not change with the variances (no finite positive df)",
}


def _satterthwaite(g: _Gathered, gamma, omega, sigma2, random) -> tuple[np.ndarray, np.ndarray]:
    """:func:`satterthwaite_df`'s arithmetic (its caller silences numpy's warnings): the (R, p)
    df and the (R, p) :data:`SATTERTHWAITE_FALLBACK` codes (0 where they are computed)."""
    usable = np.isfinite(sigma2) & (sigma2 > 0)            # a perfect fit has no variance to vary
    residual = usable.copy()
    sigma2 = np.where(usable, sigma2, 1.0)
    theta = np.stack([sigma2, gamma * sigma2, omega * sigma2], axis=1)
    free = [0, 1] + ([2] if random == "participant_condition" else [])
    P = len(free)
    # each parameter's step: 1e-4 of its size, or of the residual variance near the boundary
    steps = [1e-4 * np.maximum(theta[:, j], sigma2) for j in free]
    unit = np.zeros((P, theta.shape[0], 3))
    for a, j in enumerate(free):
        unit[a, :, j] = steps[a]
    f0 = g.restricted_ll(theta)
    H = np.zeros((theta.shape[0], P, P))
    grad = np.zeros((theta.shape[0], P, g.a_w.shape[1]))
    for a in range(P):
        plus, minus = g.restricted_ll(theta + unit[a]), g.restricted_ll(theta - unit[a])
        H[:, a, a] = (plus - 2 * f0 + minus) / steps[a] ** 2
        grad[:, a] = (g.fixed_variances(theta + unit[a]) - g.fixed_variances(theta - unit[a])) \
            / (2 * steps[a][:, None])
        for b in range(a + 1, P):
            pp = g.restricted_ll(theta + unit[a] + unit[b])
            pm = g.restricted_ll(theta + unit[a] - unit[b])
            mp = g.restricted_ll(theta - unit[a] + unit[b])
            mm = g.restricted_ll(theta - unit[a] - unit[b])
            H[:, a, b] = H[:, b, a] = (pp - pm - mp + mm) / (4 * steps[a] * steps[b])
    info = -H
    finite = np.isfinite(info).all(axis=(1, 2)) & np.isfinite(grad).all(axis=(1, 2))
    usable &= finite
    info = np.where(usable[:, None, None], info, np.eye(P)[None])
    definite = usable & np.all(np.linalg.eigvalsh(info) > 0, axis=1)
    cov = np.linalg.inv(np.where(definite[:, None, None], info, np.eye(P)[None]))
    phi = g.fixed_variances(theta)
    df = 2 * phi ** 2 / np.einsum("rap,rab,rbp->rp", grad, cov, grad)
    why = np.where(~residual, 1, np.where(~finite, 2, np.where(~definite, 3, 0)))
    return np.where(definite[:, None], df, np.nan), np.broadcast_to(why[:, None], df.shape).copy()


def within_df(g: _Gathered, within: np.ndarray, random: str) -> np.ndarray:
    """Degrees of freedom of a within-participant effect (see the module docstring)."""
    cols = within[None, :] & ~g.absent                                    # (R, p)
    if random == "participant":
        return (g.N - g.n_groups - cols.sum(axis=1)).astype(float)
    # the within columns' cell means, centred within each participant over its cells
    with np.errstate(invalid="ignore", divide="ignore"):
        xb = np.where(g.m[..., None] > 0, g.x_sum / np.maximum(g.m, 1e-300)[..., None], 0.0)
    filled = (g.m > 0)[..., None]
    k = np.maximum(filled.sum(axis=2, keepdims=True), 1)
    centred = np.where(filled, xb - (xb * filled).sum(axis=2, keepdims=True) / k, 0.0)
    centred = centred * cols[:, None, None, :]
    R = centred.shape[0]
    flat = centred.reshape(R, -1, centred.shape[-1])
    scale = np.maximum(np.abs(flat).max(axis=1, keepdims=True), 1e-300)
    rank = np.linalg.matrix_rank(flat / scale, tol=1e-8) if flat.shape[1] else np.zeros(R)
    return (g.n_cells - g.n_groups - rank).astype(float)


def maximise_log_ratio(ll_at, replicates: int, *, grid: int, iterations: int) -> np.ndarray:
    """The log variance ratio t = log(gamma) at which each replicate's profile REML likelihood
    is largest: the best point of a grid over :data:`LOG_RATIO_RANGE`, then golden-section
    search in the grid step either side of it.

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
    t_grid = np.linspace(*LOG_RATIO_RANGE, grid)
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


def maximise_two_log_ratios(ll_at, replicates: int, *, grid: int = 12, iterations: int = 160,
                            tolerance: float = 1e-8) -> tuple[np.ndarray, np.ndarray]:
    """The two log variance ratios at which each replicate's profile REML likelihood is largest:
    the best point of a ``grid`` x ``grid`` grid over :data:`LOG_RATIO_RANGE`, then a compass
    search with a parabolic step: each replicate evaluates its four neighbours at its step and
    the vertex of the parabolas through them, moves to the best point if it is better, and sets
    its step from the vertex's distance (halving it when it did not move), until its step is
    below ``tolerance`` (at most ``iterations`` rounds). Every move increases the likelihood, and
    a replicate's result does not depend on the others fitted with it.

    Parameters
    ----------
    ll_at : callable
        ``ll_at(a, b) -> (replicates,)`` log-likelihoods at the log ratios ``a`` and ``b``.
    replicates : int

    Returns
    -------
    a, b : numpy.ndarray
        (replicates,) the maximising log ratios.
    """
    lo_t, hi_t = LOG_RATIO_RANGE
    floor = lo_t - 6.0
    axis = np.linspace(lo_t, hi_t, grid)
    best_ll = np.full(replicates, -np.inf)
    a = np.zeros(replicates)
    b = np.zeros(replicates)
    for ta in axis:
        for tb in axis:
            ll = ll_at(np.full(replicates, ta), np.full(replicates, tb))
            better = ll > best_ll
            best_ll = np.where(better, ll, best_ll)
            a, b = np.where(better, ta, a), np.where(better, tb, b)
    step = np.full(replicates, axis[1] - axis[0])

    def vertex(f_minus, f_plus, s):
        curvature = f_plus - 2 * best_ll + f_minus
        with np.errstate(invalid="ignore", divide="ignore"):
            d = s * (f_minus - f_plus) / (2 * curvature)
        return np.where(curvature < 0, np.clip(np.nan_to_num(d), -2 * s, 2 * s), 0.0), curvature < 0

    for _ in range(iterations):
        active = step >= tolerance          # a converged replicate stays where it is
        if not active.any():
            break
        s = np.where(active, step, 0.0)
        points = [(np.clip(a + s, floor, hi_t), b), (np.clip(a - s, floor, hi_t), b),
                  (a, np.clip(b + s, floor, hi_t)), (a, np.clip(b - s, floor, hi_t))]
        values = [ll_at(pa, pb) for pa, pb in points]
        da, concave_a = vertex(values[1], values[0], s)
        db, concave_b = vertex(values[3], values[2], s)
        points.append((np.clip(a + da, floor, hi_t), np.clip(b + db, floor, hi_t)))
        values.append(ll_at(*points[-1]))
        cand_ll, cand_a, cand_b = best_ll, a, b
        for (pa, pb), ll in zip(points, values):
            better = active & (ll > cand_ll)
            cand_ll = np.where(better, ll, cand_ll)
            cand_a, cand_b = np.where(better, pa, cand_a), np.where(better, pb, cand_b)
        moved = cand_ll > best_ll
        best_ll, a, b = cand_ll, cand_a, cand_b
        near = 4 * np.maximum(np.abs(da), np.abs(db))
        new_step = np.where(moved, step, step / 2)
        new_step = np.where(concave_a & concave_b,
                            np.minimum(new_step, np.maximum(near, tolerance / 2)), new_step)
        step = np.where(active, new_step, step)
    return a, b
