"""Test data for the analysis tests: the seed paper's Tables III and IV, and small tidy studies
built row by row so every expected number can be worked out by hand. A plain module with a unique
name (not conftest), so tests can import its builders without clashing with other test folders."""
from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.schema import TLX_SCALES, TLX_WEIGHTS, tlx_scores

# Seed Table III (completion time, s) and Table IV (WWL): participant -> (no assistance, assisted)
SEED_TIME = {"A": (57.9, 49.6), "B": (65.5, 48.8), "C": (65.0, 57.8), "D": (65.8, 58.8)}
SEED_WWL = {"A": (54.2, 30.5), "B": (77.4, 74.0), "C": (41.2, 24.8), "D": (37.9, 23.8)}


def values_from(table: dict, measure: str) -> pd.DataFrame:
    rows = []
    for p, (u, a) in table.items():
        rows += [dict(participant=p, condition="unassisted", measure=measure, value=u, n=3),
                 dict(participant=p, condition="assisted", measure=measure, value=a, n=3)]
    return pd.DataFrame(rows)


def trial_row(participant, block, condition, trial, time, *, phase="test", outcome="success",
              reason="completed", attempt=1, study="s", **extra):
    return dict(study=study, participant=participant, session=1, block=block, phase=phase,
                condition=condition, trial=trial, attempt=attempt, peg_from=0, peg_to=3,
                outcome=outcome, reason=reason, completion_time_s=time, synthetic=False,
                trial_file=f"{participant}-{block}-{trial}.trial.zip", **extra)


def seed_trials(table: dict = SEED_TIME, familiarisation: bool = True) -> pd.DataFrame:
    """Per participant: familiarisation blocks 1-2 (slow, must be ignored), test blocks 3
    (unassisted) and 4 (assisted) with three successful trials at mean - 1, mean, mean + 1."""
    rows = []
    for p, (u, a) in table.items():
        if familiarisation:
            for b, c in ((1, "unassisted"), (2, "assisted")):
                rows += [trial_row(p, b, c, t, 200.0 + t, phase="familiarisation")
                         for t in (1, 2, 3)]
        for b, c, m in ((3, "unassisted", u), (4, "assisted", a)):
            rows += [trial_row(p, b, c, t, m + (t - 2)) for t in (1, 2, 3)]
    return pd.DataFrame(rows)


def tlx_row(participant, block, condition, ratings, weights=(5, 4, 3, 2, 1, 0), entry="1",
            study="s"):
    ratings = np.asarray(ratings, float)
    weights = np.asarray(weights, int)
    wwl, raw = tlx_scores(ratings, weights)
    return dict(study=study, participant=participant, block=block, condition=condition,
                **dict(zip(TLX_SCALES, ratings)), **dict(zip(TLX_WEIGHTS, weights)),
                wwl=float(wwl), raw_tlx=float(raw), entry=entry, synthetic=False)


def seed_tlx(participants=("A", "B", "C", "D")) -> pd.DataFrame:
    rows = []
    for i, p in enumerate(participants):
        rows.append(tlx_row(p, 3, "unassisted", [60 + 5 * i, 50, 40, 30, 55, 45]))
        rows.append(tlx_row(p, 4, "assisted",
                            [40 + 5 * i, 35 + 5 * (i % 2), 30, 25, 40 - 5 * (i % 3), 20]))
    return pd.DataFrame(rows)
