"""Cost of a ``study calibrate`` population: ``python -m study.bench.calibrate_speed
[--members 4] [--workers 2] [--model PATH] [--out FILE]``.

Measures, as a user runs it (fresh processes, wall and CPU time from the parent, start-up
included), in a temporary folder:

- one synthetic participant of the ``calibrate`` protocol without its segmenter-driven
  ``assisted`` blocks (unassisted, placebo, assisted_oracle: 2 familiarisation + 9 test trials),
  without frames and with frames kept (``apparatus.frames.enabled=true``);
- with ``--model``, one participant of the whole protocol (the assisted blocks driven by that
  segmenter, which reads frames whatever ``frames.enabled`` says);
- the wall time of a population of ``--members`` participants run by
  ``study calibrate --multirun ... hydra/launcher=joblib hydra.launcher.n_jobs=WORKERS``
  (the protocol without assisted blocks, no frames), and its throughput per core.

The machine may be shared: compare rows of one run.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The calibrate protocol without its segmenter-driven blocks.
NO_SEGMENTER = ("protocol.blocks=[{phase:familiarisation,condition:unassisted,trials:2,tlx:false},"
                "{phase:test,condition:unassisted,trials:3,tlx:true},"
                "{phase:test,condition:placebo,trials:3,tlx:true},"
                "{phase:test,condition:assisted_oracle,trials:3,tlx:true}]")


def _study() -> list[str]:
    script = Path(sys.executable).with_name("study")
    return [str(script)] if script.exists() else [sys.executable, "-m", "study.cli"]


def _timed(args: list[str], cwd: Path) -> dict:
    """Run ``study ARGS``; its wall time and the CPU time of it and its children."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(_study() + args, cwd=cwd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"study {' '.join(args[:2])} failed: {r.stderr.strip()[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}


def _trials(cwd: Path, study: str) -> int:
    from study.storage import StudyStore

    with StudyStore.open(cwd / "studies", study, create=False) as store:
        return int(len(store.trials_table()))


def one_participant(cwd: Path, study: str, extra: list[str]) -> dict:
    """One participant (member 1) into a new study."""
    out = _timed(["calibrate", f"study={study}", "participant=1", *extra], cwd)
    out["trials"] = _trials(cwd, study)
    out["wall_s_per_trial"] = round(out["wall_s"] / max(out["trials"], 1), 2)
    return out


def population(cwd: Path, members: int, workers: int) -> dict:
    """A population of ``members`` through the joblib launcher with ``workers`` jobs."""
    out = _timed(["calibrate", "--multirun", "study=bench_population",
                  f"participant=range(1,{members + 1})", "hydra/launcher=joblib",
                  f"hydra.launcher.n_jobs={workers}", f"hydra.sweep.dir={cwd / 'sweep'}",
                  NO_SEGMENTER], cwd)
    out.update(members=members, workers=workers, trials=_trials(cwd, "bench_population"))
    out["members_per_hour"] = round(members / out["wall_s"] * 3600, 1)
    out["members_per_core_hour"] = round(out["members_per_hour"] / workers, 1)
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=4, help="population size of the 2-worker run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--model", default="", help="segmenter model file for the assisted blocks")
    ap.add_argument("--out", default="", help="write the figures as JSON here too")
    args = ap.parse_args(argv)
    res: dict = {"machine": platform.machine(), "cpus": os.cpu_count(),
                 "date": time.strftime("%Y-%m-%d")}
    with tempfile.TemporaryDirectory(prefix="calibrate-speed-") as tmp:
        cwd = Path(tmp)
        res["participant_no_frames"] = one_participant(cwd, "bench_a", [NO_SEGMENTER])
        print(f"one participant, no segmenter, no frames: {res['participant_no_frames']}",
              flush=True)
        res["participant_frames"] = one_participant(
            cwd, "bench_b", [NO_SEGMENTER, "apparatus.frames.enabled=true"])
        print(f"one participant, no segmenter, frames kept: {res['participant_frames']}",
              flush=True)
        if args.model:
            res["participant_segmenter"] = one_participant(
                cwd, "bench_c", [f"model={Path(args.model).resolve()}"])
            print(f"one participant, whole protocol (segmenter): {res['participant_segmenter']}",
                  flush=True)
        res["population"] = population(cwd, args.members, args.workers)
        print(f"population of {args.members}, {args.workers} workers: {res['population']}",
              flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
