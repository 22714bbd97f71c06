"""Task-order decoding: forward moves only, back to reach after a drop, online = batch."""
from __future__ import annotations

import numpy as np
import pytest

from segmenter.decoding import TaskOrderDecoder, decode, default_drop_returns_to


def truth_sequence(drop: bool = False) -> np.ndarray:
    seq = [0] * 6 + [1] * 4 + [2] * 6
    if drop:
        seq += [0] * 5 + [1] * 4 + [2] * 6   # a drop in transport: back to reach_left
    seq += [3] * 4 + [4] * 5 + [5] * 6 + [6] * 4 + [7] * 6 + [8] * 5
    return np.array(seq)


def fitted_decoder(mode="task_order", **kw) -> TaskOrderDecoder:
    # 20 training sequences, one with a drop: drops are rare, as in real demonstrations
    y = [np.repeat(truth_sequence(), 2)] * 19 + [np.repeat(truth_sequence(drop=True), 2)]
    return TaskOrderDecoder(9, mode=mode, **kw).fit(y, y)


def test_seed_drop_rule():
    assert default_drop_returns_to(9) == [0, 0, 0, 0, 0, 5, 5, 5, 5]
    assert default_drop_returns_to(4) == [0, 0, 0, 0]


def test_argmax_passes_through():
    raw = np.array([0, 3, 3, 1])
    dec = TaskOrderDecoder(9, mode="argmax")
    assert decode(raw, dec).tolist() == raw.tolist()
    dec.reset()
    assert dec.step(0) == (0, None)
    assert dec.step(3) == (3, (0, 3))


def test_task_order_ignores_impossible_and_brief_jumps():
    dec = fitted_decoder()
    truth = np.repeat(truth_sequence(), 2)
    raw = truth.copy()
    raw[3] = 7          # an impossible jump ahead
    raw[25] = 0         # a one-frame flicker back during transport (no drop happened)
    out = decode(raw, dec)
    assert out[3] == 0 and out[25] == 2
    assert np.all(np.diff(out) >= 0)                      # no backward moves without a drop
    assert np.mean(out == truth) > 0.9


def test_task_order_follows_a_drop_back_to_reach():
    dec = fitted_decoder()
    truth = np.repeat(truth_sequence(drop=True), 2)
    out = decode(truth, dec)
    assert np.mean(out == truth) > 0.95
    assert (2, 0) in {(int(a), int(b)) for a, b in zip(out[:-1], out[1:]) if a != b}


def test_persistence_needs_consecutive_frames():
    dec = TaskOrderDecoder(9, mode="persistence", switch_frames=3)
    out = decode(np.array([0, 1, 0, 1, 1, 1, 1, 5, 5, 5, 2, 2, 2]), dec)
    assert out.tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 2]


@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_step_reports_transitions_and_matches_batch(fraction):
    dec = fitted_decoder(min_duration_fraction=fraction)
    raw = np.repeat(truth_sequence(drop=True), 2)
    batch = decode(raw, dec)
    dec.reset()
    stream, transitions = [], []
    for r in raw:
        s, tr = dec.step(r)
        stream.append(s)
        if tr is not None:
            transitions.append(tr)
    assert stream == batch.tolist()
    assert transitions[0] == (0, 1) and (2, 0) in transitions and transitions[-1] == (7, 8)


def test_unfitted_filter_and_bad_drop_map():
    with pytest.raises(ValueError, match="not fitted"):
        TaskOrderDecoder(9).step(0)
    with pytest.raises(ValueError, match="9 segments"):
        TaskOrderDecoder(9, drop_returns_to=[0, 0])
    with pytest.raises(ValueError, match="allowed"):
        TaskOrderDecoder(9, mode="viterbi")


def test_filter_on_cluster_observations():
    """Leaves whose majority label is wrong still inform the filter through P(leaf | segment)."""
    truth = np.repeat(truth_sequence(), 2)
    # observation: leaf = segment // 2 (each leaf shared by two consecutive segments), so a
    # per-frame majority label can never separate the pair; the task order can
    leaves = truth // 2
    raw = np.array([2 * (leaf) for leaf in leaves])          # each leaf's "majority" segment
    dec = TaskOrderDecoder(9).fit([raw] * 10, [truth] * 10, [leaves] * 10, n_obs=5)
    out = decode(raw, dec, leaves)
    assert np.mean(raw == truth) < 0.6
    assert np.mean(out == truth) > 0.8
    with pytest.raises(ValueError, match="pass obs"):
        dec.reset() or dec.step(0)


def test_minimum_durations_stop_the_filter_racing_through_segments():
    """Observations that name a later segment for a few frames (transport_left while placing on
    the right peg, which look alike) carry the plain filter through three segments in a few
    frames; with minimum durations it cannot leave place_right that fast, and a true transition
    is still reported on the frame it happens."""
    truth = np.repeat(truth_sequence(), 2)
    place = np.flatnonzero(truth == 3)
    raw = truth.copy()
    raw[place[2:8]] = 7                                  # 6 frames that look like transport_left
    plain = decode(raw, fitted_decoder())
    chained_dec = fitted_decoder(min_duration_fraction=0.5)
    chained = decode(raw, chained_dec)
    # shortest training runs are 8-12 frames (10 for reach_left, after the drop), so d = 4-6
    assert chained_dec.min_duration_ == [5, 4, 6, 4, 5, 6, 4, 6, 5]
    assert plain[place[2:8]].max() == 7                  # raced to transport_left
    assert chained[place[2:8]].max() <= 4                # at most the next segment
    assert np.mean(chained == truth) > np.mean(plain == truth)
    clean = decode(truth, chained_dec)
    assert np.array_equal(np.flatnonzero(np.diff(clean)), np.flatnonzero(np.diff(truth)))


def test_minimum_duration_zero_is_the_plain_filter_and_old_decoders_still_run():
    y = np.repeat(truth_sequence(drop=True), 2)
    plain = fitted_decoder(min_duration_fraction=0.0)
    assert plain.min_duration_ == [1] * 9 and plain.chain_transition_ is None
    old = fitted_decoder(min_duration_fraction=0.5)
    for name in ("chain_transition_", "chain_segment_", "chain_start_", "min_duration_"):
        delattr(old, name)                               # a decoder pickled before chains
    assert decode(y, old).tolist() == decode(y, plain).tolist()
    with pytest.raises(ValueError, match=r"min_duration_fraction=1.5 is outside \[0, 1\]"):
        TaskOrderDecoder(9, min_duration_fraction=1.5)
