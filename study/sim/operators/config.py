"""Schemas of the operators: the synthetic operator's human-motor parameters, and a person's device.

The synthetic operator's parameters are chosen from the motor-control literature where it gives a
number (sources in ``protocols/operator/synthetic.yaml``), and otherwise set so that unassisted
trials last about as long as the seed's (about a minute). They are fixed before any assisted run
and never tuned against the study's outcome.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from contracts.errors import require, require_finite_range


def _finite(prefix: str, obj, ranges: dict) -> None:
    """Check each ``key: (lo, hi, lo_open, hi_open, unit)`` of ``ranges`` on ``obj``
    (:func:`contracts.errors.require_finite_range`, named ``prefix.key``)."""
    for key, (lo, hi, lo_open, hi_open, unit) in ranges.items():
        require_finite_range(f"{prefix}.{key}", getattr(obj, key), lo, hi, lo_open=lo_open,
                             hi_open=hi_open, unit=unit)


#: The synthetic operator's ranges: key -> (lo, hi, lo_open, hi_open, unit); each field's
#: comment says its range too.
SYNTHETIC_RANGES: dict[str, tuple] = {
    "skill": (0.2, 5.0, False, False, ""),
    "reaction_time_s": (0, 5, True, False, "s"), "reaction_sd_s": (0, 5, False, False, "s"),
    "fitts_a_s": (0, 10, True, False, "s"), "fitts_b_s_per_bit": (0, 10, True, False, "s"),
    "fitts_width_m": (0, 0.1, True, False, "m"), "gain_sd": (0, 1, False, False, ""),
    "motor_noise": (0, 1, False, False, ""),
    "position_tolerance_m": (0, 0.05, True, False, "m"),
    "perception_pos_sd_m": (0, 0.05, False, False, "m"),
    "perception_rot_sd_deg": (0, 90, False, False, "deg"),
    "rot_threshold_deg": (0, 90, True, False, "deg"),
    "rot_a_s": (0, 10, True, False, "s"), "rot_b_s_per_bit": (0, 10, True, False, "s"),
    "rot_gain_sd": (0, 1, False, False, ""),
    "rot_drift_deg_per_sqrt_m": (0, 1000, False, False, ""),
    "dual_task_speed": (0, 1, True, False, ""),
    "decision_time_s": (0, 10, False, False, "s"), "grip_time_s": (0, 10, True, False, "s"),
    "learning_rate": (0, 2, False, False, ""),
    "hover_m": (0, 0.1, True, False, "m"), "carry_height_m": (0, 0.1, True, False, "m"),
}


@dataclass
class SyntheticOperatorConfig:
    kind: str = "synthetic"
    #: Skill multiplier: > 1 faster and steadier, < 1 slower and noisier; [0.2, 5].
    skill: float = 1.0
    #: Simple reaction time before each new movement, s (mean (0, 5] and SD [0, 5]).
    reaction_time_s: float = 0.30
    reaction_sd_s: float = 0.06
    #: Fitts' law for a teleoperated reach: MT = a + b log2(2D / W); a and b (0, 10] s, W
    #: (0, 0.1] m.
    fitts_a_s: float = 0.35
    fitts_b_s_per_bit: float = 0.30
    fitts_width_m: float = 0.004
    #: Amplitude error of a submovement (SD of its gain; overshoot above 1, undershoot below),
    #: [0, 1].
    gain_sd: float = 0.08
    #: Signal-dependent motor noise: SD of the velocity noise as a fraction of the speed, [0, 1].
    motor_noise: float = 0.10
    #: A corrective submovement starts when the perceived position error exceeds this, m,
    #: (0, 0.05].
    position_tolerance_m: float = 0.0012
    #: Perceptual noise on positions seen through the endoscope, m (SD, slowly varying),
    #: [0, 0.05].
    perception_pos_sd_m: float = 0.0006
    #: Perceptual noise on orientations, deg (SD); orientation is hard to judge from a 2-D view;
    #: [0, 90].
    perception_rot_sd_deg: float = 1.5
    #: Orientation is corrected only while the perceived error exceeds this, deg, (0, 90].
    rot_threshold_deg: float = 7.0
    #: Orientation submovements: duration a + b log2(1 + angle / 1 deg), slower than translation;
    #: a and b (0, 10] s, the gain's SD [0, 1].
    rot_a_s: float = 0.6
    rot_b_s_per_bit: float = 0.45
    rot_gain_sd: float = 0.15
    #: Orientation drift of the hand while translating, deg per sqrt(m) of path (random walk),
    #: [0, 1000].
    rot_drift_deg_per_sqrt_m: float = 30.0
    #: Translation slows to this fraction while the operator corrects orientation, (0, 1].
    dual_task_speed: float = 0.5
    #: Time to look and decide before each sub-goal, s, [0, 10].
    decision_time_s: float = 0.30
    #: Seconds to close or open the jaws, (0, 10].
    grip_time_s: float = 0.45
    #: Power-law learning across trials: durations and noise scale by (1 + trial_index)^-rate;
    #: [0, 2].
    learning_rate: float = 0.08
    #: Hover height above a tube or peg before descending, m, (0, 0.1].
    hover_m: float = 0.020
    #: Height the tube is lifted to for transport (its bottom above the board), m, (0, 0.1].
    carry_height_m: float = 0.045

    def __post_init__(self) -> None:
        require(self.kind == "synthetic", "operator.kind", self.kind, "must be 'synthetic' here")
        _finite("operator", self, SYNTHETIC_RANGES)


#: Actions a key can be bound to (``operator.key_map``). Motion: translate the tip along the
#: control frame's x, y, z (``translation_frame``), turn the wrist (pitch about the jaw-opening
#: axis, yaw about the axis the jaws swing about, roll about the approach axis; ``rotation_frame``),
#: open or close the jaws (held: the jaw target ramps at ``grip_rate``), slow or fast mode (held).
#: Control: ``ready`` starts a trial and continues after one, ``pause`` pauses and resumes,
#: ``abort`` asks to abort (press it again to confirm) and stops the session on the complete screen,
#: ``help`` shows or hides the controls diagram over the view (the trial goes on).
MOTION_ACTIONS: tuple[str, ...] = (
    "x_pos", "x_neg", "y_pos", "y_neg", "z_pos", "z_neg", "pitch_pos", "pitch_neg",
    "yaw_pos", "yaw_neg", "roll_pos", "roll_neg",
    "open", "close", "slow", "fast")
CONTROL_ACTIONS: tuple[str, ...] = ("ready", "pause", "abort", "help")
KEY_ACTIONS: tuple[str, ...] = MOTION_ACTIONS + CONTROL_ACTIONS

#: The default key map (pygame key names): left hand translates and works the jaws, right hand
#: turns the wrist. ``operator.key_map`` overrides single actions; a list binds several keys.
DEFAULT_KEY_MAP: dict[str, list[str]] = {
    "x_pos": ["d", "right"], "x_neg": ["a", "left"],
    "y_pos": ["w", "up"], "y_neg": ["s", "down"],
    "z_pos": ["r"], "z_neg": ["f"],
    "pitch_pos": ["i"], "pitch_neg": ["k"],
    "yaw_pos": ["l"], "yaw_neg": ["j"],
    "roll_pos": ["o"], "roll_neg": ["u"],
    "open": ["q"], "close": ["e"],
    "slow": ["left shift"], "fast": ["left ctrl"],
    "ready": ["space", "return"], "pause": ["p"], "abort": ["escape"], "help": ["h", "f1"],
}

#: Gamepad action axes (stick axes, signed) and one-directional actions (triggers, buttons).
GAMEPAD_AXES: tuple[str, ...] = ("x", "y", "z", "pitch", "yaw", "roll", "grip")


@dataclass
class StationWindowConfig:
    """The participant's window: the endoscope view with a small overlay."""

    #: Initial window size, px (the window is resizable; the view is scaled to fit, keeping aspect).
    width: int = 640
    height: int = 480
    #: Size the view is rendered at, px; smaller than the window renders faster and is scaled up.
    #: At most the model's offscreen buffer (640x480 unless apparatus.frames is larger).
    render_width: int = 640
    render_height: int = 480
    resizable: bool = True
    fullscreen: bool = False
    #: View frames per second: one every round(control_hz / display_hz) control steps (steady);
    #: [1, 240].
    display_hz: float = 25.0
    #: Bilinear scaling when the render size differs from the window (else nearest neighbour).
    smooth_scale: bool = True
    show_overlay: bool = True
    #: Show the elapsed time in the overlay and the completion time on the complete screen.
    show_time: bool = True
    #: Wait on a "ready" screen before each trial, and a "trial complete" screen after it.
    ready_screen: bool = True
    complete_screen: bool = True
    #: Wait on the welcome and per-phase instruction screens (and for ready after a rest); off
    #: for an unattended window, where they are shown without waiting.
    instruction_screens: bool = True
    title: str = "Teleoperation station"

    def __post_init__(self) -> None:
        for key in ("width", "height", "render_width", "render_height"):
            v = getattr(self, key)
            require(16 <= v <= 8192, f"operator.window.{key}", v, "must be 16..8192 px")
        require_finite_range("operator.window.display_hz", self.display_hz, 1, 240, unit="Hz")


@dataclass
class GamepadConfig:
    """Gamepad bindings (SDL joystick indices; the defaults suit an XInput pad on Linux).

    ``axes``: action axis -> stick axis index as a string, '-' inverts ("-1": push up = +).
    ``triggers``: one direction of an action axis ("z_pos") -> an analog trigger axis (rests
    at -1), or the jaws (open, close).
    ``buttons``: one direction ("roll_pos"), a held mode (slow, fast), the jaws (open, close) or a
    control (ready, pause, abort) -> button index.
    """

    #: Which joystick to use (pygame device index), 0..255.
    index: int = 0
    #: Response curve after the dead zone: out = sign * ((|v| - dz) / (1 - dz)) ** exponent;
    #: [0.5, 4].
    exponent: float = 1.5
    #: Overall speed scale of the gamepad on top of linear_speed / angular_speed, (0, 10].
    scale: float = 1.0
    axes: dict = field(default_factory=lambda: {"x": "0", "y": "-1", "yaw": "3", "pitch": "-4"})
    triggers: dict = field(default_factory=lambda: {"z_pos": 5, "z_neg": 2})
    buttons: dict = field(default_factory=lambda: {
        "roll_neg": 4, "roll_pos": 5, "close": 0, "open": 1, "slow": 2, "fast": 3,
        "help": 6, "ready": 7, "pause": 8})

    def __post_init__(self) -> None:
        require(0 <= self.index <= 255, "operator.gamepad.index", self.index, "must be 0..255")
        _finite("operator.gamepad", self, {"exponent": (0.5, 4, False, False, ""),
                                           "scale": (0, 10, True, False, "")})
        for name, spec in dict(self.axes).items():
            require(name in GAMEPAD_AXES, f"operator.gamepad.axes.{name}", spec,
                     f"unknown axis; allowed: {', '.join(GAMEPAD_AXES)}")
            s = str(spec).strip()
            require(s.lstrip("+-").isdigit(), f"operator.gamepad.axes.{name}", spec,
                     "must be a stick axis index, '-' to invert (e.g. '-1')")
        directions = [f"{a}_{s}" for a in GAMEPAD_AXES if a != "grip" for s in ("pos", "neg")]
        for name, idx in dict(self.triggers).items():
            require(name in directions + ["open", "close"], f"operator.gamepad.triggers.{name}",
                     idx, "unknown action; allowed: x_pos .. roll_neg, open, close")
            require(isinstance(idx, int) and 0 <= idx <= 255, f"operator.gamepad.triggers.{name}",
                    idx, "must be an axis index 0..255")
        allowed = directions + ["open", "close", "slow", "fast", *CONTROL_ACTIONS]
        for name, idx in dict(self.buttons).items():
            require(name in allowed, f"operator.gamepad.buttons.{name}", idx,
                     "unknown action; allowed: x_pos .. roll_neg, open, close, slow, fast, "
                     "ready, pause, abort, help")
            require(isinstance(idx, int) and 0 <= idx <= 255, f"operator.gamepad.buttons.{name}",
                    idx, "must be a button index 0..255")


@dataclass
class NetworkConfig:
    """The UDP command input for external devices (see ``study/station/README.md``)."""

    host: str = "127.0.0.1"
    #: UDP port, 1..65535.
    port: int = 47800
    #: Accepted encodings: auto (JSON or binary, told apart by the first bytes), json, binary.
    format: str = "auto"
    #: A message whose sender time ``t`` is older (or further ahead) than this is stale, s,
    #: (0, 60].
    max_age_s: float = 0.25
    #: With no accepted message for this long the tool stops (velocities zero, jaws held), s,
    #: (0, 60].
    hold_s: float = 0.2
    #: Binding to a non-loopback address must be asked for explicitly.
    allow_remote: bool = False

    def __post_init__(self) -> None:
        require(1 <= self.port <= 65535, "operator.network.port", self.port, "must be 1..65535")
        require(self.format in ("auto", "json", "binary"), "operator.network.format",
                 self.format, "allowed: auto, json, binary")
        _finite("operator.network", self, {"max_age_s": (0, 60, True, False, "s"),
                                           "hold_s": (0, 60, True, False, "s")})
        loopback = self.host in ("127.0.0.1", "localhost", "::1") or self.host.startswith("127.")
        require(loopback or self.allow_remote, "operator.network.host", self.host,
                 "must be a loopback address unless operator.network.allow_remote=true")


@dataclass
class DeviceOperatorConfig:
    """A person at the participant's station (``study.station``): keyboard, gamepad or a network
    device drives the tool while the window shows the endoscope view."""

    kind: str = "keyboard"
    #: Tip speed at full deflection (a held key), m/s, (0, 1]; slow and fast modes scale it.
    linear_speed: float = 0.03
    #: Wrist turning rate at full deflection, rad/s, (0, 20].
    angular_speed: float = 0.8
    #: Speed factors of the slow mode, (0, 1], and the fast mode, [1, 20].
    slow_factor: float = 0.3
    fast_factor: float = 2.0
    #: Gamepad stick dead zone (fraction of full deflection), [0, 1).
    deadzone: float = 0.12
    #: Jaw target ramp while open/close is held, rad/s, (0, 20], and the widest jaw opening
    #: commanded, rad, (0, 0.7].
    grip_rate: float = 1.2
    grip_open_rad: float = 0.55
    #: Frame of the translation keys: ``view`` (x right on screen, y away from the viewer on the
    #: board, z up) or ``world``. Rotations: ``tool`` (the jaw frame) or ``view``.
    translation_frame: str = "view"
    rotation_frame: str = "tool"
    #: Action -> key name or list of key names (default: DEFAULT_KEY_MAP; an action left out
    #: keeps its default keys).
    key_map: dict = field(default_factory=lambda: {a: list(k) for a, k in
                                                   DEFAULT_KEY_MAP.items()})
    window: StationWindowConfig = field(default_factory=StationWindowConfig)
    gamepad: GamepadConfig = field(default_factory=GamepadConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        require(self.kind in ("keyboard", "gamepad", "network"), "operator.kind", self.kind,
                 "allowed: synthetic, keyboard, gamepad, network")
        _finite("operator", self, {
            "linear_speed": (0, 1, True, False, "m/s"),
            "angular_speed": (0, 20, True, False, "rad/s"),
            "slow_factor": (0, 1, True, False, ""), "fast_factor": (1, 20, False, False, ""),
            "deadzone": (0, 1, False, True, ""), "grip_rate": (0, 20, True, False, "rad/s"),
            "grip_open_rad": (0, 0.7, True, False, "rad")})
        require(self.translation_frame in ("view", "world"), "operator.translation_frame",
                 self.translation_frame, "allowed: view, world")
        require(self.rotation_frame in ("tool", "view"), "operator.rotation_frame",
                 self.rotation_frame, "allowed: tool, view")
        for action, keys in dict(self.key_map).items():
            require(action in KEY_ACTIONS, f"operator.key_map.{action}", keys,
                     f"unknown action; allowed: {', '.join(KEY_ACTIONS)}")
            names = [keys] if isinstance(keys, str) else list(keys)
            require(len(names) >= 1 and all(isinstance(k, str) and k for k in names),
                     f"operator.key_map.{action}", keys,
                     "must be a key name or a list of key names")
