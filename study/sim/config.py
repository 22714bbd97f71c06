"""Schemas (dataclasses) for the apparatus, the assistance and the synthetic operator.

They are the structured configs behind ``protocols/apparatus``, ``protocols/assistance`` and
``protocols/operator``: Hydra rejects an unknown key or a wrong type, and ``__post_init__`` rejects a
bad value with one line naming the key and what is allowed. :mod:`study.sim` uses them directly,
so the simulation can be driven without Hydra (tests, notebooks).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from contracts.errors import require


@dataclass
class FramesConfig:
    """Endoscope frames recorded (and fed to the segmenter) during a trial."""

    enabled: bool = True
    hz: float = 10.0
    width: int = 224
    height: int = 224

    def __post_init__(self) -> None:
        require(self.hz > 0, "apparatus.frames.hz", self.hz, "must be > 0")
        require(16 <= self.width <= 4096, "apparatus.frames.width", self.width, "must be 16..4096")
        require(16 <= self.height <= 4096, "apparatus.frames.height", self.height,
                 "must be 16..4096")


@dataclass
class GraspConfig:
    """When closing jaws capture the tube: tip near the tube wall and the jaws aligned with it."""

    #: Largest angle between the jaw approach axis and the tube axis (pointing down into the tube).
    approach_tol_deg: float = 20.0
    #: Largest angle between the jaw opening axis and the tube's radial direction at the grasp point.
    opening_tol_deg: float = 25.0
    #: Largest distance from the jaw centre to the tube wall's rim line, m.
    capture_radius_m: float = 0.004
    #: Jaw angle below which the jaws count as closed (capture), rad.
    closed_rad: float = 0.12
    #: Jaw angle above which a held tube is released, rad.
    release_rad: float = 0.25

    def __post_init__(self) -> None:
        for key in ("approach_tol_deg", "opening_tol_deg"):
            v = getattr(self, key)
            require(0 < v < 90, f"apparatus.grasp.{key}", v, "must be in (0, 90) degrees")
        require(self.capture_radius_m > 0, "apparatus.grasp.capture_radius_m",
                 self.capture_radius_m, "must be > 0")
        require(0 <= self.closed_rad < self.release_rad, "apparatus.grasp.closed_rad",
                 self.closed_rad, "must be >= 0 and below release_rad")


@dataclass
class TaskConfig:
    """Numeric thresholds of the transition predicates (see ``study.sim.task``)."""

    #: reach -> grasp once the jaw centre is this close to the tube's grasp rim, m.
    grasp_zone_m: float = 0.012
    #: grasp -> transport once the held tube is lifted this far above its seated height, m.
    lift_m: float = 0.030
    #: transport -> place once the held tube is this close (horizontally) to the target peg, m.
    place_zone_m: float = 0.010
    #: return -> reach once the jaw centre is within this radius of the view centre, m.
    return_radius_m: float = 0.015
    #: A tube counts as seated when its axis is within this tilt of the peg axis ...
    seat_tilt_deg: float = 8.0
    #: ... its bottom below this height above the board, m ...
    seat_height_m: float = 0.004
    #: ... and it is not held. Seconds the tube must be off every peg and out of the jaws to count
    #: as dropped.
    drop_time_s: float = 0.5
    #: What a drop does: go back to the reach segment ("reach") or fail the trial ("fail").
    drop_policy: str = "reach"
    timeout_s: float = 240.0
    #: Largest allowed RCM error before the trial fails as unstable, m (the target is < 2 mm).
    rcm_fail_m: float = 0.010

    def __post_init__(self) -> None:
        for key in ("grasp_zone_m", "lift_m", "place_zone_m", "return_radius_m", "seat_height_m",
                    "drop_time_s", "timeout_s", "rcm_fail_m"):
            v = getattr(self, key)
            require(v > 0, f"apparatus.task.{key}", v, "must be > 0")
        require(0 < self.seat_tilt_deg < 45, "apparatus.task.seat_tilt_deg", self.seat_tilt_deg,
                 "must be in (0, 45)")
        require(self.drop_policy in ("reach", "fail"), "apparatus.task.drop_policy",
                 self.drop_policy, "allowed: reach, fail")


@dataclass
class BoardConfig:
    """The peg board: pegs as (x, y) on the board top (z = 0), m."""

    left_pegs: list[list[float]] = field(
        default_factory=lambda: [[-0.055, -0.035], [-0.060, 0.0], [-0.055, 0.035]])
    right_pegs: list[list[float]] = field(
        default_factory=lambda: [[0.055, -0.035], [0.060, 0.0], [0.055, 0.035]])
    peg_radius_m: float = 0.002
    peg_height_m: float = 0.022
    tube_inner_radius_m: float = 0.0031
    tube_outer_radius_m: float = 0.0055
    tube_length_m: float = 0.014
    tube_mass_kg: float = 0.002
    #: The centre of the view, where the tool starts and returns to, m.
    view_centre: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.045])

    def __post_init__(self) -> None:
        for key in ("left_pegs", "right_pegs"):
            pegs = getattr(self, key)
            require(len(pegs) >= 1 and all(len(p) == 2 for p in pegs), f"apparatus.board.{key}",
                     pegs, "must be a non-empty list of [x, y] pairs")
        require(0 < self.peg_radius_m < self.tube_inner_radius_m, "apparatus.board.peg_radius_m",
                 self.peg_radius_m, "must be > 0 and below tube_inner_radius_m")
        require(self.tube_inner_radius_m < self.tube_outer_radius_m,
                 "apparatus.board.tube_inner_radius_m", self.tube_inner_radius_m,
                 "must be below tube_outer_radius_m")
        require(self.tube_length_m > 0, "apparatus.board.tube_length_m", self.tube_length_m,
                 "must be > 0")
        require(self.peg_height_m > self.tube_length_m * 0.5, "apparatus.board.peg_height_m",
                 self.peg_height_m, "must exceed half the tube length")
        require(len(self.view_centre) == 3, "apparatus.board.view_centre", self.view_centre,
                 "must be [x, y, z]")


@dataclass
class RobotConfig:
    """Arm placement, trocar (remote centre of motion) and servo/IK gains."""

    base_position: list[float] = field(default_factory=lambda: [0.0, 0.62, -0.02])
    base_yaw_deg: float = -90.0
    trocar: list[float] = field(default_factory=lambda: [0.0, 0.06, 0.15])
    shaft_length_m: float = 0.32
    servo_kp: float = 8000.0
    servo_kv: float = 400.0
    ik_damping: float = 1e-4
    #: Gain pulling the commanded tip pose back when the IK lags, 1/s.
    ik_pose_gain: float = 8.0
    ik_rcm_gain: float = 30.0
    max_tip_speed: float = 0.08
    max_angular_speed: float = 2.0
    #: Tip workspace box (min corner, max corner), m; commands past it are clipped.
    workspace_min: list[float] = field(default_factory=lambda: [-0.09, -0.06, 0.004])
    workspace_max: list[float] = field(default_factory=lambda: [0.09, 0.05, 0.075])

    def __post_init__(self) -> None:
        for key in ("base_position", "trocar", "workspace_min", "workspace_max"):
            v = getattr(self, key)
            require(len(v) == 3, f"apparatus.robot.{key}", v, "must be [x, y, z]")
        for key in ("shaft_length_m", "servo_kp", "servo_kv", "ik_damping", "max_tip_speed",
                    "max_angular_speed"):
            v = getattr(self, key)
            require(v > 0, f"apparatus.robot.{key}", v, "must be > 0")


@dataclass
class ApparatusConfig:
    """The whole apparatus: physics and control rates, board, robot, grasp, task, frames."""

    timestep: float = 0.002
    control_hz: float = 50.0
    #: Pace trials to the wall clock (a person's trials); synthetic trials run in simulated time.
    realtime: bool = False
    noslip_iterations: int = 0
    frames: FramesConfig = field(default_factory=FramesConfig)
    board: BoardConfig = field(default_factory=BoardConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    task: TaskConfig = field(default_factory=TaskConfig)

    def __post_init__(self) -> None:
        require(0 < self.timestep <= 0.01, "apparatus.timestep", self.timestep,
                 "must be in (0, 0.01] s")
        require(self.control_hz > 0, "apparatus.control_hz", self.control_hz, "must be > 0")
        steps = 1.0 / (self.control_hz * self.timestep)
        require(abs(steps - round(steps)) < 1e-6 and round(steps) >= 1, "apparatus.control_hz",
                 self.control_hz, "must divide the physics rate 1/timestep into whole steps")
        require(self.noslip_iterations >= 0, "apparatus.noslip_iterations",
                 self.noslip_iterations, "must be >= 0")

    @property
    def substeps(self) -> int:
        return int(round(1.0 / (self.control_hz * self.timestep)))


@dataclass
class AssistanceConfig:
    """The orientation assistance (virtual fixture) and its validity modes.

    ``mode``: ``none`` (no assistance), ``assist`` (hold the predetermined orientation in the target
    segments), ``placebo`` (shown as active, never overrides), ``wrong_target`` (overrides toward an
    orientation rotated by ``wrong_target_deg``). ``source``: what drives it, ``segmenter`` (online
    predictions) or ``oracle`` (simulator ground truth).
    """

    mode: str = "none"
    source: str = "segmenter"
    #: Seconds to blend from the operator's orientation to the target (and back on release).
    blend_s: float = 0.6
    wrong_target_deg: float = 30.0
    #: Simulated delay before a prediction takes effect, s (default: the segmenter's latency).
    prediction_delay_s: float = 0.046
    #: The fixture yields (for the rest of the segment) when the operator pushes against it with an
    #: orientation rate above ``yield_rate`` for ``yield_time_s``; 0 disables yielding.
    yield_rate: float = 0.6
    yield_time_s: float = 0.25

    def __post_init__(self) -> None:
        require(self.mode in ("none", "assist", "placebo", "wrong_target"), "assistance.mode",
                 self.mode, "allowed: none, assist, placebo, wrong_target")
        require(self.source in ("segmenter", "oracle"), "assistance.source", self.source,
                 "allowed: segmenter, oracle")
        require(self.blend_s > 0, "assistance.blend_s", self.blend_s, "must be > 0")
        require(self.prediction_delay_s >= 0, "assistance.prediction_delay_s",
                 self.prediction_delay_s, "must be >= 0")
        require(self.yield_rate >= 0, "assistance.yield_rate", self.yield_rate, "must be >= 0")
