"""Operators: the synthetic operator for headless runs and the interface a person's device plugs
into. :func:`make_operator` builds one for a trial from its config; a device operator's factory
is injected (the station lives above the simulation)."""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Optional

from contracts.interfaces import Operator

from study.sim.operators.config import DeviceOperatorConfig, SyntheticOperatorConfig

if TYPE_CHECKING:  # the simulator (MuJoCo) is imported when an operator is built, not before:
    # the verbs' schemas import study.sim.operators.config, which imports this package
    from study.sim.apparatus import Apparatus
    # SyntheticOperator: declared for type checkers, the name __getattr__ gives at run time
    from study.sim.operators.synthetic import SyntheticOperator, TaskKnowledge  # noqa: F401


def __getattr__(name: str):
    if name in ("SyntheticOperator", "TaskKnowledge"):
        from study.sim.operators import synthetic

        return getattr(synthetic, name)
    if name == "Apparatus":
        from study.sim.apparatus import Apparatus

        return Apparatus
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def task_knowledge(apparatus: Apparatus, origin: int, target: int) -> TaskKnowledge:
    """What the participant is told: the trial's pegs, the view centre and the part sizes."""
    from study.sim.operators.synthetic import TaskKnowledge

    b = apparatus.cfg.board
    return TaskKnowledge(
        origin=apparatus.pegs["left"][origin].position.copy(),
        target=apparatus.pegs["right"][target].position.copy(),
        view_centre=apparatus.view_centre.copy(),
        peg_height=b.peg_height_m,
        tube_half_length=0.5 * b.tube_length_m,
        tube_mid_radius=apparatus.tube_r_mid,
        control_dt=apparatus.dt,
    )


def make_operator(cfg, apparatus: Apparatus, origin: int, target: int, *,
                  device_operator: Optional[Callable[[DeviceOperatorConfig, Apparatus],
                                                     Operator]] = None) -> Operator:
    """The operator of one trial.

    Parameters
    ----------
    cfg : SyntheticOperatorConfig or DeviceOperatorConfig
    apparatus : Apparatus
    origin, target : int
        The trial's pegs (what a synthetic operator is told).
    device_operator : callable, optional
        ``device_operator(cfg, apparatus)`` builds the operator of a person's device; the
        simulation knows no window, so whoever runs a person injects it
        (:func:`study.operators.make_operator` passes the station's).

    Returns
    -------
    Operator
    """
    if isinstance(cfg, SyntheticOperatorConfig):
        from study.sim.operators.synthetic import SyntheticOperator

        return SyntheticOperator(cfg, task_knowledge(apparatus, origin, target))
    if isinstance(cfg, DeviceOperatorConfig):
        if device_operator is None:
            raise TypeError(f"operator kind {cfg.kind!r} is a person's device: pass "
                            f"device_operator= (study.operators.make_operator does)")
        return device_operator(cfg, apparatus)
    raise TypeError(f"unknown operator config {type(cfg).__name__}")
