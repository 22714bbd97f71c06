"""Start-up time of the ``study`` command: ``python -m study.bench.startup [--runs 5]``.

Times whole calls as a user makes them (a fresh process each, wall time from the parent) and
prints the median of ``--runs`` runs per command (and the median CPU time of a call):
``study --help`` (the dispatcher alone),
``study status study=NAME`` on a small study (two synthetic participants enrolled, one session
started, in a temporary folder), a few more record verbs, and the error paths
(:func:`error_cases`: refused commands, each to be one line well under a second, before any
model, simulator or window is imported). The verbs that touch no model or
simulator should start in well under a second; ``python -X importtime -m study.cli status
--help 2>imp.txt`` shows what a call imports. The machine may be shared: compare rows of one
run, not runs of different days.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _study_command() -> list[str]:
    script = Path(sys.executable).with_name("study")
    return [str(script)] if script.exists() else [sys.executable, "-m", "study.cli"]


def make_small_study(root: Path, name: str = "bench") -> None:
    """A study with two synthetic participants, one of them with a session started."""
    from study.config import load_protocol
    from study.protocol import make_plan, plan_rng
    from study.storage import StudyStore

    proto = load_protocol("seed")
    with StudyStore.open(root, name, create=True) as store:
        for code in ("P01", "P02"):
            p = store.enroll_participant(code, synthetic=True, fields=proto.participant_fields,
                                         metadata={}, consent=None, participant_index=None)
            if code == "P01":
                plan = make_plan(proto, p.index, plan_rng(0, p.index), participant=code,
                                 study_seed=0)
                store.start_session(code, plan, config={"bench": True})


def _children_cpu_s() -> float:
    import resource

    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


#: The environment variables through which pygame would find a screen.
SCREEN_VARS = ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")


def error_cases(root: Path) -> dict[str, tuple[list[str], bool]]:
    """Refused commands, each a one-line error with exit status 2, that should come at once:
    label -> (arguments, whether to run it without a screen). None may import torch, mujoco,
    pandas or pygame before refusing (``tests/cli/test_cli_commands.py`` checks that)."""
    store = [f"storage.root={root}", "study=bench"]
    return {
        "study run participant=John": (["run", *store, "participant=John"], False),
        "study run operator=keyboard (no display)": (
            ["run", *store, "participant=P09", "operator=keyboard"], True),
        "study run (no segmenter model)": (["run", *store, "participant=P09"], False),
        "study demos n=-1": (["demos", "n=-1"], False),
        "study trial seed=x": (["trial", "seed=x"], False),
        "study fit demos=MISSING": (["fit", *store, "demos=no-such-folder"], False),
        "study correct reason=a;b": (["correct", *store, "reason=a;b"], False),
        "study plan participant=John": (["plan", "participant=John"], False),
    }


def time_call(argv: list[str], runs: int, cwd: Path, *, expect_rc: int = 0,
              env: dict | None = None) -> dict:
    """Wall time of each call (and the CPU time it used: steadier than wall time on a shared
    machine); a call that exits with another status than ``expect_rc`` is reported failed."""
    times, cpu, rc = [], [], None
    for _ in range(runs):
        c0, t0 = _children_cpu_s(), time.perf_counter()
        r = subprocess.run(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           text=True, env=env)
        times.append(time.perf_counter() - t0)
        cpu.append(_children_cpu_s() - c0)
        rc = r.returncode
        if rc != expect_rc:
            last = (r.stderr.strip().splitlines() or [""])[-1]
            return {"failed": f"exit status {rc}: {last[:80]}"}
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "cpu_median_s": statistics.median(cpu), "runs": runs}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="calls per command (median reported)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)

    tmp = Path(tempfile.mkdtemp(prefix="study-startup-"))
    try:
        root = tmp / "studies"
        make_small_study(root)
        study = _study_command()
        store = [f"storage.root={root}", "study=bench"]
        cases = {
            "study --help": ["--help"],
            "study --version": ["--version"],
            "study status study=bench": ["status", *store],
            "study status --help": ["status", "--help"],
            "study plan": ["plan"],
            "study export --cfg job": ["export", "--cfg", "job", *store],
        }
        subprocess.run([*study, "--help"], stdout=subprocess.DEVNULL)  # warm the file cache
        rows = {label: time_call([*study, *a], args.runs, tmp) for label, a in cases.items()}
        no_screen = {k: v for k, v in os.environ.items() if k not in SCREEN_VARS}
        for label, (a, headless) in error_cases(root).items():
            rows[f"error: {label}"] = time_call([*study, *a], args.runs, tmp, expect_rc=2,
                                                env=no_screen if headless else None)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    if args.json:
        print(json.dumps({"python": sys.version.split()[0], "cpus": os.cpu_count(),
                          "rows": rows}, indent=1))
    else:
        width = max(len(k) for k in rows)
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"{'command':<{width}}  median s  min s  max s  cpu s  (runs: {args.runs}, "
              f"{os.cpu_count()} CPUs, load {load:.1f})")
        for label, r in rows.items():
            if "failed" in r:
                print(f"{label:<{width}}  failed: {r['failed']}")
            else:
                print(f"{label:<{width}}  {r['median_s']:8.2f}  {r['min_s']:5.2f}  "
                      f"{r['max_s']:5.2f}  {r['cpu_median_s']:5.2f}")
    return rows


if __name__ == "__main__":
    main()
