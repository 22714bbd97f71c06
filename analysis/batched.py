"""Statistics of many studies at once, vectorised over numpy arrays: the paired t-test, Holm's
adjustment and the Wilson interval of a rate. ``study power`` (:mod:`analysis.power`) applies
them to simulated studies, ``study calibrate`` (:mod:`analysis.calibrate`) to studies drawn from
a population; each gives what the one-study function of :mod:`analysis.stats` gives, study by
study (checked in ``tests/analysis/test_power.py`` and ``test_calibrate.py``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats as sps


@dataclass
class PairedT:
    """The paired t-test of each study: p, the CI of the mean difference, the number of pairs
    (NaN where a study has fewer than two pairs or no spread)."""

    p: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    n: np.ndarray


def paired_t(differences: np.ndarray, axis: int = 1, confidence: float = 0.95) -> PairedT:
    """The two-sided paired t-test of every study, as :func:`analysis.stats.paired_ttest`.

    Parameters
    ----------
    differences : numpy.ndarray
        Each study's differences along ``axis`` (e.g. shape (studies, n) or (studies, n,
        outcomes)); NaN is a participant without a pair, left out of that study.
    axis : int
        The axis of the participants.
    confidence : float
        Of the mean difference's CI.

    Returns
    -------
    PairedT
        Arrays of the shape of ``differences`` without ``axis``.
    """
    d = np.asarray(differences, float)
    k = np.sum(~np.isnan(d), axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(k > 0, np.nansum(d, axis=axis) / np.maximum(k, 1), np.nan)
        dev = d - np.expand_dims(mean, axis)
        sd = np.sqrt(np.nansum(dev ** 2, axis=axis) / (k - 1))
        se = sd / np.sqrt(k)
        t = mean / se
        df = np.maximum(k - 1, 1)
        ok = (k >= 2) & (se > 0)
        p = np.where(ok, 2 * sps.t.sf(np.abs(t), df), np.nan)
        q = sps.t.ppf(0.5 + confidence / 2, df)
    return PairedT(p, np.where(ok, mean - q * se, np.nan), np.where(ok, mean + q * se, np.nan), k)


def holm(p: np.ndarray) -> np.ndarray:
    """Holm's step-down adjusted p along the last axis, each row one family, NaN not counted in
    its family and left NaN (as :func:`analysis.stats.holm` and statsmodels
    ``multipletests(method="holm")``).

    Parameters
    ----------
    p : numpy.ndarray
        Shape (..., m).

    Returns
    -------
    numpy.ndarray
        Same shape: sorted p times (m - k), running maximum, capped at 1, in the original order.
    """
    p = np.asarray(p, float)
    m = np.sum(~np.isnan(p), axis=-1, keepdims=True)
    filled = np.where(np.isnan(p), np.inf, p)
    order = np.argsort(filled, axis=-1, kind="stable")
    ps = np.take_along_axis(filled, order, axis=-1)
    factor = m - np.arange(p.shape[-1])
    scaled = np.where(np.isinf(ps), -np.inf, np.where(np.isinf(ps), 0.0, ps) * factor)
    adj = np.minimum(np.maximum.accumulate(scaled, axis=-1), 1.0)
    out = np.empty_like(adj)
    np.put_along_axis(out, order, adj, axis=-1)
    return np.where(np.isnan(p), np.nan, out)


def wilson(hits, trials, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """The Wilson interval of hits / trials (trials may be fractional: an effective count), as
    statsmodels ``proportion_confint(method="wilson")``; at 0 or all hits the bound is the rate
    itself.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The lower and upper bounds, within [0, 1].
    """
    hits, trials = np.asarray(hits, float), np.asarray(trials, float)
    z = sps.norm.ppf(0.5 + confidence / 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = hits / trials
        centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
        half = z * np.sqrt(p * (1 - p) / trials + z * z / (4 * trials ** 2)) / (1 + z * z / trials)
    return np.clip(np.minimum(centre - half, p), 0, 1), np.clip(np.maximum(centre + half, p), 0, 1)
