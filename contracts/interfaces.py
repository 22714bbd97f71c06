"""The interfaces every part builds on: what an operator perceives and returns, and the online
segmenter's ``step``.

An operator (synthetic or a person's device) receives, each control step, the time and what an
operator may perceive: tool and tube poses, grip and, where the operator watches the screen, the
camera frame. It never receives the condition, the assistance state or the labels: that is what
makes the placebo condition a true placebo. It returns a :class:`Command`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Perception:
    """What an operator can see at one control step (world frame, SI units).

    ``tool_rotation`` is the 3x3 rotation of the jaw frame: column 0 the jaw opening axis, column 2
    the approach axis (pointing out of the jaws). ``tube_rotation`` has the tube axis in column 2.
    ``frame`` is the endoscope image (H x W x 3 uint8) when the episode renders one at this step.
    """

    t: float
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    grip: float  # jaw opening angle, rad (0 closed)
    tube_position: np.ndarray
    tube_rotation: np.ndarray
    frame: Optional[np.ndarray] = None


@dataclass(frozen=True)
class Command:
    """An operator command: tip linear velocity (m/s), orientation rate (rad/s, world frame) and
    the grip target (rad, jaw opening angle; 0 closed)."""

    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    grip: float = 0.0

    def is_motion(self, threshold: float = 1e-4) -> bool:
        """True once the command moves the tool (starts the completion-time clock)."""
        return bool(
            np.linalg.norm(self.linear_velocity) > threshold
            or np.linalg.norm(self.angular_velocity) > threshold
        )


@runtime_checkable
class Operator(Protocol):
    """Anything that drives the tool. ``reset`` starts a trial: ``trial_index`` counts the
    participant's trials so far (learning), ``rng`` is the operator's own seeded generator."""

    #: Whether the operator needs the camera frame each step (a person watching the view).
    wants_frames: bool

    def reset(self, trial_index: int, rng: np.random.Generator) -> None: ...

    def act(self, perception: Perception) -> Command: ...


@dataclass(frozen=True)
class SegmenterTimings:
    """Seconds spent per module for one frame, as in the seed's Table II."""

    features: float = 0.0
    standardization: float = 0.0
    prediction: float = 0.0
    delivery: float = 0.0

    @property
    def total(self) -> float:
        return self.features + self.standardization + self.prediction + self.delivery

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.features, self.standardization, self.prediction, self.delivery)


@runtime_checkable
class OnlineSegmenter(Protocol):
    """Reads each frame and kinematic sample and returns the predicted segment id, the transition
    just detected (``(from_id, to_id)``) or None, and per-module timings."""

    def reset(self) -> None: ...

    def step(
        self, frame: Optional[np.ndarray], kinematics: np.ndarray, t: float
    ) -> tuple[int, Optional[tuple[int, int]], SegmenterTimings]: ...
