"""Session plans from the seed protocol: 12 trials, AB/BA counterbalancing, the same peg pairs and
seeds in both conditions, deterministic from the seeds; Latin squares for more conditions."""
from __future__ import annotations

import json
from collections import Counter

import pytest
from harness_helpers import seed_protocol

from study.config import load_protocol
from study.protocol import (condition_order, make_plan, plan_rng, validate_plan, williams_rows)


@pytest.fixture(scope="module")
def seed():
    return seed_protocol()


@pytest.mark.parametrize("index", range(6))
def test_seed_protocol_plan(seed, index):
    plan = make_plan(seed, index, plan_rng(7, index), participant=f"P{index:02d}", study_seed=7)
    assert plan["n_trials"] == 12
    blocks = plan["blocks"]
    assert [b["phase"] for b in blocks] == ["familiarisation"] * 2 + ["test"] * 2
    assert all(len(b["trials"]) == 3 for b in blocks)
    expected = ["unassisted", "assisted"] if index % 2 == 0 else ["assisted", "unassisted"]
    assert [b["condition"] for b in blocks] == expected * 2
    assert [b["tlx"] for b in blocks] == [False, False, True, True]
    assert [t["seq"] for b in blocks for t in b["trials"]] == list(range(1, 13))
    for phase in ("familiarisation", "test"):
        a, b = [blk for blk in blocks if blk["phase"] == phase]
        key = lambda t: (t["peg_from"], t["peg_to"], t["seed"])  # noqa: E731
        assert Counter(map(key, a["trials"])) == Counter(map(key, b["trials"]))
        for t in a["trials"]:
            assert 0 <= t["peg_from"] <= 2 and 0 <= t["peg_to"] <= 2
    # the two phases draw different trials
    fam = {t["seed"] for b in blocks[:2] for t in b["trials"]}
    test = {t["seed"] for b in blocks[2:] for t in b["trials"]}
    assert fam.isdisjoint(test)
    # plain JSON data, valid
    assert json.loads(json.dumps(plan)) == plan
    validate_plan(plan)


def test_plans_are_deterministic_and_shuffled(seed):
    a = make_plan(seed, 3, plan_rng(1, 3))
    assert a == make_plan(seed, 3, plan_rng(1, 3))
    assert a != make_plan(seed, 3, plan_rng(2, 3))
    # within a participant the shared trials are shuffled per block (not always the same order)
    orders = []
    for i in range(10):
        p = make_plan(seed, i, plan_rng(0, i))
        for phase in (0, 2):
            orders.append([t["seed"] for t in p["blocks"][phase]["trials"]]
                          == [t["seed"] for t in p["blocks"][phase + 1]["trials"]])
    assert not all(orders)
    # pegs within a block are distinct pairs (drawn without replacement)
    pairs = [(t["peg_from"], t["peg_to"]) for t in a["blocks"][0]["trials"]]
    assert len(set(pairs)) == len(pairs)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_williams_latin_square_is_balanced(n):
    rows = williams_rows(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for pos in range(n):  # every condition equally often in every position
        assert len(set(Counter(r[pos] for r in rows).values())) == 1
    follows = Counter((r[i], r[i + 1]) for r in rows for i in range(n - 1))
    assert len(follows) == n * (n - 1) and len(set(follows.values())) == 1


def test_four_conditions_use_a_latin_square():
    proto = load_protocol("seed", [
        "protocol.blocks=[{phase: test, condition: unassisted, trials: 2},"
        "{phase: test, condition: assisted, trials: 2},"
        "{phase: test, condition: placebo, trials: 2},"
        "{phase: test, condition: wrong_target, trials: 2, tlx: true, rest_after_s: 60}]",
        "protocol.rest_between_blocks_s=30"])
    orders = [tuple(b["condition"] for b in make_plan(proto, i, plan_rng(0, i))["blocks"])
              for i in range(4)]
    assert len(set(orders)) == 4
    for pos in range(4):
        assert len({o[pos] for o in orders}) == 4
    plan = make_plan(proto, 0, plan_rng(0, 0))
    assert [b["rest_after_s"] for b in plan["blocks"]] == [30.0, 30.0, 30.0, 60.0]
    sets = [Counter((t["peg_from"], t["peg_to"], t["seed"]) for t in b["trials"])
            for b in plan["blocks"]]
    assert all(s == sets[0] for s in sets)


def test_no_counterbalance_keeps_the_written_order():
    proto = load_protocol("seed", ["protocol.counterbalance=none"])
    for i in range(3):
        assert [b["condition"] for b in make_plan(proto, i, plan_rng(0, i))["blocks"]] == \
            ["unassisted", "assisted"] * 2
    assert condition_order(["a", "b"], 1) == ["b", "a"]


def test_validate_plan_rejects_a_broken_plan(seed):
    plan = make_plan(seed, 0, plan_rng(0, 0))
    bad = json.loads(json.dumps(plan))
    bad["blocks"][1]["trials"][0]["seed"] = -1
    with pytest.raises(ValueError, match="seed"):
        validate_plan(bad)
    bad = json.loads(json.dumps(plan))
    bad["n_trials"] = 11
    with pytest.raises(ValueError, match="n_trials"):
        validate_plan(bad)


def test_familiarisation_keeps_the_conditions_its_blocks_state():
    """The validity protocol familiarises unassisted only: every participant does, while its
    four test conditions follow the Latin square. The seed protocol's familiarisation has both
    conditions and follows each participant's order, as its test blocks do."""
    proto = load_protocol("validity")
    test_orders = []
    for i in range(4):
        blocks = make_plan(proto, i, plan_rng(0, i))["blocks"]
        fam = [b["condition"] for b in blocks if b["phase"] == "familiarisation"]
        assert fam == ["unassisted"], (i, fam)
        test_orders.append(tuple(b["condition"] for b in blocks if b["phase"] == "test"))
    assert len(set(test_orders)) == 4
    for pos in range(4):
        assert len({o[pos] for o in test_orders}) == 4
    seed = load_protocol("seed")
    for i, first in enumerate(["unassisted", "assisted"] * 2):
        blocks = make_plan(seed, i, plan_rng(0, i))["blocks"]
        for phase in ("familiarisation", "test"):
            assert [b["condition"] for b in blocks if b["phase"] == phase][0] == first
