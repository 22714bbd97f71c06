"""The segment the assistance acts on: none (unassisted), the simulator's ground truth (the oracle),
or an online segmenter reading the endoscope frames; each prediction takes effect after the
configured delay (``assistance.prediction_delay_s``), so compute time never gives the assistance a
head start."""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from contracts.interfaces import OnlineSegmenter
from study.sim.assistance import SegmentDelay
from study.sim.config import AssistanceConfig
from study.sim.oracle import OracleSegmenter


class SegmentFeed:
    """The assistance's source of segments for one trial.

    Parameters
    ----------
    cfg : AssistanceConfig
        ``mode`` (``none``: no source), ``source`` (``oracle`` or ``segmenter``) and
        ``prediction_delay_s``.
    segmenter : OnlineSegmenter, optional
        The online segmenter of ``source: segmenter``.
    truth : callable
        ``truth() -> int``, the true segment now (the oracle's source).

    Raises
    ------
    ValueError
        An assisted trial with ``source: segmenter`` and no segmenter.
    """

    def __init__(self, cfg: AssistanceConfig, segmenter: Optional[OnlineSegmenter],
                 truth: Callable[[], int]) -> None:
        assisted = cfg.mode != "none"
        if assisted and cfg.source == "oracle":
            self.source: Optional[OnlineSegmenter] = OracleSegmenter(truth)
        else:
            self.source = segmenter if assisted else None
        if assisted and self.source is None:
            raise ValueError("an assisted trial needs an online segmenter (or source: oracle)")
        self.oracle = isinstance(self.source, OracleSegmenter)
        #: whether an online segmenter reads the frames (they must then be rendered)
        self.reads_frames = self.source is not None and not self.oracle
        self._delay = SegmentDelay(cfg.prediction_delay_s, initial=-1)

    @property
    def active(self) -> bool:
        """Whether any source drives the assistance."""
        return self.source is not None

    def reset(self) -> None:
        """Reset the source for a new trial."""
        if self.source is not None:
            self.source.reset()

    def read_frame(self, frame: np.ndarray, kinematics: np.ndarray, t: float
                   ) -> tuple[int, list[float]]:
        """Give a frame to the online segmenter.

        Parameters
        ----------
        frame : ndarray
            The endoscope frame at ``t``.
        kinematics : ndarray
            The kinematic sample at ``t``.
        t : float
            Simulated time, s.

        Returns
        -------
        tuple
            The predicted segment and the per-module seconds (features, standardization,
            prediction, delivery).
        """
        seg, _, timings = self.source.step(frame, kinematics, t)
        self._delay.push(t, int(seg))
        return int(seg), [timings.features, timings.standardization, timings.prediction,
                          timings.delivery]

    def observe_truth(self, t: float) -> None:
        """The oracle reads the true segment at every control step (no-op otherwise)."""
        if self.oracle:
            seg, _, _ = self.source.step(None, None, t)
            self._delay.push(t, int(seg))

    def at(self, t: float) -> int:
        """The segment in effect at ``t`` (-1: none)."""
        return self._delay.at(t) if self.source is not None else -1
