"""Operators: the synthetic operator for headless runs and the interface a person's device plugs
into. :func:`make_operator` builds one for a trial from its config."""
from __future__ import annotations

from study.sim.apparatus import Apparatus
from study.sim.operators.config import DeviceOperatorConfig, SyntheticOperatorConfig
from study.sim.operators.synthetic import SyntheticOperator, TaskKnowledge


def task_knowledge(apparatus: Apparatus, origin: int, target: int) -> TaskKnowledge:
    """What the participant is told: the trial's pegs, the view centre and the part sizes."""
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


def make_operator(cfg, apparatus: Apparatus, origin: int, target: int):
    if isinstance(cfg, SyntheticOperatorConfig):
        return SyntheticOperator(cfg, task_knowledge(apparatus, origin, target))
    if isinstance(cfg, DeviceOperatorConfig):
        from study.errors import UserError

        raise UserError(f"operator={cfg.kind} needs the participant's station (a window with "
                        f"keyboard or gamepad input), which is not built yet; use "
                        f"operator=synthetic")
    raise TypeError(f"unknown operator config {type(cfg).__name__}")
