"""The participant's window: the endoscope view (scaled to the window, aspect kept), a small
overlay, and the ready / paused / trial-complete screens. Events are read here and routed to the
input sources; the control actions they produce (ready, pause, abort, quit, disconnected) go back
to the caller, which owns the trial's state (:class:`study.station.operator.DeviceOperator`).

The view is rendered from the apparatus's model and data with the endoscope camera, by a renderer
of the window's own size: ``Apparatus.render`` recreates its renderer whenever the size changes, so
sharing it with the recorded 224x224 frames would rebuild a GL context at every frame. What the
recorded frames and the segmenter see still comes from ``Apparatus.render``.
"""
from __future__ import annotations

import os
import time
from collections import deque
from typing import Any, Callable, Iterable, Optional

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from study.errors import UserError  # noqa: E402
from study.sim.operators.config import DeviceOperatorConfig  # noqa: E402
from study.station import _pygame  # noqa: E402
from study.station.inputs import GamepadInput, KeyboardInput  # noqa: E402
from study.station.network import NetworkInput  # noqa: E402

pygame = _pygame.pygame

WHITE = (235, 235, 235)
GREEN = (90, 220, 110)
AMBER = (250, 190, 60)
RED = (250, 90, 80)
GREY = (170, 170, 170)


def require_display(kind: str) -> None:
    """Check that the participant's window can open, before a session asks or records anything.

    Raises
    ------
    UserError
        One line naming what is missing, when no screen can be opened.
    """
    try:
        _pygame.init()
    except _pygame.NoDisplayError as exc:
        raise UserError(f"operator={kind} needs a screen for the participant's window, and none "
                        f"could be opened ({exc}): run it in the station's desktop session, or "
                        f"under a virtual X server (xvfb-run)") from None


class StationTimeout(RuntimeError):
    """A screen waited longer than ``max_wait_s`` (set in tests so a missing event fails fast)."""


class Station:
    """One window for a whole session. ``max_wait_s`` bounds every wait for the participant
    (None: wait for ever, as at a real station)."""

    def __init__(self, cfg: DeviceOperatorConfig, *, max_wait_s: Optional[float] = None,
                 joystick_api: Any = None) -> None:
        self.cfg = cfg
        self.wcfg = cfg.window
        self.max_wait_s = max_wait_s
        require_display(cfg.kind)
        flags = 0
        if self.wcfg.resizable:
            flags |= pygame.RESIZABLE
        if self.wcfg.fullscreen:
            flags |= pygame.FULLSCREEN
        pygame.display.set_mode((self.wcfg.width, self.wcfg.height), flags)
        pygame.display.set_caption(self.wcfg.title)
        self.keyboard = KeyboardInput(cfg)
        self.gamepad: Optional[GamepadInput] = (GamepadInput(cfg, joystick_api)
                                                if cfg.kind == "gamepad" else None)
        self.network: Optional[NetworkInput] = None
        if cfg.kind == "network":
            self.network = NetworkInput(cfg.network)
            self.network.open()
        self._fonts: dict[int, Any] = {}
        self._text_cache: dict[tuple, Any] = {}
        self._renderer: Optional[mujoco.Renderer] = None
        self._renderer_model = None
        self._camera = -1
        self._last_view: Optional[Any] = None  # last view surface, reused by still screens
        self.trial_k: Optional[int] = None
        self.trial_n: Optional[int] = None
        #: The trial number the operator knows (trial_index + 1) when no runner set k of n.
        self.fallback_k: Optional[int] = None
        #: Whether the assistance shows as active (fed by the session runner's on_step); None
        #: when nobody feeds it (then the overlay leaves the line out).
        self.assist_shown: Optional[bool] = None
        #: perf_counter of every view frame shown during trials, and render/draw durations.
        self.frame_times: deque = deque(maxlen=100_000)
        self.render_s: deque = deque(maxlen=100_000)
        self.draw_s: deque = deque(maxlen=100_000)
        #: Called as hook(image, flip_time) after each view frame is shown (benchmarks).
        self.frame_hook: Optional[Callable[[np.ndarray, float], None]] = None
        self.closed_by_user = False
        self.open = True

    @property
    def screen(self):
        """The window's surface (resized with the window)."""
        return pygame.display.get_surface()

    # --- rendering ----------------------------------------------------------------------------
    def attach(self, apparatus) -> None:
        """Build the view's renderer for this apparatus (once per model)."""
        if self._renderer is not None and self._renderer_model is apparatus.model:
            return
        if self._renderer is not None:
            self._renderer.close()
        m = apparatus.model
        w, h = self.wcfg.render_width, self.wcfg.render_height
        ow, oh = m.vis.global_.offwidth, m.vis.global_.offheight
        if w > ow:
            raise UserError(f"operator.window.render_width={w} is invalid: at most {ow} (the "
                            f"apparatus's offscreen buffer); the view is scaled up to the window")
        if h > oh:
            raise UserError(f"operator.window.render_height={h} is invalid: at most {oh} (the "
                            f"apparatus's offscreen buffer); the view is scaled up to the window")
        self._renderer = mujoco.Renderer(m, height=h, width=w)
        self._renderer_model = m
        self._camera = m.camera("endoscope").id

    def render(self, apparatus) -> np.ndarray:
        self.attach(apparatus)
        t0 = time.perf_counter()
        self._renderer.update_scene(apparatus.data, camera=self._camera)
        img = self._renderer.render()
        self.render_s.append(time.perf_counter() - t0)
        return img

    def _font(self, size: int):
        f = self._fonts.get(size)
        if f is None:
            f = self._fonts[size] = pygame.font.Font(None, size)
        return f

    def _text(self, s: str, size: int, color) -> Any:
        key = (s, size, color)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 512:
                self._text_cache.clear()
            surf = self._text_cache[key] = self._font(size).render(s, True, color)
        return surf

    def _blit_view(self, surf) -> None:
        W, H = self.screen.get_size()
        w, h = surf.get_size()
        s = min(W / w, H / h)
        tw, th = max(1, int(w * s)), max(1, int(h * s))
        if (tw, th) != (w, h):
            scale = pygame.transform.smoothscale if self.wcfg.smooth_scale else \
                pygame.transform.scale
            surf = scale(surf, (tw, th))
        if (tw, th) != (W, H):
            self.screen.fill((0, 0, 0))
        self.screen.blit(surf, ((W - tw) // 2, (H - th) // 2))

    def _overlay(self, lines: Iterable[tuple[str, tuple]]) -> None:
        lines = list(lines)
        if not lines or not self.wcfg.show_overlay:
            return
        H = self.screen.get_size()[1]
        size = max(14, H // 24)
        surfs = [self._text(s, size, c) for s, c in lines]
        w = max(x.get_width() for x in surfs) + 12
        h = sum(x.get_height() for x in surfs) + 8
        box = pygame.Surface((w, h), pygame.SRCALPHA)
        box.fill((0, 0, 0, 140))
        self.screen.blit(box, (6, 6))
        y = 10
        for x in surfs:
            self.screen.blit(x, (12, y))
            y += x.get_height()

    def _banner(self, lines: list[tuple[str, tuple]], dim: bool = True) -> None:
        W, H = self.screen.get_size()
        if dim:
            veil = pygame.Surface((W, H), pygame.SRCALPHA)
            veil.fill((0, 0, 0, 150))
            self.screen.blit(veil, (0, 0))
        big = max(18, H // 14)
        small = max(14, H // 26)
        surfs = [self._text(s, big if i == 0 else small, c) for i, (s, c) in enumerate(lines)]
        total = sum(x.get_height() + 6 for x in surfs)
        y = (H - total) // 2
        for x in surfs:
            self.screen.blit(x, ((W - x.get_width()) // 2, y))
            y += x.get_height() + 6

    def show_view(self, apparatus, overlay: Iterable[tuple[str, tuple]] = ()) -> np.ndarray:
        """Render the endoscope view, draw it with the overlay and show it (a trial frame)."""
        img = self.render(apparatus)
        t0 = time.perf_counter()
        h, w = img.shape[:2]
        surf = pygame.image.frombuffer(np.ascontiguousarray(img), (w, h), "RGB")
        self._last_view = surf.copy()
        self._blit_view(surf)
        self._overlay(overlay)
        pygame.display.flip()
        t1 = time.perf_counter()
        self.draw_s.append(t1 - t0)
        self.frame_times.append(t1)
        if self.frame_hook is not None:
            self.frame_hook(img, t1)
        return img

    def show_screen(self, lines: list[tuple[str, tuple]], apparatus=None,
                    overlay: Iterable[tuple[str, tuple]] = ()) -> None:
        """A still screen (ready, paused, complete): the last view dimmed, with a message."""
        if apparatus is not None and self._last_view is None:
            img = self.render(apparatus)
            h, w = img.shape[:2]
            self._last_view = pygame.image.frombuffer(np.ascontiguousarray(img), (w, h),
                                                      "RGB").copy()
        if self._last_view is not None:
            self._blit_view(self._last_view)
        else:
            self.screen.fill((0, 0, 0))
        self._overlay(overlay)
        self._banner(lines)
        pygame.display.flip()

    def refresh_still(self, apparatus) -> None:
        """Render the apparatus as it is now into the still-screen background."""
        img = self.render(apparatus)
        h, w = img.shape[:2]
        self._last_view = pygame.image.frombuffer(np.ascontiguousarray(img), (w, h), "RGB").copy()

    # --- events -------------------------------------------------------------------------------
    def pump(self) -> list[str]:
        """Read the window's events; feed the input sources; return control actions in order."""
        out: list[str] = []
        for ev in pygame.event.get():
            t = ev.type
            if t == pygame.QUIT:
                self.closed_by_user = True
                out.append("quit")
            elif t in (pygame.KEYDOWN, pygame.KEYUP):
                a = self.keyboard.handle(ev)
                if a:
                    out.append(a)
            elif t in (pygame.WINDOWFOCUSLOST,):
                self.keyboard.clear()
                if self.gamepad is not None:
                    self.gamepad.clear()
            elif self.gamepad is not None and t in (
                    pygame.JOYAXISMOTION, pygame.JOYBUTTONDOWN, pygame.JOYBUTTONUP,
                    pygame.JOYDEVICEADDED, pygame.JOYDEVICEREMOVED, pygame.JOYHATMOTION):
                a = self.gamepad.handle(ev)
                if a:
                    out.append(a)
        if self.network is not None:
            self.network.poll()
        return out

    def wait(self, draw: Callable[[], None], handle: Callable[[list[str]], Optional[str]],
             hz: float = 30.0) -> str:
        """Show ``draw`` and pump events until ``handle(actions)`` returns a result."""
        t0 = time.perf_counter()
        while True:
            draw()
            res = handle(self.pump())
            if res is not None:
                return res
            if self.max_wait_s is not None and time.perf_counter() - t0 > self.max_wait_s:
                raise StationTimeout(f"no participant input within {self.max_wait_s} s")
            time.sleep(1.0 / hz)

    def key_names(self, action: str) -> str:
        names = self.keyboard.names.get(action) or ["?"]
        return names[0].upper() if len(names[0]) == 1 else names[0].title()

    def device_status(self) -> Optional[tuple[str, tuple]]:
        if self.gamepad is not None:
            return (self.gamepad.status(), GREY if self.gamepad.connected else RED)
        if self.network is not None:
            return (self.network.status(), GREY)
        return None

    # --- session screens ------------------------------------------------------------------------
    def set_trial(self, k: Optional[int], n: Optional[int]) -> None:
        self.trial_k, self.trial_n = k, n

    def trial_label(self) -> str:
        if self.trial_k is None:
            return "Trial" if self.fallback_k is None else f"Trial {self.fallback_k}"
        return f"Trial {self.trial_k} of {self.trial_n}" if self.trial_n else \
            f"Trial {self.trial_k}"

    def on_step(self, t: float, info: dict) -> None:
        """The session runner's ``on_step`` feed: only whether the assistance shows as active
        reaches the screen (never the segment)."""
        self.assist_shown = bool(info.get("assist", False))

    def complete_screen(self, manifest: dict) -> bool:
        """After a trial: its outcome (and time, unless hidden). Ready goes on, abort stops the
        session. Returns whether the session goes on."""
        if self.closed_by_user:
            return False
        if not self.wcfg.complete_screen:
            return True
        out = manifest["outcome"]
        if out["kind"] == "success":
            head = f"{self.trial_label()} complete"
            ct = manifest.get("completion_time_s")
            sub = f"Time {ct:.1f} s" if (self.wcfg.show_time and ct is not None) else "Well done"
        elif out["kind"] == "aborted":
            head, sub = f"{self.trial_label()} aborted", f"Reason: {out['reason']}"
        else:
            head, sub = f"{self.trial_label()} ended", f"Reason: {out['reason']}"
        lines = [(head, WHITE), (sub, WHITE),
                 (f"{self.key_names('ready')}: continue    {self.key_names('abort')}: "
                  f"stop the session", GREY)]

        def handle(actions: list[str]) -> Optional[str]:
            for a in actions:
                if a in ("ready", "pause"):
                    return "go"
                if a in ("abort", "quit"):
                    return "stop"
            return None

        return self.wait(lambda: self.show_screen(lines), handle) == "go"

    def close(self) -> None:
        if not self.open:
            return
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.network is not None:
            self.network.close()
        pygame.display.quit()
        self.open = False


_SHARED: Optional[Station] = None


def shared_station(cfg: DeviceOperatorConfig) -> Station:
    """The process's station window (one window for a whole session); rebuilt if the operator
    config changed."""
    global _SHARED
    if _SHARED is not None and _SHARED.open and _SHARED.cfg == cfg:
        return _SHARED
    if _SHARED is not None:
        _SHARED.close()
    _SHARED = Station(cfg)
    return _SHARED

