"""Calibration of the report's primary analysis on a population of simulated participants.

Replicate studies of ``n`` participants are drawn from a population (:mod:`analysis.population`:
counterbalanced as the design assigns participants, no one twice in a study) and each is analysed
as the report analyses its primary contrast, for every condition against unassisted:

- paired t-tests on completion time and WWL (participant means), uncorrected and with Holm over
  the two (the primary family), and the family as a whole (``outcome`` ``primary_family``: it
  rejects when either Holm-adjusted test does, so its type-I rate is the familywise error);
- the trial-level mixed model on completion time (each condition with the reference, as the
  report fits it), with each random structure (``random``: a random intercept per participant, and
  that with one per participant x condition cell) and each inference (Wald z, and the t on the
  model's within-participant degrees of freedom) (:mod:`analysis.reml`).

``placebo`` cannot act, so its rejection rate is the type-I error; the other conditions' rates
are their power. A rate comes with two intervals:

- ``binomial_low``/``binomial_high``: the 95% Wilson interval as if the replicates were
  independent studies;
- ``ci_low``/``ci_high``: the interval that counts the population as the sample it is. Studies
  drawn from one population share members, so the rate estimates the average over the
  population's possible studies (a U-statistic), whose variance shrinks with the population's
  size, not with the number of replicates. It is estimated by the delete-one jackknife over
  members (Arvesen 1969) from the rates of the replicates without member i, for every i, plus
  the Monte Carlo variance of the rate itself. The Monte Carlo noise of those rates is left in
  the jackknife's spread, which makes it conservative (on planted populations with a known
  rate the interval held it in at least 95% of populations: :func:`population_variance`).
  ``effective_replicates`` is the number of independent studies that would give the same
  variance, and the interval is Wilson's at that count.

``disjoint_*``: one partition of the population into studies that share no member, analysed
alike: independent studies, so its Wilson interval needs no correction (and is wide).

``nominal_low``/``nominal_high``: the central 95% range of the rate of ``replicates``
independent studies at a true rate of alpha (binomial); ``within_nominal`` says whether a type-I
rate at level alpha (an uncorrected test, or the whole family under Holm) falls in it, the goal
the calibration checks. ``coverage`` is the share of replicates whose
95% CI holds the population's own value (the mean difference over all members for the t-test,
the whole population's fixed effect for the mixed model).

:func:`predictions` asks ``study power`` (:func:`analysis.power.power_study`) what it predicts
for the same contrasts from pilots of a few of the population's participants, for comparison.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Optional, Sequence

import numpy as np
import pandas as pd
from scipy import stats as sps

from . import batched, reml
from .population import MIXED_OUTCOME, Population, disjoint_studies, draw_studies, largest_study
from .schema import REFERENCE

#: The condition whose rejections are type-I errors (it cannot act).
TYPE_I_CONDITION = "placebo"
#: The ``outcome`` of the rows of the whole primary family (it rejects when any of its
#: Holm-adjusted tests does: the familywise error rate under the null).
FAMILY = "primary_family"
#: Columns of the calibration table, in this order.
CALIBRATE_COLUMNS: tuple[str, ...] = (
    "contrast", "role", "outcome", "test", "random", "inference", "correction", "n", "replicates",
    "rejections", "rate", "binomial_low", "binomial_high", "ci_low", "ci_high",
    "effective_replicates", "distinct_studies", "nominal_low", "nominal_high", "within_nominal",
    "verdict", "disjoint_studies", "disjoint_rate", "disjoint_low", "disjoint_high", "coverage",
    "population", "population_effect", "alpha", "seed")
#: Columns of the comparison with ``study power``'s predictions.
COMPARISON_COLUMNS: tuple[str, ...] = (
    "contrast", "outcome", "correction", "n", "observed", "observed_low", "observed_high",
    "predicted", "predicted_low", "predicted_high", "difference", "pilots", "predicted_p10",
    "predicted_median", "predicted_p90", "pilot_n", "pilot_effect", "pilot_d_z",
    "population_effect", "population_d_z")
DEFAULT_N: tuple[int, ...] = (4, 8, 12, 20, 30, 40)
#: How a study's participants are drawn: ``counterbalanced`` (the k-th from condition order
#: k mod g, as the design assigns them) or ``random_orders`` (from all members, whatever their
#: order: a design that assigns orders at random).
DRAWS: tuple[str, ...] = ("counterbalanced", "random_orders")


#: What the population says of a type-I rate against alpha (the ``verdict`` column):
#: ``exceeds``: its interval lies above alpha; ``holds``: it does not, and it rules out
#: :data:`UNDECIDED_FACTOR` x alpha; ``undecided``: the population is too small to tell a rate of
#: alpha from one of :data:`UNDECIDED_FACTOR` x alpha (its interval reaches that far).
VERDICTS: tuple[str, ...] = ("holds", "exceeds", "undecided")
#: A rate of this many times alpha is what a ``holds`` verdict must rule out.
UNDECIDED_FACTOR = 2.0


class CalibrateInputError(ValueError):
    """Input no calibration can use; the message is one line naming the value and what is
    allowed."""


# -- rates and their intervals ------------------------------------------------------------------

def wilson(hits, trials) -> tuple[np.ndarray, np.ndarray]:
    """95% Wilson interval of hits / trials (trials may be fractional: an effective count;
    :func:`analysis.batched.wilson`)."""
    return batched.wilson(hits, trials)


def nominal_range(alpha: float, replicates: int) -> tuple[float, float]:
    """Central 95% range of the rate of ``replicates`` independent studies at a true rate
    ``alpha`` (binomial quantiles)."""
    lo, hi = sps.binom.ppf([0.025, 0.975], replicates, alpha)
    return float(lo / replicates), float(hi / replicates)


def population_variance(hits: np.ndarray, studies: np.ndarray, size: int) -> tuple[float, float]:
    """Variance of a rate over studies drawn from one population, and the effective number of
    independent studies (see the module docstring).

    Parameters
    ----------
    hits : numpy.ndarray
        (R,) bool: the study rejected.
    studies : numpy.ndarray
        (R, n) member indices of each study.
    size : int
        Members in the population.

    Returns
    -------
    variance, effective : float
    """
    h = np.asarray(hits, float)
    R = h.size
    p = h.mean()
    mc = p * (1 - p) / R
    member = np.zeros((R, size), bool)
    member[np.arange(R)[:, None], studies] = True
    without = R - member.sum(axis=0)
    ok = without > 0
    if p in (0.0, 1.0) or ok.sum() < 2:
        return mc, float(R)
    rate_without = (h.sum() - h @ member)[ok] / without[ok]
    k = ok.sum()
    jack = (k - 1) / k * ((rate_without - rate_without.mean()) ** 2).sum()
    variance = jack + mc
    return float(variance), float(min(R, p * (1 - p) / variance))


def clopper_pearson(hits, trials) -> tuple[float, float]:
    """Two-sided 95% Clopper-Pearson interval of hits / trials (``hits`` may be fractional: a
    rate times a count of studies). At 0 hits of k the upper bound is 1 - 0.025^(1/k)."""
    x, k = float(hits), float(trials)
    if not k > 0:
        return 0.0, 1.0
    lo = 0.0 if x <= 0 else float(sps.beta.ppf(0.025, x, k - x + 1))
    hi = 1.0 if x >= k else float(sps.beta.ppf(0.975, x + 1, k - x))
    return lo, hi


def distinct_studies(studies: np.ndarray) -> int:
    """How many different member sets the drawn studies are (a study drawn twice is one)."""
    if len(studies) == 0:
        return 0
    return int(len(np.unique(np.sort(np.asarray(studies), axis=1), axis=0)))


def verdict(ci_low: float, ci_high: float, alpha: float) -> str:
    """:data:`VERDICTS`: what an interval of a type-I rate says against alpha."""
    if ci_low > alpha:
        return "exceeds"
    if ci_high >= UNDECIDED_FACTOR * alpha:
        return "undecided"
    return "holds"


def rate_row(hits: np.ndarray, studies: np.ndarray, size: int, disjoint_hits: np.ndarray,
             alpha: float) -> dict:
    """A rate with its intervals (the numeric columns of a calibration row).

    The population interval (``ci_low``, ``ci_high``) is the jackknife's (Wilson at the effective
    count) joined with the Clopper-Pearson interval of the rate at the number of disjoint studies
    the population holds: no interval is narrower than the population's independent studies
    allow, which matters where the jackknife has no variance (every delete-one rate 0 or 1).
    ``effective_replicates`` never exceeds the distinct studies drawn, and where the jackknife
    has no variance it is the disjoint studies' count.
    """
    R = hits.size
    k = int(hits.sum())
    rate = k / R
    b_lo, b_hi = wilson(k, R)
    variance, eff = population_variance(hits, studies, size)
    d = disjoint_hits.size
    distinct = distinct_studies(studies)
    jackknife_none = rate in (0.0, 1.0) or variance <= rate * (1 - rate) / R
    if jackknife_none:      # no spread between the delete-one rates: nothing to count on
        eff = float(d)
    eff = float(min(eff, distinct)) if distinct else eff
    lo, hi = wilson(rate * eff, eff) if eff > 0 else (0.0, 1.0)
    cp_lo, cp_hi = clopper_pearson(rate * d, d)
    lo, hi = min(float(lo), cp_lo), max(float(hi), cp_hi)
    n_lo, n_hi = nominal_range(alpha, R)
    d_lo, d_hi = wilson(disjoint_hits.sum(), d) if d else (np.nan, np.nan)
    return dict(replicates=R, rejections=k, rate=rate, binomial_low=float(b_lo),
                binomial_high=float(b_hi), ci_low=lo, ci_high=hi,
                effective_replicates=eff, distinct_studies=distinct, nominal_low=n_lo,
                nominal_high=n_hi, disjoint_studies=d,
                disjoint_rate=float(disjoint_hits.mean()) if d else np.nan,
                disjoint_low=float(d_lo), disjoint_high=float(d_hi))


# -- the tests, for many studies at once ---------------------------------------------------------

@dataclass
class Tests:
    """One test's p-values and 95% CIs over a set of studies (NaN where it cannot be run)."""

    p: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray


def paired_t(differences: np.ndarray, studies: np.ndarray, confidence: float = 0.95) -> Tests:
    """The paired t-test of every study (:func:`analysis.batched.paired_t` on the members'
    differences; a member without a pair is left out of that study, as the report leaves it
    out)."""
    t = batched.paired_t(differences[studies], axis=1, confidence=confidence)
    return Tests(t.p, t.ci_low, t.ci_high)


def holm_pairs(p: np.ndarray) -> np.ndarray:
    """Holm-adjusted p along the last axis, NaN not counted in the family
    (:func:`analysis.batched.holm`)."""
    return batched.holm(p)


#: The ``random`` value of the paired t-test's rows (it has no random effects).
NO_RANDOM = "none"


def mixed_tests(population: Population, studies: np.ndarray, confidence: float = 0.95,
                randoms: Sequence[str] = reml.RANDOM_EFFECTS) -> dict:
    """The report's mixed model for every study: ``(condition, random, inference)`` ->
    :class:`Tests`."""
    out = {}
    z = sps.norm.ppf(0.5 + confidence / 2)
    for random in randoms:
        for c in population.conditions:
            fits = reml.fit_studies(population.mixed[c], studies, random=random)
            est, se = fits.beta[:, 0], fits.se[:, 0]          # the condition's effect
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = np.abs(est / se)
                out[(c, random, "wald_z")] = Tests(2 * sps.norm.sf(ratio), est - z * se,
                                                   est + z * se)
                for inference, dof in (("containment_t", fits.df),
                                       ("satterthwaite_t", fits.df_satterthwaite[:, 0])):
                    ok = dof >= 1
                    q = sps.t.ppf(0.5 + confidence / 2, np.maximum(dof, 1))
                    out[(c, random, inference)] = Tests(
                        np.where(ok, 2 * sps.t.sf(ratio, np.maximum(dof, 1)), np.nan),
                        np.where(ok, est - q * se, np.nan), np.where(ok, est + q * se, np.nan))
    return out


def check_mixed(population: Population, trials: pd.DataFrame, studies: np.ndarray,
                phase: str = "test") -> dict:
    """The vectorised fit against :func:`analysis.stats.mixed_model` itself on a few studies,
    with each random structure: the largest absolute differences of the estimates and of p
    (Wald z)."""
    from . import stats
    from .power import mixed_trials

    ok = mixed_trials(trials, phase)
    d_b = d_p = 0.0
    for random in reml.RANDOM_EFFECTS:
        fits = {c: reml.fit_studies(population.mixed[c], studies, random=random)
                for c in population.conditions}
        for r, members in enumerate(studies):
            sub = ok[ok["participant"].isin(population.members[members])]
            rows = stats.mixed_model(sub, outcome=MIXED_OUTCOME, comparisons=population.conditions,
                                     inference="wald_z", random=random)
            for c in population.conditions:
                row = rows[rows["comparison"] == f"{c} - {REFERENCE}"].iloc[0]
                beta, se = fits[c].beta[r, 0], fits[c].se[r, 0]
                p_fast = 2 * sps.norm.sf(abs(beta / se))
                d_b = max(d_b, abs(float(row["mean_diff"]) - beta))
                d_p = max(d_p, abs(float(row["p"]) - p_fast))
    return {"studies": int(len(studies)), "max_abs_diff_estimate": float(d_b),
            "max_abs_diff_p": float(d_p)}


# -- the calibration -----------------------------------------------------------------------------

def role_of(condition: str) -> str:
    """``type_i`` for the condition that cannot act, ``power`` for the others."""
    return "type_i" if condition == TYPE_I_CONDITION else "power"


def population_effects(population: Population) -> dict:
    """``(condition, outcome, test, random)`` -> the population's own value: the mean
    difference over members (paired t), the whole population's fixed effect (mixed model, each
    random structure)."""
    out = {}
    for (c, m), d in population.differences.items():
        out[(c, m, "paired_t", NO_RANDOM)] = (float(np.nanmean(d)) if np.any(~np.isnan(d))
                                              else np.nan)
    everyone = np.arange(population.size)[None, :]
    for random in reml.RANDOM_EFFECTS:
        for c in population.conditions:
            whole = reml.fit_studies(population.mixed[c], everyone, random=random)
            out[(c, MIXED_OUTCOME, "mixedlm", random)] = float(whole.beta[0, 0])
    return out


def check_ns(population: Population, ns: Sequence[int]) -> list[int]:
    """The participant counts, each one the population can draw a counterbalanced study of.

    Raises
    ------
    CalibrateInputError
    """
    ns = [int(n) for n in ns]
    if not ns or any(n < 2 for n in ns):
        raise CalibrateInputError(f"n={ns} is invalid: every value must be an integer >= 2")
    top = largest_study(population)
    too_big = [n for n in ns if n > top]
    if too_big:
        sizes = population.group_sizes()
        drop = ", ".join(map(str, too_big))
        raise CalibrateInputError(
            f"n={ns} is invalid: the population has {population.size} complete participants in "
            f"{len(sizes)} condition orders ({min(sizes)} in the smallest), so a counterbalanced "
            f"study holds at most {top}; run more participants or drop n={drop}")
    return ns


def calibrate(population: Population, *, ns: Sequence[int] = DEFAULT_N, replicates: int = 1000,
              alpha: float = 0.05, seed: int = 0, draw: str = "counterbalanced",
              progress: Optional[Callable[[str, int, int], None]] = None) -> pd.DataFrame:
    """Rejection rates of the primary analysis in studies drawn from ``population``.

    Parameters
    ----------
    population : Population
    ns : sequence of int
        Participants per study.
    replicates : int
        Studies drawn per n.
    alpha : float
    seed : int
        Each n's draws come from ``default_rng([seed, n])``.
    draw : str
        :data:`DRAWS`.
    progress : callable, optional
        ``progress(stage, k, n)`` after each n.

    Returns
    -------
    pandas.DataFrame
        One row per contrast, outcome, test, random structure, inference, correction and n
        (:data:`CALIBRATE_COLUMNS`).
    """
    if draw not in DRAWS:
        raise CalibrateInputError(f"draw={draw!r} is invalid: allowed: {', '.join(DRAWS)}")
    targets = population_effects(population)
    if draw == "random_orders":
        population = replace(population, group=np.zeros(population.size, np.int64),
                             orders=["any"])
    ns = check_ns(population, ns)
    if replicates < 1:
        raise CalibrateInputError(f"replicates={replicates} is invalid: must be a positive integer")
    if not 0 < alpha < 1:
        raise CalibrateInputError(f"alpha={alpha} is invalid: must be in (0, 1)")
    rows = []
    for i, n in enumerate(ns):
        rng = np.random.default_rng([int(seed), int(n)])
        studies = draw_studies(population, n, replicates, rng)
        disjoint = disjoint_studies(population, n, rng)
        results = _tests(population, studies)
        results_disjoint = _tests(population, disjoint)
        for key, tests in results.items():
            c, m, test, random, inference, correction = key
            hits = np.nan_to_num(tests.p, nan=1.0) < alpha
            d_p = results_disjoint[key].p if key in results_disjoint else np.zeros(0)
            d_hits = np.nan_to_num(d_p, nan=1.0) < alpha
            target = targets.get((c, m, test, random), np.nan)
            covered = (tests.ci_low <= target) & (target <= tests.ci_high)
            ok = ~np.isnan(tests.ci_low)
            row = dict(contrast=f"{c} - {REFERENCE}", role=role_of(c), outcome=m, test=test,
                       random=random, inference=inference, correction=correction, n=n,
                       **rate_row(hits, studies, population.size, d_hits, alpha),
                       coverage=(float(covered[ok].mean()) if correction == "none" and ok.any()
                                 else np.nan),
                       population=population.size, population_effect=target, alpha=alpha,
                       seed=int(seed))
            nominal = row["role"] == "type_i" and (correction == "none" or m == FAMILY)
            row["within_nominal"] = (bool(row["nominal_low"] <= row["rate"] <= row["nominal_high"])
                                     if nominal else None)
            row["verdict"] = verdict(row["ci_low"], row["ci_high"], alpha) if nominal else None
            rows.append(row)
        if progress:
            progress("replicate studies", i + 1, len(ns))
    return pd.DataFrame(rows, columns=list(CALIBRATE_COLUMNS))


def _tests(population: Population, studies: np.ndarray) -> dict:
    """``(condition, outcome, test, random, inference, correction)`` -> :class:`Tests` (empty
    for no studies)."""
    if len(studies) == 0:
        return {}
    out = {}
    for c in population.conditions:
        per = {m: paired_t(population.differences[(c, m)], studies) for m in population.outcomes}
        adjusted = holm_pairs(np.stack([per[m].p for m in population.outcomes], axis=-1))
        for j, m in enumerate(population.outcomes):
            out[(c, m, "paired_t", NO_RANDOM, "t", "none")] = per[m]
            out[(c, m, "paired_t", NO_RANDOM, "t", "holm")] = Tests(adjusted[:, j], per[m].ci_low,
                                                         per[m].ci_high)
        if len(population.outcomes) > 1:   # the family rejects when any of its tests does
            none = np.full(len(studies), np.nan)
            out[(c, FAMILY, "paired_t", NO_RANDOM, "t", "holm")] = Tests(
                np.min(np.where(np.isnan(adjusted), np.inf, adjusted), axis=1), none, none)
    for (c, random, inference), tests in mixed_tests(population, studies).items():
        out[(c, MIXED_OUTCOME, "mixedlm", random, inference, "none")] = tests
    return out


# -- study power's predictions ---------------------------------------------------------------------

def pilot_members(population: Population, pilot_n: int, pilots: int) -> list[np.ndarray]:
    """Up to ``pilots`` disjoint pilots of ``pilot_n`` consecutive members in ID order (the
    first is the population's first ``pilot_n`` participants, as a pilot study would be)."""
    k = min(pilots, population.size // pilot_n)
    return [np.arange(j * pilot_n, (j + 1) * pilot_n) for j in range(k)]


def predictions(trials: pd.DataFrame, tlx: pd.DataFrame | None, population: Population,
                observed: pd.DataFrame, *, pilot_n: int = 4, pilots: int = 10,
                replicates: int = 2000, alpha: float = 0.05, seed: int = 0, phase: str = "test",
                progress: Optional[Callable[[str, int, int], None]] = None) -> pd.DataFrame:
    """What ``study power`` predicts from pilots of the population, beside the observed power.

    For every power contrast, :func:`analysis.power.power_study` (paired t, the pilot's
    estimate) runs on each pilot's tidy tables at the n of ``observed``; ``predicted`` is the
    first pilot's, and ``predicted_p10``/``median``/``p90`` summarise all pilots.

    Returns
    -------
    pandas.DataFrame
        :data:`COMPARISON_COLUMNS`, one row per contrast, outcome, correction and n.
    """
    from .power import PowerInputError, power_study

    obs = observed[(observed["role"] == "power") & (observed["test"] == "paired_t")
                   & observed["outcome"].isin(population.outcomes)]
    if not len(obs):
        return pd.DataFrame(columns=list(COMPARISON_COLUMNS))
    ns = sorted(obs["n"].unique())
    groups = pilot_members(population, pilot_n, pilots)
    contrasts = [c for c in population.conditions if role_of(c) == "power"]
    preds: dict = {}
    pilot_info: dict = {}
    steps = len(groups) * len(contrasts)
    done = 0
    for g, members in enumerate(groups):
        ids = set(population.members[members])
        t = trials[trials["participant"].isin(ids)]
        x = tlx[tlx["participant"].isin(ids)] if tlx is not None and len(tlx) else None
        for c in contrasts:
            pair = (REFERENCE, c)   # the pilot's other conditions play no part in its pairs
            tc = t[t["condition"].isin(pair)]
            xc = x[x["condition"].isin(pair)] if x is not None else None
            try:
                res = power_study(tc, xc, phase=phase, ns=ns, replicates=replicates, mixed=False,
                                  alpha=alpha, seed=seed + g, comparison=c)
            except PowerInputError:
                res = None
            if res is not None:
                tab = res.table[res.table["effect_source"] == "pilot"]
                for r in tab.itertuples(index=False):
                    preds.setdefault((c, r.outcome, r.correction, int(r.n)), []).append(
                        (r.power, r.power_ci_low, r.power_ci_high, g))
                if g == 0:
                    pilot_info[c] = {m: (p["estimate"], p["d_z"])
                                     for m, p in res.pilot["paired"].items()}
            done += 1
            if progress:
                progress("study power on pilots", done, steps)
    rows = []
    for r in obs.itertuples(index=False):
        c = r.contrast.split(" - ")[0]
        got = preds.get((c, r.outcome, r.correction, int(r.n)), [])
        first = [x for x in got if x[3] == 0]
        values = np.array([x[0] for x in got])
        d = population.differences[(c, r.outcome)]
        pop_dz = float(np.nanmean(d) / np.nanstd(d, ddof=1)) if np.sum(~np.isnan(d)) > 1 else np.nan
        est, dz = pilot_info.get(c, {}).get(r.outcome, (np.nan, np.nan))
        pred = first[0] if first else (np.nan, np.nan, np.nan, 0)
        rows.append(dict(
            contrast=r.contrast, outcome=r.outcome, correction=r.correction, n=int(r.n),
            observed=r.rate, observed_low=r.ci_low, observed_high=r.ci_high,
            predicted=pred[0], predicted_low=pred[1], predicted_high=pred[2],
            difference=r.rate - pred[0], pilots=int(values.size),
            predicted_p10=float(np.percentile(values, 10)) if values.size else np.nan,
            predicted_median=float(np.median(values)) if values.size else np.nan,
            predicted_p90=float(np.percentile(values, 90)) if values.size else np.nan,
            pilot_n=pilot_n, pilot_effect=est, pilot_d_z=dz,
            population_effect=r.population_effect, population_d_z=pop_dz))
    return pd.DataFrame(rows, columns=list(COMPARISON_COLUMNS))


@dataclass
class CalibrateResult:
    """What :func:`calibrate_study` found.

    Attributes
    ----------
    table : pandas.DataFrame
        :data:`CALIBRATE_COLUMNS`.
    comparison : pandas.DataFrame
        :data:`COMPARISON_COLUMNS`.
    summary : dict
        The population (size, orders, conditions), the settings and the mixed model's check.
    """

    table: pd.DataFrame
    comparison: pd.DataFrame
    summary: dict


def calibrate_study(trials: pd.DataFrame, tlx: pd.DataFrame | None, *,
                    ns: Sequence[int] = DEFAULT_N, replicates: int = 1000, alpha: float = 0.05,
                    seed: int = 0, draw: str = "counterbalanced", pilot_n: int = 4,
                    pilots: int = 10, power_replicates: int = 2000,
                    progress: Optional[Callable[[str, int, int], None]] = None) -> CalibrateResult:
    """Calibrate the primary analysis on the population of a study's validated tidy tables.

    Parameters
    ----------
    trials, tlx : pandas.DataFrame
        Every participant a member (``tlx`` may be None: no WWL).
    ns, replicates, alpha, seed, draw
        See :func:`calibrate`.
    pilot_n, pilots, power_replicates : int
        Pilots for ``study power``'s predictions (:func:`predictions`); ``pilots=0``: none.
    progress : callable, optional

    Returns
    -------
    CalibrateResult

    Raises
    ------
    CalibrateInputError
        No unassisted trials or no other condition; an n the population cannot give; bad counts.
    """
    from .population import population_from_tables

    if REFERENCE not in set(trials.loc[trials["phase"] == "test", "condition"]):
        raise CalibrateInputError(f"the population has no {REFERENCE} test trials: every "
                                  "contrast is against them")
    population = population_from_tables(trials, tlx)
    if not population.conditions:
        raise CalibrateInputError(f"the population has only {REFERENCE} test trials: nothing "
                                  "to compare")
    if pilots < 0 or (pilots and not 2 <= pilot_n <= population.size):
        raise CalibrateInputError(f"pilot_n={pilot_n} is invalid: must be 2..{population.size} "
                                  "(the population's size)")
    table = calibrate(population, ns=ns, replicates=replicates, alpha=alpha, seed=seed,
                      draw=draw, progress=progress)
    comparison = (predictions(trials, tlx, population, table, pilot_n=pilot_n, pilots=pilots,
                              replicates=power_replicates, alpha=alpha, seed=seed,
                              progress=progress) if pilots else
                  pd.DataFrame(columns=list(COMPARISON_COLUMNS)))
    check_rng = np.random.default_rng([int(seed), 999])
    check = check_mixed(population, trials, draw_studies(population, min(check_ns(population, ns)),
                                                         3, check_rng))
    summary = dict(population=population.size, orders=population.orders,
                   group_sizes=population.group_sizes().tolist(), conditions=population.conditions,
                   outcomes=population.outcomes, ns=list(map(int, ns)), replicates=replicates,
                   alpha=alpha, seed=seed, draw=draw, pilot_n=pilot_n, pilots=pilots,
                   power_replicates=power_replicates, mixed_check=check,
                   largest_study=largest_study(population))
    return CalibrateResult(table, comparison, summary)

