"""protocol.trial_seeds: per_condition keeps every plan's peg pairs and their order and gives each
block its own operator seeds; shared (the default) leaves plans exactly as they were; the option
is validated in one line."""
from __future__ import annotations

import subprocess
import sys

import pytest

from study.config import load_protocol
from study.protocol import make_plan, plan_rng

VALIDITY_BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:3,tlx:true},"
                   "{phase:test,condition:placebo,trials:3,tlx:true}]")


def _trials(plan):
    return [[(t["peg_from"], t["peg_to"], t["seed"]) for t in b["trials"]] for b in plan["blocks"]]


@pytest.mark.parametrize("index", range(4))
def test_per_condition_keeps_the_pegs_and_draws_new_seeds_per_block(index):
    shared = make_plan(load_protocol("seed", [VALIDITY_BLOCKS]), index, plan_rng(0, index))
    own = make_plan(load_protocol("seed", [VALIDITY_BLOCKS, "protocol.trial_seeds=per_condition"]),
                    index, plan_rng(0, index))
    a, b = _trials(shared), _trials(own)
    # the same peg pairs, in the same order, in every block
    assert [[p[:2] for p in blk] for blk in a] == [[p[:2] for p in blk] for blk in b]
    assert shared["condition_order"] == own["condition_order"]
    # shared: both conditions use one set of seeds; per_condition: no seed in two blocks
    assert sorted(s for *_, s in a[0]) == sorted(s for *_, s in a[1])
    seeds = [s for blk in b for *_, s in blk]
    assert len(set(seeds)) == len(seeds)
    assert not set(seeds) & {s for blk in a for *_, s in blk}


def test_the_default_is_shared_and_leaves_the_seed_protocols_plan_unchanged():
    seed = load_protocol("seed")
    assert seed.trial_seeds == "shared"
    explicit = load_protocol("seed", ["protocol.trial_seeds=shared"])
    assert make_plan(seed, 3, plan_rng(7, 3)) == make_plan(explicit, 3, plan_rng(7, 3))


def test_the_calibrate_protocol_has_independent_seeds_per_condition():
    p = load_protocol("calibrate")
    assert p.trial_seeds == "per_condition" and p.same_trials_across_conditions
    assert p.conditions() == ["unassisted", "placebo", "assisted_oracle", "assisted"]
    plan = make_plan(p, 5, plan_rng(0, 5))
    test = [b for b in plan["blocks"] if b["phase"] == "test"]
    pegs = {b["condition"]: sorted((t["peg_from"], t["peg_to"]) for t in b["trials"]) for b in test}
    assert len({tuple(v) for v in pegs.values()}) == 1
    seeds = {b["condition"]: {t["seed"] for t in b["trials"]} for b in test}
    assert not seeds["placebo"] & seeds["unassisted"]


@pytest.mark.parametrize("override, message", [
    ("protocol.trial_seeds=random", "protocol.trial_seeds='random' is invalid: allowed: shared, "
                                    "per_condition"),
    ("protocol.same_trials_across_conditions=false",
     "per_condition needs same_trials_across_conditions=true"),
])
def test_a_bad_trial_seeds_is_one_line(override, message, tmp_path):
    args = ["plan", "participant_index=0"]
    if "same_trials" in override:
        args += ["protocol.trial_seeds=per_condition"]
    r = subprocess.run([sys.executable, "-m", "study.cli", *args, override], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert message in r.stderr and r.stderr.strip().count("\n") == 0
