"""A trial's recording: the per-step samples, the per-frame samples and the event log, kept as
they happen and handed over as the trial file's arrays (:mod:`study.trialfile`) at the end."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from contracts.kinematics import KINEMATIC_FIELDS

#: Event names; an event's code in the trial file is its index here.
EVENT_NAMES: tuple[str, ...] = (
    "first_motion", "grasp", "grasp_failed", "release", "drop", "task_complete", "tube_lost",
    "assist_engaged", "assist_released",
    *(f"segment_{k}" for k in range(1, 9)),
)
_EVENT_CODE = {n: i for i, n in enumerate(EVENT_NAMES)}
#: seg_timings of a frame no online segmenter read
NO_TIMINGS = (np.nan,) * 4

_STEP = ("t", "kinematics", "labels", "rcm_error", "tip_error", "assist_active", "predicted")
_FRAME = ("frame_t", "frame_labels", "frame_kinematics", "frames", "frame_predicted",
          "seg_timings")


class TrialRecorder:
    """Collects one trial's samples and events.

    Parameters
    ----------
    keep_pixels : bool
        Keep the pixels of the rendered frames (``apparatus.frames.enabled``); the other frame
        arrays are kept whenever a frame is rendered.
    frame_shape : tuple of int
        ``(height, width)`` of a frame, for the empty ``frames`` array of a trial without one.
    """

    def __init__(self, keep_pixels: bool, frame_shape: tuple[int, int]) -> None:
        self.keep_pixels = keep_pixels
        self.frame_shape = frame_shape
        self._s: dict[str, list] = {k: [] for k in _STEP}
        self._f: dict[str, list] = {k: [] for k in _FRAME}
        self._event_t: list[float] = []
        self._event_code: list[int] = []
        #: ``(time, name)`` of every event so far
        self.events: list[tuple[float, str]] = []

    @property
    def n_steps(self) -> int:
        """Control steps recorded so far."""
        return len(self._s["t"])

    def event(self, t: float, name: str) -> None:
        """Log event ``name`` (one of :data:`EVENT_NAMES`) at time ``t``."""
        self.events.append((t, name))
        self._event_t.append(t)
        self._event_code.append(_EVENT_CODE[name])

    def frame(self, t: float, label: int, kinematics: np.ndarray, pixels: np.ndarray,
              predicted: int = -1, timings: Sequence[float] = NO_TIMINGS) -> None:
        """Record a rendered frame.

        Parameters
        ----------
        t : float
            Its time, s.
        label : int
            The true segment at ``t``.
        kinematics : ndarray
            The kinematic sample at ``t``.
        pixels : ndarray
            The frame (kept only with ``keep_pixels``).
        predicted : int
            The online segmenter's prediction from it (-1: none read it).
        timings : sequence of float
            The segmenter's per-module seconds (NaN where none read it).
        """
        f = self._f
        f["frame_t"].append(t)
        f["frame_labels"].append(label)
        f["frame_kinematics"].append(kinematics)
        if self.keep_pixels:
            f["frames"].append(pixels)
        f["frame_predicted"].append(predicted)
        f["seg_timings"].append(list(timings))

    def step(self, t: float, kinematics: np.ndarray, label: int, rcm_error: float,
             tip_error: float, assist_active: bool, predicted: int) -> None:
        """Record the state after a control step.

        Parameters
        ----------
        t : float
            Simulated time after the step, s.
        kinematics : ndarray
            The kinematic sample (:data:`contracts.kinematics.KINEMATIC_FIELDS`).
        label : int
            The true segment.
        rcm_error, tip_error : float
            Shaft distance from the trocar point and tip distance from its command, m.
        assist_active : bool
            Whether the assistance overrode the orientation.
        predicted : int
            The segment that drove the assistance (-1: none).
        """
        s = self._s
        s["t"].append(t)
        s["kinematics"].append(kinematics)
        s["labels"].append(label)
        s["rcm_error"].append(rcm_error)
        s["tip_error"].append(tip_error)
        s["assist_active"].append(1 if assist_active else 0)
        s["predicted"].append(predicted)

    def arrays(self) -> dict[str, np.ndarray]:
        """The recording as the trial file's arrays (names, shapes and dtypes of
        :mod:`study.trialfile`).

        Returns
        -------
        dict of str to ndarray
        """
        nk = len(KINEMATIC_FIELDS)
        s, f = self._s, self._f
        out = {
            "t": np.asarray(s["t"], np.float64),
            "kinematics": np.asarray(s["kinematics"], np.float64).reshape(-1, nk),
            "labels": np.asarray(s["labels"], np.int16),
            "rcm_error": np.asarray(s["rcm_error"], np.float64),
            "tip_error": np.asarray(s["tip_error"], np.float64),
            "assist_active": np.asarray(s["assist_active"], np.int8),
            "predicted": np.asarray(s["predicted"], np.int16),
            "frame_t": np.asarray(f["frame_t"], np.float64),
            "frame_labels": np.asarray(f["frame_labels"], np.int16),
            "frame_kinematics": np.asarray(f["frame_kinematics"], np.float64).reshape(-1, nk),
            "event_t": np.asarray(self._event_t, np.float64),
            "event_code": np.asarray(self._event_code, np.int16),
            "seg_timings": np.asarray(f["seg_timings"], np.float64).reshape(-1, 4),
            "frame_predicted": np.asarray(f["frame_predicted"], np.int16),
        }
        if self.keep_pixels:
            h, w = self.frame_shape
            out["frames"] = (np.stack(f["frames"]) if f["frames"] else
                             np.zeros((0, h, w, 3), np.uint8))
        return out
