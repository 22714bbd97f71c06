"""The arrays the segmenter works on: one :class:`Demonstration` per recorded trial.

The ``study`` verbs read trial files and hand these arrays over (the segmenter never imports
``study``): per frame ``f``, ``frames[f]`` (H, W, 3) uint8, ``kinematics[f]`` the 14 kinematic
fields (tip xyz m, linear velocity m/s, angular velocity rad/s, orientation quaternion wxyz,
gripper angle rad), ``labels[f]`` the ground-truth segment id and ``t[f]`` the time in seconds.

Validation lives here so every entry point (fit, predict, online, evaluate) rejects the same bad
input with the same one-line message naming the demonstration, never a silent wrong label.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from contracts.kinematics import KINEMATIC_FIELDS
from segmenter.errors import DataError

N_KINEMATIC = len(KINEMATIC_FIELDS)
GRIP_COLUMN = KINEMATIC_FIELDS.index("grip")


@dataclass
class Demonstration:
    """One demonstration at frame rate. ``labels`` may be None for unlabelled data (prediction
    only); ``frames`` may be None for a kinematics-only model.

    ``conditions``: how it was recorded (e.g. ``{"origin": 1, "target": 0, "had_drop": False}``),
    which train/test splits must cover (:mod:`segmenter.splits`); never a feature, never
    fingerprinted."""

    name: str
    frames: Optional[np.ndarray]
    kinematics: np.ndarray
    labels: Optional[np.ndarray]
    t: np.ndarray
    conditions: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(len(self.kinematics))

    @property
    def elapsed(self) -> np.ndarray:
        """Seconds since the demonstration's first frame (what an online segmenter can know)."""
        t = np.asarray(self.t, dtype=np.float64)
        return t - t[0] if len(t) else t

    def with_labels(self, labels: Optional[np.ndarray]) -> "Demonstration":
        return Demonstration(self.name, self.frames, self.kinematics, labels, self.t,
                             dict(self.conditions))


def validate_demonstration(demo: Demonstration, *, n_segments: Optional[int] = None,
                           need_frames: bool = True, need_labels: bool = False,
                           frame_shape: Optional[tuple[int, int]] = None) -> None:
    """Raise :class:`DataError` naming the demonstration and the bad value, or return None."""
    name = demo.name
    k = np.asarray(demo.kinematics)
    if k.ndim != 2 or k.shape[1] != N_KINEMATIC:
        raise DataError(f"demonstration {name!r}: kinematics have shape {k.shape}; expected "
                        f"(F, {N_KINEMATIC}) with fields {', '.join(KINEMATIC_FIELDS)}")
    n = k.shape[0]
    if n == 0:
        raise DataError(f"demonstration {name!r} has no frames")
    bad = ~np.isfinite(k)
    if bad.any():
        f, c = map(int, np.argwhere(bad)[0])
        raise DataError(f"demonstration {name!r}: kinematics[{f}, {c}] ({KINEMATIC_FIELDS[c]}) is "
                        f"{k[f, c]}; NaN or infinite values are not allowed "
                        f"({int(bad.sum())} such values)")
    t = np.asarray(demo.t)
    if t.shape != (n,):
        raise DataError(f"demonstration {name!r}: t has shape {t.shape}; expected ({n},)")
    if not np.all(np.isfinite(t)) or (n > 1 and np.any(np.diff(t) < 0)):
        raise DataError(f"demonstration {name!r}: frame times t must be finite and "
                        f"non-decreasing")
    if need_frames:
        fr = demo.frames
        if fr is None:
            raise DataError(f"demonstration {name!r} has no frames array (frames were off?); "
                            f"this model needs frames")
        fr = np.asarray(fr)
        if fr.ndim != 4 or fr.shape[-1] != 3:
            raise DataError(f"demonstration {name!r}: frames have shape {fr.shape}; expected "
                            f"(F, H, W, 3) RGB")
        if fr.dtype != np.uint8:
            raise DataError(f"demonstration {name!r}: frames have dtype {fr.dtype}; expected "
                            f"uint8")
        if fr.shape[0] != n:
            raise DataError(f"demonstration {name!r}: {fr.shape[0]} frames but {n} kinematic "
                            f"samples; expected one kinematic sample per frame")
        if frame_shape is not None and tuple(fr.shape[1:3]) != tuple(frame_shape):
            raise DataError(f"demonstration {name!r}: frames are {fr.shape[1]}x{fr.shape[2]}; "
                            f"the model was fit on {frame_shape[0]}x{frame_shape[1]} frames")
    if need_labels or demo.labels is not None:
        if demo.labels is None:
            raise DataError(f"demonstration {name!r} has no labels; training needs labels")
        y = np.asarray(demo.labels)
        if y.shape != (n,):
            raise DataError(f"demonstration {name!r}: labels have shape {y.shape}; "
                            f"expected ({n},)")
        if not np.issubdtype(y.dtype, np.integer):
            raise DataError(f"demonstration {name!r}: labels have dtype {y.dtype}; "
                            f"expected integers")
        if n_segments is not None and (y.min() < 0 or y.max() >= n_segments):
            bad_label = int(y[(y < 0) | (y >= n_segments)][0])
            raise DataError(f"demonstration {name!r}: label {bad_label} is outside the "
                            f"vocabulary's segment ids 0..{n_segments - 1}")


def validate_frame(frame: np.ndarray, frame_shape: tuple[int, int], where: str = "frame") -> None:
    """Check one online frame: (H, W, 3) uint8 of the training frame size."""
    if not isinstance(frame, np.ndarray) or frame.ndim != 3 or frame.shape[-1] != 3:
        shape = getattr(frame, "shape", type(frame).__name__)
        raise DataError(f"{where} has shape {shape}; expected ({frame_shape[0]}, "
                        f"{frame_shape[1]}, 3) RGB uint8")
    if frame.dtype != np.uint8:
        raise DataError(f"{where} has dtype {frame.dtype}; expected uint8")
    if tuple(frame.shape[:2]) != tuple(frame_shape):
        raise DataError(f"{where} is {frame.shape[0]}x{frame.shape[1]}; the model was fit on "
                        f"{frame_shape[0]}x{frame_shape[1]} frames")


def validate_kinematics_sample(k: np.ndarray, where: str = "kinematics") -> np.ndarray:
    k = np.asarray(k, dtype=np.float64)
    if k.shape != (N_KINEMATIC,):
        raise DataError(f"{where} has shape {k.shape}; expected ({N_KINEMATIC},)")
    if not np.all(np.isfinite(k)):
        c = int(np.flatnonzero(~np.isfinite(k))[0])
        raise DataError(f"{where}[{c}] ({KINEMATIC_FIELDS[c]}) is {k[c]}; NaN or infinite "
                        f"values are not allowed")
    return k


def check_unique_names(demos: Sequence[Demonstration]) -> None:
    seen: set[str] = set()
    for d in demos:
        if d.name in seen:
            raise DataError(f"demonstration name {d.name!r} appears twice; names must be unique")
        seen.add(d.name)


def fingerprint(demos: Sequence[Demonstration]) -> str:
    """SHA-256 over the training arrays (name, frames, kinematics, labels, t of each, in order):
    a model file records it so a model can be traced to the exact data it was fit on."""
    h = hashlib.sha256()
    for d in demos:
        h.update(d.name.encode())
        for arr in (d.frames, d.kinematics, d.labels, d.t):
            if arr is None:
                h.update(b"none")
                continue
            a = np.ascontiguousarray(arr)
            h.update(a.dtype.str.encode())
            h.update(repr(a.shape).encode())
            h.update(memoryview(a).cast("B"))
    return h.hexdigest()
