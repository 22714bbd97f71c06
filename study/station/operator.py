"""The device operator: a person at the station, through keyboard, gamepad or network input.

Per control step :meth:`DeviceOperator.act` (1) shows a view frame when one is due (every
``round(control_hz / display_hz)`` steps, so the frame rate is steady; on the wall clock, a due
frame is dropped while the loop is more than two steps behind, at most two in a row, so a busy
machine slows the view rather than the tool: counted in ``view_frames_skipped``), (2) reads the
window's events and the network, as late as possible before the step, (3) handles the experimenter's
controls (pause, abort) and an unplugged gamepad (pause, with a message), and (4) returns the
command. A key released before step k gives a zero command at step k.

Mapping (``operator.translation_frame`` / ``rotation_frame``): translation axes are the view's
x (right on screen), y (away from the viewer along the board) and world up, or world x, y, z;
rotation axes are the jaw frame's x (pitch, the jaw-opening axis), y (yaw, the axis the jaws swing
about) and z (roll, the approach axis), or the view's axes. Speed = ``linear_speed`` /
``angular_speed`` times the deflection (1 for a key) times the mode factor. The jaws: the target
ramps at ``grip_rate`` while open/close is held, between 0 and ``grip_open_rad``. Network input is
already a command in world frame and SI units and is passed through.

Pauses stop the trial's simulated time (the completion time excludes them). With
``apparatus.realtime`` the operator also keeps its own clock that excludes pauses and sleeps to it,
so the tool never fast-forwards after a pause; ``run_episode``'s own pacing then flags the rest of
that trial as behind real time (``below_realtime_stretches_s``): ``operator_stats.pauses`` says why.
"""
from __future__ import annotations

import time
from typing import Optional

import numpy as np

from contracts.interfaces import Command, Perception
from study.sim.episode import AbortTrial
from study.sim.operators.config import DeviceOperatorConfig
from study.station.inputs import Intent
from study.station.window import AMBER, GREEN, GREY, RED, WHITE, Station, shared_station


#: At most this many view frames in a row are dropped while the loop is behind the wall clock.
MAX_SKIPPED_FRAMES = 2


class PausableClock:
    """Seconds since :meth:`start`, not counting time spent paused."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.paused_total = 0.0
        self._paused_at: Optional[float] = None

    def start(self) -> None:
        self.t0 = time.perf_counter()
        self.paused_total = 0.0
        self._paused_at = None

    def pause(self) -> None:
        if self._paused_at is None:
            self._paused_at = time.perf_counter()

    def resume(self) -> float:
        if self._paused_at is None:
            return 0.0
        d = time.perf_counter() - self._paused_at
        self.paused_total += d
        self._paused_at = None
        return d

    def now(self) -> float:
        end = self._paused_at if self._paused_at is not None else time.perf_counter()
        return end - self.t0 - self.paused_total


def view_axes(apparatus) -> np.ndarray:
    """Columns: the view's right (horizontal), away (horizontal) and world up, from the camera."""
    cam = apparatus.model.camera("endoscope").id
    R = apparatus.data.cam_xmat[cam].reshape(3, 3)
    right = R[:, 0].copy()
    right[2] = 0.0
    n = np.linalg.norm(right)
    right = right / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    away = np.cross(up, right)
    return np.column_stack([right, away, up])


class DeviceOperator:
    """Implements the Operator protocol from the station's input source."""

    wants_frames = False

    def __init__(self, cfg: DeviceOperatorConfig, apparatus, station: Optional[Station] = None
                 ) -> None:
        self.cfg = cfg
        self.ap = apparatus
        self.station = station if station is not None else Station(cfg)
        self.station.attach(apparatus)
        self.dt = apparatus.dt
        self.frame_every = max(1, int(round(apparatus.cfg.control_hz /
                                            cfg.window.display_hz)))
        self.clock = PausableClock()
        self._stats: dict = {}
        #: The trial's pegs (left origin, right target) once known (:meth:`set_task`): marked in
        #: the participant's view.
        self.task: Optional[tuple[int, int]] = None
        self._reset_state()

    def set_task(self, origin: int, target: int) -> None:
        """The pegs of the coming trial (``study.operators.make_operator`` and
        ``run_station_trial`` set them), so that the view can mark them."""
        self.task = (int(origin), int(target))

    # --- lifecycle ----------------------------------------------------------------------------
    def _reset_state(self) -> None:
        self.grip_cmd = 0.0
        self.t_first: Optional[float] = None
        self.steps = 0
        self.paused: Optional[str] = None      # None, "experimenter", "confirm_abort", "device"
        self._pause_cause: Optional[str] = None
        self._pending_abort: Optional[str] = None
        self.last_command = Command()
        self.last_intent = Intent()
        self._t = 0.0
        self._skipped = 0
        self._stats = {"input": self.cfg.kind, "pauses": [], "paused_s": 0.0, "view_frames": 0,
                       "view_frames_skipped": 0}

    def reset(self, trial_index: int, rng: np.random.Generator) -> None:
        st = self.station
        st.attach(self.ap)
        st.fallback_k = trial_index + 1
        self._reset_state()
        self.grip_cmd = float(self.ap.grip)
        st.keyboard.clear()
        st.keyboard.stats = {k: 0 for k in st.keyboard.stats}
        if st.gamepad is not None:
            st.gamepad.stats = {k: 0 for k in st.gamepad.stats}
        if st.network is not None:
            st.network.reset()
        if self.task is not None:
            st.set_task(self.ap, *self.task)
        else:
            st._marks = None
        st.refresh_still(self.ap)
        if self.cfg.window.ready_screen:
            self._ready_screen()
        if st.network is not None:
            st.network.drain_silently()
        if "quit" in st.pump():  # other controls pressed before the start are not acted on
            self._pending_abort = "window_closed"
        self.clock.start()

    def _ready_screen(self) -> None:
        st = self.station
        confirm = {"on": False}

        def draw() -> None:
            ins = st.instructions
            keys = st.key_fields()
            head = st.trial_label()
            if st.phase == "familiarisation" and ins.familiarisation_banner:
                head = f"{head} - {ins.familiarisation_banner}"
            lines = [(head, WHITE)]
            if confirm["on"]:
                lines += [(ins.paused_text, AMBER)]
            elif st.gamepad is not None and not st.gamepad.connected:
                lines += [("No gamepad connected: connect one to start", RED)]
            else:
                lines += [(ins.task_short, AMBER), (ins.format("ready", **keys), WHITE),
                          (ins.format("help_hint", **keys), GREY)]
            dev = st.device_status()
            st.show_screen(lines, overlay=[dev] if dev else [])

        def handle(actions: list[str]) -> Optional[str]:
            if "quit" in actions:
                return "quit"
            st.toggle_help(actions)
            for a in actions:
                if a == "abort":
                    if confirm["on"]:
                        return "abort"
                    confirm["on"] = True
                    st.note(f"abort {st.trial_label()}? {st.key_names('abort')} again: abort, "
                            f"{st.key_names('ready')}: start it")
                elif a in ("ready", "pause"):
                    if confirm["on"]:
                        confirm["on"] = False
                        st.note("abort cancelled")
                    elif st.gamepad is None or st.gamepad.connected:
                        return "ready"
            return None

        res = st.wait(draw, handle)
        if res == "quit":
            self._pending_abort = "window_closed"
        elif res == "abort":
            self._pending_abort = "experimenter"

    # --- the step -----------------------------------------------------------------------------
    def act(self, perception: Perception) -> Command:
        if self._pending_abort is not None:
            raise AbortTrial(self._pending_abort)
        st = self.station
        self._t = perception.t
        if self.steps % self.frame_every == 0:
            behind = self.ap.cfg.realtime and perception.t - self.clock.now() < -2 * self.dt
            if behind and self._skipped < MAX_SKIPPED_FRAMES:
                # the loop is behind the wall clock (a busy machine): drop this view frame so
                # the tool keeps its real-time speed; the trial's timing matters more
                self._skipped += 1
                self._stats["view_frames_skipped"] += 1
            else:
                self._skipped = 0
                st.show_view(self.ap, self._overlay(perception))
                self._stats["view_frames"] += 1
        self.steps += 1
        self._controls(st.pump())
        if self.cfg.kind == "gamepad" and not st.gamepad.connected and self.paused is None:
            self._pause("device")
        if self.paused is not None:
            self._pause_loop()
        cmd = self._command(perception)
        if self.t_first is None and cmd.is_motion():
            self.t_first = perception.t
        self.last_command = cmd
        if self.ap.cfg.realtime:
            ahead = perception.t - self.clock.now()
            if ahead > 0:
                time.sleep(ahead)
        return cmd

    def _command(self, p: Perception) -> Command:
        st = self.station
        c = self.cfg
        if c.kind == "network":
            cmd = st.network.command()
            if cmd is None:
                cmd = Command(np.zeros(3), np.zeros(3), self.grip_cmd)
            self.grip_cmd = cmd.grip
            return cmd
        it = st.keyboard.intent() if c.kind == "keyboard" else st.gamepad.intent()
        self.last_intent = it
        T = view_axes(self.ap) if c.translation_frame == "view" else np.eye(3)
        R = p.tool_rotation if c.rotation_frame == "tool" else view_axes(self.ap)
        v = c.linear_speed * it.speed * (T @ it.translate)
        w = c.angular_speed * it.speed * (R @ it.rotate)
        self.grip_cmd = float(np.clip(self.grip_cmd + it.grip * c.grip_rate * self.dt, 0.0,
                                      c.grip_open_rad))
        return Command(v, w, self.grip_cmd)

    # --- controls and pauses --------------------------------------------------------------------
    def _pause(self, cause: str) -> None:
        if self.paused is None:
            self.clock.pause()
            self._stats["pauses"].append({"t": round(self._t, 4), "cause": cause})
            self.station.keyboard.clear()
        self.paused = cause
        if cause != "confirm_abort":
            self._pause_cause = cause

    def _resume(self) -> bool:
        st = self.station
        if self.paused == "device" or self._pause_cause == "device":
            if st.gamepad is not None and not st.gamepad.connected:
                return False
        d = self.clock.resume()
        self._stats["paused_s"] += d
        if self._stats["pauses"]:
            self._stats["pauses"][-1]["wall_s"] = round(d, 3)
        self.paused = None
        self._pause_cause = None
        st.keyboard.clear()
        if st.network is not None:
            st.network.drain_silently()
            st.network.latest = None  # a command from before the pause is not acted on
        return True

    def _controls(self, actions: list[str]) -> None:
        if "quit" in actions:
            raise AbortTrial("window_closed")
        self.station.toggle_help(actions)
        for a in actions:
            if a == "abort":
                if self.paused == "confirm_abort":
                    raise AbortTrial("device" if self._pause_cause == "device" else
                                     "experimenter")
                self._pause("confirm_abort")
                self.station.note(f"abort {self.station.trial_label()}? "
                                  f"{self.station.key_names('abort')} again: abort, "
                                  f"{self.station.key_names('pause')}: resume")
            elif a == "disconnected":
                self._pause("device")
            elif a == "pause":
                if self.paused is None:
                    self._pause("experimenter")
                    self.station.note(f"paused; {self.station.key_names('pause')}: resume, "
                                      f"{self.station.key_names('abort')} twice: abort")
                elif self.paused == "confirm_abort" and self._pause_cause is not None:
                    self.paused = self._pause_cause
                    self._resume()
                else:
                    self._resume()
            elif a == "ready" and self.paused is not None:
                if self.paused == "confirm_abort" and self._pause_cause is not None:
                    self.paused = self._pause_cause
                self._resume()

    def _pause_loop(self) -> None:
        st = self.station
        st.refresh_still(self.ap)

        def draw() -> None:
            ins = st.instructions
            if self.paused == "device":
                ok = st.gamepad is not None and st.gamepad.connected
                lines = [("Gamepad disconnected: trial paused", RED),
                         ("Gamepad back: press Start or " + st.key_names("ready") +
                          " to resume" if ok else "Reconnect the gamepad to go on", WHITE)]
            else:
                # paused by the experimenter, or an abort being confirmed: the participant
                # sees the same neutral screen (the keys are in the experimenter's view)
                lines = [(ins.paused, AMBER), (ins.paused_text, GREY)]
            st.show_screen(lines, overlay=self._overlay(None))

        def handle(actions: list[str]) -> Optional[str]:
            self._controls(actions)  # raises AbortTrial
            return "resumed" if self.paused is None else None

        st.wait(draw, handle, hz=20.0, screen="paused")

    # --- overlay --------------------------------------------------------------------------------
    def _overlay(self, p: Optional[Perception]) -> list[tuple[str, tuple]]:
        st = self.station
        lines: list[tuple[str, tuple]] = [(st.trial_label(), WHITE)]
        if self.cfg.window.show_time:
            el = 0.0 if self.t_first is None else self._t - self.t_first
            lines.append((f"Time {el:5.1f} s", WHITE))
        if st.assist_shown is not None and st.show_assistance_state:
            # what the assistance shows (a placebo shows it too), never the segment
            ins = st.instructions
            lines.append((ins.assistance_on, GREEN) if st.assist_shown else
                         (ins.assistance_off, GREY))
        grip = self.ap.grip if p is None else p.grip
        lines.append((f"Jaws {'closed' if grip < 0.08 else 'open'} ({np.degrees(grip):.0f} deg)",
                      WHITE))
        if self.last_intent.mode != "normal":
            lines.append((self.last_intent.mode.upper(), AMBER))
        dev = st.device_status()
        if dev:
            lines.append(dev)
        return lines

    def close(self) -> None:
        self.station.close()

    @property
    def stats(self) -> dict:
        """Written by the episode into the manifest's ``operator_stats``: input kind, pauses,
        view frames, and the input source's counters (network: received, accepted, malformed,
        stale, dead-man stops)."""
        st = self.station
        s = dict(self._stats)
        s["keyboard"] = dict(st.keyboard.stats)
        if st.gamepad is not None:
            s["gamepad"] = dict(st.gamepad.stats)
        if st.network is not None:
            s["network"] = dict(st.network.stats)
        return s


def device_operator(cfg: DeviceOperatorConfig, apparatus, *, wall_clock: bool = True):
    """The operator of a person's device in the process's station window.

    Parameters
    ----------
    cfg : DeviceOperatorConfig
    apparatus : Apparatus
    wall_clock : bool
        A person is in the loop, so the trial runs on the wall clock: an apparatus configured
        otherwise is switched to ``realtime`` with a note on stderr. False only for a
        rehearsal's scripted participant (``rehearse_realtime=false``): the apparatus's own
        setting is kept.

    Returns
    -------
    DeviceOperator
    """
    import sys

    if wall_clock and not apparatus.cfg.realtime:
        print(f"operator={cfg.kind}: pacing the trial to the wall clock "
              f"(apparatus.realtime=true)", file=sys.stderr)
        apparatus.cfg.realtime = True
    return DeviceOperator(cfg, apparatus, shared_station(cfg))
