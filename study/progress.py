"""Progress of the verbs' long work: stage, step k of n, elapsed time and the time left.

A verb makes one :class:`Reporter` (``with Reporter("fit", quiet=cfg.quiet) as rep:``) and
either opens stages itself (``stage = rep.stage("demonstrations", n)``, then
``stage.advance()`` after each step) or hands the segmenter's loops ``rep.callback()``, which
turns their ``progress(stage, k, n)`` calls (:mod:`segmenter.progress`) into stages.

Where it goes:

- a terminal: rich bars (description, bar, k/n, elapsed, time left), erased when a stage ends,
  and one line per finished stage above them;
- anything else (a CI log, ``| tee``): plain lines, at most one every ``every_s`` seconds per
  stage plus one when it ends, e.g.::

      fit: backbone epoch 3/8, elapsed 41 s, ETA 68 s
      fit: backbone epoch 8/8, done in 109 s

  ``every_s`` is 5 s, or the environment's ``STUDY_PROGRESS_EVERY_S`` (0: a line per step);
- ``quiet=True``: nothing (and :meth:`Reporter.callback` is None, so the loops report to no one).
"""
from __future__ import annotations

import os
import sys
import time
from typing import Callable, Optional, TextIO

#: Environment variable: seconds between a stage's plain lines.
ENV_EVERY_S = "STUDY_PROGRESS_EVERY_S"
DEFAULT_EVERY_S = 5.0


def _secs(s: float) -> str:
    return f"{s:.0f} s"


def _every_s(value: Optional[float]) -> float:
    if value is not None:
        return float(value)
    try:
        return max(0.0, float(os.environ.get(ENV_EVERY_S, DEFAULT_EVERY_S)))
    except ValueError:
        return DEFAULT_EVERY_S


class Stage:
    """k of n steps of one stage; made by :meth:`Reporter.stage`.

    Attributes
    ----------
    name : str
    total : int
        Steps in all.
    k : int
        Steps done.
    closed : bool
    """

    def __init__(self, reporter: "Reporter", name: str, total: int, *, log: bool,
                 bar: bool) -> None:
        self._rep = reporter
        self.name, self.total, self.k = name, max(int(total), 0), 0
        self.closed = False
        self._log = log
        self.started = self._last_line = reporter.clock()
        self._bar = reporter._sink.add_bar(f"{reporter.verb}: {name}", self.total) \
            if bar else None

    @property
    def elapsed(self) -> float:
        """Seconds since the stage opened."""
        return self._rep.clock() - self.started

    @property
    def eta(self) -> Optional[float]:
        """Seconds left at the pace so far; None before the first step."""
        if self.k <= 0:
            return None
        return self.elapsed / self.k * max(self.total - self.k, 0)

    def status(self) -> str:
        """``elapsed 120 s, about 240 s left`` (no estimate before the first step or after the
        last)."""
        eta = self.eta
        left = "" if eta is None or self.k >= self.total else f", about {_secs(eta)} left"
        return f"elapsed {_secs(self.elapsed)}{left}"

    def line(self, detail: str = "") -> str:
        """``fit: backbone epoch 3/8, elapsed 41 s, ETA 68 s`` (``detail`` in parentheses)."""
        eta = self.eta
        text = (f"{self._rep.verb}: {self.name} {self.k}/{self.total}, "
                f"elapsed {_secs(self.elapsed)}, ETA {'-' if eta is None else _secs(eta)}")
        return f"{text} ({detail})" if detail else text

    def advance(self, n: int = 1, detail: str = "") -> None:
        """``n`` more steps done.

        Parameters
        ----------
        n : int
            Steps just done.
        detail : str
            Shown after a plain line, e.g. the step's name.
        """
        self.update(self.k + n, detail)

    def update(self, k: int, detail: str = "") -> None:
        """``k`` steps done in all; the stage closes when ``k`` reaches its total."""
        if self.closed:
            return
        self.k = max(0, min(int(k), self.total))
        eta = self.eta
        self._rep._sink.update_bar(self._bar, self.k,
                                   None if eta is None else self._rep.clock() + eta)
        if self.k >= self.total:
            self.close(detail)
        elif self._log and self._rep.mode == "plain" and self.k > 0 and \
                self._rep.clock() - self._last_line >= self._rep.every_s:
            self._last_line = self._rep.clock()
            self._rep._sink.line(self.line(detail))

    def close(self, detail: str = "", *, quietly: bool = False) -> None:
        """End the stage: its bar goes, and one line says how far it got and in what time."""
        if self.closed:
            return
        self.closed = True
        self._rep._sink.remove_bar(self._bar)
        if self._log and not quietly:
            how = "done in" if self.k >= self.total else "stopped after"
            text = f"{self._rep.verb}: {self.name} {self.k}/{self.total}, {how} " \
                   f"{_secs(self.elapsed)}"
            self._rep._sink.line(f"{text} ({detail})" if detail else text)

    def __enter__(self) -> "Stage":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(quietly=exc_type is not None)


class _Sink:
    """Where lines and bars go: rich bars on a terminal, plain lines otherwise, or nowhere."""

    def __init__(self, mode: str, out: Optional[TextIO], console, clock) -> None:
        self.mode, self.out, self.clock = mode, out, clock
        self._console = console
        self._bars = None

    @property
    def console(self):
        if self._console is None:
            from rich.console import Console

            self._console = Console(file=self.out)
        return self._console

    def line(self, text: str) -> None:
        if self.mode == "plain":
            self.out.write(text + "\n")
            self.out.flush()
        elif self.mode == "terminal":
            self.console.print(text, markup=False, highlight=False, emoji=False,
                               soft_wrap=True)

    def add_bar(self, description: str, total: int):
        if self.mode != "terminal":
            return None
        if self._bars is None:
            self._bars = _rich_progress(self.console, self.clock)
            self._bars.start()
        return self._bars.add_task(description, total=total, deadline=None)

    def update_bar(self, task, k: int, deadline: Optional[float]) -> None:
        if task is not None and self._bars is not None:
            self._bars.update(task, completed=k, deadline=deadline, refresh=True)

    def remove_bar(self, task) -> None:
        if task is None or self._bars is None:
            return
        self._bars.remove_task(task)
        if not self._bars.tasks:  # no live display between stages: other output stays intact
            self.stop()

    def stop(self) -> None:
        if self._bars is not None:
            self._bars.stop()
            self._bars = None


def _rich_progress(console, clock):
    """rich bars: description, bar, k/n, elapsed, time left (counting down between steps).
    Redrawn at each step and once a second between steps: the drawing thread stays out of the
    way of what is measured (Table II's latencies) on a machine with few cores."""
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn,
                               TextColumn, TimeElapsedColumn)
    from rich.text import Text

    class TimeLeft(ProgressColumn):
        def render(self, task) -> Text:
            deadline = task.fields.get("deadline")
            if deadline is None:
                return Text("left -:--:--", style="progress.remaining")
            s = int(max(0.0, deadline - clock()))
            return Text(f"left {s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}",
                        style="progress.remaining")

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("elapsed"), TimeElapsedColumn(), TimeLeft(), console=console,
                    transient=True, get_time=clock, refresh_per_second=1)


class Reporter:
    """One verb's progress: stages with k of n steps, elapsed time and the time left.

    Parameters
    ----------
    verb : str
        The prefix of its lines, e.g. ``fit``.
    quiet : bool
        Report nothing.
    out : file, optional
        Where it reports (default stdout); a terminal gets rich bars, anything else plain lines.
    console : rich.console.Console, optional
        Report through this console instead (terminal or not, as the console says).
    every_s : float, optional
        Seconds between a stage's plain lines (default ``STUDY_PROGRESS_EVERY_S`` or 5).
    clock : callable
        Seconds (monotonic), for tests.
    """

    def __init__(self, verb: str, *, quiet: bool = False, out: Optional[TextIO] = None,
                 console=None, every_s: Optional[float] = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.verb, self.clock, self.every_s = verb, clock, _every_s(every_s)
        if console is not None:
            out = console.file
            mode = "terminal" if console.is_terminal else "plain"
        else:
            out = out or sys.stdout
            mode = "terminal" if getattr(out, "isatty", lambda: False)() else "plain"
        self.mode = "quiet" if quiet else mode
        self._sink = _Sink(self.mode, out, console, clock)
        self._stages: list[Stage] = []

    @property
    def quiet(self) -> bool:
        return self.mode == "quiet"

    def stage(self, name: str, total: int, *, log: bool = True, bar: bool = True) -> Stage:
        """Open a stage of ``total`` steps.

        Parameters
        ----------
        name : str
            E.g. ``backbone epoch`` (shown as ``fit: backbone epoch 3/8``).
        total : int
            Its steps.
        log : bool
            Write its own lines (throttled ones when not a terminal, one at its end); False
            where the verb prints a line per step itself (with :meth:`Stage.status`).
        bar : bool
            Show a bar on a terminal; False while other processes write to it.

        Returns
        -------
        Stage
        """
        st = Stage(self, name, total, log=log, bar=bar)
        self._stages = [s for s in self._stages if not s.closed] + [st]
        return st

    def callback(self) -> Optional[Callable[[str, int, int], None]]:
        """A ``progress(stage, k, n)`` callable for the segmenter's loops (each run of a stage,
        starting at k = 0, becomes a :class:`Stage`); None when quiet."""
        if self.quiet:
            return None
        current: dict[str, Stage] = {}

        def progress(name: str, k: int, n: int) -> None:
            if n <= 0:
                return
            st = current.get(name)
            if st is None or st.closed or k < st.k or (k == 0 and st.k > 0) or n != st.total:
                if st is not None:
                    st.close()
                st = current[name] = self.stage(name, n)
            if k > 0:
                st.update(k)

        return progress

    def say(self, text: str) -> None:
        """A line of the verb's own about its progress (above the bars on a terminal); nothing
        when quiet."""
        self._sink.line(text)

    def close(self, *, quietly: bool = False) -> None:
        """Close the stages still open (``quietly``: without their end lines) and the bars."""
        for st in self._stages:
            st.close(quietly=quietly)
        self._stages.clear()
        self._sink.stop()

    def __enter__(self) -> "Reporter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(quietly=exc_type is not None)
