"""The operator of a trial, synthetic or a person at the station: :func:`study.sim.operators.
make_operator` with the station's device operator injected (imported only when a person's device
is configured, so headless runs never load the window code)."""
from __future__ import annotations

from functools import partial

from contracts.interfaces import Operator
from study.sim.operators import make_operator as _make_operator


def device_operator(cfg, apparatus, *, wall_clock: bool = True) -> Operator:
    """A person's device operator in the process's station window, paced to the wall clock
    (``wall_clock``: :func:`study.station.device_operator`)."""
    from study.station import device_operator as station_device_operator

    return station_device_operator(cfg, apparatus, wall_clock=wall_clock)


def make_operator(cfg, apparatus, origin: int, target: int, *, wall_clock: bool = True
                  ) -> Operator:
    """The operator of one trial (see :func:`study.sim.operators.make_operator`); a person's
    device operator is told the trial's pegs, which its window marks, and paces the trial to
    the wall clock unless ``wall_clock`` is false (a rehearsal's scripted participant)."""
    op = _make_operator(cfg, apparatus, origin, target,
                        device_operator=partial(device_operator, wall_clock=wall_clock))
    set_task = getattr(op, "set_task", None)
    if set_task is not None:
        set_task(origin, target)
    return op
