"""A population of participants as the calibration reads it, and studies drawn from it.

From a study's tidy tables (every participant a member of the population) this module takes,
once, what the report's primary analysis needs of each member:

- per non-reference condition and primary outcome, the member's paired difference (condition
  minus unassisted; participant means as :mod:`analysis.units` computes them: successful test
  trials for completion time, the condition's NASA-TLX forms for the workload measure of their
  form: WWL, or raw TLX for a raw form), NaN where the member has
  no pair;
- the member's counterbalancing group (its order of conditions in the test phase);
- per non-reference condition, the sufficient statistics of the report's mixed model of that
  comparison on the member's successful test trials of the condition and the reference
  (:mod:`analysis.reml`, per participant x condition cell): a column for the condition, the practice
  term and one per
  condition order (the order term, coded by level so that a study holding only some orders still
  has its order term), the outcome completion time.

A replicate study of ``n`` participants is drawn as the design assigns participants: its k-th
participant comes from counterbalancing group ``k mod g`` (the groups in the order of their
first member's ID, which is the Latin square's row order when IDs follow participant indices),
every member at most once in a study (:func:`draw_studies`). :func:`disjoint_studies` splits the
population into studies that share no member.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from . import units
from .reml import MemberStats, member_stats
from .schema import REFERENCE

MIXED_OUTCOME = "completion_time_s"


@dataclass
class Population:
    """The members of a population and what the primary analysis needs of each.

    Attributes
    ----------
    members : numpy.ndarray
        (N,) participant IDs, sorted.
    group : numpy.ndarray
        (N,) each member's counterbalancing group (an index into ``orders``).
    orders : list of str
        The groups' condition orders (``unassisted>placebo>...``).
    conditions : list of str
        The non-reference conditions of the test phase, in the report's order.
    outcomes : list of str
        The primary outcomes with values.
    differences : dict
        ``(condition, outcome)`` -> (N,) differences, condition minus unassisted (NaN: no pair).
    mixed : dict
        Condition -> the statistics per member of the mixed model of that condition against the
        reference (completion time; the condition's effect is the first column).
    """

    members: np.ndarray
    group: np.ndarray
    orders: list
    conditions: list
    outcomes: list
    differences: dict
    mixed: dict

    @property
    def size(self) -> int:
        return int(self.members.size)

    def group_sizes(self) -> np.ndarray:
        return np.bincount(self.group, minlength=len(self.orders))


def population_from_tables(trials: pd.DataFrame, tlx: pd.DataFrame | None, *,
                           phase: str = "test") -> Population:
    """The population of a study's validated tidy tables (every participant with ``phase``
    trials is a member).

    Parameters
    ----------
    trials, tlx : pandas.DataFrame
        Validated tidy tables (``tlx`` may be None: no WWL).
    phase : str
        The trials the report analyses.

    Returns
    -------
    Population
    """
    from .power import mixed_trials, primary_measures

    order = units.condition_order(trials, phase)
    members = np.array(sorted(order.index), dtype=object)
    orders = list(dict.fromkeys(order[m] for m in members))
    group = np.array([orders.index(order[m]) for m in members], dtype=np.int64)
    used = trials[trials["phase"] == phase]
    conditions = [c for c in units.ordered_conditions(used["condition"]) if c != REFERENCE]

    primary = primary_measures(tlx)
    values = {"completion_time_s": units.trial_values(trials, "completion_time_s", phase)}
    if tlx is not None and len(tlx):
        values[primary[1]] = units.tlx_values(units.tlx_forms(tlx)[0], primary[1], collapse=False)
    outcomes = [m for m in primary if m in values and len(values[m])]
    differences = {}
    for m in outcomes:
        wide = values[m].pivot_table(index="participant", columns="condition", values="value",
                                     aggfunc="first").reindex(members)
        ref = wide[REFERENCE] if REFERENCE in wide.columns else pd.Series(np.nan, index=members)
        for c in conditions:
            comp = wide[c] if c in wide.columns else pd.Series(np.nan, index=members)
            differences[(c, m)] = (comp - ref).to_numpy(float)
    ok = mixed_trials(trials, phase)
    mixed = {c: _mixed_stats(ok[ok["condition"].isin([REFERENCE, c])], members, c, orders, order)
             for c in conditions}
    return Population(members, group, orders, conditions, outcomes, differences, mixed)


def _mixed_stats(ok: pd.DataFrame, members, condition, orders, order) -> MemberStats:
    conditions = [condition]
    names = list(conditions) + ["session_index"] + [f"order[{o}]" for o in orders]
    within = np.array([True] * (len(conditions) + 1) + [False] * len(orders))
    ok = ok.dropna(subset=[MIXED_OUTCOME])
    by = dict(tuple(ok.groupby("participant", sort=False)))
    levels = [REFERENCE] + list(conditions)
    designs, outcomes, cells = [], [], []
    for p in members:
        g = by.get(p)
        if g is None:
            designs.append(np.zeros((0, len(names))))
            outcomes.append(np.zeros(0))
            cells.append(np.zeros(0, np.int64))
            continue
        cols = [(g["condition"] == c).to_numpy(float) for c in conditions]
        cols.append(g["session_index"].to_numpy(float))
        cols += [np.full(len(g), float(order[p] == o)) for o in orders]
        designs.append(np.column_stack(cols))
        outcomes.append(g[MIXED_OUTCOME].to_numpy(float))
        cells.append(g["condition"].map({c: k for k, c in enumerate(levels)}).to_numpy(np.int64))
    return member_stats(designs, outcomes, names, within, cells=cells, n_cells=len(levels))


def slot_counts(n: int, groups: int) -> np.ndarray:
    """How many of a study's ``n`` participants come from each counterbalancing group (the
    k-th participant from group ``k mod groups``)."""
    return np.bincount(np.arange(n) % groups, minlength=groups)


def largest_study(population: Population) -> int:
    """The largest n for which every group holds enough members for one study."""
    sizes = population.group_sizes()
    n = 0
    while np.all(slot_counts(n + 1, len(sizes)) <= sizes):
        n += 1
    return n


def draw_studies(population: Population, n: int, replicates: int,
                 rng: np.random.Generator) -> np.ndarray:
    """``replicates`` studies of ``n`` participants, counterbalanced as the design assigns them,
    no member twice within a study (independently across studies).

    Returns
    -------
    numpy.ndarray
        (replicates, n) member indices.

    Raises
    ------
    ValueError
        A group has fewer members than a study of ``n`` needs.
    """
    groups = len(population.orders)
    need = slot_counts(n, groups)
    sizes = population.group_sizes()
    if np.any(need > sizes):
        raise ValueError(f"n={n} needs {need.max()} members of each condition order; the "
                         f"population has {sizes.min()} in its smallest order group")
    out = np.empty((replicates, n), dtype=np.int64)
    for j in range(groups):
        if need[j] == 0:
            continue
        pool = np.flatnonzero(population.group == j)
        chosen = rng.permuted(np.tile(pool, (replicates, 1)), axis=1)[:, : need[j]]
        out[:, np.arange(n) % groups == j] = chosen
    return out


def disjoint_studies(population: Population, n: int, rng: np.random.Generator) -> np.ndarray:
    """As many counterbalanced studies of ``n`` participants as the population holds with no
    member in two of them (one random partition).

    Returns
    -------
    numpy.ndarray
        (studies, n) member indices (0 rows when not even one fits).
    """
    groups = len(population.orders)
    need = slot_counts(n, groups)
    sizes = population.group_sizes()
    with np.errstate(divide="ignore"):
        k = int(np.min(np.where(need > 0, sizes // np.maximum(need, 1), np.iinfo(np.int64).max)))
    out = np.empty((k, n), dtype=np.int64)
    for j in range(groups):
        if need[j] == 0:
            continue
        pool = rng.permutation(np.flatnonzero(population.group == j))[: k * need[j]]
        out[:, np.arange(n) % groups == j] = pool.reshape(k, need[j])
    return out
