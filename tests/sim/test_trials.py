"""Whole synthetic trials: every peg pair completes in task order with the RCM bound held; the
assistance acts only in its segments and really turns the tool; placebo changes nothing; wrong
targets do not help; a seed reproduces its trial; failures are failures."""
from dataclasses import replace

import numpy as np
import pytest

from contracts.labels import GRASP_SEGMENTS, PLACE_SEGMENTS, REACH_FOR
from study.sim.apparatus import Apparatus
from study.sim.assistance import target_orientation
from study.sim.config import AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.sim.geometry import angle_between, quat_to_mat
from study.sim.operators import make_operator
from study.sim.operators.config import SyntheticOperatorConfig

PAIRS = [(o, t) for o in range(3) for t in range(3)]


def _check_order(labels):
    prev = labels[0]
    assert prev == 0
    for x in labels[1:]:
        if x != prev:
            assert x == prev + 1 or x == REACH_FOR[prev], (prev, x)
        prev = x


@pytest.mark.parametrize("origin,target", PAIRS)
def test_every_peg_pair_completes_in_order(run_trial, origin, target):
    rec = run_trial(origin, target, seed=10 * origin + target)
    m, a = rec.manifest, rec.arrays
    assert m["outcome"] == {"kind": "success", "reason": "completed"}
    assert 15.0 < m["completion_time_s"] < 200.0  # tens of seconds, as a person's
    assert set(np.unique(a["labels"])) == set(range(9))
    _check_order(a["labels"])
    assert a["rcm_error"].max() < 0.002
    assert m["rcm_error_max_m"] == pytest.approx(a["rcm_error"].max())
    # completion time: first operator motion to the tube seated and released on its origin peg
    assert m["completion_time_s"] == pytest.approx(m["duration_s"] - m["t_first_motion_s"])
    assert not a["assist_active"].any()


def test_placebo_equals_unassisted_exactly(run_trial):
    for seed in (1, 2):
        base = run_trial(0, 1, seed=seed)
        placebo = run_trial(0, 1, seed=seed, mode="placebo")
        for k in ("t", "kinematics", "labels", "rcm_error"):
            np.testing.assert_array_equal(base.arrays[k], placebo.arrays[k])
        assert base.manifest["completion_time_s"] == placebo.manifest["completion_time_s"]


def test_same_seed_same_trial(apparatus):
    recs = []
    for _ in range(2):
        op = make_operator(SyntheticOperatorConfig(), apparatus, 2, 0)
        recs.append(run_episode(apparatus, TrialSpec("r", 2, 0, 77), op,
                                AssistanceConfig(mode="assist", source="oracle")))
    for k in recs[0].arrays:
        np.testing.assert_array_equal(recs[0].arrays[k], recs[1].arrays[k])


def test_assistance_acts_only_in_its_segments_and_turns_the_tool(run_trial, apparatus):
    rec = run_trial(1, 2, seed=5, mode="assist", source="oracle")
    a = rec.arrays
    on = a["assist_active"] == 1
    targeted = np.isin(a["predicted"], sorted(GRASP_SEGMENTS | PLACE_SEGMENTS))
    assert on.any()
    assert not (on & ~targeted).any()            # never outside a targeted segment
    for seg in (0, 3, 5, 8):                     # engaged in each kind of targeted segment
        assert on[a["predicted"] == seg].any(), seg
    # at each grasp the jaws hold the predetermined orientation of that peg
    names = rec.manifest["event_names"]
    grasp_t = a["event_t"][a["event_code"] == names.index("grasp")]
    pegs = [apparatus.pegs["left"][1], apparatus.pegs["right"][2]]
    for t, peg in zip(grasp_t, pegs):
        i = int(np.searchsorted(a["t"], t))
        R = quat_to_mat(a["kinematics"][i, 9:13])
        R_goal = target_orientation(peg, apparatus.view_centre)
        assert angle_between(R[:, 2], R_goal[:, 2]) < np.deg2rad(3.0)
    # and the unassisted operator, same seed, grasps in its own (less exact) orientation
    base = run_trial(1, 2, seed=5)
    assert rec.manifest["completion_time_s"] != base.manifest["completion_time_s"]


def test_oracle_shortens_and_wrong_target_does_not(run_trial):
    seeds = (21, 22, 23, 24)
    pairs = [(0, 0), (1, 2), (2, 1), (0, 2)]
    def times(mode, source="oracle"):
        return np.array([run_trial(o, t, seed=s, mode=mode, source=source)
                         .manifest["completion_time_s"] or 240.0
                         for s, (o, t) in zip(seeds, pairs)])
    unassisted = times("none")
    oracle = times("assist")
    wrong = times("wrong_target")
    assert oracle.mean() < unassisted.mean()
    assert wrong.mean() >= unassisted.mean()


def test_timeout_is_a_failure(apparatus_cfg):
    cfg = replace(apparatus_cfg, task=replace(apparatus_cfg.task, timeout_s=3.0))
    ap = Apparatus(cfg)
    op = make_operator(SyntheticOperatorConfig(), ap, 0, 0)
    rec = run_episode(ap, TrialSpec("x", 0, 0, 1), op, AssistanceConfig())
    assert rec.manifest["outcome"] == {"kind": "failed", "reason": "timeout"}
    assert rec.manifest["completion_time_s"] is None


def test_unstable_physics_is_a_failure(apparatus, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the divergence to MUJOCO_LOG.TXT in the cwd
    def corrupt(t, info):
        if t > 1.0:
            apparatus.data.qvel[-6:] = np.nan
    op = make_operator(SyntheticOperatorConfig(), apparatus, 0, 0)
    rec = run_episode(apparatus, TrialSpec("x", 0, 0, 1), op, AssistanceConfig(),
                      on_step=corrupt)
    assert rec.manifest["outcome"] == {"kind": "failed", "reason": "unstable_physics"}
    assert rec.manifest["completion_time_s"] is None
