"""Type-I error of the report's mixed model on planted null data: ``python -m
study.bench.mixed_type_i [--studies 20000]``.

Studies are drawn from a random-intercept model with no condition effect (intercept 60 s,
practice -0.2 s per trial, order 1.5 s, random-intercept SD 6 s, residual SD 4 s;
counterbalanced AB/BA) for several participant counts and test trials per condition, fitted by
the vectorised REML of :func:`analysis.power.reml_random_intercept` (equal to
:func:`analysis.stats.mixed_model`), and tested with the Wald z and with the between-within t
(:func:`analysis.power.mixed_p`). Prints each rate with its 95% Wilson interval
(docs/calibrate.md).
"""
from __future__ import annotations

import argparse

import numpy as np

from analysis import power as pw

CELLS = ((4, 3), (4, 5), (4, 10), (8, 3), (12, 3), (20, 3), (40, 3))


def type_i(studies: int, cells=CELLS, alpha: float = 0.05) -> list[dict]:
    planted = pw.MixedPilot(estimate=0.0, ci_low=np.nan, ci_high=np.nan, p=np.nan,
                            intercept=60.0, session=-0.2, order=1.5, tau2=36.0, sigma2=16.0,
                            n_fam=0, trials_per_condition=3, participants=4)
    rows = []
    for n, k in cells:
        design = pw.mixed_design(n, k)
        y = pw.simulate_mixed(planted, 0.0, design, studies, np.random.default_rng([n, k]))
        row = dict(n=n, trials_per_condition=k, studies=studies)
        for inference in ("wald_z", "between_within_t"):
            hits = int((pw.mixed_p(y, design, inference) < alpha).sum())
            rate, lo, hi = pw.power_ci(hits, studies)
            row.update({inference: float(rate), f"{inference}_low": float(lo),
                        f"{inference}_high": float(hi)})
        rows.append(row)
        print(f"n={n} k={k}: Wald z {row['wald_z']:.4f} [{row['wald_z_low']:.4f}, "
              f"{row['wald_z_high']:.4f}], between-within t {row['between_within_t']:.4f} "
              f"[{row['between_within_t_low']:.4f}, {row['between_within_t_high']:.4f}]",
              flush=True)
    return rows


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=20000)
    return type_i(ap.parse_args(argv).studies)


if __name__ == "__main__":
    main()
