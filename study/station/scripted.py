"""A scripted participant for tests and benchmarks: it watches the apparatus and drives the station
through its real inputs: key events posted into the window's queue (``pygame.event.post``), key
presses sent through an X server (``xdotool``, :class:`XdotoolKeys`), or network messages on
loopback.

:class:`ScriptedParticipant` decides, each control step, where the tool should go (a position and
orientation error and a jaw target) for the seed task: reach, align and grasp the tube, lift it,
carry it over the other peg, set it upright, lower and release it, go back to the centre, and the
same back. :class:`KeyDriver` turns that into held keys (bang-bang per axis with hysteresis, slow
mode near the goal, fast mode far from it), :class:`NetDriver` into velocity messages. Both run
from ``run_episode``'s ``on_step``, so the events they post are read at the next control step,
exactly as a person's would be.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Optional

import numpy as np

from study.sim.geometry import angle_between, frame_from_axes, mat_to_rotvec, rot_z
from study.sim.operators.config import DeviceOperatorConfig
from study.station import _pygame
from study.station.network import NetworkSender
from study.station.operator import view_axes

pygame = _pygame.pygame


@dataclass
class Goal:
    e: np.ndarray          # target - tip, world, m
    r: np.ndarray          # rotation vector from the tool's orientation to the goal, world, rad
    grip: float            # jaw target: 0 closed or the open angle
    tol: float             # position tolerance, m
    rot_tol: float         # orientation tolerance, rad


class ScriptedParticipant:
    """Where the tool should go next, from the apparatus state (a test driver, not a model of a
    person: see the synthetic operator for that)."""

    def __init__(self, apparatus, origin: int, target: int, grip_open: float = 0.55,
                 carry_height: float = 0.045) -> None:
        self.ap = apparatus
        self.origin = apparatus.pegs["left"][origin].position
        self.target = apparatus.pegs["right"][target].position
        self.grip_open = grip_open
        self.carry = carry_height
        self.grip = 0.0
        self.phase = "start"
        self._gen: Optional[Iterator[Goal]] = None

    def reset(self) -> None:
        self.grip = 0.0
        self._gen = self._task()

    def goal(self) -> Goal:
        if self._gen is None:
            self.reset()
        return next(self._gen)

    # --- geometry -----------------------------------------------------------------------------
    def _grasp(self) -> tuple[np.ndarray, np.ndarray]:
        ap = self.ap
        c = ap.tube_position
        ax = ap.tube_axis
        ax = ax if ax[2] >= 0 else -ax
        to_c = ap.view_centre - c
        u = to_c - np.dot(to_c, ax) * ax
        u = u / (np.linalg.norm(u) + 1e-12)
        rim = c + ax * (ap.tube_half_len - 0.003) + u * ap.tube_r_mid
        return rim, frame_from_axes(u, -ax)

    def _rot_err(self, R_goal: np.ndarray) -> np.ndarray:
        R = self.ap.tip_rotation
        alt = R_goal @ rot_z(np.pi)  # the jaws are symmetric
        if np.trace(alt @ R.T) > np.trace(R_goal @ R.T):
            R_goal = alt
        return mat_to_rotvec(R_goal @ R.T)

    def _upright_err(self) -> np.ndarray:
        ax = self.ap.tube_axis
        ax = ax if ax[2] >= 0 else -ax
        corr = np.cross(ax, [0.0, 0.0, 1.0])
        n = np.linalg.norm(corr)
        return corr / n * angle_between(ax, [0.0, 0.0, 1.0]) if n > 1e-9 else np.zeros(3)

    # --- primitives -----------------------------------------------------------------------------
    def _move(self, target, rot=None, tol=0.001, rot_tol=np.deg2rad(4), max_s=20.0
              ) -> Iterator[Goal]:
        """Until the tip is within ``tol`` of ``target()`` (and the orientation within
        ``rot_tol`` of ``rot()``, a rotation-error function) and has settled."""
        ap = self.ap
        settled = 0
        n_max = int(max_s / ap.dt)
        for _ in range(n_max):
            e = target() - ap.tip_position
            r = rot() if rot is not None else np.zeros(3)
            ok = np.linalg.norm(e) < tol and np.linalg.norm(r) < rot_tol
            slow = np.linalg.norm(ap.tip_velocity) < 0.004
            settled = settled + 1 if (ok and slow) else 0
            if settled >= 3:
                return
            yield Goal(e, r, self.grip, tol, rot_tol)

    def _hold(self, seconds: float) -> Iterator[Goal]:
        for _ in range(max(1, int(seconds / self.ap.dt))):
            yield Goal(np.zeros(3), np.zeros(3), self.grip, 1.0, 1.0)

    def _jaws(self, target: float) -> Iterator[Goal]:
        self.grip = target
        for _ in range(int(3.0 / self.ap.dt)):
            if abs(self.ap.grip - target) < 0.03:
                break
            yield Goal(np.zeros(3), np.zeros(3), target, 1.0, 1.0)
        yield from self._hold(0.1)

    # --- the task -------------------------------------------------------------------------------
    def _acquire(self) -> Iterator[Goal]:
        ap = self.ap
        for _attempt in range(4):
            self.phase = "reach"
            self.grip = self.grip_open
            up = np.array([0.0, 0.0, 0.02])
            yield from self._move(lambda: self._grasp()[0] + up,
                                  lambda: self._rot_err(self._grasp()[1]), tol=0.002)
            yield from self._jaws(self.grip_open)
            yield from self._move(lambda: self._grasp()[0],
                                  lambda: self._rot_err(self._grasp()[1]), tol=0.0008)
            self.phase = "grasp"
            yield from self._jaws(0.0)
            tip0 = ap.tip_position
            yield from self._move(lambda: tip0 + np.array([0.0, 0.0, 0.008]), tol=0.002,
                                  max_s=3.0)
            if ap.grasped:
                break
            yield from self._jaws(self.grip_open)
        self.phase = "lift"
        z_goal = lambda: ap.tip_position + np.array(  # noqa: E731
            [0.0, 0.0, self.carry - ap.tube_bottom_height()])
        yield from self._move(z_goal, tol=0.004)

    def _deliver(self, peg: np.ndarray) -> Iterator[Goal]:
        ap = self.ap
        self.phase = "transport"
        carry_z = self.carry + ap.tube_half_len

        def over(z):
            return lambda: ap.tip_position + (np.array([peg[0], peg[1], z]) - ap.tube_position)

        yield from self._move(over(carry_z), tol=0.002)
        self.phase = "place"
        drop_z = ap.cfg.board.peg_height_m + 0.004 + ap.tube_half_len
        yield from self._move(over(drop_z), self._upright_err, tol=0.0007,
                              rot_tol=np.deg2rad(3))
        yield from self._jaws(self.grip_open)
        yield from self._hold(0.5)
        tip0 = ap.tip_position
        yield from self._move(lambda: tip0 + np.array([0.0, 0.0, 0.02]), tol=0.004, max_s=3.0)

    def _task(self) -> Iterator[Goal]:
        ap = self.ap
        yield from self._hold(0.1)
        for dst in (self.target, self.origin):
            yield from self._acquire()
            yield from self._deliver(dst)
            if dst is self.target:
                self.phase = "return"
                yield from self._move(lambda: ap.view_centre.copy(), tol=0.006)
        self.phase = "done"
        while True:
            yield from self._hold(1.0)


def post_key(down: bool, code: int) -> None:
    """Post a KEYDOWN or KEYUP event into the window's own queue."""
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=code,
                                         mod=0))


#: pygame key names whose X keysym is spelled differently (single characters are the same).
_X_KEYSYMS = {
    "space": "space", "return": "Return", "escape": "Escape", "tab": "Tab",
    "up": "Up", "down": "Down", "left": "Left", "right": "Right",
    "left shift": "Shift_L", "right shift": "Shift_R",
    "left ctrl": "Control_L", "right ctrl": "Control_R",
    "left alt": "Alt_L", "right alt": "Alt_R",
}


def x_keysym(code: int) -> str:
    """The X keysym of a pygame key code (``pygame.K_LSHIFT`` -> ``Shift_L``)."""
    name = pygame.key.name(code)
    if len(name) == 1:
        return name
    if name in _X_KEYSYMS:
        return _X_KEYSYMS[name]
    raise ValueError(f"no X keysym known for pygame key {name!r}")


class XdotoolKeys:
    """Presses and releases keys on an X server through ``xdotool`` (the XTEST extension), so
    they reach the window the way a physical keyboard's do: through the server, to the focused
    window, read by SDL.

    Parameters
    ----------
    display : str
        The X display, e.g. ``":77"``.
    """

    def __init__(self, display: str) -> None:
        import os

        self.env = dict(os.environ, DISPLAY=display)

    def __call__(self, down: bool, code: int) -> None:
        import subprocess

        subprocess.run(["xdotool", "keydown" if down else "keyup", x_keysym(code)],
                       env=self.env, check=True, timeout=10)


class KeyDriver:
    """Presses and releases keys to follow a :class:`ScriptedParticipant`.

    Parameters
    ----------
    participant : ScriptedParticipant
    station : Station
        Its key map names the key of each action.
    cfg : DeviceOperatorConfig
    send : callable, optional
        ``send(down, pygame_key_code)``; default :func:`post_key` (events posted into the window's
        queue). :class:`XdotoolKeys` sends them through an X server instead.
    """

    def __init__(self, participant: ScriptedParticipant, station, cfg: DeviceOperatorConfig,
                 send: Callable[[bool, int], None] = post_key) -> None:
        self.p = participant
        self.cfg = cfg
        self.send = send
        inv: dict[str, int] = {}
        for code, action in station.keyboard.key_map.items():
            inv.setdefault(action, code)
        self.code = inv
        self.held: set[str] = set()
        self.events = 0

    def release_all(self) -> None:
        for a in sorted(self.held):
            self._post(pygame.KEYUP, a)
        self.held.clear()

    def _post(self, kind: int, action: str) -> None:
        self.send(kind == pygame.KEYDOWN, self.code[action])
        self.events += 1

    def _axis(self, want: set, name: str, value: float, on: float, off: float) -> None:
        plus, minus = f"{name}_pos", f"{name}_neg"
        if value > on or (plus in self.held and value > off):
            want.add(plus)
        elif value < -on or (minus in self.held and value < -off):
            want.add(minus)

    def on_step(self, t: float = 0.0, info: Optional[dict] = None) -> None:
        g = self.p.goal()
        ap = self.p.ap
        want: set[str] = set()
        T = view_axes(ap) if self.cfg.translation_frame == "view" else np.eye(3)
        R = ap.tip_rotation if self.cfg.rotation_frame == "tool" else view_axes(ap)
        ce = T.T @ g.e
        cr = R.T @ g.r
        d = float(np.linalg.norm(g.e))
        rd = float(np.linalg.norm(g.r))
        for i, n in enumerate(("x", "y", "z")):
            self._axis(want, n, ce[i], 0.45 * g.tol, 0.2 * g.tol)
        for i, n in enumerate(("pitch", "yaw", "roll")):
            self._axis(want, n, cr[i], 0.45 * g.rot_tol, 0.2 * g.rot_tol)
        if d > 0.03:
            want.add("fast")
        elif d < 0.005 and rd < np.deg2rad(10):
            want.add("slow")
        if g.grip - ap.grip > 0.02:
            want.add("open")
        elif g.grip < ap.grip - 0.02:
            want.add("close")
        for a in sorted(self.held - want):
            self._post(pygame.KEYUP, a)
        for a in sorted(want - self.held):
            self._post(pygame.KEYDOWN, a)
        self.held = want


class NetDriver:
    """Sends velocity commands over UDP to follow a :class:`ScriptedParticipant` (what a device
    bridge does), proportional to the error with a speed limit."""

    def __init__(self, participant: ScriptedParticipant, sender: NetworkSender,
                 gain: float = 4.0, v_max: float = 0.05, w_max: float = 1.2) -> None:
        self.p = participant
        self.sender = sender
        self.gain = gain
        self.v_max = v_max
        self.w_max = w_max

    def on_step(self, t: float = 0.0, info: Optional[dict] = None) -> None:
        g = self.p.goal()
        v = self.gain * g.e
        if np.linalg.norm(g.e) < 0.3 * g.tol:
            v = np.zeros(3)
        n = np.linalg.norm(v)
        if n > self.v_max:
            v *= self.v_max / n
        w = self.gain * g.r
        if np.linalg.norm(g.r) < 0.3 * g.rot_tol:
            w = np.zeros(3)
        n = np.linalg.norm(w)
        if n > self.w_max:
            w *= self.w_max / n
        self.sender.send(v, w, float(np.clip(g.grip, 0.0, 0.7)))
