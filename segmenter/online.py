"""The online segmenter: one frame and kinematic sample in, segment and transition out, timed.

It implements the harness's online-segmenter interface (``reset()``, ``step(frame, kinematics, t)
-> (segment_id, (from, to) or None, timings)``). Each module is timed with ``time.perf_counter``
as in the seed's Table II:

- ``features``: the rendered uint8 frame -> resize/normalise -> ResNet18 -> autoencoder code;
- ``standardization``: checking the kinematic sample and standardizing it;
- ``prediction``: the mixture prediction and the task-order decoding;
- ``delivery``: handing the result to the robot controller through the ``delivery`` callback
  (default: a no-op call, so the figure is the call overhead; the study runner passes its own).

A step with ``frame=None`` (no frame at this control step) reuses the last frame's visual code
(``features`` time 0); before any frame it returns the decoder's current segment without
predicting. Over a stream of a demonstration's frames it returns exactly what
:meth:`segmenter.model.Segmenter.predict` returns for that demonstration (tested).
"""
from __future__ import annotations

import time
from typing import Callable, Optional

import numpy as np

from contracts.interfaces import SegmenterTimings
from segmenter.data import N_KINEMATIC, validate_kinematics_sample
from segmenter.errors import NotFittedError
from segmenter.features import FeatureSet
from segmenter.methods import predict_with_observations


#: Seconds per module for one step: the contract's record (``contracts.interfaces``).
Timings = SegmenterTimings


MODULES = ("features", "standardization", "prediction", "delivery")


def _no_delivery(segment: int, transition: Optional[tuple[int, int]]) -> None:
    return None


class OnlineSegmenter:
    """Wraps a fitted :class:`segmenter.model.Segmenter` whose method predicts frame by frame.

    ``delivery(segment, transition)`` is called once per step (timed); ``decode`` overrides the
    config's decoder mode (``"task_order"``, ``"persistence"`` or ``"argmax"``). Set torch's
    thread count in the caller (one per parallel worker); this class leaves it alone.
    """

    def __init__(self, model, delivery: Optional[Callable] = None,
                 decode: Optional[str] = None) -> None:
        if not hasattr(model, "model_"):
            raise NotFittedError("OnlineSegmenter needs a fitted Segmenter")
        if not getattr(model.model_, "per_frame", False):
            raise ValueError(f"method {model.method!r} needs whole demonstrations; it cannot "
                             f"run frame by frame")
        self.model = model
        self.delivery = delivery or _no_delivery
        self.decoder = model.decoder(decode)
        self._visual = model.features_.visual_
        self._kin = model.features_.kinematic_
        self._use_kin = model.features_.kinematic_enabled_
        self.reset()

    def reset(self) -> None:
        """Start a new trial: decoder back to the start segment, elapsed time from the next step."""
        self.decoder.reset()
        self._t0: Optional[float] = None
        self._last_code: Optional[np.ndarray] = None
        self.n_steps = 0

    def step(self, frame: Optional[np.ndarray], kinematics: np.ndarray, t: float
             ) -> tuple[int, Optional[tuple[int, int]], Timings]:
        pc = time.perf_counter
        t0 = pc()
        if self._t0 is None:
            self._t0 = float(t)
        code = None
        if self._visual is not None:
            if frame is not None:
                self._last_code = self._visual.transform_frame(frame)
            code = self._last_code
        t1 = pc()
        k = np.asarray(kinematics, dtype=np.float64)
        if k.shape != (N_KINEMATIC,) or not np.isfinite(k).all():
            validate_kinematics_sample(k, where=f"kinematics at t={t}")  # raises, naming it
        k_std = self._kin.transform_one(k) if self._use_kin else None
        t2 = pc()
        transition = None
        if self._visual is not None and code is None:
            segment = self.decoder.current if self.decoder.current is not None else \
                self.decoder.start_segment
        else:
            fs = FeatureSet.one(code, k_std, k, float(t) - self._t0)
            raw, obs, _ = predict_with_observations(self.model.model_, fs)
            segment, transition = self.decoder.step(int(raw[0]),
                                                    None if obs is None else int(obs[0]))
        t3 = pc()
        self.delivery(segment, transition)
        t4 = pc()
        self.n_steps += 1
        return segment, transition, Timings(t1 - t0, t2 - t1, t3 - t2, t4 - t3)

    def run(self, demo) -> tuple[np.ndarray, list]:
        """Stream a whole demonstration; (segments, list of (frame index, transition)), timings
        in ``self.last_timings``."""
        self.reset()
        segs, transitions, timings = [], [], []
        frames = demo.frames
        for i in range(demo.n_frames):
            s, tr, tm = self.step(None if frames is None else frames[i], demo.kinematics[i],
                                  float(demo.t[i]))
            segs.append(s)
            timings.append(tm)
            if tr is not None:
                transitions.append((i, tr))
        self.last_timings = timings
        return np.array(segs, dtype=np.int64), transitions
