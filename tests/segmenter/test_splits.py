"""Splits by demonstration, and the covering of recording conditions (segmenter.splits)."""
from __future__ import annotations

import numpy as np
import pytest

import segmenter.splits as splits
from segmenter.data import Demonstration
from segmenter.errors import DataError
from segmenter.splits import (UncoveredSplitWarning, conditions_of, cv_folds, demo_folds,
                              split_demonstrations)


def demo(i: int, **conditions) -> Demonstration:
    return Demonstration(f"d{i}", None, np.zeros((2, 14)), np.zeros(2, int), np.arange(2.0),
                         conditions)


def test_split_and_folds():
    names = list(range(14))
    demos = [demo(i) for i in names]
    train, test = split_demonstrations(demos, n_test=5, seed=0)
    assert len(train) == 9 and len(test) == 5
    assert {d.name for d in train}.isdisjoint({d.name for d in test})
    with pytest.raises(DataError, match="needs at least 7 demonstrations .* got 6"):
        split_demonstrations(demos[:6], n_test=5, min_train=2)
    folds = cv_folds(14, 3, seed=0)
    assert sorted(np.concatenate([te for _, te in folds]).tolist()) == names
    for tr, te in folds:
        assert set(tr).isdisjoint(te)
    with pytest.raises(DataError, match="got 3"):
        cv_folds(3, 4)


def uncovered(train, test, key):
    return {d.conditions[key] for d in test} - {d.conditions[key] for d in train}


def test_the_plain_random_draw_is_kept_when_it_already_covers():
    demos = [demo(i, peg=i % 3) for i in range(14)]
    plain = split_demonstrations(demos, 5, seed=0)
    assert not uncovered(*plain, "peg")
    assert split_demonstrations(demos, 5, seed=0, stratify_by=["peg"]) == plain
    plain_folds = cv_folds(14, 3, seed=0)
    covered = demo_folds(demos, 3, seed=0, stratify_by=["peg"])
    assert all(np.array_equal(a, c) and np.array_equal(b, d)
               for (a, b), (c, d) in zip(plain_folds, covered))


def test_every_training_part_covers_the_conditions_of_its_test_part():
    # Three demonstrations of a rare condition (a drop): some random folds hold all three out
    # together, so that fold's training part never shows a drop.
    rare = {0, 1, 2}
    demos = [demo(i, peg=i % 3, had_drop=i in rare) for i in range(13)]
    keys = ["peg", "had_drop"]
    bad_seed = next(s for s in range(500)
                    if any(rare <= set(te.tolist()) for _, te in cv_folds(13, 3, seed=s)))
    for seed in (bad_seed, 0, 1, 2):
        folds = demo_folds(demos, 3, seed=seed, stratify_by=keys)
        assert sorted(np.concatenate([te for _, te in folds]).tolist()) == list(range(13))
        for tr, te in folds:
            assert set(tr).isdisjoint(te)
            for key in keys:
                assert not uncovered([demos[i] for i in tr], [demos[i] for i in te], key)
        again = demo_folds(demos, 3, seed=seed, stratify_by=keys)
        assert [t.tolist() for _, t in folds] == [t.tolist() for _, t in again]
    # The single split: all three drops held out is the case to avoid.
    bad_seed = next(s for s in range(500)
                    if rare <= {int(d.name[1:]) for d in split_demonstrations(demos, 5, seed=s)[1]})
    train, test = split_demonstrations(demos, 5, seed=bad_seed, stratify_by=keys)
    assert not uncovered(train, test, "had_drop") and not uncovered(train, test, "peg")


def test_a_value_only_one_demonstration_has_cannot_be_covered_and_is_left_alone():
    demos = [demo(i, peg=0 if i else 1) for i in range(9)]
    with_unique = demo_folds(demos, 3, seed=0, stratify_by=["peg"])
    plain = cv_folds(9, 3, seed=0)
    assert [t.tolist() for _, t in with_unique] == [t.tolist() for _, t in plain]


def test_no_covering_draw_warns_with_the_uncovered_values(monkeypatch):
    demos = [demo(i, peg=int(i < 2)) for i in range(7)]  # peg=1: demonstrations 0 and 1
    monkeypatch.setattr(splits, "MAX_DRAWS", 1)
    seed = next(s for s in range(100)  # a plain draw that holds both peg=1 demonstrations out
                if {0, 1} <= {int(n.name[1:]) for n in split_demonstrations(demos, 5, 2, s)[1]})
    with pytest.warns(UncoveredSplitWarning, match=r"peg=1 in every training part"):
        split_demonstrations(demos, 5, 2, seed, stratify_by=["peg"])


def test_conditions_are_named_when_missing():
    assert conditions_of([demo(0), demo(1)], ["origin"]) is None  # no conditions recorded
    assert conditions_of([demo(0, origin=1)], []) is None
    with pytest.raises(DataError, match="stratify_by names 'operator', which demonstration "
                                        "'d0' does not record; its conditions: origin"):
        conditions_of([demo(0, origin=1)], ["operator"])


def test_conditions_never_change_a_fingerprint():
    from segmenter.data import fingerprint

    assert fingerprint([demo(0, origin=1)]) == fingerprint([demo(0, origin=2)])
    assert demo(0, origin=1).with_labels(np.ones(2, int)).conditions == {"origin": 1}
