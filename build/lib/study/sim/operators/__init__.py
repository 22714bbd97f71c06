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
        # the participant's station (a window with keyboard, gamepad or network input); imported
        # here so the simulation runs without pygame
        import sys

        from study.station import DeviceOperator, shared_station

        if not apparatus.cfg.realtime:
            # a person is in the loop: the trial runs on the wall clock
            print(f"operator={cfg.kind}: pacing the trial to the wall clock "
                  f"(apparatus.realtime=true)", file=sys.stderr)
            apparatus.cfg.realtime = True
        return DeviceOperator(cfg, apparatus, shared_station(cfg))
    raise TypeError(f"unknown operator config {type(cfg).__name__}")
