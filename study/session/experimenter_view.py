"""The experimenter's view of a live session with a person, in the terminal beside the
participant's window (which never shows it): the trial, its condition, the completion-time clock,
the true segment, the segment the assistance acts on and whether the assistance is engaged.

On a terminal it is a live panel (rich), redrawn a few times a second; otherwise (a log, a pipe)
it writes one plain line every ``line_every_s`` of trial time and one at the end of the trial.
"""
from __future__ import annotations

import sys
import time
from typing import Optional, TextIO

from contracts.labels import SEGMENTS


def _segment(i: Optional[int]) -> str:
    return SEGMENTS[i] if i is not None and 0 <= i < len(SEGMENTS) else "-"


class ExperimenterView:
    """Live state of the trial in progress, fed by the episode's ``on_step``.

    Parameters
    ----------
    out : file, optional
        Where the view is drawn (default stdout).
    refresh_hz : float
        Redraws per second of the live panel.
    line_every_s : float
        Trial seconds between plain lines when ``out`` is not a terminal.
    """

    def __init__(self, out: Optional[TextIO] = None, *, refresh_hz: float = 4.0,
                 line_every_s: float = 10.0) -> None:
        self.out = out or sys.stdout
        self.refresh_hz = refresh_hz
        self.line_every_s = line_every_s
        self.live = None
        self.trial = ""
        self.t = 0.0
        self.info: dict = {}
        self._last_draw = 0.0
        self._next_line_t = 0.0
        #: The station's latest note for the experimenter (the outcome and the keys on the
        #: trial-complete screen, an abort to confirm, a pause): never on the participant's
        #: screen.
        self.station_note = ""
        #: The experimenter's keys at the station, e.g. ``P: pause / resume, Escape twice: abort``.
        self.keys = ""

    @property
    def is_terminal(self) -> bool:
        return bool(getattr(self.out, "isatty", lambda: False)())

    def begin(self, label: str) -> None:
        """A trial starts: ``label`` such as ``trial 3 of 12 (test, assisted)``."""
        self.trial, self.t, self.info = label, 0.0, {}
        self.station_note = ""
        self._next_line_t = 0.0
        if self.is_terminal:
            from rich.console import Console
            from rich.live import Live

            self.live = Live(self.render(), console=Console(file=self.out),
                             refresh_per_second=self.refresh_hz, transient=True)
            self.live.start()

    def on_step(self, t: float, info: dict) -> None:
        self.t, self.info = t, info
        if self.live is not None:
            now = time.perf_counter()
            if now - self._last_draw >= 1.0 / self.refresh_hz:
                self._last_draw = now
                self.live.update(self.render())
        elif t >= self._next_line_t:
            self._next_line_t = t + self.line_every_s
            self.out.write(f"  [experimenter] {self.line()}\n")
            self.out.flush()

    def note(self, line: str) -> None:
        """A line from the station for the experimenter: shown in the live panel, or written."""
        self.station_note = line
        if self.live is not None:
            self.live.update(self.render())
        else:
            self.out.write(f"  [station] {line}\n")
            self.out.flush()

    def end(self, summary: str) -> None:
        """The trial is over: ``summary`` is its outcome line."""
        if self.live is not None:
            self.live.stop()
            self.live = None
        else:
            self.out.write(f"  [experimenter] {self.line()}; {summary}\n")
            self.out.flush()

    def line(self) -> str:
        """The state as one line."""
        i = self.info
        t0 = i.get("first_motion_t")
        clock = "not started" if t0 is None else f"{self.t - t0:.1f} s"
        predicted = i.get("predicted", -1)
        drives = "none" if predicted is None or predicted < 0 else _segment(predicted)
        return (f"{self.trial}: t {self.t:.1f} s, completion clock {clock}, segment "
                f"{_segment(i.get('segment'))}, assistance acts on {drives}, assistance "
                f"{'engaged' if i.get('assist') else 'off'}")

    def render(self):
        """The live panel (a rich renderable)."""
        from rich.panel import Panel
        from rich.table import Table

        i = self.info
        t0 = i.get("first_motion_t")
        predicted = i.get("predicted", -1)
        tab = Table.grid(padding=(0, 2))
        tab.add_column(style="bold")
        tab.add_column()
        tab.add_row("trial", self.trial)
        tab.add_row("trial time", f"{self.t:.1f} s")
        tab.add_row("completion clock", "not started" if t0 is None else f"{self.t - t0:.1f} s")
        tab.add_row("true segment", _segment(i.get("segment")))
        tab.add_row("assistance acts on", "none" if predicted is None or predicted < 0
                    else _segment(predicted))
        tab.add_row("assistance", "[green]engaged[/green]" if i.get("assist") else "off")
        if self.keys:
            tab.add_row("keys", self.keys)
        if self.station_note:
            from rich.markup import escape

            tab.add_row("station", escape(self.station_note))
        return Panel(tab, title="experimenter (not shown to the participant)", expand=False)
