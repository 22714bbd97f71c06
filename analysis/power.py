"""Sample size from a pilot, by simulation: power of the report's own primary analysis.

From a pilot's tidy tables this module fits exactly the models the report uses
(:func:`analysis.compare.analyse`):

- the per-participant paired differences of each primary outcome (completion time, WWL;
  condition minus unassisted, one value per participant per condition) and their correlation
  across participants, for the paired t-test with Holm over the primary family;
- the trial-level linear mixed model of :func:`analysis.stats.mixed_model` (condition, centred
  session index, condition order, the report's random structure, REML, the t on its
  within-participant degrees of freedom).

It then simulates new studies from the fitted models for a grid of participant counts (and, for
the mixed model, test trials per condition) and applies the report's tests to each:

- paired t-test: the two primary outcomes' differences are drawn jointly from a bivariate normal
  (the pilot's mean differences, SDs and correlation), t and p are computed for every replicate
  at once (:func:`ttest_p`, the same formula as :func:`analysis.stats.paired_ttest`), and Holm is
  applied to each replicate's pair of p-values (:func:`holm_p`, as ``multipletests``);
- mixed model: trials are drawn from the fitted fixed effects and variance components
  (participant, and participant x condition where the model has it), and the same REML fit is
  solved for all replicates at once (:func:`analysis.reml.fit_studies`, the fit
  :func:`analysis.stats.mixed_model` makes, which :func:`check_mixed` confirms on a few
  replicates at every run).

Power is the share of replicates with p (or Holm's p) < alpha, with a 95% Wilson interval. Every
result is one row of a tidy table with :data:`POWER_COLUMNS`.

Assumptions the simulation makes, which the section states: differences (and trial residuals)
are normal; every trial succeeds; participants' condition orders alternate (counterbalanced);
the pilot's SDs, correlation and variance components are taken as known, although with a small
pilot they are themselves uncertain.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np
import pandas as pd
from scipy import stats as sps

from . import batched, reml, stats, units
from contracts.metrics import PRIMARY_FAMILY, PRIMARY_TIME

from .compare import analyse
from .schema import PRIMARY_COMPARISON, REFERENCE, tlx_form_of

#: Columns of the power table, in this order.
POWER_COLUMNS: tuple[str, ...] = ("outcome", "model", "n", "trials_per_condition", "effect",
                                  "effect_source", "correction", "power", "power_ci_low",
                                  "power_ci_high", "replicates", "seed")
#: Where an effect comes from: the pilot's estimate, the bound of its 95% CI nearer zero, or a
#: smallest effect of interest given by the user.
EFFECT_SOURCES: tuple[str, ...] = ("pilot", "ci_bound", "given")
#: Default grids.
DEFAULT_N: tuple[int, ...] = tuple(range(4, 41, 2))
DEFAULT_MIXED_N: tuple[int, ...] = (4, 8, 12, 20, 30, 40)
DEFAULT_TRIALS: tuple[int, ...] = (3, 5, 10)
#: Power targets for the smallest-n table.
TARGETS: tuple[float, ...] = (0.8, 0.9)
#: Largest |correlation| used for the joint draw (a pilot of a few participants can give +-1,
#: which makes the covariance singular).
MAX_ABS_CORR = 0.999
_MIXED_OUTCOME = "completion_time_s"


class PowerInputError(ValueError):
    """Input that cannot give a power analysis; the message is one line naming the value and what
    is allowed."""


# -- the effect -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Effect:
    """A smallest effect of interest: ``value`` in the outcome's unit, or a percentage of the
    reference (unassisted) mean when ``percent``."""

    value: float
    percent: bool = False
    text: str = ""

    def resolve(self, reference_mean: float) -> float:
        """The effect in the outcome's unit."""
        return self.value / 100.0 * reference_mean if self.percent else self.value


def parse_effect(text) -> Optional[Effect]:
    """``-5`` (the outcome's unit) or ``-10%`` (of the reference mean) as an :class:`Effect`;
    None for None or an empty text.

    Raises
    ------
    PowerInputError
        Not a number, or zero.
    """
    if text is None or str(text).strip() == "":
        return None
    s = str(text).strip()
    m = re.fullmatch(r"([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(%?)", s)
    if m is None:
        raise PowerInputError(f"effect={s!r} is invalid: a number in the outcome's unit "
                              "(effect=-5) or a percentage of the unassisted mean (effect=-10%)")
    value = float(m.group(1))
    if value == 0:
        raise PowerInputError(f"effect={s!r} is invalid: a smallest effect of interest is nonzero "
                              "(power at 0 is alpha)")
    return Effect(value, bool(m.group(2)), s)


def ci_bound_nearer_zero(low: float, high: float) -> float:
    """The bound of a CI nearer zero; 0 when the CI crosses (or touches) zero."""
    if not (np.isfinite(low) and np.isfinite(high)) or low <= 0 <= high:
        return 0.0
    return float(low if abs(low) < abs(high) else high)


# -- the pilot ------------------------------------------------------------------------------------

@dataclass
class PairedPilot:
    """One primary outcome's paired differences in the pilot (condition - unassisted).

    Attributes
    ----------
    outcome : str
    diffs : pandas.Series
        One difference per participant with both conditions (index: participant).
    reference_mean, estimate, ci_low, ci_high, sd, p : float
        The report's paired t-test row: unassisted mean, mean difference, its 95% CI, SD of the
        differences, p.
    trials_per_condition : int
        Median test trials per participant and condition in the pilot (what a participant mean
        averages over).
    """

    outcome: str
    diffs: pd.Series
    reference_mean: float
    estimate: float
    ci_low: float
    ci_high: float
    sd: float
    p: float
    trials_per_condition: int

    @property
    def n(self) -> int:
        return int(len(self.diffs))

    @property
    def d_z(self) -> float:
        return self.estimate / self.sd


@dataclass
class MixedPilot:
    """The report's mixed model fitted to the pilot's successful test trials.

    Attributes
    ----------
    estimate, ci_low, ci_high, p : float
        The assisted fixed effect, its 95% CI and p (the report's row).
    intercept, session, order : float
        The other fixed effects (session: per trial of practice; order: the second order level
        against the first; 0 where the report dropped the term).
    tau2, sigma2 : float
        Random-intercept variance and residual variance.
    omega2 : float
        The participant x condition cell variance (0 for ``random="participant"``).
    random : str
        The model's random structure (:data:`analysis.stats.MIXED_RANDOM`).
    n_fam : int
        Familiarisation trials per participant before the test trials (median).
    trials_per_condition : int
    participants : int
    note : str
        The report row's note.
    """

    estimate: float
    ci_low: float
    ci_high: float
    p: float
    intercept: float
    session: float
    order: float
    tau2: float
    sigma2: float
    n_fam: int
    trials_per_condition: int
    participants: int
    note: str = ""
    omega2: float = 0.0
    random: str = stats.DEFAULT_MIXED_RANDOM


def primary_measures(tlx: pd.DataFrame | None) -> tuple[str, str]:
    """The report's primary outcomes for a pilot: completion time and its NASA-TLX form's
    workload measure (``wwl`` for a weighted form, ``raw_tlx`` for a raw one; ``wwl`` without
    forms), as :func:`analysis.report.write_report` takes them."""
    workload = tlx_form_of(tlx).workload_measure if tlx is not None and len(tlx) else "wwl"
    return (PRIMARY_TIME, workload)


def primary_pairs(trials: pd.DataFrame, tlx: pd.DataFrame | None, phase: str | None = "test",
                  comparison: str = PRIMARY_COMPARISON):
    """The report's analysis of the pilot (no mixed model) and its primary outcomes' pairs
    (:func:`primary_measures`).

    Returns
    -------
    analysis : analysis.compare.Analysis
    pairs : dict
        outcome -> wide table (``participant``, unassisted, ``comparison``) of participants with
        both conditions, for each primary outcome with any value.
    """
    primary = primary_measures(tlx)
    form = tlx_form_of(tlx) if tlx is not None and len(tlx) else None
    a = analyse(trials, tlx, phase=phase, mixed=False, **({"tlx_form": form} if form else {}))
    pairs = {}
    for m in primary:
        v = a.values[a.values["measure"] == m]
        if len(v):
            pairs[m] = units.paired(v, comparison, REFERENCE, m)[0]
    return a, pairs


def _trials_per_condition(trials: pd.DataFrame, phase: str | None) -> int:
    used = trials if phase is None else trials[trials["phase"] == phase]
    counts = used.groupby(["participant", "condition"]).size()
    return int(round(float(counts.median()))) if len(counts) else 0


def paired_pilots(trials: pd.DataFrame, tlx: pd.DataFrame | None, *,
                  phase: str | None = "test",
                  comparison: str = PRIMARY_COMPARISON) -> dict[str, PairedPilot]:
    """The paired differences of every primary outcome the pilot has, read as the report reads
    them (Holm's primary family holds them all).

    Parameters
    ----------
    trials, tlx : pandas.DataFrame
        Validated tidy tables (``tlx`` may be None).
    phase : str or None
        ``test`` (the report's default) or None for every phase.
    comparison : str
        The condition compared with unassisted (the primary comparison, ``assisted``, by
        default).

    Returns
    -------
    dict
        outcome -> :class:`PairedPilot`, in :func:`primary_measures` order.

    Raises
    ------
    PowerInputError
        No primary outcome; fewer than 2 participants with both conditions; differences without
        variance.
    """
    primary = primary_measures(tlx)
    a, pairs = primary_pairs(trials, tlx, phase, comparison)
    if not pairs:
        raise PowerInputError("the pilot has none of the primary outcomes "
                              f"({', '.join(primary)})")
    tpc = _trials_per_condition(trials, phase)
    return {m: _paired_pilot(a.statistics, pairs[m], m, tpc, comparison)
            for m in primary if m in pairs}


def check_outcomes(outcomes: Sequence[str] | None, pilots: dict[str, PairedPilot]) -> list[str]:
    """The outcomes to report: ``outcomes`` (each a primary outcome the pilot has) or, by default,
    every primary outcome of the pilot.

    Raises
    ------
    PowerInputError
        An outcome outside the primary family or absent from the pilot.
    """
    if not outcomes:
        return list(pilots)
    for m in outcomes:
        if m not in PRIMARY_FAMILY:
            raise PowerInputError(f"outcomes={m!r} is invalid: the primary family holds "
                                  f"{', '.join(PRIMARY_FAMILY)}")
        if m not in pilots:
            raise PowerInputError(f"outcomes={m!r} is invalid: the pilot has no {m} values "
                                  f"(it has: {', '.join(pilots)})")
    return [m for m in pilots if m in outcomes]


def _paired_pilot(statistics: pd.DataFrame, wide: pd.DataFrame, outcome: str,
                  tpc: int, comparison: str = PRIMARY_COMPARISON) -> PairedPilot:
    n = len(wide)
    if n < 2:
        raise PowerInputError(f"the pilot has {n} participant(s) with both {REFERENCE} and "
                              f"{comparison} {outcome} values: at least 2 are needed")
    label = f"{comparison} - {REFERENCE}"
    row = statistics[(statistics["test"] == "paired_t") & (statistics["outcome"] == outcome)
                     & (statistics["comparison"] == label)].iloc[0]
    diffs = pd.Series(wide[comparison].to_numpy() - wide[REFERENCE].to_numpy(),
                      index=wide["participant"].to_numpy(), name=outcome)
    sd = float(diffs.std(ddof=1))
    if not np.isfinite(row["statistic"]) or sd == 0:
        raise PowerInputError(f"the pilot's {outcome} differences are all equal "
                              f"({diffs.iloc[0]:g}): no variance to simulate from")
    return PairedPilot(outcome, diffs, float(row["mean_unassisted"]), float(row["mean_diff"]),
                       float(row["ci_low"]), float(row["ci_high"]), sd, float(row["p"]), tpc)


def pilot_correlation(pilots: dict[str, PairedPilot]) -> tuple[float, str]:
    """Correlation across participants of the first two outcomes' differences, and a note.

    Returns 0 with a note when there is one outcome or fewer than 3 participants with both.
    """
    if len(pilots) < 2:
        return 0.0, "one primary outcome: no correlation needed"
    a, b = list(pilots.values())[:2]
    both = a.diffs.index.intersection(b.diffs.index)
    if len(both) < 3:
        return 0.0, (f"{len(both)} participant(s) with both outcomes: correlation taken as 0")
    r = float(np.corrcoef(a.diffs[both], b.diffs[both])[0, 1])
    if not np.isfinite(r):
        return 0.0, "correlation undefined: taken as 0"
    note = f"Pearson r over {len(both)} participants"
    if abs(r) > MAX_ABS_CORR:
        r, note = math.copysign(MAX_ABS_CORR, r), note + f"; clipped to {MAX_ABS_CORR}"
    return r, note


def mixed_trials(trials: pd.DataFrame, phase: str | None = "test") -> pd.DataFrame:
    """The trials the report's mixed model uses (successful ``phase`` trials, with
    ``session_index`` and ``order``), as :func:`analysis.compare.analyse` builds them."""
    trials = units.add_trial_indices(trials)
    used = trials if phase is None else trials[trials["phase"] == phase]
    ok = used[used["outcome"] == "success"].copy()
    ok["order"] = ok["participant"].map(units.condition_order(trials, phase))
    return ok


def mixed_pilot(trials: pd.DataFrame, phase: str | None = "test",
                comparison: str = PRIMARY_COMPARISON,
                random: str = stats.DEFAULT_MIXED_RANDOM) -> MixedPilot:
    """Fit the report's mixed model to the pilot: the report's row (:func:`stats.mixed_model`)
    and the variance components and other fixed effects of the same REML fit
    (:func:`stats.mixed_fit`).

    Raises
    ------
    PowerInputError
        The model cannot be fitted (too few participants, no reference condition).
    """
    ok = mixed_trials(trials, phase)
    comparisons = [c for c in units.ordered_conditions(ok["condition"]) if c != REFERENCE]
    if comparison not in comparisons:
        raise PowerInputError(f"the pilot has no successful {comparison} {phase or ''} "
                              "trials: the mixed model cannot be fitted")
    row = stats.mixed_model(ok, outcome=_MIXED_OUTCOME, comparisons=[comparison], random=random)
    row = row.iloc[0]
    if not np.isfinite(row["mean_diff"]):
        raise PowerInputError("the report's mixed model cannot be fitted to the pilot: "
                              f"{row['note']}")
    fit = stats.mixed_fit(ok[ok["condition"].isin([REFERENCE, comparison])],
                          outcome=_MIXED_OUTCOME, random=random)
    order = [k for k in fit.names if k.startswith("C(order)")]
    n_fam = 0
    if phase is not None:
        idx = units.add_trial_indices(trials)
        fam = idx[idx["phase"] != phase].groupby("participant").size()
        n_fam = int(round(float(fam.median()))) if len(fam) else 0
    return MixedPilot(
        estimate=float(row["mean_diff"]), ci_low=float(row["ci_low"]),
        ci_high=float(row["ci_high"]), p=float(row["p"]), intercept=fit.effect("Intercept")[0],
        session=fit.effect("session_index_c")[0] if "session_index_c" in fit.names else 0.0,
        order=fit.effect(order[0])[0] if order else 0.0, tau2=fit.tau2, sigma2=fit.sigma2,
        n_fam=n_fam, trials_per_condition=_trials_per_condition(trials, phase),
        participants=int(ok["participant"].nunique()), note=str(row["note"]),
        omega2=fit.omega2, random=random)


# -- the paired t-test, vectorised ---------------------------------------------------------------

def ttest_p(diffs: np.ndarray) -> np.ndarray:
    """Two-sided paired t-test p-values for many samples at once
    (:func:`analysis.batched.paired_t`).

    Parameters
    ----------
    diffs : numpy.ndarray
        Shape (replicates, n) or (replicates, n, outcomes): the differences along axis 1.

    Returns
    -------
    numpy.ndarray
        Shape (replicates,) or (replicates, outcomes), as :func:`analysis.stats.paired_ttest`.
    """
    return batched.paired_t(diffs, axis=1).p


def holm_p(p: np.ndarray) -> np.ndarray:
    """Holm's adjusted p-values along the last axis, each row one family
    (:func:`analysis.batched.holm`)."""
    return batched.holm(p)


def draw_differences(means: np.ndarray, sds: np.ndarray, corr: float, n: int, replicates: int,
                     rng: np.random.Generator) -> np.ndarray:
    """Differences of every outcome for ``replicates`` studies of ``n`` participants, drawn
    jointly from a multivariate normal (pairwise correlation ``corr``).

    Returns
    -------
    numpy.ndarray
        Shape (replicates, n, outcomes).
    """
    m = len(means)
    r = np.full((m, m), corr) + (1 - corr) * np.eye(m)
    cov = r * np.outer(sds, sds)
    chol = np.linalg.cholesky(cov)
    z = rng.standard_normal((replicates, n, m))
    return np.asarray(means) + z @ chol.T


def power_ci(hits: np.ndarray | int, replicates: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Power (hits / replicates) and its 95% Wilson interval (:func:`analysis.batched.wilson`,
    as statsmodels ``proportion_confint``)."""
    hits = np.asarray(hits, dtype=float)
    low, high = batched.wilson(hits, replicates)
    return hits / replicates, low, high


def paired_power(means, sds, corr: float, n: int, replicates: int, rng: np.random.Generator,
                 alpha: float = 0.05) -> dict[str, np.ndarray]:
    """Power of the paired t-test of each outcome, without and with Holm over the outcomes.

    Returns
    -------
    dict
        ``none`` and ``holm``: hits (replicates with p < alpha) per outcome.
    """
    d = draw_differences(np.asarray(means, float), np.asarray(sds, float), corr, n, replicates, rng)
    p = ttest_p(d)
    return {"none": (p < alpha).sum(axis=0), "holm": (holm_p(p) < alpha).sum(axis=0)}


# -- the mixed model, vectorised ------------------------------------------------------------------

@dataclass
class MixedDesign:
    """A simulated study's trials: ``n`` participants, ``k`` test trials per condition,
    counterbalanced (participants alternate unassisted-first and assisted-first).

    Attributes
    ----------
    X : numpy.ndarray
        (n, 2k, p) fixed-effect design per participant: intercept, assisted, centred session
        index, order (second level; present when n >= 2).
    frame : pandas.DataFrame
        The same trials as the report's mixed model reads them (without the outcome).
    """

    n: int
    k: int
    X: np.ndarray
    frame: pd.DataFrame
    names: list = field(default_factory=list)
    cells: np.ndarray | None = None

    def within(self) -> np.ndarray:
        """The columns that vary within participants (assisted, practice)."""
        return np.array([name in (PRIMARY_COMPARISON, "session_index_c") for name in self.names])


def mixed_design(n: int, k: int, n_fam: int = 0) -> MixedDesign:
    """The design of a simulated study (see :class:`MixedDesign`); ``n_fam`` familiarisation
    trials come first in each participant's sequence (they move the session index only)."""
    orders = [(REFERENCE, PRIMARY_COMPARISON), (PRIMARY_COMPARISON, REFERENCE)]
    rows = []
    for i in range(n):
        seq = orders[i % 2]
        for j, cond in enumerate(c for c in seq for _ in range(k)):
            rows.append((f"S{i + 1:03d}", cond, n_fam + j + 1, ">".join(seq)))
    frame = pd.DataFrame(rows, columns=["participant", "condition", "session_index", "order"])
    s = frame["session_index"].to_numpy(float)
    cols = [np.ones(len(frame)), (frame["condition"] == PRIMARY_COMPARISON).to_numpy(float),
            s - s.mean()]
    names = ["Intercept", PRIMARY_COMPARISON, "session_index_c"]
    levels = sorted(frame["order"].unique())
    if len(levels) > 1:
        cols.append((frame["order"] == levels[1]).to_numpy(float))
        names.append("order")
    X = np.column_stack(cols).reshape(n, 2 * k, len(cols))
    cells = (frame["condition"] == PRIMARY_COMPARISON).to_numpy(np.int64).reshape(n, 2 * k)
    return MixedDesign(n, k, X, frame, names, cells)


def simulate_mixed(pilot: MixedPilot, effect: float, design: MixedDesign, replicates: int,
                   rng: np.random.Generator) -> np.ndarray:
    """Completion times of ``replicates`` studies from the fitted model with the assisted effect
    ``effect``: shape (replicates, n, 2k). A pilot with a participant x condition variance adds
    one draw per participant and condition."""
    beta = [pilot.intercept, effect, pilot.session, pilot.order][: design.X.shape[2]]
    mean = design.X @ np.asarray(beta)
    u = rng.standard_normal((replicates, design.n, 1)) * math.sqrt(max(pilot.tau2, 0.0))
    e = rng.standard_normal((replicates, design.n, 2 * design.k)) * math.sqrt(pilot.sigma2)
    y = mean + u + e
    if pilot.omega2 > 0:
        v = rng.standard_normal((replicates, design.n, 2)) * math.sqrt(pilot.omega2)
        y = y + np.take_along_axis(v, np.broadcast_to(design.cells, y.shape), axis=2)
    return y


def fit_replicates(y: np.ndarray, design: MixedDesign,
                   random: str = stats.DEFAULT_MIXED_RANDOM) -> reml.StudyFits:
    """The report's REML fit (:func:`analysis.reml.fit_studies`) of every simulated study.

    Parameters
    ----------
    y : numpy.ndarray
        (replicates, n, 2k) outcomes of studies with ``design``.
    design : MixedDesign
    random : str
        The random structure (:data:`analysis.stats.MIXED_RANDOM`).

    Returns
    -------
    analysis.reml.StudyFits
    """
    R, n, _ = y.shape
    member = reml.balanced_stats(y, design.X, design.cells, 2, design.names, design.within())
    return reml.fit_studies(member, np.arange(R * n).reshape(R, n), random=random)


def mixed_p(y: np.ndarray, design: MixedDesign,
            inference: str = stats.DEFAULT_MIXED_INFERENCE,
            random: str = stats.DEFAULT_MIXED_RANDOM) -> np.ndarray:
    """Two-sided p-values of the assisted effect for every replicate, by the report's model and
    inference (:func:`analysis.stats.mixed_model`): the t on the model's within-participant
    degrees of freedom (``N - n - 2`` for ``participant``: the assisted effect and practice vary
    within participants; ``2n - n - 2`` cells for ``participant_condition``), the t on
    Satterthwaite's degrees of freedom or the Wald z."""
    fits = fit_replicates(y, design, random)
    ratio = np.abs(fits.beta[:, 1] / fits.se[:, 1])
    if inference == "wald_z":
        return 2.0 * sps.norm.sf(ratio)
    df = fits.df_satterthwaite[:, 1] if inference == "satterthwaite_t" else fits.df
    return np.where(df >= 1, 2.0 * sps.t.sf(ratio, np.maximum(df, 1)), np.nan)


def check_mixed(pilot: MixedPilot, effect: float, design: MixedDesign, rng: np.random.Generator,
                replicates: int = 3) -> dict[str, float]:
    """The vectorised fit against :func:`analysis.stats.mixed_model` itself on a few simulated
    studies: the largest absolute differences of the estimate and of p."""
    y = simulate_mixed(pilot, effect, design, replicates, rng)
    beta = fit_replicates(y, design, pilot.random).beta
    p_fast = mixed_p(y, design, random=pilot.random)
    d_b, d_p = 0.0, 0.0
    for r in range(replicates):
        df = design.frame.assign(completion_time_s=y[r].ravel())
        row = stats.mixed_model(df, outcome=_MIXED_OUTCOME, comparisons=[PRIMARY_COMPARISON],
                                random=pilot.random).iloc[0]
        d_b = max(d_b, abs(float(row["mean_diff"]) - beta[r, 1]))
        d_p = max(d_p, abs(float(row["p"]) - p_fast[r]))
    return {"replicates": replicates, "max_abs_diff_estimate": d_b, "max_abs_diff_p": d_p}


# -- tables ---------------------------------------------------------------------------------------

def wilcoxon_floor(ns: Sequence[int], alpha: float = 0.05) -> pd.DataFrame:
    """Per n, the smallest two-sided p of the exact Wilcoxon signed-rank test (2 / 2^n, no ties
    or zeros) and whether it can reach p < alpha at all."""
    ns = [int(n) for n in ns]
    floor = [stats.wilcoxon_min_p(n) for n in ns]
    return pd.DataFrame({"n": ns, "min_p": floor, "can_reach_alpha": [f < alpha for f in floor],
                         "alpha": alpha})


def smallest_n(table: pd.DataFrame, targets: Sequence[float] = TARGETS) -> pd.DataFrame:
    """Per outcome, model, trials, effect source and correction: the smallest n of the grid whose
    power (point estimate) reaches each target; NaN where none does."""
    keys = ["outcome", "model", "trials_per_condition", "effect_source", "correction", "effect"]
    rows = []
    for key, g in table.groupby(keys, sort=False):
        row = dict(zip(keys, key))
        g = g.sort_values("n")
        for t in targets:
            hit = g[g["power"] >= t]
            row[f"n_for_{round(t * 100)}"] = int(hit["n"].iloc[0]) if len(hit) else np.nan
        row["max_n"] = int(g["n"].max())
        row["power_at_max_n"] = float(g["power"].iloc[-1])
        rows.append(row)
    return pd.DataFrame(rows)


def _rows(outcome, model, ns_or_n, tpc, effect, source, correction, hits, replicates, seed):
    power, low, high = power_ci(hits, replicates)
    return [dict(outcome=outcome, model=model, n=int(n), trials_per_condition=int(tpc),
                 effect=float(effect), effect_source=source, correction=correction,
                 power=float(pw), power_ci_low=float(lo), power_ci_high=float(hi),
                 replicates=int(replicates), seed=int(seed))
            for n, pw, lo, hi in zip(np.atleast_1d(ns_or_n), np.atleast_1d(power),
                                     np.atleast_1d(low), np.atleast_1d(high))]


# -- the whole analysis ---------------------------------------------------------------------------

# -- what the figures rest on -------------------------------------------------------------------

#: A pilot of fewer participants than this is called small beside its figures.
SMALL_PILOT = 10


@dataclass(frozen=True)
class OutcomeBasis:
    """What one outcome's headline figure (the smallest n for 80% at the pilot's estimate,
    paired t with Holm) rests on.

    Attributes
    ----------
    outcome : str
    pilot_n : int
        Participants with both conditions in the pilot.
    d_z, d_z_ci_low, d_z_ci_high : float
        The pilot's d_z and its 95% CI (noncentral t: the SD's uncertainty counted).
    d_z_bound : float
        The CI's bound nearer zero (0 where it crosses zero).
    n_for_80 : int or None
        Smallest n of the grid with 80% simulated power at the pilot's estimate (None: not
        reached).
    power_n : int
        The n at which ``power_at_bound`` is given (``n_for_80``, else the grid's largest).
    power_at_bound : float
        The paired t-test's exact power at ``d_z_bound`` and ``power_n`` (uncorrected; under
        Holm at most this; alpha where the CI crosses zero).
    model_output : bool
        The outcome's values are the synthetic NASA-TLX response model's output, not
        measurements.
    """

    outcome: str
    pilot_n: int
    d_z: float
    d_z_ci_low: float
    d_z_ci_high: float
    d_z_bound: float
    n_for_80: Optional[int]
    power_n: int
    power_at_bound: float
    model_output: bool


@dataclass(frozen=True)
class PilotBasis:
    """What the power figures rest on: the pilot's size, who its participants are, and per
    outcome :class:`OutcomeBasis`.

    Attributes
    ----------
    participants : int
        Participants in the pilot.
    synthetic_participants : int
        How many of them are synthetic (runs of the simulated operator).
    small : bool
        Fewer than :data:`SMALL_PILOT` participants.
    outcomes : tuple of OutcomeBasis
    """

    participants: int
    synthetic_participants: int
    small: bool
    outcomes: tuple

    @property
    def warn(self) -> bool:
        """The figures need a warning beside them: a small or synthetic pilot, an outcome that is
        model output, or a d_z whose CI reaches zero."""
        return (self.small or self.synthetic_participants > 0
                or any(o.model_output or o.d_z_bound == 0 for o in self.outcomes))

    def as_dict(self) -> dict:
        return dict(participants=self.participants,
                    synthetic_participants=self.synthetic_participants, small=self.small,
                    warn=self.warn, small_pilot=SMALL_PILOT,
                    outcomes={o.outcome: dict(o.__dict__) for o in self.outcomes})


def d_z_ci(d_z: float, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """CI of a paired d_z from n pairs by inverting the noncentral t (Cumming & Finch 2001);
    an infinite bound where the inversion does not close (tiny pilots)."""
    from scipy.optimize import brentq

    if n < 2 or not np.isfinite(d_z):
        return (np.nan, np.nan)
    df, t_obs, q = n - 1, d_z * math.sqrt(n), (1 - confidence) / 2

    def solve(f, start, step):
        a, b = start, start + step
        for _ in range(60):
            if f(a) * f(b) <= 0:
                return brentq(f, min(a, b), max(a, b), xtol=1e-8)
            a, b = b, b + step
            step *= 2
        return math.copysign(math.inf, step)

    lo = solve(lambda nc: sps.nct.sf(t_obs, df, nc) - q, t_obs, -1.0)
    hi = solve(lambda nc: sps.nct.cdf(t_obs, df, nc) - q, t_obs, 1.0)
    return lo / math.sqrt(n), hi / math.sqrt(n)


def exact_paired_power(d_z: float, n: int, alpha: float = 0.05) -> float:
    """Power of the two-sided paired t-test at a true d_z with n pairs (noncentral t)."""
    df, nc = n - 1, d_z * math.sqrt(n)
    crit = sps.t.ppf(1 - alpha / 2, df)
    return float(sps.nct.sf(crit, df, nc) + sps.nct.cdf(-crit, df, nc))


def pilot_basis(pilots: dict[str, "PairedPilot"], wanted: Sequence[str], smallest: pd.DataFrame,
                trials: pd.DataFrame, tlx: pd.DataFrame | None, ns: Sequence[int],
                alpha: float) -> PilotBasis:
    """:class:`PilotBasis` of a power analysis (the pilot's tables and its smallest-n table)."""
    from .schema import parse_flags

    people = sorted(set().union(*(set(p.diffs.index) for p in pilots.values())))
    syn = (parse_flags(trials["synthetic"]).eq(True).groupby(trials["participant"]).all()
           if "synthetic" in trials.columns and len(trials) else pd.Series(dtype=bool))
    n_syn = int(syn.reindex(people).fillna(False).astype(bool).sum())
    model_tlx = False
    if tlx is not None and len(tlx):
        col = "model_output" if "model_output" in tlx.columns else "synthetic"
        model_tlx = bool(parse_flags(tlx[col]).eq(True).any()) if col in tlx.columns else False
    out = []
    for m in wanted:
        p = pilots[m]
        lo, hi = d_z_ci(p.d_z, p.n)
        bound = ci_bound_nearer_zero(lo, hi)
        row = smallest[(smallest["outcome"] == m) & (smallest["model"] == "paired_t")
                       & (smallest["correction"] == "holm")
                       & (smallest["effect_source"] == "pilot")]
        n80 = row["n_for_80"].iloc[0] if len(row) else np.nan
        n80 = None if not np.isfinite(n80) else int(n80)
        at = n80 if n80 is not None else int(max(ns))
        out.append(OutcomeBasis(outcome=m, pilot_n=p.n, d_z=float(p.d_z), d_z_ci_low=float(lo),
                                d_z_ci_high=float(hi), d_z_bound=float(bound), n_for_80=n80,
                                power_n=at, power_at_bound=exact_paired_power(bound, at, alpha),
                                model_output=bool(model_tlx and m in tlx.columns)))
    return PilotBasis(participants=len(people), synthetic_participants=n_syn,
                      small=len(people) < SMALL_PILOT, outcomes=tuple(out))


def _fmt(x: float, d: int = 2) -> str:
    return "unbounded" if not np.isfinite(x) else f"{x:.{d}f}"


def basis_notes(basis: PilotBasis, alpha: float) -> list[str]:
    """:class:`PilotBasis` as sentences (the first of the section's notes)."""
    lead = (f"What the figures rest on: a pilot of {basis.participants} participant"
            f"{'' if basis.participants == 1 else 's'}"
            + (f" (fewer than {SMALL_PILOT}: its estimates, the SD's included, are very uncertain, "
               "and a sample size from them is a rough guide, not a plan)" if basis.small else "")
            + ".")
    if basis.synthetic_participants:
        lead += (" Every participant of the pilot is"
                 if basis.synthetic_participants == basis.participants
                 else f" {basis.synthetic_participants} of its participants are") + (
            " synthetic: their trials are runs of the simulated operator, so the effect is the "
            "simulation's.")
    notes = [lead]
    for o in basis.outcomes:
        label = units.measure_label(o.outcome)
        head = (f"80% power at n = {o.n_for_80}" if o.n_for_80 is not None
                else f"80% power not reached up to n = {o.power_n}")
        text = (f"{label}: {head} (paired t, Holm) at the pilot's d_z = {_fmt(o.d_z)} from "
                f"{o.pilot_n} pairs, whose 95% CI is [{_fmt(o.d_z_ci_low)}, "
                f"{_fmt(o.d_z_ci_high)}]; at its bound nearer zero ({_fmt(o.d_z_bound)}) the power "
                f"at n = {o.power_n} is {o.power_at_bound:.2f}"
                + (f" (the CI reaches zero: power there is alpha, {alpha:g})" if o.d_z_bound == 0
                   else "")
                + ".")
        if o.model_output:
            text += (" Its values are the output of the synthetic NASA-TLX response model, not "
                     "measurements: the power is that of the model's difference.")
        notes.append(text)
    return notes


@dataclass
class PowerResult:
    """What :func:`power_study` found.

    Attributes
    ----------
    table : pandas.DataFrame
        The power table (:data:`POWER_COLUMNS`).
    smallest : pandas.DataFrame
        :func:`smallest_n` of the table.
    wilcoxon : pandas.DataFrame
        :func:`wilcoxon_floor` over the paired grid.
    pilot : dict
        What was fitted (per outcome, the correlation, the mixed model) and the settings.
    notes : list of str
        What the figures rest on (from ``basis``), what the simulation assumes and what cannot
        work.
    basis : PilotBasis
        What the figures rest on, as data (the pilot's size, its d_z's CIs and the power at their
        bounds, synthetic participants and model-output outcomes).
    """

    table: pd.DataFrame
    smallest: pd.DataFrame
    wilcoxon: pd.DataFrame
    pilot: dict
    notes: list
    basis: Optional[PilotBasis] = None


def effects_for(pilot_est: float, ci_low: float, ci_high: float, given: Optional[float]) -> dict:
    """effect_source -> effect: the pilot estimate, the CI bound nearer zero, and the given
    effect when there is one."""
    out = {"pilot": pilot_est, "ci_bound": ci_bound_nearer_zero(ci_low, ci_high)}
    if given is not None:
        out["given"] = given
    return out


def given_effects(effect: Optional[Effect], pilots: dict[str, PairedPilot],
                  outcomes: list[str]) -> dict[str, float]:
    """The given effect in each reported outcome's unit.

    Raises
    ------
    PowerInputError
        An effect in units with more than one outcome, or one whose sign differs from the
        pilot's estimate.
    """
    if effect is None:
        return {}
    if not effect.percent and len(outcomes) > 1:
        raise PowerInputError(f"effect={effect.text} is in one outcome's unit but outcomes are "
                              f"{', '.join(outcomes)}: name one (outcomes=[{outcomes[0]}]) or give "
                              "a percentage (effect=-10%)")
    out = {}
    for m in outcomes:
        value = effect.resolve(pilots[m].reference_mean)
        est = pilots[m].estimate
        if est != 0 and math.copysign(1, value) != math.copysign(1, est):
            raise PowerInputError(f"effect={effect.text} is invalid: its sign differs from the "
                                  f"pilot's {m} estimate ({est:+.3g}); give an effect in the "
                                  "pilot's direction")
        out[m] = value
    return out


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), *[int(k) for k in key]])


def _paired_stage(pilots, corr, source, effects, ns, replicates, seed, alpha, stage_no, progress):
    """Rows of one effect source for every reported outcome (the others at their pilot
    estimate), each n drawn jointly for the whole primary family."""
    names = list(pilots)
    means = [effects.get(m, pilots[m].estimate) for m in names]
    sds = [pilots[m].sd for m in names]
    rows = []
    for i, n in enumerate(ns):
        hits = paired_power(means, sds, corr, n, replicates, _rng(seed, stage_no, n), alpha)
        for j, m in enumerate(names):
            if m not in effects:
                continue
            for corr_name in ("none", "holm"):
                rows += _rows(m, "paired_t", n, pilots[m].trials_per_condition, effects[m], source,
                              corr_name, hits[corr_name][j], replicates, seed)
        if progress:
            progress(f"paired t ({source})", i + 1, len(ns))
    return rows


def _mixed_stage(pilot, source, effect, ns, trials, replicates, seed, alpha, stage_no, progress):
    rows, cells = [], [(n, k) for k in trials for n in ns]
    for i, (n, k) in enumerate(cells):
        design = mixed_design(n, k, pilot.n_fam)
        y = simulate_mixed(pilot, effect, design, replicates, _rng(seed, stage_no, n, k))
        hits = int((np.nan_to_num(mixed_p(y, design, random=pilot.random), nan=1.0) < alpha).sum())
        rows += _rows(_MIXED_OUTCOME, "mixedlm", n, k, effect, source, "none", hits, replicates,
                      seed)
        if progress:
            progress(f"mixed model ({source})", i + 1, len(cells))
    return rows


def power_study(trials: pd.DataFrame, tlx: pd.DataFrame | None, *, phase: str | None = "test",
                outcomes: Sequence[str] | None = None, ns: Sequence[int] = DEFAULT_N,
                replicates: int = 5000, mixed: bool = True,
                mixed_ns: Sequence[int] = DEFAULT_MIXED_N,
                trials_per_condition: Sequence[int] = DEFAULT_TRIALS, mixed_replicates: int = 200,
                effect=None, alpha: float = 0.05, seed: int = 0,
                progress: Optional[Callable[[str, int, int], None]] = None,
                comparison: str = PRIMARY_COMPARISON,
                random: str = stats.DEFAULT_MIXED_RANDOM) -> PowerResult:
    """Power of the report's primary analysis for new studies simulated from a pilot.

    Parameters
    ----------
    trials, tlx : pandas.DataFrame
        The pilot's validated tidy tables (``tlx`` may be None: no WWL).
    phase : str or None
        The trials the report analyses (``test``; None: every phase).
    outcomes : sequence of str, optional
        Primary outcomes to report (default: those the pilot has).
    ns : sequence of int
        Participant counts of the paired simulation.
    replicates : int
        Simulated studies per n (paired).
    mixed : bool
        Also simulate the mixed model (completion time only, as the report fits it).
    mixed_ns, trials_per_condition : sequence of int
        The mixed model's grid.
    mixed_replicates : int
        Simulated studies per grid cell (mixed model).
    effect : str, Effect or None
        A smallest effect of interest (``-5``: the outcome's unit; ``-10%``: of the unassisted
        mean), simulated besides the pilot estimate and the CI bound nearer zero.
    alpha : float
    seed : int
        Every cell's generator derives from it (reproducible, independent of the grid's order).
    progress : callable, optional
        ``progress(stage, k, n)`` after each step of a stage.
    comparison : str
        The condition compared with unassisted (the report's primary comparison, ``assisted``,
        by default; ``study calibrate`` predicts the power of other conditions too).
    random : str
        The mixed model's random structure (:data:`analysis.stats.MIXED_RANDOM`; the report's
        by default).

    Returns
    -------
    PowerResult

    Raises
    ------
    PowerInputError
        Bad input (see :func:`check_grid`, :func:`paired_pilots`, :func:`check_outcomes`,
        :func:`given_effects`).
    """
    check_grid(ns, replicates, mixed_ns, trials_per_condition, mixed_replicates, alpha)
    effect = effect if isinstance(effect, Effect) or effect is None else parse_effect(effect)
    pilots = paired_pilots(trials, tlx, phase=phase, comparison=comparison)
    wanted = check_outcomes(outcomes, pilots)
    given = given_effects(effect, pilots, wanted)
    corr, corr_note = pilot_correlation(pilots)
    mp = (mixed_pilot(trials, phase, comparison, random=random)
          if mixed and _MIXED_OUTCOME in wanted else None)

    rows, stage_no = [], 0
    for source in EFFECT_SOURCES:
        eff = {m: effects_for(p.estimate, p.ci_low, p.ci_high, given.get(m)).get(source)
               for m, p in pilots.items() if m in wanted}
        eff = {m: v for m, v in eff.items() if v is not None}
        if eff:
            stage_no += 1
            rows += _paired_stage(pilots, corr, source, eff, list(ns), replicates, seed, alpha,
                                  stage_no, progress)
    check = None
    if mp is not None:
        for source, eff in effects_for(mp.estimate, mp.ci_low, mp.ci_high,
                                       given.get(_MIXED_OUTCOME)).items():
            stage_no += 1
            rows += _mixed_stage(mp, source, eff, list(mixed_ns), list(trials_per_condition),
                                 mixed_replicates, seed, alpha, stage_no, progress)
        check = check_mixed(mp, mp.estimate, mixed_design(min(mixed_ns), min(trials_per_condition),
                                                          mp.n_fam), _rng(seed, 999))
    table = pd.DataFrame(rows, columns=list(POWER_COLUMNS))
    pilot = _pilot_summary(pilots, wanted, corr, corr_note, mp, check, given, effect, alpha, seed,
                           phase)
    smallest = smallest_n(table)
    basis = pilot_basis(pilots, wanted, smallest, trials, tlx, ns, alpha)
    pilot["basis"] = basis.as_dict()
    return PowerResult(table, smallest, wilcoxon_floor(ns, alpha), pilot,
                       basis_notes(basis, alpha) + assumption_notes(pilots, mp, alpha), basis)


def check_grid(ns, replicates, mixed_ns, trials_per_condition, mixed_replicates, alpha) -> None:
    """One-line errors for a grid or count no simulation can use.

    Raises
    ------
    PowerInputError
    """
    for key, values, low in (("n", ns, 2), ("mixed_n", mixed_ns, 2),
                             ("trials", trials_per_condition, 1)):
        values = list(values)
        if not values:
            raise PowerInputError(f"{key}=[] is invalid: at least one value")
        bad = [v for v in values if int(v) != v or v < low]
        if bad:
            raise PowerInputError(f"{key}={values} is invalid: every value must be an integer "
                                  f">= {low} ({bad[0]} is not)")
    for key, value in (("replicates", replicates), ("mixed_replicates", mixed_replicates)):
        if int(value) != value or value < 1:
            raise PowerInputError(f"{key}={value} is invalid: must be a positive integer")
    if not 0 < alpha < 1:
        raise PowerInputError(f"alpha={alpha} is invalid: must be in (0, 1)")


def _pilot_summary(pilots, wanted, corr, corr_note, mp, check, given, effect, alpha, seed, phase):
    out = {"alpha": alpha, "seed": seed, "phase": phase or "all",
           "primary_family": list(pilots), "outcomes": wanted,
           "correlation": corr, "correlation_note": corr_note,
           "effect": effect.text if effect is not None else None, "given_effects": given,
           "paired": {m: dict(n=p.n, reference_mean=p.reference_mean, estimate=p.estimate,
                              ci_low=p.ci_low, ci_high=p.ci_high, sd=p.sd, d_z=p.d_z, p=p.p,
                              ci_bound=ci_bound_nearer_zero(p.ci_low, p.ci_high),
                              trials_per_condition=p.trials_per_condition)
                      for m, p in pilots.items()}}
    if mp is not None:
        out["mixed"] = dict(mp.__dict__, ci_bound=ci_bound_nearer_zero(mp.ci_low, mp.ci_high),
                            check=check)
    return out


def assumption_notes(pilots: dict[str, PairedPilot], mp: Optional[MixedPilot],
                     alpha: float) -> list:
    """What the simulation assumes, and what it cannot show, as sentences."""
    notes = [
        "Differences are drawn from a normal distribution with the pilot's mean difference and SD "
        "(the SD taken as known, though a small pilot estimates it poorly); a participant mean "
        "averages as many test trials as in the pilot.",
        f"With a CI that crosses zero the bound nearer zero is 0 and the power there is alpha "
        f"({alpha:g}) by construction (under Holm, at most alpha).",
    ]
    if len(pilots) == 1:
        notes.append("The pilot has one primary outcome, so Holm over the primary family changes "
                     "nothing.")
    else:
        notes.append("Holm over the primary family: both outcomes are drawn jointly per simulated "
                     "study (with the pilot's correlation of the participants' differences) and "
                     "Holm is applied to their two p-values; an outcome not varied by the effect "
                     "source stays at its pilot estimate.")
    if mp is not None:
        cell = mp.random == "participant_condition"
        notes.append("Mixed model: every trial succeeds; orders alternate between participants; "
                     "the pilot's variance components "
                     + ("(participant, participant x condition, residual) " if cell else
                        "(participant, residual) ")
                     + "are taken as known. Its p is the report's: the t on the degrees of "
                     "freedom of the " + ("participant x condition cells" if cell else "trials")
                     + " (a Wald z is anticonservative with few participants: docs/calibrate.md).")
    return notes
