"""A synthetic tidy study (trials + TLX tables) for the report benchmark and the tests.

This is not a model of people: it only makes tables with the shape and the ranges of a real study
(counterbalanced blocks, familiarisation then test trials, a few failures, one TLX form per test
block) so that the analysis can be exercised at any size without the simulator. Every random
choice comes from the seeded Generator passed in.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .schema import TLX_SCALES, TLX_WEIGHTS, tlx_scores

#: Example weight tallies (each a possible result of 15 pairwise comparisons).
_WEIGHT_SETS = np.array([[5, 3, 2, 1, 4, 0], [4, 4, 1, 2, 3, 1], [3, 1, 4, 2, 5, 0],
                         [2, 3, 3, 3, 2, 2], [5, 1, 3, 4, 2, 0]])


def synthetic_study(n_participants: int = 20, *, trials_per_block: int = 3,
                    rng: np.random.Generator | None = None, study: str = "synthetic",
                    effect_s: float = -8.0, fail_rate: float = 0.03,
                    secondary: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Trials and TLX tables for ``n_participants``: blocks familiarisation (unassisted, assisted
    in the participant's order) then test (same order), ``trials_per_block`` trials each, so 4 x
    ``trials_per_block`` trials per participant. Assisted trials are ``effect_s`` seconds shorter
    on average."""
    rng = np.random.default_rng(0) if rng is None else rng
    trows, frows = [], []
    for i in range(n_participants):
        pid = f"P{i + 1:03d}"
        base = rng.normal(63.0, 6.0)
        order = ["unassisted", "assisted"] if i % 2 == 0 else ["assisted", "unassisted"]
        block = 0
        wl_base = rng.normal(55, 12)
        for phase in ("familiarisation", "test"):
            for cond in order:
                block += 1
                for t in range(trials_per_block):
                    practice = 6.0 * np.exp(-(block - 1) * trials_per_block / 4 - t / 4)
                    time = (base + practice + (effect_s if cond == "assisted" else 0)
                            + rng.normal(0, 4))
                    u = rng.random()
                    outcome, reason = ("success", "completed")
                    if u < fail_rate:
                        outcome, reason = ("failed", "timeout")
                    elif u < fail_rate * 1.3:
                        outcome, reason = ("aborted", "device")
                    row = dict(study=study, participant=pid, session=1, block=block, phase=phase,
                               condition=cond, trial=t + 1, attempt=1,
                               peg_from=int(rng.integers(0, 3)), peg_to=int(rng.integers(3, 6)),
                               outcome=outcome, reason=reason,
                               completion_time_s=(float(max(time, 5.0)) if outcome == "success"
                                                  else np.nan),
                               synthetic=True,
                               trial_file=f"trials/{pid}/b{block}t{t + 1}.trial.zip")
                    if secondary:
                        row.update(drops=int(rng.poisson(0.3 if cond == "assisted" else 0.5)),
                                   regrasps=int(rng.poisson(0.6 if cond == "assisted" else 1.0)),
                                   grasp_orientation_error_rad=float(abs(rng.normal(
                                       0.08 if cond == "assisted" else 0.2, 0.05))),
                                   path_length_m=float(abs(rng.normal(
                                       0.55 if cond == "assisted" else 0.6, 0.05))))
                    trows.append(row)
                if phase == "test":
                    level = wl_base + (-12 if cond == "assisted" else 0)
                    ratings = np.clip(np.round((level + rng.normal(0, 10, 6)) / 5) * 5, 0, 100)
                    weights = _WEIGHT_SETS[rng.integers(len(_WEIGHT_SETS))]
                    wwl, raw = tlx_scores(ratings, weights)
                    frows.append(dict(study=study, participant=pid, block=block, condition=cond,
                                      **dict(zip(TLX_SCALES, ratings.astype(float))),
                                      **dict(zip(TLX_WEIGHTS, weights.astype(int))),
                                      wwl=float(wwl), raw_tlx=float(raw), entry="1",
                                      synthetic=True))
    return pd.DataFrame(trows), pd.DataFrame(frows)
