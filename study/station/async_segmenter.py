"""An online segmenter run in a thread of its own, so the control loop and the view never wait
for it.

``AsyncSegmenter(seg).step(frame, kinematics, t)`` hands the sample to the worker (replacing any
sample it has not started on: the newest frame wins) and returns at once with the newest finished
prediction. Its latency is then real: a prediction reaches the assistance when the worker is done,
so with it give ``assistance.prediction_delay_s: 0`` (the simulated delay would count it twice).
Feature extraction in torch or numpy releases the GIL, so the worker runs beside the loop.

With ``nice`` > 0 (Linux) the worker runs at a lower priority than the loop, so on a busy
machine the view and the control loop get the CPU first and the segmenter's latency grows
instead; the default (0) leaves priorities alone.

The returned timings are the worker's for that prediction, with ``delivery`` set to the time from
the sample's hand-over to the prediction's return (queueing and hand-back included).
"""
from __future__ import annotations

import os
import threading
import time
from dataclasses import replace
from typing import Optional

import numpy as np

from contracts.interfaces import OnlineSegmenter, SegmenterTimings


class AsyncSegmenter:
    """Wraps an :class:`OnlineSegmenter`; the same protocol, never blocking."""

    def __init__(self, segmenter: OnlineSegmenter, initial: int = -1, nice: int = 0) -> None:
        self.inner = segmenter
        self.initial = initial
        self.nice = nice
        self._cv = threading.Condition()
        self._pending: Optional[tuple] = None
        self._result: tuple = (initial, None, SegmenterTimings())
        self._fresh_transition: Optional[tuple[int, int]] = None
        self._busy = False
        self._stop = False
        self._error: Optional[BaseException] = None
        self.stats = {"submitted": 0, "replaced": 0, "completed": 0}
        self._thread = threading.Thread(target=self._run, name="segmenter", daemon=True)
        self._thread.start()

    def reset(self) -> None:
        with self._cv:
            self._pending = ("reset",)
            self._cv.notify_all()
            self._cv.wait_for(lambda: (self._pending is None and not self._busy) or self._stop,
                              timeout=30.0)
            self._result = (self.initial, None, SegmenterTimings())
            self._fresh_transition = None
            self.stats = {k: 0 for k in self.stats}

    def step(self, frame, kinematics, t: float):
        if self._error is not None:
            raise RuntimeError("the segmenter thread failed") from self._error
        with self._cv:
            if self._pending is not None and self._pending[0] == "step":
                self.stats["replaced"] += 1
            self._pending = ("step", None if frame is None else np.array(frame, copy=True),
                             None if kinematics is None else np.array(kinematics, copy=True),
                             t, time.perf_counter())
            self.stats["submitted"] += 1
            self._cv.notify_all()
            seg, _, timings = self._result
            tr, self._fresh_transition = self._fresh_transition, None
        return seg, tr, timings

    def _run(self) -> None:
        if self.nice and hasattr(os, "setpriority") and hasattr(threading, "get_native_id"):
            try:  # Linux: a thread is a task with its own niceness; lowering it needs no rights
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(),
                               os.getpriority(os.PRIO_PROCESS, 0) + self.nice)
            except OSError:
                pass
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._pending is not None or self._stop)
                if self._stop:
                    return
                job, self._pending, self._busy = self._pending, None, True
            try:
                if job[0] == "reset":
                    self.inner.reset()
                else:
                    _, frame, kin, t, t_in = job
                    seg, tr, timings = self.inner.step(frame, kin, t)
                    timings = replace(timings, delivery=time.perf_counter() - t_in)
            except BaseException as exc:  # noqa: BLE001 - reported on the next step
                self._error = exc
                with self._cv:
                    self._busy = False
                    self._stop = True
                    self._cv.notify_all()
                return
            with self._cv:
                if job[0] == "step":
                    self._result = (int(seg), tr, timings)
                    if tr is not None:
                        self._fresh_transition = tr
                    self.stats["completed"] += 1
                self._busy = False
                self._cv.notify_all()

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        self._thread.join(timeout=5.0)
