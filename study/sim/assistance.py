"""The orientation assistance: a virtual fixture in the controller.

Given the current segment (the online segmenter's prediction, delayed by the configured simulated
latency, or the simulator's ground truth for the oracle condition) it drives the tool orientation
to a predetermined orientation for that segment, superseding the operator's orientation command
while the operator keeps position control:

- reaching and grasping (segments 0, 1 at the trial's left peg; 5, 6 at its right peg): the grasp
  orientation: approach axis down the peg axis, jaw opening axis pointing from the peg toward the
  view centre (the wall an operator coming from the centre grasps);
- placing (3 at the right peg, 8 at the left peg): the release orientation, the same form, which
  holds a tube grasped that way upright over the peg.

Targets come from the peg poses in the configuration, never from the tube's simulated pose. The
jaws are symmetric, so of a target and its half-turn about the approach axis the nearer is used.
On entering a target segment the orientation blends to the target over ``blend_s`` (minimum-jerk
profile) and is then held; on leaving it the override ends and the operator's rate commands
continue from the held orientation (no jump). If the operator pushes against the fixture (an
orientation rate above ``yield_rate`` for ``yield_time_s``) it yields for the rest of the segment.

Validity modes: ``placebo`` reports itself active in the same segments but never overrides (no
effect can exist); ``wrong_target`` overrides toward the target tilted by ``wrong_target_deg``.
"""
from __future__ import annotations

from collections import deque
from typing import Optional

import numpy as np

from contracts.labels import GRASP_SEGMENTS, PLACE_SEGMENTS
from study.sim.apparatus import PegRef
from study.sim.config import AssistanceConfig
from study.sim.geometry import frame_from_axes, rot_z, rotvec_to_mat, slerp_mat


def target_orientation(peg: PegRef, view_centre: np.ndarray) -> np.ndarray:
    """The predetermined grasp/release orientation at ``peg``."""
    to_centre = np.array([view_centre[0] - peg.position[0], view_centre[1] - peg.position[1], 0.0])
    return frame_from_axes(to_centre, np.array([0.0, 0.0, -1.0]))


def _minjerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


class SegmentDelay:
    """A prediction made at time t takes effect at t + delay (simulated latency)."""

    def __init__(self, delay_s: float, initial: int = 0) -> None:
        self.delay = delay_s
        self.queue: deque[tuple[float, int]] = deque()
        self.current = initial

    def push(self, t: float, segment: int) -> None:
        self.queue.append((t + self.delay, segment))

    def at(self, t: float) -> int:
        while self.queue and self.queue[0][0] <= t + 1e-12:
            self.current = self.queue.popleft()[1]
        return self.current


class Assistance:
    """Per-trial assistance state. ``step`` returns (override rotation or None, shown_active)."""

    def __init__(self, cfg: AssistanceConfig, origin: PegRef, target: PegRef,
                 view_centre: np.ndarray, dt: float) -> None:
        self.cfg = cfg
        self.dt = dt
        R_left = target_orientation(origin, view_centre)
        R_right = target_orientation(target, view_centre)
        if cfg.mode == "wrong_target":
            # tilt the approach axis about the horizontal axis across the jaw opening
            tilt = np.deg2rad(cfg.wrong_target_deg)
            R_left = rotvec_to_mat(tilt * R_left[:, 1]) @ R_left
            R_right = rotvec_to_mat(tilt * R_right[:, 1]) @ R_right
        self.targets: dict[int, np.ndarray] = {0: R_left, 1: R_left, 3: R_right,
                                               5: R_right, 6: R_right, 8: R_left}
        self._segment: Optional[int] = None
        self._engaged = False
        self._yielded = False
        self._push_time = 0.0
        self._blend_t = 0.0
        self._R_from: Optional[np.ndarray] = None
        self._R_goal: Optional[np.ndarray] = None

    @property
    def active_mode(self) -> bool:
        return self.cfg.mode in ("assist", "wrong_target")

    def is_target_segment(self, segment: int) -> bool:
        return segment in GRASP_SEGMENTS or segment in PLACE_SEGMENTS

    def step(self, segment: int, R_current: np.ndarray,
             operator_rate: np.ndarray) -> tuple[Optional[np.ndarray], bool]:
        if self.cfg.mode == "none":
            return None, False
        if segment != self._segment:
            self._on_enter(segment, R_current)
        if not self.is_target_segment(segment):
            return None, False
        if self.cfg.mode == "placebo":
            return None, True
        if self._yielded:
            return None, False
        # yielding to an operator who pushes against the fixture
        if self.cfg.yield_rate > 0 and np.linalg.norm(operator_rate) > self.cfg.yield_rate:
            self._push_time += self.dt
            if self._push_time >= self.cfg.yield_time_s:
                self._yielded = True
                return None, False
        else:
            self._push_time = 0.0
        self._blend_t += self.dt
        s = _minjerk(self._blend_t / self.cfg.blend_s)
        return slerp_mat(self._R_from, self._R_goal, s), True

    def _on_enter(self, segment: int, R_current: np.ndarray) -> None:
        was_target = self._segment is not None and self.is_target_segment(self._segment)
        same_goal = (was_target and self.is_target_segment(segment)
                     and segment in self.targets and self._segment in self.targets
                     and self.targets[segment] is self.targets[self._segment])
        self._segment = segment
        if not self.is_target_segment(segment):
            self._engaged = False
            return
        if same_goal:
            return  # e.g. reach -> grasp at the same peg: keep holding (or yielding), no re-blend
        self._yielded = False
        self._push_time = 0.0
        self._blend_t = 0.0
        R = self.targets[segment]
        R_flip = R @ rot_z(np.pi)
        # the nearer of the two equivalent jaw orientations
        if np.trace(R_flip @ R_current.T) > np.trace(R @ R_current.T):
            R = R_flip
        self._R_from = R_current.copy()
        self._R_goal = R
        self._engaged = True
