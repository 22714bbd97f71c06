"""Keyboard and gamepad input: state kept from the window's events, turned into an :class:`Intent`.

Both sources keep their state from the events themselves (KEYDOWN/KEYUP, JOYAXISMOTION,
JOYBUTTONDOWN/UP, JOYDEVICEADDED/REMOVED), never from ``pygame.key.get_pressed()`` or polling a
joystick: holding a key moves continuously, releasing it stops at the next control step, and
scripted events (``pygame.event.post``) drive exactly the code a person's keys do.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from contracts.errors import ConfigError
from study.sim.operators.config import (
    CONTROL_ACTIONS, DEFAULT_KEY_MAP, DeviceOperatorConfig, GamepadConfig, KEY_ACTIONS,
)
from study.station import _pygame

pygame = _pygame.pygame

#: Order of the six motion axes in an Intent.
AXES = ("x", "y", "z", "pitch", "yaw", "roll")


@dataclass
class Intent:
    """What the person asks for this step: translation and rotation in [-1, 1] per axis (control
    frames: ``operator.translation_frame`` / ``rotation_frame``), the jaws (-1 close .. +1 open, a
    rate) and the speed multiplier (slow / normal / fast)."""

    translate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    grip: float = 0.0
    speed: float = 1.0
    mode: str = "normal"


#: Actions whose default keys give way to an override that binds them (help came after the key
#: maps labs had written: ``operator.key_map.x_pos=[h]`` leaves help on F1).
SOFT_DEFAULTS: tuple[str, ...] = ("help",)


def resolve_key_map(overrides: dict | None) -> dict[int, str]:
    """Key code -> action from DEFAULT_KEY_MAP with ``overrides`` (action -> name or names).
    A bad key name or a key bound to two actions is one line naming the key; a default key of
    :data:`SOFT_DEFAULTS` that an override binds is left to the override."""
    merged: dict[str, list[str]] = {a: list(k) for a, k in DEFAULT_KEY_MAP.items()}
    explicit: set[str] = set()
    for action, keys in dict(overrides or {}).items():
        if action not in KEY_ACTIONS:
            raise ConfigError(f"operator.key_map.{action}={keys!r} is invalid: unknown action; "
                              f"allowed: {', '.join(KEY_ACTIONS)}")
        merged[action] = [keys] if isinstance(keys, str) else [str(k) for k in keys]
        explicit.add(action)
    soft = [a for a in merged if a in SOFT_DEFAULTS and a not in explicit]
    out: dict[int, str] = {}
    for action in [a for a in merged if a not in soft] + soft:
        for name in merged[action]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    code = pygame.key.key_code(name)
                except ValueError:
                    raise ConfigError(
                        f"operator.key_map.{action}={name!r} is invalid: not a key name "
                        f"(pygame names, e.g. 'a', 'left shift', 'page up', 'escape')") from None
            if code in out and out[code] != action:
                if action in soft:
                    continue
                raise ConfigError(f"operator.key_map.{action}={name!r} is invalid: the key is "
                                  f"already bound to {out[code]!r}")
            out[code] = action
    return out


def _axis_intent(pos: set[str], name: str) -> float:
    return float((f"{name}_pos" in pos) - (f"{name}_neg" in pos))


class KeyboardInput:
    """Held keys from KEYDOWN/KEYUP. ``handle`` returns control actions (ready, pause, abort) as
    they are pressed; motion actions are held state read by :meth:`intent`."""

    kind = "keyboard"

    def __init__(self, cfg: DeviceOperatorConfig) -> None:
        self.cfg = cfg
        self.key_map = resolve_key_map(cfg.key_map)
        self.held: set[int] = set()
        self.stats = {"key_presses": 0}
        self.names = {a: [pygame.key.name(c) for c, b in self.key_map.items() if b == a]
                      for a in KEY_ACTIONS}

    def handle(self, event) -> Optional[str]:
        if event.type == pygame.KEYDOWN:
            action = self.key_map.get(event.key)
            if action is None:
                return None
            if action in CONTROL_ACTIONS:
                return action
            self.held.add(event.key)
            self.stats["key_presses"] += 1
        elif event.type == pygame.KEYUP:
            self.held.discard(event.key)
        return None

    def clear(self) -> None:
        """Forget held keys (focus lost, pause): a missed KEYUP must never keep the tool moving."""
        self.held.clear()

    def actions(self) -> set[str]:
        return {self.key_map[k] for k in self.held if k in self.key_map}

    def intent(self) -> Intent:
        a = self.actions()
        c = self.cfg
        speed, mode = 1.0, "normal"
        if "slow" in a:
            speed, mode = c.slow_factor, "slow"
        elif "fast" in a:
            speed, mode = c.fast_factor, "fast"
        return Intent(translate=np.array([_axis_intent(a, n) for n in AXES[:3]]),
                      rotate=np.array([_axis_intent(a, n) for n in AXES[3:]]),
                      grip=float(("open" in a) - ("close" in a)), speed=speed, mode=mode)


def shape(value: float, deadzone: float, exponent: float) -> float:
    """Dead zone and response curve of one stick axis: 0 inside the dead zone, then
    sign * ((|v| - dz) / (1 - dz)) ** exponent, so full deflection is 1 and the edge is smooth."""
    v = float(np.clip(value, -1.0, 1.0))
    if abs(v) <= deadzone:
        return 0.0
    return float(np.sign(v) * ((abs(v) - deadzone) / (1.0 - deadzone)) ** exponent)


class GamepadInput:
    """A gamepad (SDL joystick) from its events. ``joystick_api`` is ``pygame.joystick`` or
    anything with ``get_count()`` and ``Joystick(i)`` (whose objects have ``get_instance_id()``,
    ``get_name()``); tests pass a fake one, the events are the real ones.

    Unplugging the active gamepad (JOYDEVICEREMOVED) clears its state and reports
    ``disconnected``: the operator pauses the trial and says so; it resumes only once a gamepad is
    back (JOYDEVICEADDED) and the participant presses ready (or pause)."""

    kind = "gamepad"

    def __init__(self, cfg: DeviceOperatorConfig, joystick_api: Any = None) -> None:
        self.cfg = cfg
        self.gp: GamepadConfig = cfg.gamepad
        self.api = joystick_api if joystick_api is not None else pygame.joystick
        self.axes: dict[int, float] = {}
        self.buttons: set[int] = set()
        self.joystick = None
        self.instance_id: Optional[int] = None
        self.name = ""
        self.stats = {"disconnects": 0, "connects": 0}
        self._axis_map = {}
        for action, spec in dict(self.gp.axes).items():
            s = str(spec).strip()
            self._axis_map[action] = (int(s.lstrip("+-")), -1.0 if s.startswith("-") else 1.0)
        self._triggers = {a: int(i) for a, i in dict(self.gp.triggers).items()}
        self._buttons = {int(i): a for a, i in dict(self.gp.buttons).items()}
        self._seen_axes: set[int] = set()
        self._try_open(self.gp.index)

    @property
    def connected(self) -> bool:
        return self.instance_id is not None

    def _try_open(self, index: int) -> bool:
        try:
            if index >= self.api.get_count():
                return False
            js = self.api.Joystick(index)
            if hasattr(js, "init"):
                js.init()
            self.joystick = js
            self.instance_id = int(js.get_instance_id())
            self.name = str(js.get_name())
            self.stats["connects"] += 1
            return True
        except Exception:  # noqa: BLE001 - a device that vanished while opening
            return False

    def _clear(self) -> None:
        self.axes.clear()
        self.buttons.clear()
        self._seen_axes.clear()

    def handle(self, event) -> Optional[str]:
        t = event.type
        if t == pygame.JOYDEVICEADDED:
            if not self.connected:
                self._try_open(getattr(event, "device_index", self.gp.index))
            return None
        if t == pygame.JOYDEVICEREMOVED:
            if self.connected and getattr(event, "instance_id", None) == self.instance_id:
                self.instance_id = None
                self.joystick = None
                self._clear()
                self.stats["disconnects"] += 1
                return "disconnected"
            return None
        if getattr(event, "instance_id", None) != self.instance_id or not self.connected:
            return None
        if t == pygame.JOYAXISMOTION:
            self.axes[event.axis] = float(event.value)
            self._seen_axes.add(event.axis)
        elif t == pygame.JOYBUTTONDOWN:
            self.buttons.add(event.button)
            action = self._buttons.get(event.button)
            if action in CONTROL_ACTIONS:
                return action
        elif t == pygame.JOYBUTTONUP:
            self.buttons.discard(event.button)
        return None

    def clear(self) -> None:
        self.buttons.clear()

    def _trigger(self, axis: int) -> float:
        # a trigger rests at -1; until it has moved it counts as at rest (some drivers report 0)
        if axis not in self._seen_axes:
            return 0.0
        return shape((self.axes.get(axis, -1.0) + 1.0) / 2.0, self.cfg.deadzone, self.gp.exponent)

    def intent(self) -> Intent:
        if not self.connected:
            return Intent()
        dz, ex = self.cfg.deadzone, self.gp.exponent
        val = {a: 0.0 for a in (*AXES, "grip")}
        for action, (idx, sign) in self._axis_map.items():
            val[action] += sign * shape(self.axes.get(idx, 0.0), dz, ex)
        for action, idx in self._triggers.items():
            p = self._trigger(idx)
            if action in ("open", "close"):
                val["grip"] += p if action == "open" else -p
            else:
                axis, sign = action.rsplit("_", 1)
                val[axis] += p if sign == "pos" else -p
        held = {self._buttons[b] for b in self.buttons if b in self._buttons}
        for action in held:
            if action in ("open", "close"):
                val["grip"] += 1.0 if action == "open" else -1.0
            elif action.endswith(("_pos", "_neg")):
                axis, sign = action.rsplit("_", 1)
                val[axis] += 1.0 if sign == "pos" else -1.0
        c = self.cfg
        speed, mode = self.gp.scale, "normal"
        if "slow" in held:
            speed, mode = speed * c.slow_factor, "slow"
        elif "fast" in held:
            speed, mode = speed * c.fast_factor, "fast"
        clip = lambda x: float(np.clip(x, -1.0, 1.0))  # noqa: E731
        return Intent(translate=np.array([clip(val[a]) for a in AXES[:3]]),
                      rotate=np.array([clip(val[a]) for a in AXES[3:]]),
                      grip=clip(val["grip"]), speed=speed, mode=mode)

    def status(self) -> str:
        return f"gamepad: {self.name}" if self.connected else "gamepad DISCONNECTED"
