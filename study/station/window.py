"""The participant's window: the endoscope view (scaled to the window, aspect kept), a small
overlay, the ready / paused / trial-complete screens, the help overlay (the device's controls
drawn, :mod:`study.station.legend`) and the session's phase screens (welcome and instructions,
rest, questionnaire, end: :meth:`Station.show_phase_screen`), their texts from the protocol
(``protocol.instructions``). Only participant text is drawn here: outcomes, reasons and the
experimenter's keys go to :attr:`Station.experimenter` (the terminal). Events are read here and
routed to the input sources; the control actions they produce (ready, pause, abort, quit,
disconnected) go back to the caller, which owns the trial's state
(:class:`study.station.operator.DeviceOperator`).

The view is rendered from the apparatus's model and data with the endoscope camera, by a renderer
of the window's own size: ``Apparatus.render`` recreates its renderer whenever the size changes, so
sharing it with the recorded 224x224 frames would rebuild a GL context at every frame. What the
recorded frames and the segmenter see still comes from ``Apparatus.render``.
"""
from __future__ import annotations

import os
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any, Callable, Iterable, Optional

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from study.errors import UserError  # noqa: E402
from contracts.instructions import InstructionsConfig  # noqa: E402
from study.sim.scene import MARK_GROUP, mark_site  # noqa: E402
from study.sim.operators.config import DeviceOperatorConfig  # noqa: E402
from study.station import _pygame  # noqa: E402
from study.station.inputs import GamepadInput, KeyboardInput  # noqa: E402
from study.station.legend import Legend  # noqa: E402
from study.station.network import NetworkInput  # noqa: E402

pygame = _pygame.pygame

WHITE = (235, 235, 235)
GREEN = (90, 220, 110)
AMBER = (250, 190, 60)
RED = (250, 90, 80)
GREY = (170, 170, 170)
PAGE = (18, 24, 34)
#: The marks' colours (RGBA): the peg the tube is on, the peg it goes to, the view centre (blue).
MARK_CURRENT = (1.0, 0.78, 0.1, 0.65)
MARK_GOAL = (0.2, 0.9, 0.3, 0.65)
MARK_CENTRE = (0.3, 0.75, 1.0, 0.6)

#: Font files with wide coverage (CJK and more), tried in order when a text has characters the
#: station's font lacks: Debian's fonts-wqy-microhei, fonts-droid-fallback, fonts-noto-cjk.
FALLBACK_FONT_FILES = (
    "/usr/share/fonts/truetype/wqy/wqy-microhei.ttc",
    "/usr/share/fonts/truetype/wqy/wqy-zenhei.ttc",
    "/usr/share/fonts/truetype/droid/DroidSansFallbackFull.ttf",
    "/usr/share/fonts/opentype/noto/NotoSansCJK-Regular.ttc",
    "/usr/share/fonts/truetype/noto/NotoSansCJK-Regular.ttc",
)
FALLBACK_FONT_NAMES = ("wenquanyimicrohei", "wenquanyizenhei", "droidsansfallback",
                       "droidsansfallbackfull", "notosanscjksc", "notosanscjk")


def find_fallback_font() -> Optional[str]:
    """A font file with CJK glyphs found on this machine (None if there is none)."""
    for f in FALLBACK_FONT_FILES:
        if Path(f).is_file():
            return f
    for name in FALLBACK_FONT_NAMES:
        try:
            path = pygame.font.match_font(name)
        except Exception:  # noqa: BLE001 - fontconfig missing or broken
            path = None
        if path:
            return path
    return None


def _mmss(seconds: float) -> str:
    s = max(0, int(round(seconds)))
    return f"{s // 60}:{s % 60:02d}"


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
                 joystick_api: Any = None,
                 instructions: Optional[InstructionsConfig] = None) -> None:
        self.cfg = cfg
        self.wcfg = cfg.window
        self.max_wait_s = max_wait_s
        #: A rehearsal's scripted participant (:class:`study.station.rehearsal.
        #: RehearsalParticipant`): its keys go into this window's queue; None at a real session.
        self.autopilot = None
        self.waits = 0   # waits begun, so the autopilot knows a new screen from the last one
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
        self._fonts: dict[tuple, Any] = {}
        self._text_cache: dict[tuple, Any] = {}
        self._coverage: dict[tuple, bool] = {}
        self._fallback_path: Optional[str] = None
        self._fallback_searched = False
        #: One-line notes on text the fonts could not show (each said once on stderr).
        self.font_notes: list[str] = []
        #: The participant's texts (``protocol.instructions``); set_instructions changes them.
        self.instructions = instructions if instructions is not None else InstructionsConfig()
        #: The strings drawn on the screen last shown (in drawing order), and those being drawn.
        self.last_texts: list[str] = []
        self._drawing: list[str] = []
        #: The controls diagram is shown over the view (toggled by the help key).
        self.help_visible = False
        #: The trial's phase (``familiarisation`` shows the practice banner) or None.
        self.phase: Optional[str] = None
        #: Show "Assistance on/off" in the overlay (``protocol.show_assistance_state``).
        self.show_assistance_state = False
        #: Where the experimenter's information goes (outcomes, reasons, session keys): a
        #: callable taking one line; by default stderr. StationTrials routes it to the
        #: experimenter's view.
        self.experimenter: Callable[[str], None] = self._note_stderr
        self._scene_option: Optional[mujoco.MjvOption] = None
        self._marks: Optional[dict] = None      # the trial's pegs and mark state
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
        self._scene_option = mujoco.MjvOption()
        if apparatus.cfg.view.mark_target:
            self._scene_option.sitegroup[MARK_GROUP] = 1

    def render(self, apparatus) -> np.ndarray:
        self.attach(apparatus)
        t0 = time.perf_counter()
        self.update_marks(apparatus)
        self._renderer.update_scene(apparatus.data, camera=self._camera,
                                    scene_option=self._scene_option)
        img = self._renderer.render()
        self.render_s.append(time.perf_counter() - t0)
        return img

    # --- text ---------------------------------------------------------------------------------
    def _note_stderr(self, line: str) -> None:
        print(f"[experimenter] {line}", file=sys.stderr, flush=True)

    def note(self, line: str) -> None:
        """Tell the experimenter (never the participant's screen)."""
        try:
            self.experimenter(line)
        except Exception:  # noqa: BLE001 - a broken sink must not stop a trial
            self._note_stderr(line)

    def set_instructions(self, instructions: Optional[InstructionsConfig]) -> None:
        """Use ``instructions`` (``protocol.instructions``; None: the defaults) from now on."""
        self.instructions = instructions if instructions is not None else InstructionsConfig()
        self._fonts.clear()
        self._text_cache.clear()
        self._coverage.clear()

    def _primary_path(self) -> Optional[str]:
        path = self.instructions.font or None
        if path is not None and not Path(path).is_file():
            self._font_note(f"protocol.instructions.font={path!r} is not a file; using the "
                            f"default font")
            return None
        return path

    def _font_note(self, line: str) -> None:
        if line not in self.font_notes:
            self.font_notes.append(line)
            print(f"station: {line}", file=sys.stderr, flush=True)

    def _font(self, size: int, fallback: bool = False):
        key = (size, fallback)
        f = self._fonts.get(key)
        if f is None:
            path = self._fallback_path if fallback else self._primary_path()
            f = self._fonts[key] = pygame.font.Font(path, size)
        return f

    def _covered(self, s: str, fallback: bool) -> bool:
        """Whether the font has a glyph for every visible character of ``s`` (freetype's
        metrics are None for a missing glyph; pygame.font would draw a box)."""
        key = (s, fallback)
        ok = self._coverage.get(key)
        if ok is None:
            import pygame.freetype as ft

            if not ft.get_init():
                ft.init()
            path = self._fallback_path if fallback else self._primary_path()
            chars = "".join(sorted({c for c in s if not c.isspace()}))
            if not chars or all(ord(c) < 0x250 for c in chars):
                ok = True  # Latin: every font the station uses has it
            else:
                try:
                    ok = all(m is not None for m in ft.Font(path, 16).get_metrics(chars))
                except Exception:  # noqa: BLE001 - an unreadable font file
                    ok = False
            self._coverage[key] = ok
        return ok

    def _render_font(self, s: str, size: int):
        if self._covered(s, False):
            return self._font(size)
        if not self._fallback_searched:
            self._fallback_searched = True
            self._fallback_path = find_fallback_font()
        if self._fallback_path is not None and self._covered(s, True):
            return self._font(size, fallback=True)
        self._font_note(
            f"no font on this machine has every character of {s[:40]!r}: it shows as boxes; "
            f"install a font that has them (Debian: apt-get install fonts-wqy-microhei) or set "
            f"protocol.instructions.font to a font file")
        return self._font(size)

    def _text(self, s: str, size: int, color) -> Any:
        key = (s, size, color)
        self._drawing.append(s)
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 512:
                self._text_cache.clear()
            surf = self._text_cache[key] = self._render_font(s, size).render(s, True, color)
        return surf

    def flip(self) -> None:
        """Show what was drawn; :attr:`last_texts` becomes the strings drawn since the last
        flip (a module drawing its own screen calls this instead of pygame.display.flip)."""
        self.last_texts = self._drawing
        self._drawing = []
        pygame.display.flip()

    def wrap(self, text: str, size: int, width: int) -> list[str]:
        """``text`` broken into lines at most ``width`` px wide at ``size`` (at its line breaks,
        between words, and between characters where a word, or a script without spaces, is
        wider than the line)."""
        out: list[str] = []
        for para in str(text).split("\n"):
            font = self._render_font(para, size) if para else self._font(size)
            line = ""
            for word in para.split(" "):
                cand = word if not line else f"{line} {word}"
                if font.size(cand)[0] <= width:
                    line = cand
                    continue
                if line:
                    out.append(line)
                line = ""
                for ch in word:
                    if font.size(line + ch)[0] > width and line:
                        out.append(line)
                        line = ch
                    else:
                        line += ch
            out.append(line)
        return out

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
        self._view_rect = pygame.Rect((W - tw) // 2, (H - th) // 2, tw, th)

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
        surfs = []
        for i, (s, c) in enumerate(lines):
            size = big if i == 0 else small
            surfs += [self._text(part, size, c) for part in self.wrap(s, size, int(W * 0.9))]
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
        self._corner_hints()
        if self.help_visible:
            self.draw_help()
        self.flip()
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
        if self.help_visible:
            self.draw_help()
        self.flip()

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
             hz: float = 30.0, screen: str = "") -> str:
        """Show ``draw`` and pump events until ``handle(actions)`` returns a result (a
        rehearsal's scripted participant, :attr:`autopilot`, presses its keys here; ``screen``
        names the screen for it, ``paused`` the experimenter's pause, which it leaves alone)."""
        t0 = time.perf_counter()
        self.waits += 1
        while True:
            if self.autopilot is not None:
                self.autopilot.on_wait(self, time.perf_counter() - t0, screen)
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
        ins = self.instructions
        ct = manifest.get("completion_time_s")
        # the participant sees neutral text; the outcome, its reason and the keys that stop
        # the session are the experimenter's (the terminal)
        lines = [(self.trial_label(), WHITE), (ins.complete, WHITE)]
        if self.wcfg.show_time and ct is not None and out["kind"] == "success":
            lines.append((f"{ct:.1f} s", WHITE))
        lines.append((ins.format("next", **self.key_fields()), GREY))
        self.note(f"{self.trial_label()}: {out['kind']} ({out['reason']})"
                  + (f" in {ct:.1f} s" if ct is not None else "")
                  + f"; {self.key_names('ready')}: next trial, {self.key_names('abort')}: "
                    f"stop the session")

        def handle(actions: list[str]) -> Optional[str]:
            self.toggle_help(actions)
            for a in actions:
                if a in ("ready", "pause"):
                    return "go"
                if a in ("abort", "quit"):
                    return "stop"
            return None

        return self.wait(lambda: self.show_screen(lines), handle) == "go"

    # --- help, hints and the controls diagram ---------------------------------------------------
    def toggle_help(self, actions: Iterable[str]) -> None:
        """Each ``help`` action shows or hides the controls diagram."""
        for a in actions:
            if a == "help":
                self.help_visible = not self.help_visible

    def key_fields(self) -> dict[str, str]:
        """The placeholders of the participant's texts: ``{ready}`` and ``{help}`` as this
        device names them."""
        ready, help_ = self.key_names("ready"), self.key_names("help")
        if self.gamepad is not None:
            names = {a: n for n, a in ((self._pad_name("ready"), "ready"),
                                       (self._pad_name("help"), "help")) if n}
            ready = f"{names['ready']} ({ready})" if "ready" in names else ready
            help_ = f"{names['help']} ({help_})" if "help" in names else help_
        return {"ready": ready, "help": help_}

    def _pad_name(self, action: str) -> Optional[str]:
        from study.station.legend import PAD_BUTTONS

        idx = dict(self.cfg.gamepad.buttons).get(action)
        return None if idx is None else PAD_BUTTONS.get(int(idx), f"button {idx}")

    def legend_size(self, width: int) -> tuple[int, int]:
        return Legend.size(self.cfg.kind, width)

    def draw_legend(self, rect) -> None:
        """The device's controls diagram, centred in ``rect`` (a pygame.Rect)."""
        gp = self.cfg.gamepad
        Legend(self._text, self.instructions.legend).draw(
            self.screen, rect, self.cfg.kind, self.keyboard.names,
            buttons=dict(gp.buttons), axes=dict(gp.axes), triggers=dict(gp.triggers))

    def draw_help(self) -> None:
        """The help overlay: the task in short and the device's controls drawn, on a panel over
        whatever is on the screen."""
        W, H = self.screen.get_size()
        ins = self.instructions
        pw, ph = int(W * 0.94), int(H * 0.8)
        panel = pygame.Surface((pw, ph), pygame.SRCALPHA)
        panel.fill((12, 16, 24, 225))
        x0, y0 = (W - pw) // 2, int(H * 0.15)   # below the overlay's first lines
        self.screen.blit(panel, (x0, y0))
        big, small = max(18, H // 18), max(13, H // 32)
        y = y0 + 8
        t = self._text(ins.help_title, big, WHITE)
        self.screen.blit(t, ((W - t.get_width()) // 2, y))
        y += t.get_height() + 4
        for part in self.wrap(ins.task_short, small, pw - 24):
            t = self._text(part, small, AMBER)
            self.screen.blit(t, ((W - t.get_width()) // 2, y))
            y += t.get_height()
        foot = self._text(ins.format("help_close", **self.key_fields()), small, GREY)
        bottom = y0 + ph - foot.get_height() - 8
        self.screen.blit(foot, ((W - foot.get_width()) // 2, bottom))
        lw, lh = self.legend_size(pw - 24)
        area = pygame.Rect(x0 + 12, y + 6, pw - 24, max(10, bottom - y - 12))
        s = min(1.0, area.width / lw, area.height / lh)
        self.draw_legend(pygame.Rect(area.x, area.y, area.width, int(lh * s))
                         if s < 1.0 else area)

    def _corner_hints(self) -> None:
        """During a trial: the practice banner (top right) and the help key (bottom left), in
        the view's area (not on the bars beside it)."""
        r = getattr(self, "_view_rect", None) or self.screen.get_rect()
        W, H = r.right, r.bottom
        size = max(13, H // 30)
        ins = self.instructions
        if self.phase == "familiarisation" and ins.familiarisation_banner:
            t = self._text(ins.familiarisation_banner, max(14, H // 24), AMBER)
            box = pygame.Surface((t.get_width() + 12, t.get_height() + 6), pygame.SRCALPHA)
            box.fill((0, 0, 0, 140))
            self.screen.blit(box, (W - box.get_width() - 6, 6))
            self.screen.blit(t, (W - t.get_width() - 12, 9))
        if not self.help_visible and self.wcfg.show_overlay:
            t = self._text(ins.format("help_hint", **self.key_fields()), size, WHITE)
            box = pygame.Surface((t.get_width() + 12, t.get_height() + 6), pygame.SRCALPHA)
            box.fill((0, 0, 0, 140))
            self.screen.blit(box, (r.left + 6, H - box.get_height() - 6))
            self.screen.blit(t, (r.left + 12, H - t.get_height() - 9))

    # --- the task's marks in the view -------------------------------------------------------------
    def set_task(self, apparatus, origin: int, target: int) -> None:
        """Mark trial's pegs in the participant's view (``apparatus.view.mark_target``): the
        peg the tube is on (yellow) and the peg it goes to (green); once the tube has reached the
        right peg, the two swap. The marks are sites of their own group that only this window
        renders: the recorded frames never show them."""
        m = apparatus.model
        if not apparatus.cfg.view.mark_target:
            self._marks = None
            return
        self._marks = {"origin": apparatus.pegs["left"][origin],
                       "target": apparatus.pegs["right"][target], "back": False,
                       "ids": {side: [m.site(mark_site(side, k)).id
                                      for k in range(len(apparatus.pegs[side]))]
                               for side in ("left", "right")},
                       "centre": m.site("mark_centre").id, "shown": None}

    def update_marks(self, apparatus) -> None:
        mk = self._marks
        if mk is None:
            return
        b = apparatus.cfg.board
        if not mk["back"]:
            tube = apparatus.tube_position
            d = float(np.linalg.norm(tube[:2] - mk["target"].position[:2]))
            if d < b.tube_outer_radius_m and apparatus.tube_bottom_height() < 0.5 * \
                    b.peg_height_m:
                mk["back"] = True     # on the right peg: now it goes back to the left one
        state = mk["back"]
        if mk["shown"] == state:
            return
        rgba = apparatus.model.site_rgba
        for ids in mk["ids"].values():
            for i in ids:
                rgba[i] = (0, 0, 0, 0)
        cur, goal = (mk["target"], mk["origin"]) if state else (mk["origin"], mk["target"])
        rgba[mk["ids"][cur.side][cur.index]] = MARK_CURRENT
        rgba[mk["ids"][goal.side][goal.index]] = MARK_GOAL
        rgba[mk["centre"]] = MARK_CENTRE
        mk["shown"] = state

    # --- pages and the session's phase screens ------------------------------------------------
    def draw_page(self, title: str, body: str = "", footer: Iterable[tuple[str, tuple]] = (),
                  legend: bool = False, note: str = "", big_note: bool = False) -> None:
        """A full page (no view behind it): a title, wrapped text, optionally the controls
        diagram, a highlighted note, and footer lines at the bottom. Draws; does not flip."""
        W, H = self.screen.get_size()
        self.screen.fill(PAGE)
        big, small = max(20, H // 13), max(14, H // 27)
        margin = max(12, W // 20)
        y = max(8, H // 30)
        for part in self.wrap(title, big, W - 2 * margin):
            t = self._text(part, big, WHITE)
            self.screen.blit(t, ((W - t.get_width()) // 2, y))
            y += t.get_height()
        y += max(4, H // 60)
        for part in self.wrap(body, small, W - 2 * margin):
            t = self._text(part, small, WHITE)
            self.screen.blit(t, (margin, y))
            y += t.get_height() + 2
        if note:
            y += 4
            nsize = big * 2 if big_note else small
            if big_note:
                y += H // 10
            for part in self.wrap(note, nsize, W - 2 * margin):
                t = self._text(part, nsize, AMBER)
                self.screen.blit(t, ((W - t.get_width()) // 2, y))
                y += t.get_height() + 2
        foot = [self._text(s, small, c) for s, c in footer]
        bottom = H - sum(f.get_height() + 4 for f in foot) - max(6, H // 40)
        yb = bottom
        for f in foot:
            self.screen.blit(f, ((W - f.get_width()) // 2, yb))
            yb += f.get_height() + 4
        if legend:
            lw, lh = self.legend_size(W - 2 * margin)
            avail = bottom - y - 8
            h = min(lh, avail)
            if h > 40:
                self.draw_legend(pygame.Rect(margin, y + 4 + (avail - h) // 2, W - 2 * margin,
                                             h))

    #: The kinds of :meth:`show_phase_screen`.
    PHASE_SCREENS = ("welcome", "instructions", "rest", "questionnaire", "end")

    def show_phase_screen(self, kind: str, **fields: Any) -> None:
        """Draw and show one of the session's screens, at once, without waiting:

        - ``welcome``: the welcome and the task (``protocol.instructions.welcome``, ``task``);
        - ``instructions``, ``phase=familiarisation|test``: that phase's text with the
          device's controls diagram;
        - ``rest``, ``seconds=`` left (and ``over=True`` when the rest is over);
        - ``questionnaire`` (``block=`` optional): while a NASA-TLX form is taken at the
          experimenter's prompt;
        - ``end``: the session is over.

        The waiting versions are :meth:`instructions_screens`, :meth:`rest_screen` and
        :meth:`end_screen`; :meth:`questionnaire_screen` only draws.
        """
        ins = self.instructions
        keys = self.key_fields()
        go = [(ins.format("ready", **keys), GREY)]
        self.help_visible = False
        if kind == "welcome":
            self.draw_page(ins.welcome_title,
                           ins.format("welcome", **keys) + "\n\n" + ins.task_title + "\n"
                           + ins.format("task", **keys),
                           footer=[(ins.format("next", **keys), GREY)])
        elif kind == "instructions":
            phase = fields.get("phase", "test")
            if phase not in ("familiarisation", "test"):
                raise ValueError(f"phase={phase!r}: familiarisation or test")
            self.draw_page(getattr(ins, f"{phase}_title"), ins.format(phase, **keys),
                           footer=go, legend=True, note=ins.task_short)
        elif kind == "rest":
            left = float(fields.get("seconds", 0.0))
            vals = dict(keys, seconds=_mmss(left))
            foot = [(ins.format("rest_over", **keys), GREY)] if fields.get("over") else []
            self.draw_page(ins.rest_title, "" if fields.get("over") else
                           ins.format("rest", **vals), footer=foot,
                           note=_mmss(left) if not fields.get("over") else "", big_note=True)
        elif kind == "questionnaire":
            self.draw_page(ins.questionnaire_title, ins.format("questionnaire", **keys))
        elif kind == "end":
            self.draw_page(ins.end_title, ins.format("end", **keys))
        else:
            raise ValueError(f"kind={kind!r}: one of {', '.join(self.PHASE_SCREENS)}")
        self.flip()

    def _wait_ready(self, draw: Callable[[], None]) -> bool:
        """Show ``draw`` until ready (True) or the window is closed (False)."""
        def handle(actions: list[str]) -> Optional[str]:
            if "quit" in actions:
                return "quit"
            if "ready" in actions:
                return "ready"
            return None

        return self.wait(draw, handle) == "ready"

    def instructions_screens(self, phase: str, welcome: bool = False) -> bool:
        """Before a phase's first trial: the welcome page (``welcome``), then the phase's
        instructions with the controls diagram, each until ready. Returns False when the window
        was closed."""
        if welcome and not self._wait_ready(lambda: self.show_phase_screen("welcome")):
            return False
        return self._wait_ready(lambda: self.show_phase_screen("instructions", phase=phase))

    def rest_screen(self, seconds: float, wait_for_ready: bool = False) -> bool:
        """A rest of ``seconds`` with its countdown; then returns (with ``wait_for_ready``, after
        the participant presses ready). Returns False when the window was closed."""
        t_end = time.perf_counter() + float(seconds)
        self.note(f"rest of {seconds:.0f} s on the participant's screen")

        def handle(actions: list[str]) -> Optional[str]:
            if "quit" in actions:
                return "quit"
            return "over" if time.perf_counter() >= t_end else None

        saved, self.max_wait_s = self.max_wait_s, (None if self.max_wait_s is None else
                                                   self.max_wait_s + float(seconds))
        try:
            res = self.wait(lambda: self.show_phase_screen(
                "rest", seconds=max(0.0, t_end - time.perf_counter())), handle, hz=10.0)
        finally:
            self.max_wait_s = saved
        if res == "quit":
            return False
        if wait_for_ready:
            return self._wait_ready(lambda: self.show_phase_screen("rest", seconds=0,
                                                                   over=True))
        return True

    def questionnaire_screen(self, block: Optional[int] = None) -> None:
        """Show "please fill in the questionnaire" (while the form is taken at the prompt) and
        return at once."""
        self.show_phase_screen("questionnaire", block=block)
        self.pump()

    def end_screen(self, wait_s: Optional[float] = None) -> None:
        """Show the end screen; with ``wait_s``, keep it up (events read) for that long or until
        ready."""
        self.show_phase_screen("end")
        if not wait_s:
            self.pump()
            return
        t_end = time.perf_counter() + wait_s

        def handle(actions: list[str]) -> Optional[str]:
            if "quit" in actions or "ready" in actions or time.perf_counter() >= t_end:
                return "done"
            return None

        saved, self.max_wait_s = self.max_wait_s, None
        try:
            self.wait(lambda: self.show_phase_screen("end"), handle, hz=10.0)
        finally:
            self.max_wait_s = saved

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

