"""Benchmark of the apparatus (the figures of docs/apparatus.md): \
``python -m study.bench.sim_speed``.

Measures, in one run on this machine: bare ``mj_step`` of the same model (the physics alone),
the real-time factor of whole synthetic trials without frames and with 224x224 frames at 10 Hz,
their ratio to bare stepping, the wall time of a control step without frames beside that of its
bare physics, render time per frame, and trial-file size and write time per simulated minute.
Compare ratios, not absolute seconds: the machine is shared and noisy.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from study.sim.apparatus import Apparatus  # noqa: E402
from study.sim.config import ApparatusConfig, AssistanceConfig  # noqa: E402
from study.sim.episode import TrialSpec, run_episode  # noqa: E402
from study.sim.operators import make_operator  # noqa: E402
from study.sim.operators.config import SyntheticOperatorConfig  # noqa: E402
from study.trialfile import write_trial  # noqa: E402


def bare_step_rate(cfg: ApparatusConfig, seconds: float = 20.0) -> float:
    """Simulated seconds per wall second of plain mj_step on the apparatus model."""
    ap = Apparatus(cfg)
    ap.reset(ap.pegs["left"][0])
    n = int(seconds / cfg.timestep)
    t0 = time.perf_counter()
    mujoco.mj_step(ap.model, ap.data, nstep=n)
    return seconds / (time.perf_counter() - t0)


def trial_rates(cfg: ApparatusConfig, seeds: list[int]) -> list[dict]:
    ap = Apparatus(cfg)
    out = []
    for s in seeds:
        o, t = s % 3, (s // 3) % 3
        op = make_operator(SyntheticOperatorConfig(), ap, o, t)
        t0 = time.perf_counter()
        rec = run_episode(ap, TrialSpec(f"b{s}", o, t, s), op, AssistanceConfig())
        wall = time.perf_counter() - t0
        m = rec.manifest
        out.append({"seed": s, "sim_s": m["duration_s"], "wall_s": wall,
                    "rtf": m["duration_s"] / wall, "record": rec})
    ap.close()
    return out


def render_ms(cfg: ApparatusConfig, n: int = 200) -> float:
    ap = Apparatus(cfg)
    ap.render(cfg.frames.width, cfg.frames.height)
    t0 = time.perf_counter()
    for _ in range(n):
        ap.render(cfg.frames.width, cfg.frames.height)
    ap.close()
    return 1000 * (time.perf_counter() - t0) / n


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    base = ApparatusConfig()
    no_frames = replace(base, frames=replace(base.frames, enabled=False))
    seeds = list(range(args.trials))
    bare = bare_step_rate(base)
    plain = trial_rates(no_frames, seeds)
    framed = trial_rates(base, seeds)
    r_ms = render_ms(base)
    sizes, writes = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k, row in enumerate(framed):
            p = Path(tmp) / f"t{k}.trial.zip"
            t0 = time.perf_counter()
            write_trial(p, row["record"])
            writes.append(time.perf_counter() - t0)
            sizes.append(p.stat().st_size / 1e6 / (row["sim_s"] / 60.0))
    rtf_plain = float(np.median([r["rtf"] for r in plain]))
    rtf_framed = float(np.median([r["rtf"] for r in framed]))
    step_us = 1e6 / (rtf_plain * base.control_hz)        # wall time of a control step
    bare_step_us = 1e6 / (bare * base.control_hz)        # its physics (substeps), bare
    result = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or ''}",
        "mujoco": mujoco.__version__,
        "bare_mj_step_rtf": bare,
        "trial_rtf_no_frames": rtf_plain,
        "trial_rtf_frames_224_10hz": rtf_framed,
        "ratio_no_frames_to_bare": rtf_plain / bare,
        "ratio_frames_to_bare": rtf_framed / bare,
        "control_step_us_no_frames": step_us,
        "bare_physics_us_per_control_step": bare_step_us,
        "render_ms_224": r_ms,
        "trial_file_mb_per_sim_minute": float(np.median(sizes)),
        "trial_file_write_s": float(np.median(writes)),
        "trials": args.trials,
    }
    print(f"machine: {result['machine']} (MuJoCo {result['mujoco']})")
    print(f"bare mj_step:                      {bare:7.1f}x real time")
    print(f"synthetic trial, no frames:        {rtf_plain:7.1f}x real time "
          f"({rtf_plain / bare:.2f} of bare stepping)")
    print(f"synthetic trial, 224x224 @ 10 Hz:  {rtf_framed:7.1f}x real time "
          f"({rtf_framed / bare:.2f} of bare stepping)")
    print(f"control step, no frames:           {step_us:7.0f} us "
          f"(its physics bare: {bare_step_us:.0f} us)")
    print(f"render 224x224:                    {r_ms:7.1f} ms/frame")
    print(f"trial file:                        {result['trial_file_mb_per_sim_minute']:7.1f} "
          f"MB per simulated minute, written in {result['trial_file_write_s']:.2f} s")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
