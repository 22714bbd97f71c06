"""Speed of ``study power`` on a 4-participant pilot: ``python -m study.bench.power_speed
[--runs 1]``.

The pilot is :func:`analysis.synthetic.synthetic_study` with 4 participants (3 test trials per
condition, one NASA-TLX form per test block), brought in with ``study import`` in a temporary
folder. ``study power`` then runs with its defaults, as a user runs it (a fresh process, wall
time from the parent): 2 primary outcomes x 19 values of n x 5000 paired replicates per effect
source, and the mixed model at 6 values of n x 3 trial counts x 200 replicates per effect source.
The target is 60 s on a 2-core machine. Prints the wall time (median of ``--runs``), the CPU
time, and the time of each stage from ``study power``'s own lines. The machine may be shared:
compare rows of one run.
"""
from __future__ import annotations

import argparse
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 60.0


def _study() -> list[str]:
    script = Path(sys.executable).with_name("study")
    return [str(script)] if script.exists() else [sys.executable, "-m", "study.cli"]


def make_pilot(folder: Path, name: str = "pilot") -> Path:
    """Import a synthetic 4-participant pilot into ``folder/studies``; returns that root."""
    import numpy as np

    from analysis.synthetic import synthetic_study

    trials, tlx = synthetic_study(4, rng=np.random.default_rng(0), study=name)
    trials.to_csv(folder / "trials.csv", index=False)
    tlx.to_csv(folder / "tlx.csv", index=False)
    root = folder / "studies"
    r = subprocess.run(_study() + ["import", f"storage.root={root}", f"study={name}",
                                   f"trials={folder / 'trials.csv'}", f"tlx={folder / 'tlx.csv'}"],
                       cwd=folder, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"study import failed: {r.stderr.strip()}")
    return root


def time_power(root: Path, cwd: Path, runs: int, name: str = "pilot") -> dict:
    """Wall and CPU time of ``study power`` (each run into a fresh output folder)."""
    import resource

    walls, cpus, lines = [], [], []
    for k in range(runs):
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run(_study() + ["power", f"storage.root={root}", f"study={name}",
                                       f"out={cwd / f'power{k}'}"],
                           cwd=cwd, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime)
        if r.returncode != 0:
            raise SystemExit(f"study power failed: {r.stderr.strip()}")
        lines = [ln for ln in r.stdout.splitlines() if re.match(r"power: .* done in", ln)]
    return {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus), "stages": lines}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=1)
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="power-bench-"))
    try:
        res = time_power(make_pilot(folder), folder, args.runs)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    for ln in res["stages"]:
        print(f"  {ln}")
    verdict = "within" if res["wall_s"] <= TARGET_S else "over"
    print(f"study power, 4-participant pilot, defaults: {res['wall_s']:.1f} s wall "
          f"({res['cpu_s']:.1f} s CPU), {verdict} the {TARGET_S:.0f} s target")
    return res


if __name__ == "__main__":
    main()
