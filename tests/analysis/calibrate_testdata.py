"""Planted populations for the calibration tests: tidy trials and NASA-TLX tables of members
counterbalanced by a balanced Latin square, with a random intercept, practice, known condition
effects and rated workload that follows the block's mean time (never the condition)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.schema import validate_tlx, validate_trials
from analysis_testdata import tlx_row, trial_row

#: Balanced Latin square rows for two (AB/BA), three and four conditions.
ROWS = {2: [[0, 1], [1, 0]], 3: [[0, 1, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0], [0, 2, 1], [1, 0, 2]],
        4: [[0, 1, 3, 2], [1, 2, 0, 3], [2, 3, 1, 0], [3, 0, 2, 1]]}


def planted_population(n: int = 24, k: int = 3, effects: dict | None = None, *, seed: int = 0,
                       tau: float = 6.0, sigma: float = 4.0, practice: float = -0.3,
                       fail_every: int = 0):
    """Validated (trials, tlx) of ``n`` members with ``k`` test trials per condition.

    ``effects``: condition -> planted effect on completion time (s); unassisted first.
    ``fail_every``: every so many trials fail (a drop), so members have unequal trial counts.
    """
    effects = effects or {"unassisted": 0.0, "placebo": 0.0, "assisted_oracle": -8.0}
    rng = np.random.default_rng(seed)
    conds = list(effects)
    rows = ROWS[len(conds)]
    trials, forms = [], []
    count = 0
    for i in range(n):
        p = f"P{i + 1:05d}"
        u = rng.normal(0, tau)
        seq = 0
        for b, c in enumerate((conds[j] for j in rows[i % len(rows)]), start=1):
            times = []
            for t in range(1, k + 1):
                seq += 1
                count += 1
                y = 60 + u + practice * seq + effects[c] + rng.normal(0, sigma)
                if fail_every and count % fail_every == 0:
                    trials.append(trial_row(p, b, c, t, None, outcome="failed", reason="dropped"))
                    continue
                times.append(y)
                trials.append(trial_row(p, b, c, t, float(y)))
            mean = np.mean(times) if times else 60.0
            ratings = np.clip(50 + 0.8 * (mean - 60) + rng.normal(0, 8, 6), 0, 100)
            forms.append(tlx_row(p, b, c, np.round(ratings / 5) * 5))
    return validate_trials(pd.DataFrame(trials)), validate_tlx(pd.DataFrame(forms))
