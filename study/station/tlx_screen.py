"""The NASA-TLX on the participant's screen: the participant fills in the form in the station's
window, by keyboard, mouse or gamepad, and the form is stored exactly as one taken at the prompt.

:func:`run_screen_form` presents what the official paper form presents, one screen at a time, in
black on a white page:

1. the six scales (a scale per screen): its title, its question, the manual's description, a
   line with 21 marks (0-100 in steps of 5; a taller mark at the middle) and the anchors' words
   under its ends (Low / High; Performance Good / Poor). ``step5`` moves the mark in steps of 5,
   ``step1`` in steps of 1 (minor ticks), ``continuous`` anywhere on the line (to 0.1 with the
   mouse, steps of 1 with the keys). No position is pre-selected: the first press of an arrow
   puts the mark at the middle, a click where it lands, and "Next" refuses a scale not yet set;
2. for a weighted form, the 15 pairwise comparisons one at a time, in the order and with the
   sides :func:`study.tlx.scales.presentation` draws from ``rng`` (as the prompt form does), each
   picked from two boxes holding the scale's title and description; the picks are recorded as
   :class:`~study.tlx.scales.Pick` (order, left, right, chosen), as at the prompt;
3. a review screen listing the six ratings, with "Change" (back to the scales, the values kept;
   or one scale, by its number or a click on its row) and "Save".

A raw form has no comparisons. A score-only form (``record: score``) asks the same screens and
keeps only the block's score, computed from them: its WWL when weighted, its raw TLX when raw
(the prompt asks the experimenter for that number, computed from a paper sheet).

Input: Left/Right or A/D (the station's ``x_neg``/``x_pos`` keys) move the mark or choose a side,
Page Up/Down move by 10, Home/End go to the ends; Return, Space (the station's ``ready`` keys) or
Tab go on; Backspace or Shift+Tab go back; Up/Down (``y_pos``/``y_neg``) or Left/Right choose
Change/Save on the review, 1-6 change that scale; Escape (the station's ``abort``) asks, a second
Escape stops the form. Mouse: click (or drag) on the line, click a box, a row, a button. Gamepad:
the left stick or the d-pad moves and chooses, Start (``ready``) goes on, Back (``pause``) goes
back. Held-key state stays with the station's :class:`~study.station.inputs.KeyboardInput`
(cleared when the form ends, so nothing leaks into the next trial).

``progress`` receives only the step ("scale 3 of 6", "comparison 7 of 15", "review"), never a
rating or a pick: it is what the experimenter's terminal shows.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Optional

from contracts.tlx_form import TLX_WHERE, TlxFormSpec
from study.station import _pygame
from study.station.window import StationTimeout
from study.tlx.scales import BY_KEY, KEYS, N_PAIRS, SUBSCALES, Pick, TlxForm, presentation

pygame = _pygame.pygame

PAPER = (252, 252, 248)
INK = (18, 18, 18)
FAINT = (95, 95, 95)
RULE = (190, 190, 190)
MARK = (200, 30, 30)
CHOSEN = (214, 228, 250)
DISABLED = (175, 175, 175)
WARN = (185, 35, 25)

#: Gamepad stick deflection that counts as a press, and its auto-repeat (first delay, interval).
STICK_PRESS = 0.5
REPEAT_S = (0.45, 0.12)
#: Steps that Page Up / Page Down move a mark by, in rating points.
BIG_STEP = 10

Progress = Callable[[str], None]


@dataclass(frozen=True)
class _Step:
    kind: str      # "scale", "pair" or "review"
    index: int     # scale 0-5 or pair 0-14


class _Done(Exception):
    def __init__(self, form: Optional[TlxForm]) -> None:
        self.form = form


def _rect(x, y, w, h):
    return pygame.Rect(int(x), int(y), int(w), int(h))


class ScreenForm:
    """One NASA-TLX form being filled in on ``station``'s window (see the module docstring).

    :meth:`run` returns the :class:`TlxForm` once saved, or None when stopped. Tests may use
    :attr:`ratings`, :attr:`chosen`, :attr:`step` and :meth:`layout` to aim clicks."""

    def __init__(self, station, spec: TlxFormSpec, rng, *, title: str,
                 progress: Optional[Progress] = None) -> None:
        self.st = station
        self.spec = spec
        self.title = title
        self.progress = progress
        self.kb_step = spec.step if spec.step is not None else 1
        # the pairs are drawn only where the form weights (a weighted score needs them too)
        self.pairs: list[tuple[str, str]] = presentation(rng) if spec.weighted else []
        self.steps = ([_Step("scale", i) for i in range(len(SUBSCALES))]
                      + [_Step("pair", j) for j in range(len(self.pairs))] + [_Step("review", 0)])
        self.i = 0
        self.ratings: dict[str, float] = {}
        self.chosen: dict[int, str] = {}
        #: After a scale confirmed from the review: None (walk on), "one" (back to the review),
        #: "all" (the next scale, the review after the sixth).
        self.changing: Optional[str] = None
        self.review_focus = "save"
        self.message = ""
        self.abort_asked = False
        self.dragging = False
        self._fonts: dict[tuple[int, bool], object] = {}
        self._stick = {"x": [0, 0.0], "y": [0, 0.0]}   # direction, next repeat time
        self._announced: Optional[int] = None
        self._last_input = time.perf_counter()

    # --- state ---------------------------------------------------------------------------------
    @property
    def step(self) -> _Step:
        return self.steps[self.i]

    def step_label(self) -> str:
        s = self.step
        if s.kind == "scale":
            return f"scale {s.index + 1} of {len(SUBSCALES)}"
        if s.kind == "pair":
            return f"comparison {s.index + 1} of {len(self.pairs)}"
        return "review"

    def _go(self, i: int) -> None:
        self.i = i
        self.message = ""
        self.dragging = False
        self._last_input = time.perf_counter()
        if self.step.kind == "review":
            self.review_focus = "save"
            self.changing = None

    def _announce(self) -> None:
        if self._announced != self.i:
            self._announced = self.i
            if self.progress is not None:
                self.progress(self.step_label())

    def form(self) -> TlxForm:
        """The form as answered (every scale set, every pair chosen)."""
        picks = tuple(Pick(j + 1, left, right, self.chosen[j])
                      for j, (left, right) in enumerate(self.pairs))
        ratings = {k: self.ratings[k] for k in KEYS}
        if self.spec.per_scale:
            return TlxForm(ratings, picks, self.spec)
        full = TlxForm(ratings, picks, replace(self.spec, record="scales"))
        return TlxForm.score_only(full.wwl if self.spec.weighted else full.raw_tlx, self.spec)

    def _snap(self, value: float) -> float:
        value = min(100.0, max(0.0, float(value)))
        step = self.spec.step
        if step is None:
            return round(value, 1)
        return int(round(value / step) * step)

    def _set_rating(self, value: float) -> None:
        self.ratings[KEYS[self.step.index]] = self._snap(value)
        self.message = ""

    def _move(self, delta: float) -> None:
        s = self.step
        if s.kind == "scale":
            key = KEYS[s.index]
            if key not in self.ratings:
                self._set_rating(50)   # the first press puts the mark at the middle
            else:
                self._set_rating(self.ratings[key] + delta)
        elif s.kind == "pair":
            left, right = self.pairs[s.index]
            self.chosen[s.index] = left if delta < 0 else right
            self.message = ""
        else:
            self.review_focus = "change" if delta < 0 else "save"

    def _next(self) -> None:
        s = self.step
        if s.kind == "scale":
            if KEYS[s.index] not in self.ratings:
                self.message = ("Mark the scale first: Left / Right (A / D), or click on the "
                                "line")
                return
            if self.changing == "one" or (self.changing == "all"
                                          and s.index == len(SUBSCALES) - 1):
                self._go(len(self.steps) - 1)
            else:
                self._go(self.i + 1)
        elif s.kind == "pair":
            if s.index not in self.chosen:
                self.message = "Choose one of the two first: Left / Right (A / D), or click it"
                return
            self._go(self.i + 1)
        elif self.review_focus == "save":
            raise _Done(self.form())
        else:
            self._change("all", 0)

    def _change(self, how: str, scale: int) -> None:
        self._go(scale)
        self.changing = how

    def _back(self) -> None:
        if self.i > 0:
            keep = self.changing
            self._go(self.i - 1)
            self.changing = keep

    def _abort(self) -> None:
        if self.abort_asked:
            raise _Done(None)
        self.abort_asked = True

    # --- input ---------------------------------------------------------------------------------
    def _key(self, ev) -> None:
        kb = self.st.keyboard
        action = kb.handle(ev)           # ready / pause / abort, as at a trial; held state kept
        bound = kb.key_map.get(ev.key)   # the station's motion keys (A/D, W/S, arrows)
        k = ev.key
        shift = bool(getattr(ev, "mod", 0) & pygame.KMOD_SHIFT)
        if action == "abort":
            self._abort()
            return
        self.abort_asked = False
        if action == "ready" or k in (pygame.K_RETURN, pygame.K_KP_ENTER) or (
                k == pygame.K_TAB and not shift):
            self._next()
        elif k == pygame.K_BACKSPACE or (k == pygame.K_TAB and shift):
            self._back()
        elif k in (pygame.K_LEFT, pygame.K_KP4) or bound == "x_neg":
            self._move(-self.kb_step)
        elif k in (pygame.K_RIGHT, pygame.K_KP6) or bound == "x_pos":
            self._move(self.kb_step)
        elif k in (pygame.K_UP, pygame.K_KP8) or bound == "y_pos":
            self._vertical(-1)
        elif k in (pygame.K_DOWN, pygame.K_KP2) or bound == "y_neg":
            self._vertical(1)
        elif k == pygame.K_PAGEUP:
            self._move(BIG_STEP)
        elif k == pygame.K_PAGEDOWN:
            self._move(-BIG_STEP)
        elif k in (pygame.K_HOME, pygame.K_END) and self.step.kind == "scale":
            self._set_rating(0 if k == pygame.K_HOME else 100)
        elif self.step.kind == "review" and pygame.K_1 <= k <= pygame.K_6:
            self._change("one", k - pygame.K_1)
        elif self.step.kind == "review" and pygame.K_KP1 <= k <= pygame.K_KP6:
            self._change("one", k - pygame.K_KP1)

    def _vertical(self, d: int) -> None:
        if self.step.kind == "review":
            self.review_focus = "change" if d < 0 else "save"

    def _click(self, pos) -> None:
        self.abort_asked = False
        lay = self.layout()
        if lay["back"].collidepoint(pos) and self.i > 0:
            self._back()
            return
        if lay["next"].collidepoint(pos):
            if self.step.kind == "review":
                self.review_focus = "save"
            self._next()
            return
        s = self.step
        if s.kind == "scale" and lay["scale_hit"].collidepoint(pos):
            self.dragging = True
            self._drag(pos)
        elif s.kind == "pair":
            for side, j in (("left", 0), ("right", 1)):
                if lay[side].collidepoint(pos):
                    self.chosen[s.index] = self.pairs[s.index][j]
                    self.message = ""
        elif s.kind == "review":
            if lay["change"].collidepoint(pos):
                self._change("all", 0)
                return
            for n, row in enumerate(lay["rows"]):
                if row.collidepoint(pos):
                    self._change("one", n)
                    return

    def _drag(self, pos) -> None:
        line = self.layout()["line"]
        self._set_rating((pos[0] - line.left) / max(1, line.width) * 100.0)

    def _joy(self, ev) -> None:
        gp = self.st.gamepad
        if gp is None:
            return
        if ev.type == pygame.JOYHATMOTION:
            hx, hy = getattr(ev, "value", (0, 0))
            self.abort_asked = False
            if hx:
                self._move(hx * self.kb_step)
            elif hy:
                self._vertical(-hy)
            return
        action = gp.handle(ev)
        if action == "ready":
            self.abort_asked = False
            self._next()
        elif action == "pause":
            self.abort_asked = False
            self._back()
        elif action == "abort":
            self._abort()

    def _poll_stick(self, now: float) -> bool:
        gp = self.st.gamepad
        if gp is None or not gp.connected:
            return False
        intent = gp.intent()
        moved = False
        for axis, value in (("x", float(intent.translate[0])), ("y", float(intent.translate[1]))):
            d = 0 if abs(value) < STICK_PRESS else (1 if value > 0 else -1)
            state = self._stick[axis]
            if d == 0:
                state[0] = 0
                continue
            if d != state[0]:
                state[0], state[1] = d, now + REPEAT_S[0]
            elif now >= state[1]:
                state[1] = now + REPEAT_S[1]
            else:
                continue
            moved = True
            self.abort_asked = False
            if axis == "x":
                self._move(d * self.kb_step)
            else:
                self._vertical(-d)
        return moved

    def handle(self, ev) -> bool:
        """One window event; returns whether the screen changed. Raises :class:`_Done`."""
        t = ev.type
        if t == pygame.QUIT:
            self.st.closed_by_user = True
            raise _Done(None)
        if t == pygame.KEYDOWN:
            self._key(ev)
        elif t == pygame.KEYUP:
            self.st.keyboard.handle(ev)
            return False
        elif t == pygame.MOUSEBUTTONDOWN and getattr(ev, "button", 1) == 1:
            self._click(ev.pos)
        elif t == pygame.MOUSEMOTION:
            if not (self.dragging and ev.buttons and ev.buttons[0]):
                return False
            self._drag(ev.pos)
        elif t == pygame.MOUSEBUTTONUP:
            self.dragging = False
            return False
        elif t == pygame.WINDOWFOCUSLOST:
            self.st.keyboard.clear()
            if self.st.gamepad is not None:
                self.st.gamepad.clear()
            return False
        elif t in (pygame.JOYAXISMOTION, pygame.JOYBUTTONDOWN, pygame.JOYBUTTONUP,
                   pygame.JOYDEVICEADDED, pygame.JOYDEVICEREMOVED, pygame.JOYHATMOTION):
            if t == pygame.JOYAXISMOTION and self.st.gamepad is not None:
                self.st.gamepad.handle(ev)
                return False
            self._joy(ev)
        elif t in (pygame.VIDEORESIZE, pygame.WINDOWSIZECHANGED, pygame.WINDOWEXPOSED):
            return True
        else:
            return False
        self._last_input = time.perf_counter()
        return True

    def run(self, hz: float = 60.0) -> Optional[TlxForm]:
        st = self.st
        st.keyboard.clear()
        dirty = True
        try:
            while True:
                self._announce()
                if st.autopilot is not None:   # a rehearsal's scripted participant
                    st.autopilot.on_form(self)
                if dirty:
                    self.draw()
                    pygame.display.flip()
                    dirty = False
                for ev in pygame.event.get():
                    dirty = self.handle(ev) or dirty
                    self._announce()
                if st.network is not None:
                    st.network.poll()    # keep the device's socket drained; it moves nothing here
                now = time.perf_counter()
                dirty = self._poll_stick(now) or dirty
                if st.max_wait_s is not None and now - self._last_input > st.max_wait_s:
                    raise StationTimeout(f"no participant input within {st.max_wait_s} s "
                                         f"(NASA-TLX {self.step_label()})")
                time.sleep(1.0 / hz)
        except _Done as done:
            self._farewell(done.form is not None)
            return done.form
        except KeyboardInterrupt:
            return None
        finally:
            st.keyboard.clear()
            if st.gamepad is not None:
                st.gamepad.clear()

    # --- drawing -------------------------------------------------------------------------------
    def _font(self, size: int, bold: bool = False):
        f = self._fonts.get((size, bold))
        if f is None:
            # pygame's default font is a bold face already (freesansbold): "bold" only makes
            # it a little larger, never synthetically emboldened (which smears it)
            f = pygame.font.Font(None, max(8, int(size * (1.06 if bold else 1.0))))
            self._fonts[(size, bold)] = f
        return f

    def _blit(self, text: str, size: float, color, pos, *, bold=False, anchor="topleft"):
        surf = self._font(int(size), bold).render(text, True, color)
        r = surf.get_rect(**{anchor: (int(pos[0]), int(pos[1]))})
        self.st.screen.blit(surf, r)
        return r

    def _wrap(self, text: str, size: float, width: float) -> list[str]:
        font = self._font(int(size))
        lines, line = [], ""
        for word in text.split():
            trial = f"{line} {word}".strip()
            if line and font.size(trial)[0] > width:
                lines.append(line)
                line = word
            else:
                line = trial
        if line:
            lines.append(line)
        return lines

    def _paragraph(self, text: str, size: float, color, x, y, width, *, center=False) -> float:
        for line in self._wrap(text, size, width):
            if center:
                r = self._blit(line, size, color, (x + width / 2, y), anchor="midtop")
            else:
                r = self._blit(line, size, color, (x, y))
            y = r.bottom + 2
        return y

    def layout(self) -> dict:
        """Where things are on the window as it is now (the clicks' targets)."""
        W, H = self.st.screen.get_size()
        u = H / 480.0
        m = max(16.0, W * 0.07)
        bw, bh = 120 * u, 38 * u
        lay = {"u": u, "m": m, "W": W, "H": H,
               "back": _rect(m, H - bh - 16 * u, bw, bh),
               "next": _rect(W - m - bw, H - bh - 16 * u, bw, bh)}
        line_y = 292 * u
        lay["line"] = _rect(m + 10 * u, line_y, W - 2 * m - 20 * u, 1)
        lay["scale_hit"] = _rect(m - 6 * u, line_y - 48 * u, W - 2 * m + 12 * u, 72 * u)
        box_w = (W - 2 * m - 50 * u) / 2
        lay["left"] = _rect(m, 152 * u, box_w, 180 * u)
        lay["right"] = _rect(W - m - box_w, 152 * u, box_w, 180 * u)
        lay["rows"] = [_rect(m, (112 + 36 * n) * u, W - 2 * m, 32 * u)
                       for n in range(len(SUBSCALES))]
        lay["change"] = lay["back"]
        lay["save"] = lay["next"]
        return lay

    def _button(self, rect, label: str, *, enabled=True, focus=False, primary=False) -> None:
        scr = self.st.screen
        u = rect.height / 38
        if primary and enabled:
            pygame.draw.rect(scr, CHOSEN, rect)
        pygame.draw.rect(scr, INK if enabled else DISABLED, rect,
                         max(1, int((4 if focus else 2) * u)))
        self._blit(label, 26 * u, INK if enabled else DISABLED, rect.center, bold=focus,
                   anchor="center")

    def _header(self, lay) -> None:
        u, m, W = lay["u"], lay["m"], lay["W"]
        self._blit("NASA Task Load Index", 27 * u, INK, (m, 14 * u), bold=True)
        label = self.step_label()
        self._blit(label[0].upper() + label[1:], 22 * u, FAINT, (W - m, 17 * u),
                   anchor="topright")
        self._blit(self.title, 19 * u, FAINT, (m, 40 * u))
        pygame.draw.line(self.st.screen, RULE, (m, 60 * u), (W - m, 60 * u), max(1, int(u)))

    def _footer(self, lay, hint: str) -> None:
        u, m, W = lay["u"], lay["m"], lay["W"]
        y = self._paragraph(hint, 18 * u, FAINT, m, 356 * u, W - 2 * m, center=True)
        if self.abort_asked:
            text = "Press Escape again to stop the form (nothing is saved); any other key goes on"
        else:
            text = self.message
        if text:
            self._paragraph(text, 20 * u, WARN, m, y + 4 * u, W - 2 * m, center=True)

    def _gamepad_hint(self) -> str:
        return ("  |  Gamepad: stick or d-pad, Start: next, Back: back"
                if self.st.gamepad is not None else "")

    def draw(self) -> None:
        self.st.screen.fill(PAPER)
        lay = self.layout()
        self._header(lay)
        kind = self.step.kind
        if kind == "scale":
            self._draw_scale(lay)
        elif kind == "pair":
            self._draw_pair(lay)
        else:
            self._draw_review(lay)

    def _draw_ticks(self, line, u, value, *, big: bool) -> None:
        scr = self.st.screen
        x0, x1, y = line.left, line.right, line.top
        lw = max(1, int((2 if big else 1) * u))
        tall, short = (34 if big else 12) * u, (20 if big else 7) * u
        if big and self.spec.step == 1:
            for n in range(101):
                x = x0 + (x1 - x0) * n / 100
                pygame.draw.line(scr, RULE, (x, y), (x, y - 7 * u), max(1, int(u)))
        pygame.draw.line(scr, INK, (x0, y), (x1, y), lw)
        for n in range(21):
            x = x0 + (x1 - x0) * n / 20
            pygame.draw.line(scr, INK, (x, y), (x, y - (tall if n == 10 else short)), lw)
        if value is not None:
            x = x0 + (x1 - x0) * float(value) / 100
            h = (44 if big else 16) * u
            pygame.draw.line(scr, MARK, (x, y + 2 * u), (x, y - h), max(2, int((4 if big else 3)
                                                                               * u)))
            if big:
                t = 10 * u
                pygame.draw.polygon(scr, MARK, [(x, y + 3 * u), (x - t, y + 3 * u + 1.6 * t),
                                                (x + t, y + 3 * u + 1.6 * t)])

    def _draw_scale(self, lay) -> None:
        u, m, W = lay["u"], lay["m"], lay["W"]
        s = SUBSCALES[self.step.index]
        self._blit(s.name, 38 * u, INK, (m, 74 * u), bold=True)
        y = self._paragraph(s.question, 25 * u, INK, m, 110 * u, W - 2 * m)
        self._paragraph(s.definition, 19 * u, FAINT, m, y + 6 * u, W - 2 * m)
        line = lay["line"]
        self._draw_ticks(line, u, self.ratings.get(s.key), big=True)
        ay = line.top + 26 * u
        self._blit(s.low, 27 * u, INK, (line.left, ay), bold=True, anchor="midtop")
        self._blit(s.high, 27 * u, INK, (line.right, ay), bold=True, anchor="midtop")
        self._footer(lay, "Left / Right (A / D): move the mark  |  Return: next  |  "
                          "Backspace: back  |  or click on the line" + self._gamepad_hint())
        self._button(lay["back"], "Back", enabled=self.i > 0)
        self._button(lay["next"], "Next", enabled=s.key in self.ratings, primary=True)

    def _draw_pair(self, lay) -> None:
        u, m, W = lay["u"], lay["m"], lay["W"]
        j = self.step.index
        y = self._paragraph("Which of the two contributed more to the workload of the task?",
                            27 * u, INK, m, 72 * u, W - 2 * m, center=True)
        self._paragraph("Choose the one that was the more important source of workload.",
                        19 * u, FAINT, m, y + 2 * u, W - 2 * m, center=True)
        chosen = self.chosen.get(j)
        scr = self.st.screen
        for side, key in zip(("left", "right"), self.pairs[j]):
            r = lay[side]
            on = chosen == key
            if on:
                pygame.draw.rect(scr, CHOSEN, r)
            pygame.draw.rect(scr, INK if on else FAINT, r, max(1, int((5 if on else 2) * u)))
            sc = BY_KEY[key]
            self._blit(sc.name, 30 * u, INK, (r.centerx, r.top + 14 * u), bold=True,
                       anchor="midtop")
            self._paragraph(sc.definition, 17 * u, INK if on else FAINT, r.left + 10 * u,
                            r.top + 48 * u, r.width - 20 * u, center=True)
        mid = (lay["left"].right + lay["right"].left) / 2
        self._blit("or", 24 * u, FAINT, (mid, lay["left"].centery), anchor="center")
        self._footer(lay, "Left / Right (A / D): choose  |  Return: next  |  Backspace: back  |  "
                          "or click a box" + self._gamepad_hint())
        self._button(lay["back"], "Back", enabled=True)
        self._button(lay["next"], "Next", enabled=chosen is not None, primary=True)

    def _draw_review(self, lay) -> None:
        u, m = lay["u"], lay["m"]
        self._blit("Your answers", 30 * u, INK, (m, 72 * u), bold=True)
        done = (f"; the {N_PAIRS} comparisons are done" if self.pairs else "")
        self._blit(f"Check them{done}.", 19 * u, FAINT, (m + 190 * u, 80 * u))
        scr = self.st.screen
        name_w = max(self._font(int(22 * u), True).size(s.name)[0] for s in SUBSCALES)
        low_w = max(self._font(int(16 * u)).size(s.low)[0] for s in SUBSCALES)
        for n, (s, row) in enumerate(zip(SUBSCALES, lay["rows"])):
            if n % 2 == 0:
                pygame.draw.rect(scr, (240, 240, 234), row)
            self._blit(f"{n + 1}", 21 * u, FAINT, (row.left + 6 * u, row.centery),
                       anchor="midleft")
            self._blit(s.name, 22 * u, INK, (row.left + 26 * u, row.centery), bold=True,
                       anchor="midleft")
            x0 = row.left + 26 * u + name_w + low_w + 22 * u
            x1 = row.right - 110 * u
            self._blit(s.low, 16 * u, FAINT, (x0 - 6 * u, row.centery + 2 * u),
                       anchor="midright")
            self._blit(s.high, 16 * u, FAINT, (x1 + 6 * u, row.centery + 2 * u),
                       anchor="midleft")
            line = _rect(x0, row.centery + 8 * u, x1 - x0, 1)
            value = self.ratings[s.key]
            self._draw_ticks(line, u, value, big=False)
            shown = str(int(value)) if float(value).is_integer() else f"{value:g}"
            self._blit(shown, 23 * u, INK, (row.right - 8 * u, row.centery), bold=True,
                       anchor="midright")
        self._footer(lay, "Left / Right: Change or Save  |  Return: choose  |  1-6 or a click "
                          "on a row: change that scale" + self._gamepad_hint())
        self._button(lay["change"], "Change", focus=self.review_focus == "change")
        self._button(lay["save"], "Save", focus=self.review_focus == "save", primary=True)

    def _farewell(self, saved: bool) -> None:
        try:
            lay = self.layout()
            self.st.screen.fill(PAPER)
            text = ("Thank you. The experimenter will go on." if saved else
                    "The form was stopped; nothing was saved.")
            self._blit(text, 30 * lay["u"], INK, (lay["W"] / 2, lay["H"] / 2), anchor="center")
            pygame.display.flip()
        except pygame.error:   # the window is already gone
            pass


def run_screen_form(station, spec: TlxFormSpec, rng, *, title: str,
                    progress: Optional[Progress] = None) -> Optional[TlxForm]:
    """Take one NASA-TLX form on the participant's screen.

    Parameters
    ----------
    station : study.station.Station
        The participant's window (its keyboard map, gamepad and ``max_wait_s`` are used).
    spec : TlxFormSpec
        The form the protocol declares.
    rng : numpy.random.Generator
        The order and sides of the 15 pairs (:func:`study.tlx.scales.presentation`, drawn only
        by a weighted form), as :func:`study.tlx.form.run_form` draws them.
    title : str
        The line under the form's heading (e.g. the block just finished).
    progress : callable, optional
        Called with each step as it opens ("scale 3 of 6", "comparison 7 of 15", "review"):
        the experimenter's terminal; never given a rating or a pick.

    Returns
    -------
    TlxForm or None
        The saved form (of ``spec``: a score-only form holds only its score); None when the
        window was closed (``station.closed_by_user`` set), on Ctrl-C, or when Escape was
        pressed twice (the experimenter's abort).

    Raises
    ------
    StationTimeout
        No input for ``station.max_wait_s`` (tests).
    """
    return ScreenForm(station, spec, rng, title=title, progress=progress).run()


def takes_form_on_screen(where: str, player) -> bool:
    """Whether a person's form is taken on the participant's screen: ``protocol.tlx.where`` is
    ``participant_screen`` and the session's trial player has a window (``StationTrials``)."""
    if where not in TLX_WHERE:
        raise ValueError(f"tlx.where={where!r}: allowed: {', '.join(TLX_WHERE)}")
    return where == "participant_screen" and callable(getattr(player, "window", None))


def take_form_on_screen(player, spec: TlxFormSpec, rng, title: str,
                        progress: Optional[Progress] = None) -> Optional[TlxForm]:
    """The session runner's entry: one form on the window of ``player``
    (:class:`study.session.trials.StationTrials`; opened if no trial has run yet, as on a
    resume that asks a missing form first). Returns as :func:`run_screen_form`."""
    return run_screen_form(player.window(), spec, rng, title=title, progress=progress)
