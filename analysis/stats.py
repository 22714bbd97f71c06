"""Statistical tests for small within-subject studies: each test one function, one tidy row out.

Every function returns a DataFrame with exactly the statistics columns of docs/design.md
(``schema.STATISTICS_COLUMNS``) followed by ``comparison`` and ``note``, one row per test, as
pingouin does. Differences are always ``comparison - reference`` (assisted minus unassisted), so a
negative ``mean_diff`` on completion time means assistance made trials shorter. ``mean_assisted``
holds the mean of the comparison condition named in ``comparison``.

Inputs are one value per participant per condition (see :mod:`analysis.units`): paired arrays of
equal length, in participant order. Nothing here drops or reorders data silently; degenerate input
(too few pairs, no variance) gives a row of NaNs with a note rather than an exception.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats as sps

from . import reml
from .reml import RANDOM_EFFECTS, check_random
from .formatting import format_df, format_number, format_p
from .schema import PRIMARY_COMPARISON, REFERENCE, STATISTICS_COLUMNS, STATISTICS_EXTRA_COLUMNS

#: Which degrees of freedom a row's statistic used, and why Satterthwaite's could not be:
#: ``df_method`` is ``n_minus_1`` (paired t-test), ``containment`` (the mixed model's t on the
#: degrees of freedom of the level that contains the condition effect), ``satterthwaite``,
#: ``wald_z`` (no df) or empty (a test without df, or a mixed model not fitted);
#: ``df_fallback_reason`` says why the containment df stands in where Satterthwaite's were asked
#: for (:data:`analysis.reml.SATTERTHWAITE_FALLBACK`), empty otherwise.
DF_COLUMNS: tuple[str, ...] = ("df_method", "df_fallback_reason")
ALL_COLUMNS = STATISTICS_COLUMNS + STATISTICS_EXTRA_COLUMNS + DF_COLUMNS
#: The text columns of the statistics table.
TEXT_COLUMNS: tuple[str, ...] = ("outcome", "family", "test", "effect_name", "comparison", "note",
                                 *DF_COLUMNS)
#: ``df_method`` values.
DF_METHODS: tuple[str, ...] = ("n_minus_1", "containment", "satterthwaite", "wald_z", "")


def empty_statistics() -> pd.DataFrame:
    """A statistics table with no rows and every column (:data:`ALL_COLUMNS`)."""
    return pd.DataFrame({c: pd.Series(dtype="str" if c in TEXT_COLUMNS else "float64")
                         for c in ALL_COLUMNS})
#: Wilcoxon p-values: up to EXACT_MAX_N non-zero differences, exact. Without ties, scipy's exact
#: null distribution (zeros dropped); with tied differences, the exact null distribution of the
#: signed-rank sum given the tied (average) ranks, the conditional test that a full permutation of
#: signs computes, here by convolution (:func:`signed_rank_exact_p`). Beyond EXACT_MAX_N, scipy's
#: normal approximation with tie and continuity corrections. The row's note names the method.
EXACT_MAX_N = 50


def _row(**kw) -> dict:
    row = {c: np.nan for c in ALL_COLUMNS}
    row.update({c: "" for c in TEXT_COLUMNS})
    row.update(kw)
    return row


def _frame(rows: list[dict]) -> pd.DataFrame:
    if not rows:
        return empty_statistics()
    df = pd.DataFrame(rows, columns=list(ALL_COLUMNS))
    df["n"] = df["n"].astype("int64")
    for c in ("mean_unassisted", "mean_assisted", "mean_diff", "ci_low", "ci_high", "statistic",
              "df", "p", "p_holm", "effect_size"):
        df[c] = df[c].astype("float64")
    return df


def _pairs(reference, comparison) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(reference, dtype=float).ravel()
    b = np.asarray(comparison, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples differ in length: {a.size} reference, "
                         f"{b.size} comparison")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("paired samples contain NaN or infinite values; exclude incomplete pairs "
                         "first (analysis.units.paired) so the exclusion is recorded")
    return a, b


#: Differences are rounded to this many decimals before ranking, zero and tie detection, and the
#: "all differences equal" checks, so that floating-point noise (65.5 - 48.8 vs 57.9 - 41.2) neither
#: breaks a tie nor invents variance. 1e-9 is far below any resolution of the data (s, 0-100, 0-1).
DIFF_DECIMALS = 9


def _clean(d: np.ndarray) -> np.ndarray:
    return np.round(d, DIFF_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0


def _comparison_label(comparison: str, reference: str) -> str:
    return f"{comparison} - {reference}"


def paired_ttest(unassisted, assisted, *, outcome: str = "", family: str = "secondary",
                 comparison: str = PRIMARY_COMPARISON, reference: str = REFERENCE,
                 confidence: float = 0.95) -> pd.DataFrame:
    """Paired t-test on diff = assisted - unassisted: mean difference with its CI, t(df = n - 1),
    exact two-sided p, and d_z = mean(diff) / SD(diff) (= t / sqrt(n); not pingouin's paired
    ``cohen-d``, which divides by the average SD of the conditions)."""
    a, b = _pairs(unassisted, assisted)
    n = a.size
    base = dict(outcome=outcome, family=family, test="paired_t", n=n, effect_name="d_z",
                comparison=_comparison_label(comparison, reference))
    if n == 0:
        return _frame([_row(**base, note="no complete pairs")])
    d = b - a
    base.update(mean_unassisted=a.mean(), mean_assisted=b.mean(), mean_diff=d.mean())
    if n < 2:
        return _frame([_row(**base, note="n < 2: no test")])
    sd = d.std(ddof=1)
    if np.ptp(_clean(d)) == 0:
        return _frame([_row(**base, df=n - 1, df_method="n_minus_1",
                            note="all differences are equal: t is undefined")])
    se = sd / math.sqrt(n)
    t = d.mean() / se
    df = n - 1
    p = 2 * sps.t.sf(abs(t), df)
    q = sps.t.ppf(0.5 + confidence / 2, df)
    note = "" if confidence == 0.95 else f"{confidence:.0%} CI"
    return _frame([_row(**base, ci_low=d.mean() - q * se, ci_high=d.mean() + q * se, statistic=t,
                        df=df, df_method="n_minus_1", p=p, effect_size=d.mean() / sd, note=note)])


def rank_biserial(diff) -> float:
    """Matched-pairs rank-biserial correlation (Kerby 2014): (R+ - R-) / (R+ + R-), zero
    differences dropped, ranks of |diff| averaged over ties. +1: every difference positive."""
    d = np.asarray(diff, dtype=float)
    d = d[d != 0]
    if d.size == 0:
        return float("nan")
    r = sps.rankdata(np.abs(d))
    rp, rm = r[d > 0].sum(), r[d < 0].sum()
    return float((rp - rm) / (rp + rm))


def wilcoxon_min_p(n: int) -> float:
    """The smallest two-sided p the exact signed-rank test can give with n non-zero differences
    without ties: 2 / 2^n (0.125 at n = 4, 0.03125 at n = 6)."""
    return min(1.0, 2.0 / 2.0 ** n) if n > 0 else 1.0


def signed_rank_exact_p(diff) -> tuple[float, float]:
    """Exact two-sided p of the signed-rank test given the observed ranks (ties averaged, zeros
    dropped), and the statistic min(R+, R-). Under H0 each non-zero difference is equally likely
    positive or negative, so the null distribution of R+ is that of a sum of independent
    {0, rank} terms; doubled ranks are integers, so it is a convolution over integers. Same
    two-sided rule as scipy's permutation test: 2 x the smaller tail, at most 1."""
    d = np.asarray(diff, dtype=float)
    d = d[d != 0]
    if d.size == 0:
        return float("nan"), float("nan")
    r2 = np.rint(2 * sps.rankdata(np.abs(d))).astype(np.int64)
    dist = np.zeros(int(r2.sum()) + 1)
    dist[0] = 1.0
    for v in r2:
        new = 0.5 * dist
        new[v:] += 0.5 * dist[:-v]  # doubled ranks are >= 2
        dist = new
    obs = int(r2[d > 0].sum())
    p = min(1.0, 2.0 * min(dist[: obs + 1].sum(), dist[obs:].sum()))
    return float(p), float(min(obs, r2.sum() - obs) / 2.0)


def wilcoxon(unassisted, assisted, *, outcome: str = "", family: str = "nonparametric",
             comparison: str = PRIMARY_COMPARISON, reference: str = REFERENCE,
             alpha: float = 0.05) -> pd.DataFrame:
    """Wilcoxon signed-rank test on diff = assisted - unassisted, two-sided, zero differences
    dropped (Wilcoxon's method). ``statistic`` is scipy's min(R+, R-); the effect size is the
    matched-pairs rank-biserial correlation. The p is exact where possible (see EXACT_MAX_N); the
    note says which method was used and when n is too small for p to reach ``alpha``.
    ``mean_diff`` is the mean difference; ``ci_low``/``ci_high`` are left empty. Differences are
    rounded to DIFF_DECIMALS first, so float noise cannot break ties."""
    a, b = _pairs(unassisted, assisted)
    d = _clean(b - a)
    n = a.size
    base = dict(outcome=outcome, family=family, test="wilcoxon", n=n, effect_name="rank_biserial",
                comparison=_comparison_label(comparison, reference))
    if n:
        base.update(mean_unassisted=a.mean(), mean_assisted=b.mean(), mean_diff=d.mean())
    nz = d[d != 0]
    n_eff = nz.size
    notes = []
    if n_eff < n:
        notes.append(f"{n - n_eff} zero difference(s) dropped")
    if n_eff == 0:
        return _frame([_row(**base, note="; ".join(notes + ["no non-zero differences: no test"]))])
    ties = np.unique(np.abs(nz)).size < n_eff
    if n_eff <= EXACT_MAX_N and not ties:
        res = sps.wilcoxon(d, zero_method="wilcox", method="exact", alternative="two-sided")
        stat, p, label = float(res.statistic), float(res.pvalue), "exact"
    elif n_eff <= EXACT_MAX_N:
        p, stat = signed_rank_exact_p(d)
        label = "exact given tied ranks"
    else:
        res = sps.wilcoxon(d, zero_method="wilcox", method="asymptotic", correction=True,
                           alternative="two-sided")
        stat, p = float(res.statistic), float(res.pvalue)
        label = "normal approximation with tie and continuity corrections"
    notes.insert(0, label)
    floor = wilcoxon_min_p(n_eff)
    if floor > alpha and label.startswith("exact"):
        notes.append(f"n = {n_eff}: the smallest possible two-sided p is {floor:.4g}, so p < "
                     f"{alpha:g} cannot be reached")
    return _frame([_row(**base, statistic=stat, p=p, effect_size=rank_biserial(d),
                        note="; ".join(notes))])


def shapiro(unassisted, assisted, *, outcome: str = "", family: str = "assumption",
            comparison: str = PRIMARY_COMPARISON, reference: str = REFERENCE) -> pd.DataFrame:
    """Shapiro-Wilk test of normality on diff = assisted - unassisted (the assumption of the
    paired t-test). ``statistic`` is W. Needs n >= 3; with small n it has little power, so a large
    p is not evidence of normality."""
    a, b = _pairs(unassisted, assisted)
    d = b - a
    n = a.size
    base = dict(outcome=outcome, family=family, test="shapiro", n=n,
                comparison=_comparison_label(comparison, reference))
    if n:
        base.update(mean_unassisted=a.mean(), mean_assisted=b.mean(), mean_diff=d.mean())
    if n < 3:
        return _frame([_row(**base, note="n < 3: Shapiro-Wilk needs at least 3 differences")])
    if np.ptp(_clean(d)) == 0:
        return _frame([_row(**base, note="all differences are equal: W is undefined")])
    res = sps.shapiro(d)
    return _frame([_row(**base, statistic=float(res.statistic), p=float(res.pvalue))])


def holm(results: pd.DataFrame, by: str = "family") -> pd.DataFrame:
    """Holm's step-down correction within each family (``by``), via statsmodels ``multipletests``.
    Rows whose p is NaN keep ``p_holm`` NaN and do not count toward the family size. Returns a
    copy with ``p_holm`` filled."""
    from statsmodels.stats.multitest import multipletests

    out = results.copy()
    out["p_holm"] = np.nan
    for _, idx in out.groupby(by, sort=False).groups.items():
        p = out.loc[idx, "p"]
        ok = p.notna()
        if ok.any():
            out.loc[p[ok].index, "p_holm"] = multipletests(p[ok].to_numpy(), method="holm")[1]
    return out


def sensitivity_power(n: int, power: float = 0.8, alpha: float = 0.05) -> float:
    """Smallest |d_z| a two-sided paired t-test at ``alpha`` detects with ``power`` at n pairs
    (statsmodels TTestPower): 2.13 at n = 4, 1.16 at n = 8, 0.89 at n = 12, 0.66 at n = 20."""
    from statsmodels.stats.power import TTestPower

    if n < 2:
        return float("nan")
    return float(TTestPower().solve_power(effect_size=None, nobs=n, alpha=alpha, power=power,
                                          alternative="two-sided"))


def power_table(ns, power: float = 0.8, alpha: float = 0.05) -> pd.DataFrame:
    """``sensitivity_power`` for several n: columns n, alpha, power, min_d_z."""
    ns = [int(n) for n in ns]
    return pd.DataFrame({"n": ns, "alpha": alpha, "power": power,
                         "min_d_z": [sensitivity_power(n, power, alpha) for n in ns]})


#: Inference of the mixed model's fixed effects: ``containment_t`` (the default: t on the
#: degrees of freedom of the level that contains the condition effect,
#: :func:`analysis.reml.within_df`: for the random-intercept model the between-within df
#: N - n - p_within of the trials, for ``participant_condition`` the same count over the
#: participant x condition cells), ``satterthwaite_t`` (t on Satterthwaite's degrees of freedom,
#: :func:`analysis.reml.satterthwaite_df`, as lmerTest computes them) or ``wald_z`` (the normal
#: reference). Calibration: docs/calibrate.md (python -m study.bench.mixed_type_i).
MIXED_INFERENCE: tuple[str, ...] = ("containment_t", "satterthwaite_t", "wald_z")
DEFAULT_MIXED_INFERENCE = MIXED_INFERENCE[0]
#: Random structures of the mixed model (:data:`analysis.reml.RANDOM_EFFECTS`): ``participant``
#: (a random intercept per participant) or ``participant_condition`` (and one per participant x
#: condition cell: the condition's effect may differ between participants).
#: The default is ``participant_condition``: on planted data whose condition effect differs
#: between participants the random-intercept model rejected a true null at .17-.42 at every n
#: (python -m study.bench.mixed_type_i), and in the simulated population its 95% CI held the
#: population's effect in 78-83% of studies of 4 against 97-98% with the cell term
#: (docs/calibrate.md).
MIXED_RANDOM: tuple[str, ...] = RANDOM_EFFECTS
DEFAULT_MIXED_RANDOM = MIXED_RANDOM[1]
#: The random part of each structure, in lme4's notation (for notes and methods).
RANDOM_FORMULA = {"participant": "(1 | participant)",
                  "participant_condition": "(1 | participant) + (1 | participant:condition)"}


def between_within_df(trials: int, participants: int, within_effects: int) -> int:
    """Between-within degrees of freedom of a within-participant fixed effect: the residual
    degrees of freedom of the model with a fixed effect per participant."""
    return int(trials) - int(participants) - int(within_effects)


@dataclass
class MixedFit:
    """The report's mixed model fitted to one study's trials (:func:`mixed_fit`).

    Attributes
    ----------
    names : list of str
        The fixed effects: ``Intercept``, ``C(condition)[T.<c>]`` per non-reference condition,
        ``session_index_c`` and ``C(order)[T.<o>]`` where the data have them.
    beta, se : numpy.ndarray
        The fixed effects and their standard errors.
    sigma2, tau2, omega2 : float
        Residual, participant and participant x condition variances (omega2 0 for
        ``random="participant"``).
    df : int
        Degrees of freedom of a within-participant effect (:func:`analysis.reml.within_df`).
    df_satterthwaite : numpy.ndarray
        Satterthwaite's degrees of freedom of each fixed effect.
    formula, random : str
    trials, participants : int
    notes : list of str
        Terms dropped and variances at their boundary 0.
    satterthwaite_fallback : list of str
        Per fixed effect, why Satterthwaite's df could not be computed (empty where they were;
        :data:`analysis.reml.SATTERTHWAITE_FALLBACK`, with the variances at their boundary 0).
    """

    names: list
    beta: np.ndarray
    se: np.ndarray
    sigma2: float
    tau2: float
    omega2: float
    df: int
    df_satterthwaite: np.ndarray
    formula: str
    random: str
    trials: int
    participants: int
    notes: list
    satterthwaite_fallback: list = field(default_factory=list)

    def effect(self, name: str) -> tuple[float, float]:
        """The estimate and standard error of a fixed effect (NaN if the data lack it)."""
        if name not in self.names:
            return np.nan, np.nan
        j = self.names.index(name)
        return float(self.beta[j]), float(self.se[j])

    def effect_df(self, name: str, inference: str) -> float:
        """The degrees of freedom of a fixed effect's t by ``inference`` (NaN for wald_z)."""
        return self.effect_inference(name, inference)[0]

    def effect_inference(self, name: str, inference: str) -> tuple[float, str, str]:
        """How a fixed effect is tested by ``inference``: its degrees of freedom (NaN for
        wald_z), the ``df_method`` used (``containment``, ``satterthwaite`` or ``wald_z``) and
        the ``df_fallback_reason`` (why the containment df stands in for Satterthwaite's; empty
        where it does not)."""
        if name not in self.names:
            return np.nan, "", ""
        if inference == "wald_z":
            return np.nan, "wald_z", ""
        j = self.names.index(name)
        if inference == "satterthwaite_t":
            why = self.satterthwaite_fallback[j] if self.satterthwaite_fallback else ""
            if why:
                return float(self.df), "containment", why
            return float(self.df_satterthwaite[j]), "satterthwaite", ""
        return float(self.df), "containment", ""


def mixed_fit(trials: pd.DataFrame, *, outcome: str = "completion_time_s",
              reference: str = REFERENCE, random: str = DEFAULT_MIXED_RANDOM) -> MixedFit | str:
    """Fit the report's mixed model (see :func:`mixed_model`) to ``trials``.

    Returns
    -------
    MixedFit, or str
        The fit, or the reason it cannot be made (``not fitted: ...``).
    """
    check_random(random)
    df = trials[["participant", "condition", "session_index", "order", outcome]].dropna()
    n_groups = df["participant"].nunique()
    if reference not in set(df["condition"]) or n_groups < 2:
        return "not fitted: needs the reference condition and at least 2 participants"
    levels = [reference] + sorted(c for c in df["condition"].unique() if c != reference)
    if random == "participant_condition" and len(levels) < 2:
        return (f"not fitted: the participant x condition term needs at least two conditions, and "
                f"these trials hold only {reference}")
    names = ["Intercept"] + [f"C(condition)[T.{c}]" for c in levels[1:]]
    cols = [np.ones(len(df))] + [(df["condition"] == c).to_numpy(float) for c in levels[1:]]
    terms = [f"C(condition, Treatment({reference!r}))"]
    notes = []
    within = [False] + [True] * (len(levels) - 1)
    if df["session_index"].nunique() > 1:
        s = df["session_index"].to_numpy(float)
        cols.append(s - s.mean())
        names.append("session_index_c")
        within.append(True)
        terms.append("session_index_c")
    orders = sorted(df["order"].unique())
    if len(orders) > 1:
        for o in orders[1:]:
            cols.append((df["order"] == o).to_numpy(float))
            names.append(f"C(order)[T.{o}]")
            within.append(False)
        terms.append("C(order)")
    else:
        notes.append("order term dropped: every participant had the same order")
    X = np.column_stack(cols)
    formula = "y ~ " + " + ".join(terms) + " + " + RANDOM_FORMULA[random]
    rank = np.linalg.matrix_rank(X)
    if rank < X.shape[1]:
        return "; ".join([f"not fitted: the fixed effects are not estimable from these trials "
                          f"(the design of {formula} is singular: rank {rank} of {X.shape[1]} "
                          f"columns)"] + notes)
    groups = df["participant"].to_numpy()
    members = list(dict.fromkeys(groups))
    cell = df["condition"].map({c: k for k, c in enumerate(levels)}).to_numpy()
    y = df[outcome].to_numpy(float)
    by = [groups == m for m in members]
    stats_ = reml.member_stats([X[s] for s in by], [y[s] for s in by], names, np.array(within),
                               cells=[cell[s] for s in by], n_cells=len(levels))
    fit = reml.fit_studies(stats_, np.arange(len(members))[None, :], random=random)
    boundary = []
    if fit.gamma[0] == 0:
        boundary.append("participant variance at its boundary 0")
    if random == "participant_condition" and fit.omega[0] == 0:
        boundary.append("participant x condition variance at its boundary 0")
    notes += boundary
    sigma2 = float(fit.sigma2[0])
    fallback = [reml.SATTERTHWAITE_FALLBACK[int(k)]
                + (f" ({'; '.join(boundary)})" if boundary and k else "")
                for k in fit.satterthwaite_fallback[0]]
    return MixedFit(names=names, beta=fit.beta[0], se=fit.se[0], sigma2=sigma2,
                    tau2=float(fit.gamma[0]) * sigma2, omega2=float(fit.omega[0]) * sigma2,
                    df=int(fit.df[0]), df_satterthwaite=fit.df_satterthwaite[0], formula=formula,
                    random=random, trials=len(df), participants=n_groups, notes=notes,
                    satterthwaite_fallback=fallback)


def mixed_model(trials: pd.DataFrame, *, outcome: str = "completion_time_s",
                family: str = "sensitivity", reference: str = REFERENCE,
                comparisons: list[str] | None = None, confidence: float = 0.95,
                inference: str = DEFAULT_MIXED_INFERENCE,
                random: str = DEFAULT_MIXED_RANDOM) -> pd.DataFrame:
    """Linear mixed model on trial-level values: ``outcome ~ C(condition) + session_index +
    C(order)`` with random intercepts by ``random`` (REML, :mod:`analysis.reml`), as a
    sensitivity analysis to the paired tests. One row per non-reference condition, each from its
    own model of the trials of that condition and the reference (as the paired tests use those
    two conditions only, so that every comparison has its own participant x condition
    variance): ``mean_diff`` is the condition's fixed effect (adjusted for practice and order),
    with its CI, statistic and p by ``inference``:

    - ``containment_t`` (default): the estimate over its standard error as t on the degrees of
      freedom of the level that contains the condition effect (``df``): for
      ``random="participant"`` the between-within df (trials - participants - fixed effects that
      vary within participants, i.e. the condition effect and the practice term); for
      ``participant_condition`` the same count at the level of the participant x condition cells
      (cells - participants - the rank of the within-participant columns' cell means: n - 2 in
      a counterbalanced two-condition study with a practice term), and the CI from that t;
    - ``satterthwaite_t``: the same t on Satterthwaite's degrees of freedom
      (:func:`analysis.reml.satterthwaite_df`, as lmerTest computes them);
    - ``wald_z``: the same ratio as a Wald z against the normal, ``df`` empty.

    ``random``: ``participant_condition`` (default: a random intercept per participant and one
    per participant x condition cell, so that the condition's effect may differ between
    participants; with two conditions, a random slope for condition) or ``participant`` (a random
    intercept per participant only).

    The fit (:func:`mixed_fit`) is the REML optimum over the variance ratios (a grid, then a
    local search, each variance's boundary 0 included), the fixed effects the GLS estimates there
    with covariance ``sigma^2 (X' V^-1 X)^-1`` (as lme4 and SAS PROC MIXED report them);
    statsmodels ``MixedLM`` finds the same estimates (tests/analysis/test_mixed_model.py).
    ``n`` counts participants; the note gives trials, the model, the reference distribution and a
    variance estimated at its boundary 0. ``trials`` must hold only the trials to model (e.g.
    successful test trials) with ``participant``, ``condition``, ``session_index`` and ``order``.

    A model its data cannot estimate (too few participants, a singular design) gives rows of NaN
    with the reason in the note instead of raising.
    """
    if inference not in MIXED_INFERENCE:
        raise ValueError(f"inference={inference!r} is invalid: allowed: "
                         f"{', '.join(MIXED_INFERENCE)}")
    check_random(random)
    df = trials[["participant", "condition", "session_index", "order", outcome]].dropna()
    present = [c for c in df["condition"].unique() if c != reference]
    comparisons = comparisons if comparisons is not None else sorted(present)
    if not comparisons:
        return empty_statistics()
    n_groups = df["participant"].nunique()
    rows_base = []
    for c in comparisons:
        sub_a = df.loc[df["condition"] == reference, outcome]
        sub_b = df.loc[df["condition"] == c, outcome]
        rows_base.append(dict(outcome=outcome, family=family, test="mixedlm", n=n_groups,
                              mean_unassisted=sub_a.mean() if len(sub_a) else np.nan,
                              mean_assisted=sub_b.mean() if len(sub_b) else np.nan,
                              effect_name="", comparison=_comparison_label(c, reference)))
    rows = []
    for b, c in zip(rows_base, comparisons):
        if c not in present:
            rows.append(_row(**b, note=f"no trials in {c}"))
            continue
        fit = mixed_fit(df[df["condition"].isin([reference, c])], outcome=outcome,
                        reference=reference, random=random)
        if isinstance(fit, str):
            rows.append(_row(**b, note=fit))
            continue
        b = dict(b, n=fit.participants)
        name = f"C(condition)[T.{c}]"
        est, se = fit.effect(name)
        dof, method, why = fit.effect_inference(name, inference)
        head = f"{fit.trials} trials, {fit.participants} participants; {fit.formula}"
        level = ("between-within df" if random == "participant"
                 else "participant x condition cell df")
        ratio = est / se if se > 0 else np.nan
        kw = dict(mean_diff=est, df_method=method, df_fallback_reason=why)
        if method == "wald_z":
            q, p = sps.norm.ppf(0.5 + confidence / 2), 2 * sps.norm.sf(abs(ratio))
            rows.append(_row(**b, **kw, ci_low=est - q * se, ci_high=est + q * se, statistic=ratio,
                             p=p, note="; ".join([f"{head}; Wald z"] + fit.notes)))
            continue
        used = ("Satterthwaite df" if method == "satterthwaite" else
                level + (f" (Satterthwaite's df could not be computed: {why})" if why else ""))
        if not dof >= 1:
            why_not = (f"Satterthwaite df = {format_df(dof)}, below 1: no t"
                       if method == "satterthwaite" else
                       f"{used} = {format_df(dof)}: no degrees of freedom left for a t"
                       + (" (cells - participants - within-participant fixed effects)"
                          if random == "participant_condition" else ""))
            rows.append(_row(**b, **kw, df=dof,
                             note="; ".join([f"{head}; {why_not}, so no test"] + fit.notes)))
            continue
        q, p = sps.t.ppf(0.5 + confidence / 2, dof), 2 * sps.t.sf(abs(ratio), dof)
        rows.append(_row(**b, **kw, ci_low=est - q * se, ci_high=est + q * se, statistic=ratio,
                         df=dof, p=p, note="; ".join([f"{head}; t({format_df(dof)}), {used}"]
                                                     + fit.notes)))
    return _frame(rows)


def _fmt_p(p: float, name: str = "p") -> str:
    text = format_p(p)
    if not text:
        return f"{name} not available"
    return f"{name} {text}" if text.startswith("<") else f"{name} = {text}"


def _num(x: float, digits: int = 2) -> str:
    return format_number(x, digits) or "n/a"


#: The random part of the mixed model in words (for the APA sentence).
RANDOM_WORDS = {"participant": "random intercept per participant",
                "participant_condition": "random intercepts per participant and per "
                                         "participant x condition"}


def apa(row, label: str | None = None, unit: str | None = None, *,
        mixed_random: str | None = None) -> str:
    """An APA-style sentence with the exact numbers of one statistics row (a Series, dict or
    namedtuple). ``label``/``unit`` default to the measure's label and unit. A mixed-model row
    needs ``mixed_random``, the random structure it was fitted with (the analysis's settings,
    :class:`analysis.settings.AnalysisSettings`); its statistic is t or z by the row's
    ``df_method``. Degrees of freedom print as integers, or to two decimals when fractional."""
    from .units import measure_label, measure_unit

    r = dict(row._asdict()) if hasattr(row, "_asdict") else dict(row)
    label = label or measure_label(r["outcome"])
    unit = measure_unit(r["outcome"]) if unit is None else unit
    u = f" {unit}" if unit else ""
    comp, ref = (r.get("comparison") or f"{PRIMARY_COMPARISON} - {REFERENCE}").split(" - ")
    n = int(r["n"])
    test = r["test"]
    means = (f"M = {_num(r['mean_assisted'])}{u} {comp} vs {_num(r['mean_unassisted'])}{u} {ref}")
    holm_txt = (f", Holm-adjusted {_fmt_p(r['p_holm'], 'p')}"
                if np.isfinite(r.get("p_holm", np.nan)) else "")
    note = f" ({r['note']})" if r.get("note") else ""
    if test == "paired_t":
        if not np.isfinite(r["statistic"]):
            return f"{label}: {means}; paired t-test not available, n = {n}{note}."
        return (f"{label}: {means}, mean difference {_num(r['mean_diff'])}{u}, "
                f"95% CI [{_num(r['ci_low'])}, {_num(r['ci_high'])}], t({format_df(r['df'])}) = "
                f"{_num(r['statistic'])}, {_fmt_p(r['p'])}{holm_txt}, d_z = "
                f"{_num(r['effect_size'])}, n = {n}.")
    if test == "wilcoxon":
        if not np.isfinite(r["p"]):
            return f"{label}: Wilcoxon signed-rank test not available, n = {n}{note}."
        return (f"{label}: Wilcoxon signed-rank W = {_num(r['statistic'], 1)}, "
                f"{_fmt_p(r['p'])}{holm_txt}, rank-biserial r = {_num(r['effect_size'])}, "
                f"n = {n}{note}.")
    if test == "shapiro":
        if not np.isfinite(r["p"]):
            return f"{label}: Shapiro-Wilk on the differences not available, n = {n}{note}."
        return (f"{label}: Shapiro-Wilk on the differences W = {_num(r['statistic'], 3)}, "
                f"{_fmt_p(r['p'])}, n = {n}.")
    if test == "mixedlm":
        if mixed_random not in RANDOM_WORDS:
            raise ValueError(f"mixed_random={mixed_random!r} is invalid for a mixed-model row: "
                             f"allowed: {', '.join(RANDOM_WORDS)} (the random structure the "
                             "analysis fitted)")
        model = RANDOM_WORDS[mixed_random]
        if not np.isfinite(r["mean_diff"]):
            return f"{label} (linear mixed model, {model}): not available{note}."
        if not np.isfinite(r["p"]):
            return (f"{label} (linear mixed model, {model}): {comp} vs {ref} "
                    f"b = {_num(r['mean_diff'])}{u}, no test, {n} participants{note}.")
        ratio = (f"z = {_num(r['statistic'])}" if r.get("df_method") == "wald_z"
                 else f"t({format_df(r['df'])}) = {_num(r['statistic'])}")
        return (f"{label} (linear mixed model, {model}): {comp} vs {ref} "
                f"b = {_num(r['mean_diff'])}{u}, 95% CI [{_num(r['ci_low'])}, "
                f"{_num(r['ci_high'])}], {ratio}, {_fmt_p(r['p'])}, {n} participants{note}.")
    return f"{label}: {test} statistic = {_num(r['statistic'])}, {_fmt_p(r['p'])}, n = {n}{note}."
