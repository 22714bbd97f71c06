"""Sample size from a pilot, by simulation: ``study power study=NAME`` ->
``reports/NAME/power/``.

Reads the study's records (run here or brought in with ``study import``) as ``study report``
does, fits the models the report uses (the primary outcomes' paired differences, the trial-level
mixed model), simulates new studies for a grid of participant counts (and test trials per
condition, for the mixed model) and runs the report's primary tests on each (Holm over the
primary family included). Power is shown at the pilot's estimate, at the bound of its 95% CI
nearer zero, and at ``effect=`` (a smallest effect of interest: ``effect=-5`` in the outcome's
unit, ``effect=-10%`` of the unassisted mean). Writes power.csv, smallest_n.csv, wilcoxon.csv
(whether the exact Wilcoxon test can reach alpha at each n), power.json, the power-curve figure
(PNG, PDF) and power.md, which ``study report`` includes. An existing power folder is replaced
only with ``overwrite=true``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional

from omegaconf import MISSING

from contracts.errors import require
from contracts.metrics import PRIMARY_FAMILY
from contracts.files import POWER_DIR, report_dir
from study.errors import UserError
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study

#: The outcomes a power analysis can model (the report's primary family: completion time and
#: the NASA-TLX form's workload measure, WWL for a weighted form, raw TLX for a raw one).
OUTCOMES = PRIMARY_FAMILY


@dataclass
class PowerConfig:
    #: The pilot study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    storage: StorageConfig = MISSING
    #: Output folder (default ``reports/<study>/power``).
    out: Optional[str] = None
    #: Replace an existing power analysis in ``out``.
    overwrite: bool = False
    #: Include familiarisation trials, as ``study report include_familiarisation=true`` does.
    include_familiarisation: bool = False
    #: Primary outcomes to report (default: those the pilot has; completion_time_s and wwl, or
    #: raw_tlx for a raw NASA-TLX form).
    outcomes: Optional[List[str]] = None
    #: Participant counts of the paired t-test simulation.
    n: List[int] = field(default_factory=lambda: list(range(4, 41, 2)))
    #: Simulated studies per participant count (paired t-test).
    replicates: int = 5000
    #: Simulate the trial-level mixed model too (completion time, as the report fits it).
    mixed: bool = True
    #: Participant counts of the mixed-model simulation.
    mixed_n: List[int] = field(default_factory=lambda: [4, 8, 12, 20, 30, 40])
    #: Test trials per condition of the mixed-model simulation.
    trials: List[int] = field(default_factory=lambda: [3, 5, 10])
    #: Simulated studies per mixed-model grid cell.
    mixed_replicates: int = 200
    #: A smallest effect of interest besides the pilot's: -5 (the outcome's unit) or -10% (of
    #: the unassisted mean); a unit value needs a single outcome (outcomes=[completion_time_s]).
    effect: Optional[str] = None
    #: Significance level (two-sided).
    alpha: float = 0.05
    #: Seed of the simulation (every grid cell's generator derives from it).
    seed: int = 0
    #: No progress lines.
    quiet: bool = False

    def __post_init__(self) -> None:
        require_study(self.study)
        for key, values, low in (("n", self.n, 2), ("mixed_n", self.mixed_n, 2),
                                 ("trials", self.trials, 1)):
            require(len(values) > 0 and all(v >= low for v in values), key, list(values),
                    f"every value must be an integer >= {low}")
        require(self.replicates >= 1, "replicates", self.replicates, "must be a positive integer")
        require(self.mixed_replicates >= 1, "mixed_replicates", self.mixed_replicates,
                "must be a positive integer")
        require(0 < self.alpha < 1, "alpha", self.alpha, "must be in (0, 1)")
        for m in self.outcomes or []:
            require(m in OUTCOMES, "outcomes", list(self.outcomes),
                    f"each must be one of {', '.join(OUTCOMES)} (the primary family)")
        if self.effect is not None:
            from analysis.power import PowerInputError, parse_effect

            try:
                parse_effect(self.effect)
            except PowerInputError as exc:
                from contracts.errors import ConfigError

                raise ConfigError(str(exc)) from None


def register(cs) -> None:
    cs.store(name="base_power", node=PowerConfig)


def read_pilot(cfg: PowerConfig):
    """The pilot's tidy tables, read and validated as ``study report`` reads them."""
    from analysis.schema import validate_tlx, validate_trials

    study = require_study(cfg.study)
    with open_store(cfg.storage, study, create=False) as store:
        trials = store.trials_table()
        tlx = store.tlx_table()
    if not len(trials):
        raise UserError(f"study {study!r} has no recorded trials yet; run 'study run "
                        f"study={study} participant=ID' first")
    trials = validate_trials(trials)
    tlx = validate_tlx(tlx) if tlx is not None and len(tlx) else None
    return trials, tlx


def output_folder(cfg: PowerConfig) -> Path:
    """``out`` or ``reports/<study>/power``."""
    return report_dir(str(cfg.study), cfg.out, POWER_DIR)


def run(cfg: PowerConfig) -> Path:
    from analysis.power import PowerInputError, power_study
    from analysis.power_report import write_power
    from study.progress import Reporter

    out = output_folder(cfg)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not cfg.overwrite:
        raise UserError(f"{out} already exists; pass overwrite=true to replace it (study power "
                        f"study={cfg.study} overwrite=true)")
    trials, tlx = read_pilot(cfg)
    with Reporter("power", quiet=cfg.quiet) as rep:
        try:
            result = power_study(
                trials, tlx, phase=None if cfg.include_familiarisation else "test",
                outcomes=list(cfg.outcomes) if cfg.outcomes else None, ns=list(cfg.n),
                replicates=cfg.replicates, mixed=cfg.mixed, mixed_ns=list(cfg.mixed_n),
                trials_per_condition=list(cfg.trials), mixed_replicates=cfg.mixed_replicates,
                effect=cfg.effect, alpha=cfg.alpha, seed=cfg.seed, progress=rep.callback())
        except PowerInputError as exc:
            raise UserError(str(exc)) from None
    path = write_power(out, result, overwrite=cfg.overwrite, provenance={"study": cfg.study})
    _summary(result)
    _basis(result.basis, cfg.alpha)
    print(f"power analysis written: {path} (and power.csv, the figure, smallest_n.csv)")
    return path


def _summary(result) -> None:
    """One line per outcome, model and effect source: the smallest n for 80% and 90%."""
    for r in result.smallest.itertuples(index=False):
        if r.model == "paired_t" and r.correction != "holm":
            continue
        n80 = "not reached" if r.n_for_80 != r.n_for_80 else f"at n = {int(r.n_for_80)}"
        n90 = "not reached" if r.n_for_90 != r.n_for_90 else f"at n = {int(r.n_for_90)}"
        what = ("paired t, Holm" if r.model == "paired_t"
                else f"mixed model, {r.trials_per_condition} trials/condition")
        crosses = " (the CI crosses 0: power is alpha)" if r.effect == 0 else ""
        print(f"  {r.outcome}, {what}, {r.effect_source} effect {r.effect:.3g}{crosses}: 80% "
              f"{n80}, 90% {n90} (grid up to n = {r.max_n})")


def _basis(basis, alpha: float) -> None:
    """What the figures rest on, from the result's :class:`analysis.power.PilotBasis`: one line
    for the pilot and one per outcome, marked ``warning:`` where the figures need it."""
    if basis is None:
        return
    from analysis.power import SMALL_PILOT

    mark = "warning: " if basis.warn else ""
    who = (" (all synthetic: runs of the simulated operator)"
           if basis.synthetic_participants == basis.participants and basis.participants else
           f" ({basis.synthetic_participants} synthetic)" if basis.synthetic_participants else "")
    small = f", fewer than {SMALL_PILOT}: a rough guide, not a plan" if basis.small else ""
    print(f"  {mark}these figures rest on a pilot of {basis.participants} participants{who}{small}")
    for o in basis.outcomes:
        ci = ", ".join("unbounded" if v != v or abs(v) == float("inf") else f"{v:.2f}"
                       for v in (o.d_z_ci_low, o.d_z_ci_high))
        line = (f"  {mark}{o.outcome}: pilot d_z {o.d_z:.2f}, 95% CI [{ci}] from "
                f"{o.pilot_n} pairs; "
                f"at its bound nearer zero ({o.d_z_bound:.2f}) the power at n = {o.power_n} is "
                f"{o.power_at_bound:.2f}"
                + (" (alpha: the CI reaches zero)" if o.d_z_bound == 0 else ""))
        if o.model_output:
            line += "; its values are synthetic NASA-TLX response-model output, not measurements"
        print(line)
