"""Same seeds, same trials, bit for bit: the arrays and the manifest (its wall-clock fields aside)
of a few recorded cases match digests kept in ``data/golden_trials.json``. The digests hold on the
platform they were recorded on (MuJoCo, NumPy, Python, machine, and the SIMD extensions NumPy found
on its CPU, which choose the kernels of NumPy and OpenBLAS and so the last bits of their results);
elsewhere the test is skipped.

Regenerate (only when a change of the trials is intended):
``python tests/sim/test_reproducible.py``.
"""
from __future__ import annotations

import hashlib
import json
import platform
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from contracts.interfaces import SegmenterTimings
from study.sim.apparatus import Apparatus
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.sim.operators import make_operator
from study.sim.operators.config import SyntheticOperatorConfig
from study.trialfile import arrays_checksum

GOLDEN = Path(__file__).parent / "data" / "golden_trials.json"
WALL_CLOCK = ("wall_time_s", "realtime_factor", "below_realtime_stretches_s")
#: (origin, target, seed, mode, source) of the cached trials of conftest's ``run_trial``
CACHED = {"oracle_1_2_5": (1, 2, 5, "assist", "oracle"), "none_1_2_5": (1, 2, 5, "none", "oracle"),
          "placebo_0_1_1": (0, 1, 1, "placebo", "oracle")}


class KinematicSegmenter:
    """A deterministic online segmenter of the kinematics (not the pixels), for the frame path."""

    def reset(self) -> None:
        self.n = 0

    def step(self, frame, kinematics, t):
        self.n += 1
        seg = int(abs(kinematics[0]) * 2000 + abs(kinematics[1]) * 700) % 9
        return seg, None, SegmenterTimings(0.001 * self.n, 0.0002, 0.0003, 0.0)


def platform_key() -> dict:
    simd = np.show_config(mode="dicts")["SIMD Extensions"]["found"]
    return {"mujoco": mujoco.__version__, "numpy": np.__version__,
            "python": platform.python_version(), "machine": platform.machine(),
            "numpy_simd": sorted(simd)}


def digest(record, steps: list | None = None) -> dict:
    """Checksum of the arrays, the manifest without its wall-clock fields, and a checksum of the
    ``on_step`` stream when given."""
    manifest = {k: v for k, v in record.manifest.items() if k not in WALL_CLOCK}
    out = {"arrays_sha256": arrays_checksum(record.arrays),
           "manifest": json.loads(json.dumps(manifest))}
    if steps is not None:
        out["on_step_sha256"] = hashlib.sha256(
            json.dumps(steps, sort_keys=True).encode()).hexdigest()
    return out


def segmenter_case() -> dict:
    """A short segmenter-driven trial (frames rendered for the segmenter, not kept): 4 s."""
    cfg = ApparatusConfig()
    cfg = replace(cfg, frames=replace(cfg.frames, enabled=False, width=48, height=40, hz=12.0),
                  task=replace(cfg.task, timeout_s=4.0))
    ap = Apparatus(cfg)
    try:
        op = make_operator(SyntheticOperatorConfig(), ap, 2, 1)
        steps: list = []
        rec = run_episode(ap, TrialSpec("seg", 2, 1, 11, "assisted", 4, {"k": 1}), op,
                          AssistanceConfig(mode="assist", source="segmenter"),
                          segmenter=KinematicSegmenter(),
                          on_step=lambda t, info: steps.append([t, info]))
    finally:
        ap.close()
    return digest(rec, steps)


def _golden() -> dict:
    if not GOLDEN.exists():
        pytest.skip("no golden digests recorded")
    golden = json.loads(GOLDEN.read_text())
    if golden["platform"] != platform_key():
        pytest.skip(f"digests recorded on {golden['platform']}, this is {platform_key()}")
    return golden


def _same(got: dict, want: dict) -> None:
    diff = sorted(k for k in set(got["manifest"]) | set(want["manifest"])
                  if got["manifest"].get(k) != want["manifest"].get(k))
    assert not diff, f"manifest keys differ: {diff}"
    assert got == want


@pytest.mark.parametrize("case", sorted(CACHED))
def test_synthetic_trials_reproduce_bit_for_bit(run_trial, case):
    want = _golden()["cases"][case]
    origin, target, seed, mode, source = CACHED[case]
    _same(digest(run_trial(origin, target, seed=seed, mode=mode, source=source)), want)


def test_segmenter_driven_trial_reproduces_bit_for_bit():
    _same(segmenter_case(), _golden()["cases"]["segmenter_short"])


def main() -> None:
    cfg = ApparatusConfig()
    cfg.frames.enabled = False   # conftest's apparatus
    ap = Apparatus(cfg)
    cases = {}
    for name, (origin, target, seed, mode, source) in CACHED.items():
        op = make_operator(SyntheticOperatorConfig(), ap, origin, target)
        cases[name] = digest(run_episode(ap, TrialSpec(f"t{seed}", origin, target, seed, mode, 0),
                                         op, AssistanceConfig(mode=mode, source=source)))
    ap.close()
    cases["segmenter_short"] = segmenter_case()
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps({"platform": platform_key(), "cases": cases}, indent=1,
                                 sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)


if __name__ == "__main__":
    main()
