"""Schemas (dataclasses) for the apparatus, the assistance and the synthetic operator.

They are the structured configs behind ``protocols/apparatus``, ``protocols/assistance`` and
``protocols/operator``: Hydra rejects an unknown key or a wrong type, and ``__post_init__`` rejects
a bad value with one line naming the key and what is allowed. :mod:`study.sim` uses them directly,
so the simulation can be driven without Hydra (tests, notebooks).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from contracts.errors import require, require_finite_range


def _finite(prefix: str, obj: Any, ranges: dict) -> None:
    """Check each ``key: (lo, hi, lo_open, hi_open, unit)`` of ``ranges`` on ``obj``
    (:func:`contracts.errors.require_finite_range`, named ``prefix.key``)."""
    for key, (lo, hi, lo_open, hi_open, unit) in ranges.items():
        require_finite_range(f"{prefix}.{key}", getattr(obj, key), lo, hi, lo_open=lo_open,
                             hi_open=hi_open, unit=unit)


def _finite_coordinates(key: str, values: Any, bound: float) -> None:
    """Every coordinate of ``values`` (a point, or a list of points) a finite number within
    +-``bound`` m."""
    import math

    flat = []
    for v in values:
        flat.extend(v if hasattr(v, "__len__") else [v])
    try:
        ok = all(math.isfinite(float(x)) and abs(float(x)) <= bound for x in flat)
    except (TypeError, ValueError):
        ok = False
    require(ok, key, values, f"every coordinate must be a finite number in [-{bound:g}, "
            f"{bound:g}] m")


@dataclass
class FramesConfig:
    """Endoscope frames recorded (and fed to the segmenter) during a trial."""

    enabled: bool = True
    #: Frames per second, (0, 240].
    hz: float = 10.0
    #: Frame size, px, 16..4096 each.
    width: int = 224
    height: int = 224

    def __post_init__(self) -> None:
        require_finite_range("apparatus.frames.hz", self.hz, 0, 240, lo_open=True, unit="Hz")
        require(16 <= self.width <= 4096, "apparatus.frames.width", self.width, "must be 16..4096")
        require(16 <= self.height <= 4096, "apparatus.frames.height", self.height,
                 "must be 16..4096")


@dataclass
class GraspConfig:
    """When closing jaws capture the tube: tip near the tube wall and the jaws aligned with it."""

    #: Largest angle between the jaw approach axis and the tube axis (pointing down into the
    #: tube), deg, (0, 90).
    approach_tol_deg: float = 20.0
    #: Largest angle between the jaw opening axis and the tube's radial direction at the grasp
    #: point, deg, (0, 90).
    opening_tol_deg: float = 25.0
    #: Largest distance from the jaw centre to the tube wall's rim line, m, (0, 0.05].
    capture_radius_m: float = 0.004
    #: Jaw angle below which the jaws count as closed (capture), rad, [0, release_rad).
    closed_rad: float = 0.12
    #: Jaw angle above which a held tube is released, rad, (0, 1.6].
    release_rad: float = 0.25

    def __post_init__(self) -> None:
        _finite("apparatus.grasp", self, {
            "approach_tol_deg": (0, 90, True, True, "deg"),
            "opening_tol_deg": (0, 90, True, True, "deg"),
            "capture_radius_m": (0, 0.05, True, False, "m"),
            "release_rad": (0, 1.6, True, False, "rad"),
            "closed_rad": (0, 1.6, False, True, "rad")})
        require(self.closed_rad < self.release_rad, "apparatus.grasp.closed_rad",
                 self.closed_rad, "must be >= 0 and below release_rad")


@dataclass
class TaskConfig:
    """Numeric thresholds of the transition predicates (see ``study.sim.task``)."""

    #: reach -> grasp once the jaw centre is this close to the tube's grasp rim, m, (0, 0.1].
    grasp_zone_m: float = 0.012
    #: grasp -> transport once the held tube is lifted this far above its seated height, m,
    #: (0, 0.1].
    lift_m: float = 0.030
    #: transport -> place once the held tube is this close (horizontally) to the target peg, m,
    #: (0, 0.1].
    place_zone_m: float = 0.010
    #: return -> reach once the jaw centre is within this radius of the view centre, m,
    #: (0, 0.1].
    return_radius_m: float = 0.015
    #: A tube counts as seated when its axis is within this tilt of the peg axis, deg, (0, 45) ...
    seat_tilt_deg: float = 8.0
    #: ... its bottom below this height above the board, m, (0, 0.05] ...
    seat_height_m: float = 0.004
    #: ... and it is not held. Seconds the tube must be off every peg and out of the jaws to count
    #: as dropped, (0, 60].
    drop_time_s: float = 0.5
    #: What a drop does: go back to the reach segment ("reach") or fail the trial ("fail").
    drop_policy: str = "reach"
    #: A trial not completed by then fails (timeout), s, (0, 3600].
    timeout_s: float = 240.0
    #: Largest allowed RCM error before the trial fails as unstable, m (the target is < 2 mm),
    #: (0, 0.1].
    rcm_fail_m: float = 0.010

    def __post_init__(self) -> None:
        _finite("apparatus.task", self, {
            "grasp_zone_m": (0, 0.1, True, False, "m"), "lift_m": (0, 0.1, True, False, "m"),
            "place_zone_m": (0, 0.1, True, False, "m"),
            "return_radius_m": (0, 0.1, True, False, "m"),
            "seat_tilt_deg": (0, 45, True, True, "deg"),
            "seat_height_m": (0, 0.05, True, False, "m"),
            "drop_time_s": (0, 60, True, False, "s"), "timeout_s": (0, 3600, True, False, "s"),
            "rcm_fail_m": (0, 0.1, True, False, "m")})
        require(self.drop_policy in ("reach", "fail"), "apparatus.task.drop_policy",
                 self.drop_policy, "allowed: reach, fail")


@dataclass
class BoardConfig:
    """The peg board: pegs as (x, y) on the board top (z = 0), m."""

    left_pegs: list[list[float]] = field(
        default_factory=lambda: [[-0.055, -0.035], [-0.060, 0.0], [-0.055, 0.035]])
    right_pegs: list[list[float]] = field(
        default_factory=lambda: [[0.055, -0.035], [0.060, 0.0], [0.055, 0.035]])
    #: Peg and tube sizes, m, each (0, 0.05] (the pegs thinner than the tube's bore, the pegs
    #: taller than half the tube), and the tube's mass, kg, (0, 1].
    peg_radius_m: float = 0.002
    peg_height_m: float = 0.022
    tube_inner_radius_m: float = 0.0031
    tube_outer_radius_m: float = 0.0055
    tube_length_m: float = 0.014
    tube_mass_kg: float = 0.002
    #: The centre of the view, where the tool starts and returns to, m (each coordinate within
    #: +-0.5; the pegs' within +-0.2).
    view_centre: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.045])

    def __post_init__(self) -> None:
        for key in ("left_pegs", "right_pegs"):
            pegs = getattr(self, key)
            require(len(pegs) >= 1 and all(len(p) == 2 for p in pegs), f"apparatus.board.{key}",
                     pegs, "must be a non-empty list of [x, y] pairs")
            _finite_coordinates(f"apparatus.board.{key}", pegs, 0.2)
        _finite("apparatus.board", self, {
            k: (0, 0.05, True, False, "m") for k in (
                "peg_radius_m", "peg_height_m", "tube_inner_radius_m", "tube_outer_radius_m",
                "tube_length_m")} | {"tube_mass_kg": (0, 1, True, False, "kg")})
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
        _finite_coordinates("apparatus.board.view_centre", self.view_centre, 0.5)


@dataclass
class RobotConfig:
    """Arm placement, trocar (remote centre of motion) and servo/IK gains."""

    #: Where the arm stands, m (each coordinate within +-2), and its yaw, deg, [-360, 360].
    base_position: list[float] = field(default_factory=lambda: [0.0, 0.62, -0.02])
    base_yaw_deg: float = -90.0
    #: The trocar (remote centre of motion), m (each coordinate within +-2).
    trocar: list[float] = field(default_factory=lambda: [0.0, 0.06, 0.15])
    #: The instrument shaft's length, m, (0, 2].
    shaft_length_m: float = 0.32
    #: Joint servo gains, (0, 1e6] and (0, 1e5].
    servo_kp: float = 8000.0
    servo_kv: float = 400.0
    #: Damping of the IK's least squares, (0, 1].
    ik_damping: float = 1e-4
    #: Gain pulling the commanded tip pose back when the IK lags, 1/s, [0, 1000].
    ik_pose_gain: float = 8.0
    #: Gain pulling the shaft back through the trocar, 1/s, [0, 1000].
    ik_rcm_gain: float = 30.0
    #: Fastest tip motion, m/s, (0, 1], and wrist rotation, rad/s, (0, 50].
    max_tip_speed: float = 0.08
    max_angular_speed: float = 2.0
    #: Tip workspace box (min corner, max corner), m (each coordinate within +-0.5); commands
    #: past it are clipped.
    workspace_min: list[float] = field(default_factory=lambda: [-0.09, -0.06, 0.004])
    workspace_max: list[float] = field(default_factory=lambda: [0.09, 0.05, 0.075])

    def __post_init__(self) -> None:
        for key, bound in (("base_position", 2.0), ("trocar", 2.0), ("workspace_min", 0.5),
                           ("workspace_max", 0.5)):
            v = getattr(self, key)
            require(len(v) == 3, f"apparatus.robot.{key}", v, "must be [x, y, z]")
            _finite_coordinates(f"apparatus.robot.{key}", v, bound)
        _finite("apparatus.robot", self, {
            "base_yaw_deg": (-360, 360, False, False, "deg"),
            "shaft_length_m": (0, 2, True, False, "m"),
            "servo_kp": (0, 1e6, True, False, ""), "servo_kv": (0, 1e5, True, False, ""),
            "ik_damping": (0, 1, True, False, ""),
            "ik_pose_gain": (0, 1000, False, False, "1/s"),
            "ik_rcm_gain": (0, 1000, False, False, "1/s"),
            "max_tip_speed": (0, 1, True, False, "m/s"),
            "max_angular_speed": (0, 50, True, False, "rad/s")})


@dataclass
class ViewConfig:
    """What the participant's view adds to the scene. The marks are MuJoCo sites in their own
    site group (:data:`study.sim.scene.MARK_GROUP`) that only the station's window renders: the
    recorded endoscope frames, the segmenter's input, never show them, and sites take no part in
    the physics."""

    #: Mark the tube's current peg and the peg it goes to next (coloured halos on the board) and
    #: the view centre the tool returns to; false: the bare view.
    mark_target: bool = True


@dataclass
class ApparatusConfig:
    """The whole apparatus: physics and control rates, board, robot, grasp, task, frames."""

    #: Physics step, s, (0, 0.01].
    timestep: float = 0.002
    #: Operator commands, IK and recording, Hz, (0, 1000]; must divide 1/timestep.
    control_hz: float = 50.0
    #: Pace trials to the wall clock (a person's trials); synthetic trials run in simulated time.
    realtime: bool = False
    #: MuJoCo's no-slip solver iterations, 0..1000.
    noslip_iterations: int = 0
    frames: FramesConfig = field(default_factory=FramesConfig)
    board: BoardConfig = field(default_factory=BoardConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    #: The participant's view (the station's window only).
    view: ViewConfig = field(default_factory=ViewConfig)

    def __post_init__(self) -> None:
        require_finite_range("apparatus.timestep", self.timestep, 0, 0.01, lo_open=True,
                             unit="s")
        require_finite_range("apparatus.control_hz", self.control_hz, 0, 1000, lo_open=True,
                             unit="Hz")
        steps = 1.0 / (self.control_hz * self.timestep)
        require(abs(steps - round(steps)) < 1e-6 and round(steps) >= 1, "apparatus.control_hz",
                 self.control_hz, "must divide the physics rate 1/timestep into whole steps")
        require(0 <= self.noslip_iterations <= 1000, "apparatus.noslip_iterations",
                 self.noslip_iterations, "must be 0..1000")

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
    #: Seconds to blend from the operator's orientation to the target (and back on release),
    #: (0, 10].
    blend_s: float = 0.6
    #: How far ``wrong_target`` rotates the target orientation, deg, [-180, 180].
    wrong_target_deg: float = 30.0
    #: Simulated delay before a prediction takes effect, s (default: the segmenter's latency),
    #: [0, 10].
    prediction_delay_s: float = 0.046
    #: The fixture yields (for the rest of the segment) when the operator pushes against it with an
    #: orientation rate above ``yield_rate`` (rad/s, [0, 100]; 0 disables yielding) for
    #: ``yield_time_s`` (s, [0, 10]).
    yield_rate: float = 0.6
    yield_time_s: float = 0.25

    def __post_init__(self) -> None:
        require(self.mode in ("none", "assist", "placebo", "wrong_target"), "assistance.mode",
                 self.mode, "allowed: none, assist, placebo, wrong_target")
        require(self.source in ("segmenter", "oracle"), "assistance.source", self.source,
                 "allowed: segmenter, oracle")
        _finite("assistance", self, {
            "blend_s": (0, 10, True, False, "s"),
            "wrong_target_deg": (-180, 180, False, False, "deg"),
            "prediction_delay_s": (0, 10, False, False, "s"),
            "yield_rate": (0, 100, False, False, "rad/s"),
            "yield_time_s": (0, 10, False, False, "s")})
