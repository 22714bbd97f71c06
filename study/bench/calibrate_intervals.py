"""How well the calibration's intervals hold a known rate: \
``python -m study.bench.calibrate_intervals
[--members 60] [--populations 300] [--replicates 1000]``.

Each planted population has ``--members`` members whose paired differences are drawn from a
normal with mean 0 (four condition orders), so the paired t-test's type-I rate over the
superpopulation is exactly .05. From each, ``--replicates`` counterbalanced studies of n are
drawn as ``study calibrate`` draws them (:func:`analysis.population.draw_studies`). Per n it
prints the SD of the rate over populations (what an interval must cover), the binomial SE of
independent studies, the mean SE of the population interval (:func:`analysis.calibrate.
population_variance`) and the share of populations whose binomial and population intervals hold
.05 (docs/calibrate.md).
"""
from __future__ import annotations

import argparse

import numpy as np

from analysis.calibrate import paired_t, population_variance, rate_row
from analysis.population import Population, draw_studies


def check(members: int, populations: int, replicates: int, ns=(4, 8, 12, 20)) -> list[dict]:
    rows = []
    for n in ns:
        rates, ses, held, held_binomial = [], [], 0, 0
        for k in range(populations):
            rng = np.random.default_rng([k, n])
            d = rng.standard_normal(members)
            pop = Population(np.arange(members), np.arange(members) % 4, list("abcd"),
                             ["placebo"], ["x"], {("placebo", "x"): d}, None)
            studies = draw_studies(pop, n, replicates, rng)
            hits = np.nan_to_num(paired_t(d, studies).p, nan=1.0) < 0.05
            row = rate_row(hits, studies, members, np.zeros(0, bool), 0.05)
            rates.append(row["rate"])
            ses.append(population_variance(hits, studies, members)[0])
            held += row["ci_low"] <= 0.05 <= row["ci_high"]
            held_binomial += row["binomial_low"] <= 0.05 <= row["binomial_high"]
        rows.append(dict(n=n, sd_over_populations=float(np.std(rates, ddof=1)),
                         binomial_se=float(np.sqrt(0.05 * 0.95 / replicates)),
                         mean_population_se=float(np.sqrt(np.mean(ses))),
                         held_population=held / populations,
                         held_binomial=held_binomial / populations))
        print(" ".join(f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in rows[-1].items()), flush=True)
    return rows


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=60)
    ap.add_argument("--populations", type=int, default=300)
    ap.add_argument("--replicates", type=int, default=1000)
    args = ap.parse_args(argv)
    return check(args.members, args.populations, args.replicates)


if __name__ == "__main__":
    main()
