"""The study's analysis plan: which tests run on which measures, in which Holm family.

One function, :func:`analyse`, turns the tidy trials and TLX tables into the statistics table, the
participant values every number came from, the exclusions, and the sensitivity power. The plan:

- every non-reference condition present is compared with ``unassisted``;
- per measure (completion time, success rate, the optional trial columns present, WWL, raw TLX
  and the six subscales): paired t-test, exact Wilcoxon signed-rank, Shapiro-Wilk on the
  differences;
- a linear mixed model on trial-level completion times (sensitivity);
- Holm correction within each family:

  ============== ==================================================================
  family         rows
  ============== ==================================================================
  primary        paired t-tests on completion_time_s and wwl, assisted - unassisted
  secondary      every other paired t-test
  nonparametric  the Wilcoxon signed-rank tests
  assumption     the Shapiro-Wilk tests
  sensitivity    the mixed-model rows
  ============== ==================================================================
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import pandas as pd

from contracts.metrics import PRIMARY_MEASURES, PRIMARY_TIME

from . import stats, units
from .schema import PRIMARY_COMPARISON, REFERENCE, TRIAL_OPTIONAL_COLUMNS
from .settings import AnalysisSettings
from .stats import empty_statistics


@dataclass
class Analysis:
    """What :func:`analyse` found. ``statistics`` has the columns of docs/design.md ("Contracts")
    (+ comparison, note);
    ``values`` is the long table of participant values (units.VALUE_COLUMNS); ``exclusions`` uses
    units.EXCLUSION_COLUMNS; ``power`` has n, alpha, power, min_d_z; ``design`` summarises counts;
    ``settings`` is what the analysis ran with (every sentence, table and caption takes it)."""

    statistics: pd.DataFrame
    values: pd.DataFrame
    exclusions: pd.DataFrame
    power: pd.DataFrame
    design: dict = field(default_factory=dict)
    settings: AnalysisSettings = field(default_factory=AnalysisSettings)


def family_of(test: str, measure: str, comparison: str,
              primary: tuple[str, ...] = PRIMARY_MEASURES) -> str:
    """The Holm family of a test (see the module table); ``primary`` are the primary outcomes."""
    if test == "paired_t":
        return ("primary" if (measure in primary and comparison == PRIMARY_COMPARISON)
                else "secondary")
    return {"wilcoxon": "nonparametric", "shapiro": "assumption",
            "mixedlm": "sensitivity"}.get(test, "secondary")


def trial_measures_present(trials: pd.DataFrame) -> list[str]:
    """completion_time_s, success_rate, and the optional trial columns that hold any value."""
    out = ["completion_time_s", "success_rate"]
    out += [c for c in TRIAL_OPTIONAL_COLUMNS if c in trials.columns and trials[c].notna().any()]
    return out


def _collapse(excl: pd.DataFrame) -> pd.DataFrame:
    """Join rows that differ only in ``measure`` (one participant lacking a condition is left out
    of every measure's pair: one row that lists the measures)."""
    if len(excl) == 0:
        return excl
    keys = [c for c in units.EXCLUSION_COLUMNS if c != "measure"]
    e = excl.astype(str)
    out = (e.groupby(keys, sort=False)["measure"].agg(lambda s: ", ".join(dict.fromkeys(s)))
           .reset_index())
    return out[list(units.EXCLUSION_COLUMNS)]


def analyse(trials: pd.DataFrame, tlx: pd.DataFrame | None = None,
            settings: AnalysisSettings | None = None, **overrides) -> Analysis:
    """Run the analysis plan on validated tidy tables (see :mod:`analysis.schema`) with
    ``settings`` (:class:`analysis.settings.AnalysisSettings`; default its defaults), any of
    whose fields ``overrides`` replaces (``analyse(t, f, mixed=False)``). ``phase=None``
    includes familiarisation trials; the primary workload outcome is the TLX form's
    (``wwl`` weighted, ``raw_tlx`` raw). Missing data never raises: it is excluded and
    recorded. The result carries the settings (``Analysis.settings``)."""
    settings = replace(settings or AnalysisSettings(), **overrides)
    phase, mixed, alpha, power = settings.phase, settings.mixed, settings.alpha, settings.power
    primary_outcomes = settings.primary_outcomes
    trials = units.add_trial_indices(trials)
    n_fam = int((trials["phase"] != phase).sum()) if phase is not None else 0
    used = trials if phase is None else trials[trials["phase"] == phase]
    conditions = units.ordered_conditions(used["condition"])
    comparisons = [c for c in conditions if c != REFERENCE]
    excl_parts = [units.trial_exclusions(trials, phase)]
    values_parts, rows = [], []

    participants = sorted(set(trials["participant"]))
    # (measure, values, participants expected to have a value)
    measures: list[tuple[str, pd.DataFrame, list]] = [(m, units.trial_values(trials, m, phase),
                                                       participants)
                                                      for m in trial_measures_present(trials)]
    if tlx is not None and len(tlx):
        forms, form_excl = units.tlx_forms(tlx)
        excl_parts.append(form_excl)
        no_tlx = sorted(set(participants) - set(forms["participant"]))
        excl_parts.append(units.exclusions_frame([dict(participant=p, measure="tlx",
                                                       reason="no NASA-TLX form") for p in no_tlx]))
        with_forms = sorted(set(forms["participant"]))  # the others are recorded above, once
        measures += [(m, units.tlx_values(forms, m, collapse=False), with_forms)
                     for m in units.tlx_measures_present(tlx)]
    else:
        excl_parts.append(units.exclusions_frame([dict(participant="(all)", measure="tlx",
                                                       reason="no NASA-TLX forms in the study")]))

    pair_excl = []
    for measure, values, expected in measures:
        values_parts.append(values)
        for comp in comparisons:
            wide, ex = units.paired(values, comp, REFERENCE, measure, participants=expected)
            pair_excl.append(ex)
            a, b = wide[REFERENCE].to_numpy(), wide[comp].to_numpy()
            kw = dict(outcome=measure, comparison=comp, reference=REFERENCE)
            rows.append(stats.paired_ttest(a, b, family=family_of("paired_t", measure, comp,
                                                                  primary_outcomes),
                                           confidence=settings.confidence, **kw))
            rows.append(stats.wilcoxon(a, b, family=family_of("wilcoxon", measure, comp),
                                       alpha=alpha, **kw))
            rows.append(stats.shapiro(a, b, family=family_of("shapiro", measure, comp), **kw))
    if mixed and comparisons:
        ok = used[used["outcome"] == "success"].copy()
        ok["order"] = ok["participant"].map(units.condition_order(trials, phase))
        rows.append(stats.mixed_model(ok, outcome="completion_time_s", comparisons=comparisons,
                                      confidence=settings.confidence,
                                      inference=settings.mixed_inference,
                                      random=settings.mixed_random))
    excl_parts.append(_collapse(pd.concat(pair_excl, ignore_index=True)) if pair_excl
                      else units.empty_exclusions())

    statistics = pd.concat(rows, ignore_index=True) if rows else empty_statistics()
    statistics = stats.holm(statistics) if len(statistics) else statistics
    values = (pd.concat(values_parts, ignore_index=True) if values_parts
              else pd.DataFrame(columns=list(units.VALUE_COLUMNS)))
    exclusions = pd.concat([e for e in excl_parts if len(e)], ignore_index=True) if any(
        len(e) for e in excl_parts) else units.empty_exclusions()

    primary = statistics[(statistics["test"] == "paired_t")
                         & (statistics["outcome"] == PRIMARY_TIME)]
    primary = (primary[primary["comparison"] == f"{PRIMARY_COMPARISON} - {REFERENCE}"]
               if len(primary) else primary)
    n_primary = int(primary["n"].iloc[0]) if len(primary) else 0
    ns = sorted({n_primary, 4, 8, 12, 20} - {0, 1})
    power_df = stats.power_table(ns, power=power, alpha=alpha)
    power_df["this_study"] = power_df["n"] == n_primary

    design = dict(
        participants=len(participants),
        conditions=conditions,
        comparisons=comparisons,
        phase=phase,
        familiarisation_excluded=n_fam,
        trials_used=int((used["outcome"] == "success").sum()),
        trials_total=int(len(trials)),
        outcomes=used["outcome"].value_counts().to_dict(),
        orders=units.condition_order(trials, phase).value_counts().to_dict(),
        n_primary=n_primary,
        tlx_forms=0 if tlx is None else int(len(tlx)),
    )
    return Analysis(statistics=statistics, values=values, exclusions=exclusions, power=power_df,
                    design=design, settings=settings)
