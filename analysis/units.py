"""The unit of analysis: one value per participant per condition, and the record of what was
left out.

Treating trials as independent observations is pseudoreplication, so every test and table works on
participant means. This module is the only place that reduces trials and forms to those means; it
says, row by row in an exclusions table, what it left out and why (an aborted or failed trial, a
participant without one of the two conditions, a participant without a TLX form). Familiarisation
trials are left out by design (``phase="test"``), which the report states once rather than
per trial.

Which trials feed which measure:

=============================  ==================================  ==========================
measure                        trials used                         per participant
=============================  ==================================  ==========================
completion_time_s              successful test trials              mean, s
path_length_m                  successful test trials              mean, m
grasp_orientation_error_rad    successful test trials              mean, rad
drops, regrasps                successful and failed test trials   mean count per trial
success_rate                   successful and failed test trials   successes / trials, 0-1
=============================  ==================================  ==========================

Aborted trials (experimenter, device, crash) say nothing about the condition, so no measure uses
them. TLX measures (``wwl``, ``raw_tlx`` and the six subscales) are the mean over a participant's
forms in that condition (usually one).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .schema import CONDITIONS, REFERENCE, TLX_SCALES, tlx_form_of

#: Columns of a long table of participant values.
VALUE_COLUMNS: tuple[str, ...] = ("participant", "condition", "measure", "value", "n")
#: Columns of an exclusions table. ``measure`` is ``all`` when a row is left out of everything.
EXCLUSION_COLUMNS: tuple[str, ...] = ("participant", "condition", "block", "trial", "attempt",
                                      "measure", "reason")

#: measure -> (label, unit for text, which trials: "success" or "completed")
TRIAL_MEASURES: dict[str, tuple[str, str, str]] = {
    "completion_time_s": ("Completion time", "s", "success"),
    "success_rate": ("Success rate", "", "completed"),
    "drops": ("Drops per trial", "", "completed"),
    "regrasps": ("Regrasps per trial", "", "completed"),
    "grasp_orientation_error_rad": ("Grasp orientation error", "rad", "success"),
    "path_length_m": ("Path length", "m", "success"),
}
TLX_MEASURES: dict[str, tuple[str, str]] = {
    "wwl": ("NASA-TLX weighted workload (WWL)", ""),
    "raw_tlx": ("Raw TLX", ""),
    **{s: (f"TLX {s}", "") for s in TLX_SCALES},
}


def measure_label(measure: str) -> str:
    if measure in TRIAL_MEASURES:
        return TRIAL_MEASURES[measure][0]
    if measure in TLX_MEASURES:
        return TLX_MEASURES[measure][0]
    return measure


def measure_unit(measure: str) -> str:
    if measure in TRIAL_MEASURES:
        return TRIAL_MEASURES[measure][1]
    return TLX_MEASURES.get(measure, ("", ""))[1]


def empty_exclusions() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype="object") for c in EXCLUSION_COLUMNS})


def exclusions_frame(rows: list[dict]) -> pd.DataFrame:
    """Rows (dicts with any of EXCLUSION_COLUMNS) as an exclusions table; absent fields are
    empty."""
    if not rows:
        return empty_exclusions()
    return pd.DataFrame([{c: r.get(c, "") for c in EXCLUSION_COLUMNS} for r in rows],
                        columns=list(EXCLUSION_COLUMNS)).astype(object)


def ordered_conditions(present) -> list[str]:
    """Conditions in the order of CONDITIONS, unknown names (there should be none) last."""
    present = list(dict.fromkeys(present))
    return [c for c in CONDITIONS if c in present] + [c for c in present if c not in CONDITIONS]


def add_trial_indices(trials: pd.DataFrame) -> pd.DataFrame:
    """Add ``session_index`` (1-based position of the row in the participant's whole sequence of
    attempts, all phases, ordered by session, block, trial, attempt) and ``condition_index`` (the
    same within participant x condition). The first captures practice for the mixed model; the
    second is the x axis of learning curves."""
    df = trials.copy()
    order = df.sort_values(["participant", "session", "block", "trial", "attempt"],
                           kind="stable").index
    df["session_index"] = 0
    df.loc[order, "session_index"] = df.loc[order].groupby("participant").cumcount().to_numpy() + 1
    df["condition_index"] = 0
    df.loc[order, "condition_index"] = (df.loc[order].groupby(["participant", "condition"])
                                        .cumcount().to_numpy() + 1)
    return df


def condition_order(trials: pd.DataFrame, phase: str | None = "test") -> pd.Series:
    """Each participant's order of conditions (first appearance among ``phase`` trials), as text
    like ``"unassisted>assisted"``: the counterbalancing group."""
    df = trials if phase is None else trials[trials["phase"] == phase]
    df = df.sort_values(["participant", "session", "block", "trial", "attempt"], kind="stable")
    return (df.groupby("participant", sort=True)["condition"]
            .agg(lambda s: ">".join(dict.fromkeys(s))))


def trial_exclusions(trials: pd.DataFrame, phase: str | None = "test") -> pd.DataFrame:
    """The test trials no measure uses (aborted) and those only some use (failed), with reasons."""
    df = trials if phase is None else trials[trials["phase"] == phase]
    rows = []
    for r in df[df["outcome"] != "success"].itertuples(index=False):
        measure = "all" if r.outcome == "aborted" else "completion_time_s and per-success measures"
        rows.append(dict(participant=r.participant, condition=r.condition, block=r.block,
                         trial=r.trial, attempt=r.attempt, measure=measure,
                         reason=f"{r.outcome}: {r.reason}"))
    return exclusions_frame(rows)


def trial_values(trials: pd.DataFrame, measure: str = "completion_time_s",
                 phase: str | None = "test") -> pd.DataFrame:
    """Participant x condition values of a trial measure (see the module table), long form with
    VALUE_COLUMNS. ``phase=None`` uses every phase."""
    if measure not in TRIAL_MEASURES:
        raise ValueError(f"unknown trial measure {measure!r}; known: {', '.join(TRIAL_MEASURES)}")
    df = trials if phase is None else trials[trials["phase"] == phase]
    use = TRIAL_MEASURES[measure][2]
    df = df[df["outcome"] == "success"] if use == "success" else df[df["outcome"] != "aborted"]
    if measure == "success_rate":
        v = df.assign(value=(df["outcome"] == "success").astype(float))
    else:
        if measure not in df.columns:
            return pd.DataFrame(columns=list(VALUE_COLUMNS))
        v = df.assign(value=pd.to_numeric(df[measure], errors="coerce")).dropna(subset=["value"])
    g = (v.groupby(["participant", "condition"], sort=True)["value"].agg(["mean", "size"])
         .reset_index())
    out = pd.DataFrame({"participant": g["participant"], "condition": g["condition"],
                        "measure": measure, "value": g["mean"].astype(float),
                        "n": g["size"].astype("int64")})
    return out[list(VALUE_COLUMNS)]


def tlx_forms(tlx: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """One form per participant and block: identical repeated entries (double data entry) collapse
    to one; entries that disagree leave that block's forms out, with the reason recorded."""
    if tlx is None or len(tlx) == 0:
        return (pd.DataFrame(columns=["participant", "block", "condition", *TLX_MEASURES]),
                empty_exclusions())
    cols = list(TLX_SCALES) + [f"w_{s}" for s in TLX_SCALES] + ["condition"]
    if not tlx_form_of(tlx).per_scale:  # a score-only form's entries differ only in their score
        cols += [c for c in ("wwl", "raw_tlx") if c in tlx.columns]
    key = ["participant", "block"]
    distinct = tlx.drop_duplicates(subset=key + cols)
    n_versions = distinct.groupby(key, sort=False)["condition"].transform("size")
    bad = distinct[n_versions > 1]
    rows = []
    for (p, b), g in (tlx[tlx.set_index(key).index.isin(bad.set_index(key).index)]
                      .groupby(key, sort=True)):
        rows.append(dict(participant=p, condition=g["condition"].iloc[0], block=b, measure="tlx",
                         reason=f"{len(g)} entries of this form disagree (entries "
                                f"{', '.join(map(str, g['entry']))}); settle them against the "
                                "paper form"))
    forms = distinct[n_versions == 1].sort_values(key, kind="stable").reset_index(drop=True)
    return forms, exclusions_frame(rows)


def tlx_values(tlx: pd.DataFrame, measure: str = "wwl", *, collapse: bool = True) -> pd.DataFrame:
    """Participant x condition values of a TLX measure (mean over that condition's forms).
    ``collapse=False`` when ``tlx`` already went through :func:`tlx_forms`."""
    if measure not in TLX_MEASURES:
        raise ValueError(f"unknown TLX measure {measure!r}; known: {', '.join(TLX_MEASURES)}")
    forms = tlx_forms(tlx)[0] if collapse else tlx
    if len(forms) == 0:
        return pd.DataFrame(columns=list(VALUE_COLUMNS))
    g = (forms.assign(value=pd.to_numeric(forms[measure]))
         .groupby(["participant", "condition"], sort=True)["value"].agg(["mean", "size"])
         .reset_index())
    out = pd.DataFrame({"participant": g["participant"], "condition": g["condition"],
                        "measure": measure, "value": g["mean"].astype(float),
                        "n": g["size"].astype("int64")})
    return out[list(VALUE_COLUMNS)]


def paired(values: pd.DataFrame, comparison: str = "assisted", reference: str = REFERENCE,
           measure: str | None = None, participants=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Participants with a value in both conditions, wide (``participant``, reference,
    comparison), and the exclusions of those lacking one, with the reason. ``participants``: every
    participant expected, so one with no value at all is recorded too."""
    v = values if measure is None else values[values["measure"] == measure]
    measure = measure if measure is not None else (v["measure"].iloc[0] if len(v) else "")
    wide = v.pivot_table(index="participant", columns="condition", values="value", aggfunc="first")
    if participants is not None:
        wide = wide.reindex(sorted(set(wide.index) | set(participants)))
    for c in (reference, comparison):
        if c not in wide.columns:
            wide[c] = np.nan
    wide = wide[[reference, comparison]]
    rows = []
    for p, r in wide.iterrows():
        lacking = [c for c in (reference, comparison) if pd.isna(r[c])]
        if lacking:
            rows.append(dict(participant=p, condition=", ".join(lacking), measure=measure,
                             reason=f"no value in {' or '.join(lacking)}, so no pair "
                                    f"{comparison} - {reference}"))
    complete = wide.dropna().reset_index()
    complete.columns.name = None
    return complete, exclusions_frame(rows)


def tlx_measures_present(tlx: pd.DataFrame | None) -> list[str]:
    """The NASA-TLX measures (WWL, raw TLX, subscales) that a TLX table holds any value of: a
    form that records only each block's WWL, or the raw TLX without weights, has no others."""
    if tlx is None or len(tlx) == 0:
        return []
    return [m for m in TLX_MEASURES
            if m in tlx.columns and pd.to_numeric(tlx[m], errors="coerce").notna().any()]
