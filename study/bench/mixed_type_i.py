"""Type-I error of the report's mixed model on planted null data: ``python -m
study.bench.mixed_type_i [--studies 20000]``.

Studies are drawn with no condition effect (intercept 60 s, practice -0.2 s per trial, order
1.5 s, participant SD 6 s, residual SD 4 s; counterbalanced AB/BA) from two models:

- ``intercept``: a random intercept per participant only;
- ``cell``: and a participant x condition intercept with SD 3 s (the assistance's effect
  differs between participants, as it does in the simulated population).

Each study is fitted with both random structures of :func:`analysis.stats.mixed_model`
(:data:`analysis.stats.MIXED_RANDOM`, by the vectorised REML it uses) for several participant
counts and test trials per condition, and tested with the Wald z and with the t on the model's
within-participant degrees of freedom (:func:`analysis.power.mixed_p`). Prints each rate with
its 95% Wilson interval (docs/calibrate.md).
"""
from __future__ import annotations

import argparse

import numpy as np

from analysis import power as pw
from analysis import stats

CELLS = ((4, 3), (4, 5), (4, 10), (8, 3), (12, 3), (20, 3), (40, 3))
#: The planted models: participant x condition SD (s).
PLANTED = {"intercept": 0.0, "cell": 3.0}


def type_i(studies: int, cells=CELLS, alpha: float = 0.05, planted_models=PLANTED) -> list[dict]:
    rows = []
    for model, omega in planted_models.items():
        planted = pw.MixedPilot(estimate=0.0, ci_low=np.nan, ci_high=np.nan, p=np.nan,
                                intercept=60.0, session=-0.2, order=1.5, tau2=36.0, sigma2=16.0,
                                n_fam=0, trials_per_condition=3, participants=4,
                                omega2=omega ** 2)
        for n, k in cells:
            design = pw.mixed_design(n, k)
            y = pw.simulate_mixed(planted, 0.0, design, studies, np.random.default_rng([n, k]))
            for random in stats.MIXED_RANDOM:
                row = dict(planted=model, random=random, n=n, trials_per_condition=k,
                           studies=studies)
                for inference in stats.MIXED_INFERENCE:
                    p = pw.mixed_p(y, design, inference, random)
                    hits = int((np.nan_to_num(p, nan=1.0) < alpha).sum())
                    rate, lo, hi = pw.power_ci(hits, studies)
                    row.update({inference: float(rate), f"{inference}_low": float(lo),
                                f"{inference}_high": float(hi)})
                rows.append(row)
                print(f"planted {model}, fitted {random}, n={n} k={k}: " + ", ".join(
                      f"{i} {row[i]:.4f} [{row[i + '_low']:.4f}, {row[i + '_high']:.4f}]"
                      for i in stats.MIXED_INFERENCE), flush=True)
    return rows


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=20000)
    return type_i(ap.parse_args(argv).studies)


if __name__ == "__main__":
    main()
