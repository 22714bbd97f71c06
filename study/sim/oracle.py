"""The oracle online segmenter: reads the simulator's ground truth. It serves tests and the
``assisted_oracle`` condition (the largest effect the assistance can have)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from contracts.interfaces import SegmenterTimings


class OracleSegmenter:
    """Implements the online-segmenter interface from a ground-truth source ``segment_fn``."""

    def __init__(self, segment_fn) -> None:
        self.segment_fn = segment_fn
        self._last: Optional[int] = None

    def reset(self) -> None:
        self._last = None

    def step(self, frame: Optional[np.ndarray], kinematics: np.ndarray, t: float):
        seg = int(self.segment_fn())
        trans = None if self._last is None or seg == self._last else (self._last, seg)
        self._last = seg
        return seg, trans, SegmenterTimings()
