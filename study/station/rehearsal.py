"""A scripted participant for a whole person's session (``study run ... rehearse=true``).

A lab rehearses the session it will run with people: the same window, screens, trials and
NASA-TLX form, with the experimenter's terminal as in a real session, while a scripted
participant presses the keys. Every key goes into the window's own event queue
(:func:`study.station.scripted.post_key`) and is read by the station exactly as a key of the
keyboard is; nothing else of the session knows it is a rehearsal.

:class:`RehearsalParticipant` is the station's ``autopilot``:

- on a screen that waits for the participant (welcome, instructions, ready, trial complete,
  rest over), it presses the ``ready`` key once the screen has been up for ``pace_s``; the
  experimenter's pause it leaves to the experimenter;
- in a trial, :meth:`trial_driver` follows the seed's task with
  :class:`~study.station.scripted.ScriptedParticipant` and
  :class:`~study.station.scripted.KeyDriver` (held keys, as a person's);
- in an on-screen NASA-TLX form, it sets each scale to a rating drawn from its own generator
  with the arrow and Page keys, picks a side of each pair, and saves on the review screen, one
  key each ``pace_s / 10``. :attr:`answers` keeps what it entered, per form, for a test to
  compare with the stored form.
"""
from __future__ import annotations

import time
from typing import Callable, Optional

import numpy as np

from study.station import _pygame
from study.station.scripted import KeyDriver, ScriptedParticipant, post_key

pygame = _pygame.pygame


class RehearsalParticipant:
    """Presses the keys of a whole session.

    Parameters
    ----------
    seed : int or sequence of int
        Seeds the ratings and picks it enters in the NASA-TLX forms (``[study seed,
        participant index]`` in a session).
    pace_s : float
        How long a waiting screen stays up before it goes on, s; a form's keys come at a tenth
        of it. 0 goes on at once (tests).
    """

    def __init__(self, seed, pace_s: float = 1.0) -> None:
        self.rng = np.random.default_rng(np.atleast_1d(seed).tolist() + [42])
        self.pace_s = float(pace_s)
        #: One dict per form entered: ``ratings`` (key -> rating) and ``chosen`` (pair index ->
        #: the scale picked), as pressed.
        self.answers: list[dict] = []
        #: Ready presses on waiting screens (welcome, instructions, ready, trial complete).
        self.ready_presses = 0
        self._form = None
        self._form_plan: Optional[dict] = None
        self._last_key = 0.0
        self._wait = -1
        self._presses = 0

    # --- screens that wait for ready -------------------------------------------------------------
    def on_wait(self, station, elapsed: float, screen: str = "") -> None:
        """Called by :meth:`Station.wait` each time round with the seconds since that wait
        began: press ready once the screen has been up for ``pace_s``, and again each
        ``pace_s`` while it stays up (a screen that ignores ready, such as a rest, goes on when
        its own time is over). The experimenter's pause (``screen="paused"``) is left to the
        experimenter: the participant does not resume it."""
        if screen == "paused":
            return
        if station.waits != self._wait:      # a new wait began
            self._wait, self._presses = station.waits, 0
        if elapsed >= self.pace_s * (1 + self._presses):
            self._presses += 1
            self._tap(station, "ready")
            self.ready_presses += 1

    @staticmethod
    def _tap(station, action: str) -> None:
        code = next(c for c, a in station.keyboard.key_map.items() if a == action)
        post_key(True, code)
        post_key(False, code)

    # --- trials ----------------------------------------------------------------------------------
    def trial_driver(self, apparatus, station, operator_cfg, origin: int, target: int
                     ) -> tuple[Callable[[float, dict], None], Callable[[], None]]:
        """Drive one trial: returns ``(on_step, finish)``; ``on_step`` goes to the episode's
        step callback, ``finish`` releases every key still held (call it when the trial ends)."""
        driver = KeyDriver(ScriptedParticipant(apparatus, origin, target), station, operator_cfg)
        state = {"done": False}

        def on_step(t: float, info: dict) -> None:
            if state["done"]:
                return
            driver.on_step(t, info)
            if driver.p.phase == "done":
                state["done"] = True
                driver.release_all()

        return on_step, driver.release_all

    # --- the on-screen NASA-TLX ------------------------------------------------------------------
    def on_form(self, form) -> None:
        """Called by the on-screen form each time round: one key towards the answers."""
        if form is not self._form:
            self._form = form
            self._form_plan = self._plan(form)
            self.answers.append(self._form_plan)
        now = time.perf_counter()
        if now - self._last_key < self.pace_s / 10:
            return
        self._last_key = now
        code = self._next_key(form)
        post_key(True, code)
        post_key(False, code)

    def _plan(self, form) -> dict:
        from study.tlx.scales import KEYS

        step = form.spec.step if form.spec.step is not None else 1
        ratings = {k: int(self.rng.integers(0, 100 // step + 1)) * step for k in KEYS}
        chosen = {j: pair[int(self.rng.integers(0, 2))] for j, pair in enumerate(form.pairs)}
        return {"ratings": ratings, "chosen": chosen}

    def _next_key(self, form) -> int:
        from study.tlx.scales import KEYS

        s = form.step
        plan = self._form_plan
        if s.kind == "scale":
            key = KEYS[s.index]
            if key not in form.ratings:
                return pygame.K_RIGHT          # the first press puts the mark at the middle
            diff = plan["ratings"][key] - form.ratings[key]
            if diff >= 10:
                return pygame.K_PAGEUP
            if diff <= -10:
                return pygame.K_PAGEDOWN
            if diff > 0:
                return pygame.K_RIGHT
            if diff < 0:
                return pygame.K_LEFT
            return pygame.K_RETURN
        if s.kind == "pair":
            want = plan["chosen"][s.index]
            if form.chosen.get(s.index) != want:
                return pygame.K_LEFT if want == form.pairs[s.index][0] else pygame.K_RIGHT
            return pygame.K_RETURN
        return pygame.K_RETURN if form.review_focus == "save" else pygame.K_RIGHT
