"""Each metric against examples computed by hand."""
from __future__ import annotations

import numpy as np
import pytest

from segmenter.metrics import (activation_scores, edit_score, f1_at, f1_counts, f1_per_sequence,
                               frame_accuracy, levenshtein, match_transitions, nmi, segments_of,
                               transition_scores)

A_TRUE = np.array([0] * 4 + [1] * 4 + [2] * 2)   # segments [0,4) [4,8) [8,10)
A_PRED = np.array([0] * 5 + [1] * 1 + [2] * 4)   # IoUs 4/5, 1/4, 2/4
B_TRUE = np.zeros(6, int)
B_PRED = np.array([0, 0, 1, 0, 0, 0])            # two predicted 0-segments for one true one


def test_frame_accuracy():
    assert frame_accuracy([0, 0, 1, 1], [0, 1, 1, 1]) == 0.75
    with pytest.raises(ValueError):
        frame_accuracy([0, 1], [0])


def test_segments_and_levenshtein():
    lab, s, e = segments_of([3, 3, 1, 1, 1, 3])
    assert lab.tolist() == [3, 1, 3] and s.tolist() == [0, 2, 5] and e.tolist() == [2, 5, 6]
    assert levenshtein("kitten", "sitting") == 3
    assert levenshtein([], [1, 2]) == 2


def test_edit_score():
    # collapsed: truth [0, 1, 2], prediction [0, 1, 3, 2]: one insertion over max length 4
    assert edit_score([0, 0, 1, 1, 2], [0, 1, 1, 3, 2]) == pytest.approx(75.0)
    assert edit_score(A_TRUE, A_TRUE) == 100.0
    assert edit_score([0, 0, 0], [1, 1, 1]) == 0.0


def test_f1_single_sequences():
    assert f1_counts(A_TRUE, A_PRED, 0.10) == (3, 0, 0)
    assert f1_counts(A_TRUE, A_PRED, 0.25) == (3, 0, 0)   # IoU 1/4 counts at tau = 0.25
    assert f1_counts(A_TRUE, A_PRED, 0.50) == (2, 1, 1)
    assert f1_per_sequence(A_TRUE, A_PRED, 0.50) == pytest.approx(200 / 3)
    # the second 0-segment finds the true segment already matched: a false positive
    assert f1_counts(B_TRUE, B_PRED, 0.10) == (1, 2, 0)
    assert f1_per_sequence(B_TRUE, B_PRED, 0.10) == pytest.approx(50.0)
    assert f1_counts(B_TRUE, B_PRED, 0.50) == (1, 2, 0)   # 2/6 < 0.5, then 3/6 >= 0.5


def test_f1_sums_counts_over_sequences():
    # tau 0.5: A (2, 1, 1) + B (1, 2, 0) = (3, 3, 1): P = 0.5, R = 0.75, F1 = 60
    assert f1_at([A_TRUE, B_TRUE], [A_PRED, B_PRED], 0.50) == pytest.approx(60.0)
    per_seq = np.mean([f1_per_sequence(A_TRUE, A_PRED, 0.5), f1_per_sequence(B_TRUE, B_PRED, 0.5)])
    assert per_seq == pytest.approx((200 / 3 + 50) / 2)


def test_transitions_within_tolerance():
    t = np.arange(10.0)
    truth = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 2])       # transitions at 3 s and 6 s
    pred = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 1])        # at 4, 7 and 9 s
    r = transition_scores([truth], [pred], [t], tolerance_s=1.0)
    assert (r["n_true"], r["n_pred"], r["n_matched"]) == (2, 3, 2)
    assert r["precision"] == pytest.approx(2 / 3) and r["recall"] == 1.0
    assert r["delays"] == [1.0, 1.0]
    r = transition_scores([truth], [pred], [t], tolerance_s=0.5)
    assert r["precision"] == 0.0 and r["recall"] == 0.0
    r = transition_scores([truth], [np.zeros(10, int)], [t], tolerance_s=1.0)
    assert np.isnan(r["precision"]) and r["recall"] == 0.0


def test_each_prediction_matches_once():
    n, pairs = match_transitions(np.array([5.0, 6.0]), np.array([5.5]), 1.0)
    assert n == 1 and pairs == [(0, 0)]
    # greedy in time order still finds the full matching
    n, _ = match_transitions(np.array([5.0, 6.0]), np.array([4.5, 5.6]), 1.0)
    assert n == 2


def test_nmi():
    y = np.array([0, 0, 1, 1, 2, 2])
    assert nmi(y, np.array([5, 5, 3, 3, 9, 9])) == pytest.approx(1.0)
    assert nmi(np.array([0, 1, 0, 1]), np.array([0, 0, 1, 1])) == pytest.approx(0.0)


def test_activation_scores():
    t = np.arange(10.0)
    truth = np.array([0, 0, 1, 1, 1, 2, 2, 3, 3, 3])
    pred = np.array([0, 0, 0, 1, 1, 2, 3, 2, 3, 3])
    r = activation_scores(truth, pred, t, targets=[1, 3], tolerance_s=0.5)
    # entry into 1 at 2 s found at 3 s; entry into 3 at 7 s found at 8 s; the 3 at 6 s is
    # early by 1 s (> 0.5 s tolerance) while the truth is 2: a false activation
    assert r["delays"] == [1.0, 1.0]
    assert r["missed"] == 0 and r["false_activations"] == 1
