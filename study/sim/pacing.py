"""The wall clock of a trial: synthetic trials run in simulated time; with
``apparatus.realtime`` (a person's trials) each control step waits for the wall clock, and the
stretches where the simulation fell behind real time are noted."""
from __future__ import annotations

import time


class WallClock:
    """Measures a trial's wall time and, when ``realtime``, paces it to the wall clock.

    Parameters
    ----------
    realtime : bool
        Pace the simulation to the wall clock.
    dt : float
        The control period, s; a step more than two periods late counts as below real time.
    """

    def __init__(self, realtime: bool, dt: float) -> None:
        self.realtime = realtime
        self.dt = dt
        #: ``[start, end]`` simulated times of the stretches that fell below real time
        self.below_realtime: list[list[float]] = []
        self._wall0 = time.perf_counter()

    def start(self) -> None:
        """Start the clock (the trial's first step comes next)."""
        self.below_realtime = []
        self._wall0 = time.perf_counter()

    def elapsed(self) -> float:
        """Wall seconds since :meth:`start`."""
        return time.perf_counter() - self._wall0

    def pace(self, sim_time: float) -> None:
        """After a control step that reached ``sim_time``: wait until the wall clock reaches it
        (when paced), or note that this step was late."""
        if not self.realtime:
            return
        ahead = sim_time - self.elapsed()
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -2 * self.dt:
            stretches = self.below_realtime
            if stretches and sim_time - stretches[-1][1] <= 2 * self.dt:
                stretches[-1][1] = sim_time
            else:
                stretches.append([sim_time, sim_time])
