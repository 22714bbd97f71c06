"""Schemas of the operators: the synthetic operator's human-motor parameters, and a person's device.

The synthetic operator's parameters are chosen from the motor-control literature where it gives a
number (sources in ``protocols/operator/synthetic.yaml``), and otherwise set so that unassisted
trials last about as long as the seed's (about a minute). They are fixed before any assisted run
and never tuned against the study's outcome.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from study.sim.config import _require


@dataclass
class SyntheticOperatorConfig:
    kind: str = "synthetic"
    #: Skill multiplier: > 1 faster and steadier, < 1 slower and noisier.
    skill: float = 1.0
    #: Simple reaction time before each new movement, s (mean and SD).
    reaction_time_s: float = 0.30
    reaction_sd_s: float = 0.06
    #: Fitts' law for a teleoperated reach: MT = a + b log2(2D / W).
    fitts_a_s: float = 0.35
    fitts_b_s_per_bit: float = 0.30
    fitts_width_m: float = 0.004
    #: Amplitude error of a submovement (SD of its gain; overshoot above 1, undershoot below).
    gain_sd: float = 0.08
    #: Signal-dependent motor noise: SD of the velocity noise as a fraction of the speed.
    motor_noise: float = 0.10
    #: A corrective submovement starts when the perceived position error exceeds this, m.
    position_tolerance_m: float = 0.0012
    #: Perceptual noise on positions seen through the endoscope, m (SD, slowly varying).
    perception_pos_sd_m: float = 0.0006
    #: Perceptual noise on orientations, deg (SD); orientation is hard to judge from a 2-D view.
    perception_rot_sd_deg: float = 1.5
    #: Orientation is corrected only while the perceived error exceeds this, deg.
    rot_threshold_deg: float = 7.0
    #: Orientation submovements: duration a + b log2(1 + angle / 1 deg), slower than translation.
    rot_a_s: float = 0.6
    rot_b_s_per_bit: float = 0.45
    rot_gain_sd: float = 0.15
    #: Orientation drift of the hand while translating, deg per sqrt(m) of path (random walk).
    rot_drift_deg_per_sqrt_m: float = 30.0
    #: Translation slows to this fraction while the operator corrects orientation.
    dual_task_speed: float = 0.5
    #: Time to look and decide before each sub-goal, s.
    decision_time_s: float = 0.30
    #: Seconds to close or open the jaws.
    grip_time_s: float = 0.45
    #: Power-law learning across trials: durations and noise scale by (1 + trial_index)^-rate.
    learning_rate: float = 0.08
    #: Hover height above a tube or peg before descending, m.
    hover_m: float = 0.020
    #: Height the tube is lifted to for transport (its bottom above the board), m.
    carry_height_m: float = 0.045

    def __post_init__(self) -> None:
        _require(self.kind == "synthetic", "operator.kind", self.kind, "must be 'synthetic' here")
        _require(0.2 <= self.skill <= 5.0, "operator.skill", self.skill, "must be in [0.2, 5]")
        for key in ("reaction_time_s", "fitts_a_s", "fitts_b_s_per_bit", "fitts_width_m",
                    "position_tolerance_m", "rot_threshold_deg", "rot_a_s", "rot_b_s_per_bit",
                    "grip_time_s", "hover_m", "carry_height_m"):
            v = getattr(self, key)
            _require(v > 0, f"operator.{key}", v, "must be > 0")
        for key in ("reaction_sd_s", "gain_sd", "motor_noise", "perception_pos_sd_m",
                    "perception_rot_sd_deg", "rot_gain_sd", "rot_drift_deg_per_sqrt_m",
                    "decision_time_s", "learning_rate"):
            v = getattr(self, key)
            _require(v >= 0, f"operator.{key}", v, "must be >= 0")
        _require(0 < self.dual_task_speed <= 1, "operator.dual_task_speed", self.dual_task_speed,
                 "must be in (0, 1]")


@dataclass
class DeviceOperatorConfig:
    """A person's input device (the participant's station is its own issue)."""

    kind: str = "keyboard"
    linear_speed: float = 0.03
    angular_speed: float = 0.8
    slow_factor: float = 0.3
    fast_factor: float = 2.0
    deadzone: float = 0.12
    key_map: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        _require(self.kind in ("keyboard", "gamepad", "network"), "operator.kind", self.kind,
                 "allowed: synthetic, keyboard, gamepad, network")
        _require(self.linear_speed > 0, "operator.linear_speed", self.linear_speed, "must be > 0")
        _require(self.angular_speed > 0, "operator.angular_speed", self.angular_speed,
                 "must be > 0")
        _require(0 <= self.deadzone < 1, "operator.deadzone", self.deadzone, "must be in [0, 1)")
