"""A human-like synthetic operator for headless trials.

It is not a perfect script. It perceives the tool and tube poses through slowly varying
perceptual noise and acts on what it perceives, with:

- a reaction time before each new sub-goal and a decision pause after each submovement;
- minimum-jerk submovements (Flash & Hogan 1985) whose duration follows Fitts' law, with
  amplitude (gain) errors that overshoot or undershoot, then corrective submovements while the
  perceived error exceeds its tolerance (Meyer et al. 1988);
- signal-dependent motor noise (Harris & Wolpert 1998);
- orientation control that is slower and noisier than translation: the hand's orientation drifts
  while it translates, and it corrects orientation only while its *perceived* orientation error is
  above its own threshold, slowing translation meanwhile (dual-task cost);
- when a grasp does not hold, it opens, backs off and tries again (regrasp); when a released tube
  does not seat, it picks it up again;
- a skill level and power-law learning across trials.

It never receives the condition, the assistance state or the labels: only :class:`Perception`.
When the tool turns by itself (as under the assistance) it waits for it to settle before judging
the orientation, as a person watching the screen would; when a correction does not take, it pushes
harder next time. Everything random comes from the generator given to :meth:`reset`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Iterator, Optional

import numpy as np

from contracts.interfaces import Command, Perception
from study.sim.geometry import (
    angle_between, frame_from_axes, mat_to_rotvec, norm, rot_z, rotvec_to_mat,
)
from study.sim.operators.config import SyntheticOperatorConfig

GRIP_OPEN = 0.55
GRIP_CLOSED = 0.0


@dataclass(frozen=True)
class TaskKnowledge:
    """What a participant is told and can see of the apparatus: where the trial's pegs are, where
    the centre of the view is, and the sizes of pegs and tube."""

    origin: np.ndarray      # (x, y, 0) of the left peg the tube starts on
    target: np.ndarray      # (x, y, 0) of the right peg
    view_centre: np.ndarray
    peg_height: float
    tube_half_length: float
    tube_mid_radius: float
    control_dt: float


class _Seen:
    """What the operator perceives at one control step: the poses through the perceptual noise
    drawn for this step. Each is worked out when the operator first looks at it (within a
    submovement it mostly does not), from this step's perception and noise.

    Parameters
    ----------
    p : Perception
        This step's perception.
    prev_R : ndarray or None
        The tool rotation perceived the step before (None at the first step).
    pos_sd, rot_sd : float
        Perceptual noise scales, m and rad.
    noise : ndarray
        This step's unit noise (12,): of the tool rotation, the tube axis, the tip position and
        the tube position, in that order.
    dt : float
        The control period, s.
    """

    def __init__(self, p: Perception, prev_R: Optional[np.ndarray], pos_sd: float,
                 rot_sd: float, noise: np.ndarray, dt: float) -> None:
        self.t = p.t
        self.grip = p.grip
        self._p = p
        self._prev_R = prev_R
        self._pos_sd = pos_sd
        self._rot_sd = rot_sd
        self._noise = noise
        self._dt = dt

    @cached_property
    def tip(self) -> np.ndarray:
        return self._p.tool_position + self._pos_sd * self._noise[6:9]

    @cached_property
    def R(self) -> np.ndarray:
        return rotvec_to_mat(self._rot_sd * self._noise[0:3]) @ self._p.tool_rotation

    @cached_property
    def tube(self) -> np.ndarray:
        return self._p.tube_position + self._pos_sd * self._noise[9:12]

    @cached_property
    def tube_axis(self) -> np.ndarray:
        axis = self._p.tube_rotation[:, 2]
        axis = axis if axis[2] >= 0 else -axis
        axis_seen = rotvec_to_mat(self._rot_sd * self._noise[3:6]) @ axis
        return axis_seen / norm(axis_seen)

    @cached_property
    def tool_rate(self) -> float:
        """Perceived angular speed of the tool, rad/s."""
        if self._prev_R is None:
            return 0.0
        return float(norm(mat_to_rotvec(self._p.tool_rotation @ self._prev_R.T))) / self._dt


def _minjerk_rate(s: float) -> float:
    """d/ds of the minimum-jerk position profile 10s^3 - 15s^4 + 6s^5."""
    return 30.0 * s * s * (1.0 - s) ** 2


class _OU:
    """Ornstein-Uhlenbeck noise with unit stationary SD and time constant tau (vector)."""

    def __init__(self, rng: np.random.Generator, dim: int, tau: float, dt: float) -> None:
        self.rng = rng
        self.dim = dim
        self.a = float(np.exp(-dt / tau))
        self.b = float(np.sqrt(1.0 - self.a ** 2))
        self.x = rng.standard_normal(dim)

    def __call__(self) -> np.ndarray:
        self.x = self.a * self.x + self.b * self.rng.standard_normal(self.dim)
        return self.x

    @classmethod
    def joint(cls, parts: list[_OU]) -> _OU:
        """The independent processes ``parts`` (of one generator) as one, advanced by one draw:
        the same numbers as advancing each part in turn."""
        ou = cls.__new__(cls)
        ou.rng = parts[0].rng
        ou.dim = sum(p.dim for p in parts)
        ou.a = np.concatenate([np.full(p.dim, p.a) for p in parts])
        ou.b = np.concatenate([np.full(p.dim, p.b) for p in parts])
        ou.x = np.concatenate([p.x for p in parts])
        return ou


class SyntheticOperator:
    """The synthetic operator; ``reset`` before each trial, then ``act`` each control step."""

    wants_frames = False

    def __init__(self, cfg: SyntheticOperatorConfig, knowledge: TaskKnowledge) -> None:
        self.cfg = cfg
        self.k = knowledge
        self.dt = knowledge.control_dt
        self._gen: Optional[Iterator[Command]] = None
        self.stats = {"orientation_corrections": 0, "regrasps": 0, "replacements": 0,
                      "submovements": 0}

    # --- lifecycle ----------------------------------------------------------------------------
    def reset(self, trial_index: int, rng: np.random.Generator) -> None:
        c = self.cfg
        self.rng = rng
        learn = (1.0 + max(0, trial_index)) ** (-c.learning_rate)
        self.time_scale = learn / c.skill
        self.noise_scale = learn / c.skill
        self.threshold = np.deg2rad(c.rot_threshold_deg) / np.sqrt(c.skill)
        self._pos_sd = c.perception_pos_sd_m * self.noise_scale
        self._rot_sd = np.deg2rad(c.perception_rot_sd_deg) * self.noise_scale
        self._drift_gain = np.deg2rad(c.rot_drift_deg_per_sqrt_m) * self.noise_scale
        pos_tip, pos_tube = _OU(rng, 3, 0.4, self.dt), _OU(rng, 3, 0.4, self.dt)
        rot_tool, rot_tube = _OU(rng, 3, 0.6, self.dt), _OU(rng, 3, 0.6, self.dt)
        self._motor = _OU(rng, 3, 0.08, self.dt)
        self._drift = _OU(rng, 3, 0.5, self.dt)
        #: the perceptual noise (tool rotation, tube axis, tip and tube position) as one process
        self._seen_noise = _OU.joint([rot_tool, rot_tube, pos_tip, pos_tube])
        self._prev_R: Optional[np.ndarray] = None
        self.seen: Optional[_Seen] = None
        self.grip_cmd = GRIP_CLOSED
        self.effort = 1.0
        self.stats = {k: 0 for k in self.stats}
        self._gen = self._task()

    def act(self, perception: Perception) -> Command:
        self._perceive(perception)
        return next(self._gen)

    # --- perception ---------------------------------------------------------------------------
    def _perceive(self, p: Perception) -> None:
        # the perceptual noise advances every step whether or not the operator looks
        # (:class:`_Seen` works out what it sees when it does)
        self.seen = _Seen(p, self._prev_R, self._pos_sd, self._rot_sd, self._seen_noise(),
                          self.dt)
        self._prev_R = p.tool_rotation.copy()

    # --- primitives ---------------------------------------------------------------------------
    def _cmd(self, v=None, w=None) -> Command:
        return Command(np.zeros(3) if v is None else v, np.zeros(3) if w is None else w,
                       self.grip_cmd)

    def _wait(self, seconds: float) -> Iterator[Command]:
        for _ in range(max(1, int(round(seconds / self.dt)))):
            yield self._cmd()

    def _react(self) -> Iterator[Command]:
        c = self.cfg
        rt = max(0.1, self.rng.normal(c.reaction_time_s, c.reaction_sd_s)) * self.time_scale
        yield from self._wait(rt)

    def _grip(self, target: float) -> Iterator[Command]:
        start = self.grip_cmd
        n = max(1, int(round(self.cfg.grip_time_s * self.time_scale / self.dt)))
        for k in range(n):
            self.grip_cmd = start + (target - start) * (k + 1) / n
            yield self._cmd()
        yield from self._wait(0.15)

    def _rot_error(self, R_goal: np.ndarray) -> np.ndarray:
        """Perceived rotation vector from the tool's orientation to the goal (nearer jaw flip)."""
        R = self.seen.R
        R_alt = R_goal @ rot_z(np.pi)
        if np.trace(R_alt @ R.T) > np.trace(R_goal @ R.T):
            R_goal = R_alt
        return mat_to_rotvec(R_goal @ R.T)

    def _move(self, goal, rot_goal=None, tol: Optional[float] = None,
              max_submovements: int = 8) -> Iterator[Command]:
        """Submovements toward ``goal()`` (a function: goals are re-judged from what is seen),
        with orientation corrections toward ``rot_goal()`` while the perceived error exceeds the
        threshold."""
        c = self.cfg
        tol = c.position_tolerance_m if tol is None else tol
        for _ in range(max_submovements):
            e = goal() - self.seen.tip
            D = float(np.linalg.norm(e))
            r = np.zeros(3)
            if rot_goal is not None:
                # a person waits for a tool that is turning by itself before judging it
                waited = 0.0
                while self.seen.tool_rate > 0.12 and waited < 2.0:
                    yield self._cmd()
                    waited += self.dt
                r = self._rot_error(rot_goal())
            need_rot = float(np.linalg.norm(r)) > self.threshold
            if D < tol and not need_rot:
                return
            self.stats["submovements"] += 1
            T_tr = 0.0
            if D >= tol:
                T_tr = (c.fitts_a_s + c.fitts_b_s_per_bit *
                        np.log2(1.0 + D / c.fitts_width_m)) * self.time_scale
            T_rot = 0.0
            if need_rot:
                self.stats["orientation_corrections"] += 1
                theta = np.degrees(np.linalg.norm(r))
                T_rot = (c.rot_a_s + c.rot_b_s_per_bit * np.log2(1.0 + theta)) * \
                    self.time_scale / self.effort
                if D >= tol:
                    T_tr /= c.dual_task_speed
            T = max(T_tr, T_rot, self.dt)
            gain = 1.0 + self.rng.normal(0.0, c.gain_sd * self.noise_scale)
            perp = self.rng.normal(0.0, 0.5 * c.gain_sd * self.noise_scale, 3) * D
            disp = e * gain + perp
            rot = r * (1.0 + self.rng.normal(0.0, c.rot_gain_sd * self.noise_scale))
            r_before = float(np.linalg.norm(r))
            n = max(1, int(round(T / self.dt)))
            n_tr = max(1, int(round(T_tr / self.dt))) if T_tr > 0 else 0
            n_rot = max(1, int(round(T_rot / self.dt))) if T_rot > 0 else 0
            for k in range(n):
                v = np.zeros(3)
                if n_tr and k < n_tr:
                    s = (k + 0.5) / n_tr
                    v = disp * _minjerk_rate(s) / (n_tr * self.dt)
                    v = v + norm(v) * c.motor_noise * self.noise_scale * self._motor()
                w = np.zeros(3)
                if n_rot and k < n_rot:
                    s = (k + 0.5) / n_rot
                    w = rot * _minjerk_rate(s) / (n_rot * self.dt)
                    w = w + norm(w) * c.motor_noise * self.noise_scale * self._motor()
                speed = float(norm(v))
                if speed > 0:
                    # the hand's orientation wanders as it moves: variance grows with path length
                    w = w + self._drift_gain * np.sqrt(speed / (2 * 0.5)) * self._drift()
                yield self._cmd(v, w)
            if need_rot and rot_goal is not None:
                # did the correction take? if not (something resisted), push harder next time
                r_after = float(np.linalg.norm(self._rot_error(rot_goal())))
                self.effort = min(4.0, self.effort * 1.6) if r_after > 0.7 * r_before else 1.0
            yield from self._wait(0.3 * c.decision_time_s * self.time_scale)

    # --- task knowledge -------------------------------------------------------------------------
    def _grasp_point(self) -> tuple[np.ndarray, np.ndarray]:
        """Perceived grasp point on the tube wall facing the view centre, and the grasp rotation."""
        s = self.seen
        ax = s.tube_axis
        to_c = self.k.view_centre - s.tube
        u = to_c - np.dot(to_c, ax) * ax
        u = u / (np.linalg.norm(u) + 1e-12)
        rim = s.tube + ax * (self.k.tube_half_length - 0.003) + u * self.k.tube_mid_radius
        return rim, frame_from_axes(u, -ax)

    def _release_rotation(self) -> np.ndarray:
        """The tool rotation that would bring the (perceived) held tube upright."""
        ax = self.seen.tube_axis
        corr = np.cross(ax, [0.0, 0.0, 1.0])
        ang = angle_between(ax, [0.0, 0.0, 1.0])
        if np.linalg.norm(corr) > 1e-9:
            corr = corr / np.linalg.norm(corr) * ang
        return rotvec_to_mat(corr) @ self.seen.R

    def _seated_on(self, peg: np.ndarray) -> bool:
        s = self.seen
        horiz = np.hypot(s.tube[0] - peg[0], s.tube[1] - peg[1])
        bottom = s.tube[2] - self.k.tube_half_length
        return horiz < 0.0025 and bottom < 0.005 and angle_between(s.tube_axis, [0, 0, 1]) < 0.2

    # --- the task -----------------------------------------------------------------------------
    def _acquire(self) -> Iterator[Command]:
        """Reach the tube, align, grasp; regrasp until it holds; lift it to carrying height."""
        c = self.cfg
        attempts = 0
        while True:
            yield from self._react()
            self.grip_cmd = GRIP_OPEN
            yield from self._move(lambda: self._grasp_point()[0] + self.seen.tube_axis * c.hover_m,
                                  lambda: self._grasp_point()[1], tol=0.003)
            yield from self._move(lambda: self._grasp_point()[0], lambda: self._grasp_point()[1],
                                  tol=0.0012)
            yield from self._grip(GRIP_CLOSED)
            z0 = self.seen.tube[2]
            tip0 = self.seen.tip.copy()
            yield from self._move(lambda: tip0 + np.array([0, 0, 0.008]), tol=0.002,
                                  max_submovements=2)
            yield from self._wait(c.decision_time_s * self.time_scale)
            if self.seen.tube[2] - z0 > 0.004:
                break
            attempts += 1
            self.stats["regrasps"] += 1
            yield from self._grip(GRIP_OPEN)
        yield from self._move(
            lambda: self.seen.tip + np.array(
                [0, 0, c.carry_height_m - (self.seen.tube[2] - self.k.tube_half_length)]),
            tol=0.004)

    def _deliver(self, peg: np.ndarray) -> Iterator[Command]:
        """Carry the held tube over ``peg``, bring it upright, lower it and let go."""
        c = self.cfg
        carry_z = c.carry_height_m + self.k.tube_half_length
        yield from self._react()
        yield from self._move(
            lambda: self.seen.tip + (np.array([peg[0], peg[1], carry_z]) - self.seen.tube),
            tol=0.003)
        drop_z = self.k.peg_height + 0.004 + self.k.tube_half_length
        yield from self._move(
            lambda: self.seen.tip + (np.array([peg[0], peg[1], drop_z]) - self.seen.tube),
            self._release_rotation, tol=0.0012)
        yield from self._grip(GRIP_OPEN)
        yield from self._wait(0.5)
        tip0 = self.seen.tip.copy()
        yield from self._move(lambda: tip0 + np.array([0, 0, 0.02]), tol=0.004,
                              max_submovements=2)
        yield from self._wait(c.decision_time_s * self.time_scale)

    def _task(self) -> Iterator[Command]:
        k = self.k
        yield from self._wait(0.2)
        for src, dst in ((k.origin, k.target), (k.target, k.origin)):
            first = True
            while not self._seated_on(dst):
                if not first:
                    self.stats["replacements"] += 1
                first = False
                yield from self._acquire()
                yield from self._deliver(dst)
            if dst is k.target:
                yield from self._react()
                yield from self._move(lambda: k.view_centre, tol=0.006)
        while True:
            yield self._cmd()
