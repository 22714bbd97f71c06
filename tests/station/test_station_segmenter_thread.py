"""The segmenter in its own thread: the loop (and the view) never waits for it."""
import time

import numpy as np
import pytest

from contracts.interfaces import SegmenterTimings
from study.station import AsyncSegmenter


class SlowSegmenter:
    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.calls = 0
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1
        self.calls = 0

    def step(self, frame, kinematics, t):
        time.sleep(self.seconds)
        self.calls += 1
        tr = (0, 1) if self.calls == 2 else None
        return self.calls, tr, SegmenterTimings(features=self.seconds)


def test_step_returns_at_once_with_the_newest_finished_prediction():
    inner = SlowSegmenter(0.05)
    seg = AsyncSegmenter(inner)
    try:
        seg.reset()
        frame = np.zeros((8, 8, 3), np.uint8)
        t0 = time.perf_counter()
        first = seg.step(frame, np.zeros(14), 0.0)
        assert time.perf_counter() - t0 < 0.01
        assert first[0] == -1 and first[1] is None  # nothing finished yet
        out, waited = [], []
        for k in range(40):  # 40 steps of 5 ms: faster than the segmenter
            t1 = time.perf_counter()
            out.append(seg.step(frame, np.zeros(14), 0.005 * k))
            waited.append(time.perf_counter() - t1)
            time.sleep(0.005)
        assert max(waited) < 0.01
        segs = [o[0] for o in out]
        assert segs[-1] >= 2 and np.all(np.diff(segs) >= 0)
        assert sum(o[1] == (0, 1) for o in out) == 1  # a transition is delivered once
        assert seg.stats["replaced"] > 0  # the newest frame wins
        done = [o[2] for o in out if o[0] > 0]
        assert done and all(t.features == pytest.approx(0.05) and t.delivery >= 0.05
                            for t in done)
        seg.reset()
        assert inner.resets == 2 and seg.step(frame, None, 0.0)[0] == -1
    finally:
        seg.close()


def test_a_failing_segmenter_is_reported():
    class Broken(SlowSegmenter):
        def step(self, frame, kinematics, t):
            raise ValueError("boom")

    seg = AsyncSegmenter(Broken(0.0))
    try:
        seg.step(None, None, 0.0)
        time.sleep(0.05)
        with pytest.raises(RuntimeError, match="segmenter thread failed"):
            seg.step(None, None, 0.01)
    finally:
        seg.close()
