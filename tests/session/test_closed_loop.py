"""Closed-loop activation measures on hand-made label streams (study.closed_loop)."""
import numpy as np

from study.sim.activations import activation_measures

# 0 reach_left, 1 grasp_left, 2 transport_right, 3 place_right, 4 return_centre, 5 reach_right


def _t(n, dt=0.1):
    return np.arange(n) * dt


def test_an_on_time_engagement_has_its_delay_and_no_early_or_false_activation():
    truth = np.array([0, 0, 1, 1, 2, 2, 2, 3, 3, 3])
    pred = np.array([0, 0, 0, 1, 1, 2, 2, 2, 3, 3])  # place_right engaged 0.1 s late
    m = activation_measures(truth, pred, _t(10))
    assert m["activations"] == 2  # reach_left at the start, place_right
    assert m["early_activations"] == 0 and m["false_activations"] == 0
    assert m["missed_activations"] == 0
    # delays 0 (reach_left) and 0.1 s (place_right): median 0.05
    assert np.isclose(m["activation_delay_s"], 0.05)


def test_an_engagement_just_before_the_true_start_is_early_with_a_negative_delay():
    truth = np.array([0, 0, 1, 2, 2, 2, 3, 3, 3, 3])
    pred = np.array([0, 0, 1, 2, 3, 3, 3, 3, 3, 3])  # place_right 0.2 s early
    m = activation_measures(truth, pred, _t(10), tolerance_s=0.5)
    assert m["early_activations"] == 1 and m["false_activations"] == 0
    assert np.isclose(m["activation_delay_s"], -0.1)  # median of 0 and -0.2


def test_an_engagement_far_from_any_true_entry_is_false():
    truth = np.array([0] * 2 + [1] * 2 + [2] * 20 + [3] * 4)
    pred = truth.copy()
    pred[8:10] = 3  # place_right read in the middle of transport_right, 1.4 s before its start
    m = activation_measures(truth, pred, _t(len(truth)), tolerance_s=1.0)
    assert m["activations"] == 3
    assert m["false_activations"] == 1 and m["early_activations"] == 0
    # the true place_right entry is found by the later engagement, on time
    assert m["missed_activations"] == 0


def test_a_true_entry_never_engaged_is_missed():
    truth = np.array([0, 0, 1, 2, 2, 3, 3, 3])
    pred = np.array([0, 0, 1, 2, 2, 2, 2, 2])
    m = activation_measures(truth, pred, _t(8))
    assert m["missed_activations"] == 1 and m["activations"] == 1


def test_an_engagement_after_its_segment_has_ended_is_false_and_every_engagement_is_classed():
    truth = np.array([0, 0, 1, 2, 2, 3, 3, 4, 4, 4, 4])
    pred = np.array([0, 0, 1, 2, 2, 2, 2, 2, 3, 3, 4])  # place_right read once return began
    m = activation_measures(truth, pred, _t(11), tolerance_s=1.0)
    assert m["false_activations"] == 1 and m["early_activations"] == 0
    assert m["missed_activations"] == 1  # the true place_right entry was never engaged in time
    assert m["activations"] == 2
