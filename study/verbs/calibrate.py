"""Calibrate the report's primary analysis on a simulated population: ``study calibrate``.

One study is the population. Two steps:

1. **The population**, one synthetic participant per job through a Hydra launcher::

       study calibrate --multirun study=cal participant=range(1,201) \\
           hydra/launcher=joblib hydra.launcher.n_jobs=2

   ``participant=K`` runs population member K (ID ``P00001`` for 1, counterbalancing index
   K - 1) through the protocol (``protocol=calibrate``: unassisted, placebo, assisted_oracle and
   assisted, the same peg pairs in every condition with independent operator noise seeds), its
   skill drawn from the study's skill spread (``skill_sd``). A member already complete is
   skipped and one interrupted is resumed (the attempt in progress recorded as aborted and run
   again), so the same command continues an interrupted population. ``hydra/launcher=slurm``
   runs the jobs on a cluster (``protocols/hydra/launcher/slurm.yaml``),
   ``hydra/launcher=submitit_local`` the same through submitit as local processes.
   ``members_per_job=M`` makes a job run members K .. K + M - 1 in turn: 10,000 members are
   ``participant=range(1,10001,100) members_per_job=100``, 100 jobs (the command line checks
   every job's config before launching, a fraction of a second each).
2. **The calibration**: ``study calibrate study=cal`` draws ``replicates`` studies of each ``n``
   from the complete members (counterbalanced as the design assigns participants, no one twice in
   a study), analyses each with the report's primary analysis (paired t-tests on completion time
   and WWL, Holm over the two; the mixed model with each random structure, by Wald z and by t) for
   every condition against unassisted: placebo's rejection rate is the type-I error, the other
   conditions' is their power, set beside what ``study power`` predicts from pilots of
   ``pilot_n`` members. Writes ``reports/NAME/calibrate/`` (``calibrate.csv``,
   ``power_comparison.csv``, ``calibrate.json``, the figure as PNG and PDF, ``calibrate.md``);
   an existing folder is replaced only with ``overwrite=true``.

The assisted condition needs the study's segmenter (``study fit``, or ``model=PATH``); a
protocol without it needs none.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, List, Optional

from omegaconf import MISSING

from contracts.errors import require
from contracts.files import CALIBRATE_DIR, report_dir
from study.errors import UserError
from study.protocol.schema import ProtocolConfig
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study

#: Largest population member number (IDs P00001 .. P999999 fit the protocol's ID pattern).
MAX_MEMBER = 999_999


@dataclass
class CalibrateConfig:
    #: The population's study: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    #: Run this population member (1..999999, ID P00001 for 1) into the study instead of
    #: calibrating; ``--multirun participant=range(1,N+1)`` runs a population of N.
    participant: Optional[int] = None
    #: Members per job: ``participant=K`` runs members K .. K + members_per_job - 1 in turn
    #: (``participant=range(1,10001,100) members_per_job=100``: 10,000 members in 100 jobs).
    members_per_job: int = 1
    protocol: ProtocolConfig = MISSING
    apparatus: ApparatusConfig = MISSING
    operator: Any = MISSING
    assistance: AssistanceConfig = MISSING
    storage: StorageConfig = MISSING
    #: The population's seed: the members' skills, plans, noise and NASA-TLX forms derive from it.
    seed: int = 0
    #: SD of the log skill across members (the study's skill spread).
    skill_sd: float = 0.2
    #: Segmenter model file of the assisted trials; default ``<storage.root>/<study>/segmenter.pt``.
    model: str = ""
    #: A line per trial of a member's session (otherwise one line per member).
    verbose: bool = False
    #: Output folder of the calibration (default ``reports/<study>/calibrate``).
    out: Optional[str] = None
    #: Replace an existing calibration in ``out``.
    overwrite: bool = False
    #: Participants per replicate study.
    n: List[int] = field(default_factory=lambda: [4, 8, 12, 20, 30, 40])
    #: Replicate studies drawn per n.
    replicates: int = 1000
    #: Significance level (two-sided).
    alpha: float = 0.05
    #: Seed of the replicate draws.
    resample_seed: int = 0
    #: ``counterbalanced`` (a study's k-th participant from condition order k mod the number of
    #: orders, as the design assigns them) or ``random_orders`` (whatever their order).
    draw: str = "counterbalanced"
    #: Participants of each pilot ``study power`` predicts from.
    pilot_n: int = 4
    #: Disjoint pilots (the first is the population's first pilot_n members); 0: no prediction.
    pilots: int = 10
    #: Simulated studies of each ``study power`` prediction.
    power_replicates: int = 2000
    #: No progress lines.
    quiet: bool = False

    def __post_init__(self) -> None:
        require_study(self.study)
        require(self.participant is None or 1 <= self.participant <= MAX_MEMBER, "participant",
                self.participant, f"a population member number 1..{MAX_MEMBER}")
        last = (self.participant or 1) + self.members_per_job - 1
        require(self.members_per_job >= 1 and last <= MAX_MEMBER, "members_per_job",
                self.members_per_job, f"must be >= 1, the job's last member at most {MAX_MEMBER}")
        require(0 <= self.skill_sd <= 1, "skill_sd", self.skill_sd, "must be in [0, 1]")
        require(getattr(self.operator, "kind", "") == "synthetic", "operator",
                getattr(self.operator, "kind", self.operator),
                "allowed: synthetic (a population is simulated)")
        require(len(self.n) > 0 and all(v >= 2 for v in self.n), "n", list(self.n),
                "every value must be an integer >= 2")
        require(self.replicates >= 1, "replicates", self.replicates, "must be a positive integer")
        require(0 < self.alpha < 1, "alpha", self.alpha, "must be in (0, 1)")
        require(self.pilot_n >= 2, "pilot_n", self.pilot_n, "must be >= 2")
        require(self.draw in ("counterbalanced", "random_orders"), "draw", self.draw,
                "allowed: counterbalanced, random_orders")
        require(self.pilots >= 0, "pilots", self.pilots, "must be >= 0")
        require(self.power_replicates >= 1, "power_replicates", self.power_replicates,
                "must be a positive integer")


def register(cs) -> None:
    cs.store(name="base_calibrate", node=CalibrateConfig)


def member_id(number: int) -> str:
    """A population member's ID: ``P00001`` for 1 (five digits, six above 99999)."""
    return f"P{int(number):05d}"


def run(cfg: CalibrateConfig):
    if cfg.participant is not None:
        first = cfg.participant
        return [run_member(replace(cfg, participant=k))
                for k in range(first, first + cfg.members_per_job)]
    return calibrate_population(cfg)


# -- the population --------------------------------------------------------------------------------

def member_state(cfg: CalibrateConfig, pid: str) -> str:
    """``new``, ``complete``, ``interrupted`` (its session is running) or ``abandoned``, from
    what the study's database committed."""
    from contracts.files import DB_NAME
    from study.storage.database import holds_records

    if not holds_records(Path(cfg.storage.root) / str(cfg.study) / DB_NAME):
        return "new"     # no study yet, or one another job is creating
    with open_store(cfg.storage, str(cfg.study)) as store:
        session = store.latest_session(pid)
    if session is None:
        return "new"
    return {"running": "interrupted", "completed": "complete"}.get(session.status, session.status)


def run_member(cfg: CalibrateConfig) -> dict:
    """Run population member ``cfg.participant`` (skip it when complete, resume it when
    interrupted)."""
    import torch

    from study.session.runner import RunConfig, run_participant

    pid = member_id(cfg.participant)
    state = member_state(cfg, pid)
    if state in ("complete", "abandoned"):
        print(f"{cfg.study}: {pid} is {state}: skipped", flush=True)
        return {"participant": pid, "trials_run": 0, "skipped": state}
    torch.set_num_threads(1)
    run_cfg = RunConfig(study=str(cfg.study), participant=pid, protocol=cfg.protocol,
                        apparatus=cfg.apparatus, operator=cfg.operator,
                        assistance=cfg.assistance, storage=cfg.storage,
                        participant_index=cfg.participant - 1, seed=cfg.seed, model=cfg.model,
                        resume=state == "interrupted", skill_sd=cfg.skill_sd,
                        verbose=cfg.verbose)
    result = run_participant(run_cfg)
    how = "resumed, " if state == "interrupted" else ""
    print(f"{cfg.study}: {pid} {how}{result['trials_run']} trials run"
          f"{', stopped early' if result.get('stopped') else ', complete'}", flush=True)
    return result


# -- the calibration -------------------------------------------------------------------------------

def output_folder(cfg: CalibrateConfig) -> Path:
    """``out`` or ``reports/<study>/calibrate``."""
    return report_dir(str(cfg.study), cfg.out, CALIBRATE_DIR)


def read_population(cfg: CalibrateConfig):
    """The complete members' validated tidy tables, and the IDs of the members left out (a
    session not complete)."""
    from analysis.schema import validate_tlx, validate_trials
    from contracts.files import DB_NAME

    study = require_study(cfg.study)
    if not (Path(cfg.storage.root) / study / DB_NAME).is_file():
        raise UserError(f"study {study!r} has no records under {cfg.storage.root}; run its "
                        f"population first (study calibrate --multirun study={study} "
                        "participant=range(1,41) hydra/launcher=joblib)")
    with open_store(cfg.storage, study) as store:
        trials = store.trials_table()
        tlx = store.tlx_table()
        latest = {}
        for s in store.sessions():
            latest[s.participant] = s.status
    complete = sorted(p for p, status in latest.items() if status == "completed")
    left_out = sorted(p for p, status in latest.items() if status != "completed")
    if not complete:
        raise UserError(f"study {study!r} has no complete participants yet; run its population "
                        f"first (study calibrate --multirun study={study} participant=range(1,41) "
                        "hydra/launcher=joblib)")
    trials = validate_trials(trials[trials["participant"].isin(complete)].reset_index(drop=True))
    if tlx is not None and len(tlx):
        tlx = tlx[tlx["participant"].isin(complete)].reset_index(drop=True)
        tlx = validate_tlx(tlx) if len(tlx) else None
    else:
        tlx = None
    return trials, tlx, left_out


def calibrate_population(cfg: CalibrateConfig) -> Path:
    from analysis.calibrate import CalibrateInputError, calibrate_study
    from analysis.calibrate_report import write_calibration
    from study.progress import Reporter

    out = output_folder(cfg)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not cfg.overwrite:
        raise UserError(f"{out} already exists; pass overwrite=true to replace it (study "
                        f"calibrate study={cfg.study} overwrite=true)")
    trials, tlx, left_out = read_population(cfg)
    with Reporter("calibrate", quiet=cfg.quiet) as rep:
        try:
            result = calibrate_study(trials, tlx, ns=list(cfg.n), replicates=cfg.replicates,
                                     alpha=cfg.alpha, seed=cfg.resample_seed, draw=cfg.draw,
                                     pilot_n=cfg.pilot_n, pilots=cfg.pilots,
                                     power_replicates=cfg.power_replicates,
                                     progress=rep.callback())
        except CalibrateInputError as exc:
            raise UserError(str(exc)) from None
    result.summary["left_out"] = left_out
    path = write_calibration(out, result, overwrite=cfg.overwrite,
                             provenance={"study": cfg.study, "population_seed": cfg.seed})
    _summary(result, left_out)
    print(f"calibration written: {path} (and calibrate.csv, power_comparison.csv, the figure)")
    return path


def _summary(result, left_out) -> None:
    """The type-I rates of the primary tests at each n, one line per test."""
    t = result.table
    print(f"population: {result.summary['population']} complete participants"
          + (f" ({len(left_out)} not complete, left out)" if left_out else ""))
    rows = t[(t["role"] == "type_i") & t["within_nominal"].notna()]
    keys = ["outcome", "test", "random", "inference"]
    for (outcome, test, random, inference), g in rows.groupby(keys, sort=False):
        cells = ", ".join(f"n={r.n} {r.rate:.3f} [{r.ci_low:.3f}, {r.ci_high:.3f}] {r.verdict}"
                          for r in g.itertuples(index=False))
        model = test if random == "none" else f"{test} [{random}]"
        print(f"  type-I, {outcome}, {model} ({inference}): {cells}", file=sys.stdout)
