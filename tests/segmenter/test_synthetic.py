"""The synthetic demonstrations follow the task order, with drops back to reach."""
from __future__ import annotations

import numpy as np

from segmenter.data import validate_demonstration
from segmenter.metrics import segments_of
from segmenter.synthetic import make_demonstrations


def test_task_order_and_drops():
    plain = make_demonstrations(2, seed=1, image_size=16, frame_hz=5, render=False)
    for d in plain:
        assert segments_of(d.labels)[0].tolist() == list(range(9))
        validate_demonstration(d, n_segments=9, need_frames=False, need_labels=True)
    (dropped,) = make_demonstrations(1, seed=2, image_size=16, frame_hz=5, p_drop=1.0)
    runs = segments_of(dropped.labels)[0].tolist()
    assert runs[:6] == [0, 1, 2, 0, 1, 2] and runs[-1] == 8    # at most two drops per half
    assert dropped.frames.shape == (dropped.n_frames, 16, 16, 3)
    assert dropped.frames.dtype == np.uint8
    again = make_demonstrations(1, seed=2, image_size=16, frame_hz=5, p_drop=1.0)[0]
    assert np.array_equal(again.frames, dropped.frames)       # seeded: reproducible
