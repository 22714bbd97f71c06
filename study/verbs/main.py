"""The whole pipeline on the embedded defaults, as ``make main`` runs it:

1. ``study demos``: record 14 demonstrations with synthetic operators (frames 224x224 at 10 Hz);
2. ``study evaluate deploy=true``: train the segmenter (the ``fast`` preset by default) on the
   seed's 9 training demonstrations, score it on the 5 held out (Table I; the seed's method
   against the flat GMM, the gripper rule and the time prior: ``evaluate_methods``), time it
   online (Table II), and deploy exactly that model as the study's ``segmenter.pt``. The model
   that drives the assisted trials is so the one whose held-out accuracy the report gives, and
   it is trained once (``study fit`` on all 14 would be a second, unevaluated model);
3. ``study run``: a simulated study of 4 synthetic participants through the seed protocol
   (3 familiarisation + 3 test trials per condition, NASA-TLX after each test condition),
   assisted trials driven by the online segmenter, two participants at a time;
4. ``study power``: sample size from this study as a pilot, by simulation of the report's
   primary tests (``reports/<study>/power/``; ``power=false`` leaves it out; a pilot it cannot
   use is one line, and the report follows without it);
5. ``study report``: the report in ``reports/<study>/``, with the power section.

Each stage's wall time is printed and kept in ``<storage.root>/<study>/main_timings.json``. The
study folder must not exist yet (recorded data is never overwritten): pass ``study=OTHER``.

Progress: each stage starts with ``== [k/5] NAME (elapsed E s)``; inside, the demonstrations,
the evaluation's fits and each participant's trials show k of n, elapsed time and the time
left, and each finished participant is a line; ``quiet=true`` leaves all that out.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from omegaconf import MISSING

from contracts.errors import require
from contracts.files import MAIN_TIMINGS
from study.errors import UserError
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.storage.config import StorageConfig, check_study_name
from study.worker_pool import process_pool


@dataclass
class MainConfig:
    #: The study's name (its folder under ``storage.root`` must not exist yet).
    study: str = "main"
    apparatus: ApparatusConfig = MISSING
    operator: Any = MISSING
    assistance: AssistanceConfig = MISSING
    protocol: Any = MISSING
    segmenter: Any = MISSING
    storage: StorageConfig = MISSING
    #: Demonstrations to record.
    n_demos: int = 14
    #: Synthetic participants of the simulated study.
    participants: int = 4
    #: Seed of the whole pipeline: demonstrations, plans and participants derive from it.
    seed: int = 0
    #: Worker processes (demonstrations and participants in parallel; the evaluation's torch
    #: threads).
    workers: int = 2
    #: Record the study trials' frames too (14 MB per simulated minute each).
    study_frames: bool = False
    #: Methods the main job's evaluation compares (``study evaluate`` alone runs every baseline).
    evaluate_methods: list = field(default_factory=lambda: [
        "hierarchical", "flat_gmm", "gripper_rule", "time_prior"])
    #: No progress (the stages' own progress and the participants' trial lines); the stage
    #: times are still printed.
    quiet: bool = False
    #: Run ``study power`` on the simulated study (sample size by simulation, in the report).
    power: bool = True

    def __post_init__(self) -> None:
        check_study_name(self.study)
        require(self.n_demos >= 2, "n_demos", self.n_demos, "must be >= 2")
        require(1 <= self.participants <= 999, "participants", self.participants,
                 "must be 1..999")
        require(self.workers >= 1, "workers", self.workers, "must be >= 1")


def register(cs) -> None:
    cs.store(name="base_main", node=MainConfig)


def _participant(args) -> dict:
    cfg, pid, threads = args
    import torch

    torch.set_num_threads(threads)
    from study.session.runner import run_participant

    return run_participant(replace(cfg, participant=pid))


def _participant_done(rep, done, result: dict) -> dict:
    """One participant's session is over: ``participant P02 done (2/4); elapsed E s, about L s
    left``."""
    done.advance()
    rep.say(f"participant {result['participant']} done ({done.k}/{done.total}); "
            f"{done.status()}")
    return result


def _power(cfg: MainConfig):
    """``study power`` with its defaults on the simulated study; a pilot it cannot use is one
    line, not the end of the pipeline."""
    from study.verbs import power as power_verb

    try:
        return power_verb.run(power_verb.PowerConfig(study=cfg.study, storage=cfg.storage,
                                                     seed=cfg.seed, quiet=cfg.quiet))
    except UserError as exc:
        print(f"power: skipped: {exc}", flush=True)
        return None


def run(cfg: MainConfig) -> Path:
    from study.verbs.demos import DemosConfig
    from study.progress import Reporter
    from study.session.runner import RunConfig
    from study.verbs import demos as demos_verb
    from study.verbs import evaluate as evaluate_verb
    from study.verbs import report as report_verb

    folder = Path(cfg.storage.root) / cfg.study
    if folder.exists():
        raise UserError(f"{folder} already exists (recorded data is never overwritten); pass "
                        f"study=OTHER for a new run")
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    names = ("demos", "fit_evaluate", "study", "power", "report") if cfg.power else \
        ("demos", "fit_evaluate", "study", "report")
    rep = Reporter("main", quiet=cfg.quiet)

    def stage(name: str, fn):
        k = names.index(name) + 1
        print(f"\n== {name}" if cfg.quiet else
              f"\n== [{k}/{len(names)}] {name} (elapsed {time.perf_counter() - t_all:.0f} s)",
              flush=True)
        t0 = time.perf_counter()
        out = fn()
        timings[name] = time.perf_counter() - t0
        print(f"== {name}: {timings[name]:.0f} s", flush=True)
        return out

    demo_dir = folder / "demos"
    stage("demos", lambda: demos_verb.run(DemosConfig(
        apparatus=cfg.apparatus, operator=cfg.operator, n=cfg.n_demos, out=str(demo_dir),
        seed=cfg.seed, workers=cfg.workers, quiet=cfg.quiet)))
    stage("fit_evaluate", lambda: evaluate_verb.run(evaluate_verb.EvaluateConfig(
        study=cfg.study, demos=str(demo_dir), segmenter=cfg.segmenter, storage=cfg.storage,
        methods=list(cfg.evaluate_methods), threads=cfg.workers, deploy=True,
        quiet=cfg.quiet)))
    apparatus = replace(cfg.apparatus, frames=replace(cfg.apparatus.frames,
                                                      enabled=cfg.study_frames))
    run_cfg = RunConfig(study=cfg.study, participant="P01", protocol=cfg.protocol,
                        apparatus=apparatus, operator=cfg.operator, assistance=cfg.assistance,
                        storage=cfg.storage, seed=cfg.seed, verbose=not cfg.quiet)
    pids = [f"P{k + 1:02d}" for k in range(cfg.participants)]

    def run_study():
        workers = min(cfg.workers, len(pids))
        # no bar: the participants' processes print their trial lines to the same output
        with rep, rep.stage("participants", len(pids), log=False, bar=False) as done:
            if workers == 1:
                return [_participant_done(rep, done, _participant((run_cfg, p, 1)))
                        for p in pids]
            with process_pool(workers) as pool:
                return [_participant_done(rep, done, r)
                        for r in pool.map(_participant, [(run_cfg, p, 1) for p in pids])]

    stage("study", run_study)
    if cfg.power:
        stage("power", lambda: _power(cfg))
    report = stage("report", lambda: report_verb.run(report_verb.ReportConfig(
        study=cfg.study, storage=cfg.storage)))
    timings["total"] = time.perf_counter() - t_all
    tmp = folder / ".main_timings.json.tmp"
    tmp.write_text(json.dumps(timings, indent=1))
    os.replace(tmp, folder / MAIN_TIMINGS)
    print("\nstage times (s): " + ", ".join(f"{k} {v:.0f}" for k, v in timings.items()))
    print(f"report: {report}")
    return report
