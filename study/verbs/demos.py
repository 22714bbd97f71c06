"""Record a demonstration dataset: ``n`` trials by synthetic operators of varied skill, seeds and
practice, cycling through the left/right peg pairs, each written as a trial file in ``out``.

Skill, peg pairs, practice level and noise seeds all derive from ``seed``; the same command gives
the same dataset. An existing trial file is never overwritten: choose another ``out``.

Each finished demonstration is a line, ``[k/n]`` with its outcome, the time elapsed and the time
left (with a bar on a terminal); ``quiet=true`` leaves them out.
"""
from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from omegaconf import MISSING

from study.config.schema import MAX_SEED
from study.errors import UserError
from study.progress import Reporter, Stage
from study.sim.config import ApparatusConfig
from study.sim.operators.config import SyntheticOperatorConfig
from study.trialfile import SUFFIX, write_trial
from study.worker_pool import process_pool

DATASET_INDEX = "dataset.json"


@dataclass
class DemosConfig:
    """``study demos``: record a demonstration dataset with synthetic operators."""

    apparatus: ApparatusConfig = MISSING
    operator: SyntheticOperatorConfig = MISSING
    #: Number of demonstrations, 1..100000.
    n: int = 14
    #: Output folder (created; an existing trial file in it is never overwritten).
    out: str = "demos"
    #: Seed of the dataset: operator skills, peg pairs and noise all derive from it; 0..2**32-1.
    seed: int = 0
    #: Spread of the operators' skill (a multiplier drawn from [1 - spread, 1 + spread]),
    #: [0, 1).
    skill_spread: float = 0.35
    #: Worker processes recording in parallel, 1..256.
    workers: int = 1
    #: No progress: neither the line per demonstration (with elapsed time and time left) nor
    #: the bar on a terminal.
    quiet: bool = False

    def __post_init__(self) -> None:
        from contracts.errors import require, require_finite_range

        require(1 <= self.n <= 100_000, "n", self.n, "must be 1..100000")
        require(bool(self.out), "out", self.out, "must be a folder path")
        require(0 <= self.seed <= MAX_SEED, "seed", self.seed, f"must be 0..{MAX_SEED}")
        require_finite_range("skill_spread", self.skill_spread, 0, 1, hi_open=True)
        require(1 <= self.workers <= 256, "workers", self.workers, "must be 1..256")


def register(cs) -> None:
    cs.store(name="base_demos", node=DemosConfig)


def plan_demos(cfg: DemosConfig) -> list[dict]:
    """One entry per demonstration: name, pegs, operator skill, practice level and seed."""
    n_left = len(cfg.apparatus.board.left_pegs)
    n_right = len(cfg.apparatus.board.right_pegs)
    pairs = [(o, t) for o in range(n_left) for t in range(n_right)]
    rng = np.random.default_rng(cfg.seed)
    order: list[tuple[int, int]] = []
    while len(order) < cfg.n:
        order += [pairs[i] for i in rng.permutation(len(pairs))]
    plans = []
    for i in range(cfg.n):
        o, t = order[i]
        plans.append({
            "name": f"demo_{i:03d}",
            "origin": int(o), "target": int(t),
            "skill": float(cfg.operator.skill * (1.0 + rng.uniform(-cfg.skill_spread,
                                                                    cfg.skill_spread))),
            "practice": int(rng.integers(0, 6)),
            "seed": int(rng.integers(0, 2**31 - 1)),
        })
    return plans


def record_one(cfg: DemosConfig, plan: dict, out: str) -> dict:
    """Run and write one demonstration; returns its summary."""
    from study.sim.apparatus import Apparatus
    from study.sim.config import AssistanceConfig
    from study.sim.episode import TrialSpec, run_episode
    from study.operators import make_operator

    ap = Apparatus(cfg.apparatus)
    op_cfg = replace(cfg.operator, skill=plan["skill"])
    operator = make_operator(op_cfg, ap, plan["origin"], plan["target"])
    spec = TrialSpec(trial_id=plan["name"], origin=plan["origin"], target=plan["target"],
                     seed=plan["seed"], condition="demonstration", trial_index=plan["practice"],
                     extra={"skill": plan["skill"]})
    record = run_episode(ap, spec, operator, AssistanceConfig(mode="none"))
    ap.close()
    if record.manifest["outcome"] == {"kind": "aborted", "reason": "interrupted"}:
        raise KeyboardInterrupt  # a dataset holds only finished recordings
    path = Path(out) / f"{plan['name']}{SUFFIX}"
    checksum = write_trial(path, record)
    m = record.manifest
    return {"name": plan["name"], "file": path.name, "checksum_sha256": checksum,
            "outcome": m["outcome"], "completion_time_s": m["completion_time_s"],
            "duration_s": m["duration_s"], "frames": int(len(record.arrays["frame_t"])),
            "drops": int(m["drops"]),
            "realtime_factor": m["realtime_factor"]}


def run(cfg: DemosConfig) -> list[dict]:
    out = Path(cfg.out)
    plans = plan_demos(cfg)
    clashes = [p["name"] for p in plans if (out / f"{p['name']}{SUFFIX}").exists()]
    if clashes or (out / DATASET_INDEX).exists():
        raise UserError(f"out={cfg.out!r} already holds demonstrations "
                        f"({(clashes or [DATASET_INDEX])[0]}...); choose another out= (recorded "
                        "data is never overwritten)")
    if not cfg.apparatus.frames.enabled:
        raise UserError("apparatus.frames.enabled=false: demonstrations need frames for the "
                        "segmenter's visual features")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    workers = max(1, min(cfg.workers, len(plans)))
    print(f"recording {len(plans)} demonstrations into {out}/ ({workers} worker(s))", flush=True)
    summaries: list[dict] = []
    rep = Reporter("demos", quiet=cfg.quiet)
    try:
        with rep, rep.stage("demonstrations", len(plans), log=False) as stage:
            if workers == 1:
                for plan in plans:
                    s = record_one(cfg, plan, str(out))
                    summaries.append(s)
                    _report(rep, stage, s)
            else:
                with process_pool(workers) as pool:
                    for s in pool.map(record_one, [cfg] * len(plans), plans,
                                      [str(out)] * len(plans)):
                        summaries.append(s)
                        _report(rep, stage, s)
    except (KeyboardInterrupt, BrokenProcessPool):
        _write_index(cfg, out, plans, summaries, t0, interrupted=True)
        print(f"interrupted after {len(summaries)} of {len(plans)} demonstrations: "
              f"{DATASET_INDEX} lists them; the one cut off was not kept",
              file=sys.stderr, flush=True)
        raise KeyboardInterrupt from None
    _write_index(cfg, out, plans, summaries, t0, interrupted=False)
    ok = sum(s["outcome"]["kind"] == "success" for s in summaries)
    print(f"done: {ok}/{len(summaries)} succeeded, {time.perf_counter() - t0:.1f} s", flush=True)
    print(drop_coverage(summaries), flush=True)
    return summaries


def _write_index(cfg: DemosConfig, out: Path, plans: list[dict], summaries: list[dict],
                 t0: float, *, interrupted: bool) -> None:
    """``dataset.json``: the plan and the finished recordings (written last, atomically)."""
    index = {"schema": "assistance-study/demos", "schema_version": 1, "seed": cfg.seed,
             "n": cfg.n, "plans": plans, "demonstrations": summaries,
             "interrupted": interrupted,
             "apparatus": asdict(cfg.apparatus), "operator": asdict(cfg.operator),
             "wall_time_s": time.perf_counter() - t0}
    tmp = out / f".{DATASET_INDEX}.tmp"
    tmp.write_text(json.dumps(index, indent=1))
    os.replace(tmp, out / DATASET_INDEX)


def drop_coverage(summaries: list[dict]) -> str:
    """One line on how many successful demonstrations include a drop. A segmenter fit on a set
    with none has never seen a dropped tube and a re-grasp; in live assisted trials with a drop
    it then misreads the re-grasp (docs/segmenter.md), so the user should know."""
    ok = [s for s in summaries if s["outcome"]["kind"] == "success"]
    n = sum(s["drops"] > 0 for s in ok)
    if n == 0:
        return (f"none of the {len(ok)} successful demonstrations has a drop: a segmenter fit on "
                f"them has never seen a dropped tube or a re-grasp")
    return f"{n} of the {len(ok)} successful demonstrations include a drop"


def _report(rep: Reporter, stage: Stage, s: dict) -> None:
    """One finished demonstration: ``[k/n] name: outcome in T s (F frames, Rx real time);
    elapsed E s, about L s left``."""
    stage.advance()
    ct = s["completion_time_s"]
    rep.say(f"  [{stage.k}/{stage.total}] {s['name']}: {s['outcome']['kind']}"
            f"{'' if ct is None else f' in {ct:.1f} s'} ({s['frames']} frames, "
            f"{s['realtime_factor']:.1f}x real time); {stage.status()}")
