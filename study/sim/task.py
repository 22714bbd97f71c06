"""The seed task's ground truth: 9 segments, 8 transitions, each a predicate on simulator state.

Predicates (thresholds in ``apparatus.task``, defaults in brackets):

====  ===========================  ==========================================================
from  to                           when
====  ===========================  ==========================================================
0     grasp_left                   jaw centre within ``grasp_zone_m`` [12 mm] of the tube's
                                   grasp rim
1     transport_right              tube held and its bottom ``lift_m`` [30 mm] above the board
2     place_right                  tube held and within ``place_zone_m`` [10 mm] of the target
                                   right peg, horizontally
3     return_centre                tube seated on the target peg and the jaws open
4     reach_right                  jaw centre within ``return_radius_m`` [15 mm] of the centre
5     grasp_right                  as 0 -> 1
6     transport_left               as 1 -> 2
7     place_left                   held and within ``place_zone_m`` of the original left peg
8     (done)                       seated on the original left peg and the jaws open: success
====  ===========================  ==========================================================

Seated: not held, tube axis within ``seat_tilt_deg`` [8 deg] of vertical, its bottom below
``seat_height_m`` [4 mm] and its axis within the peg clearance (+0.5 mm) of the peg axis.
Drop: in a carrying segment (1-3, 6-8), a tube that was held is neither held nor seated on any
peg for ``drop_time_s`` [0.5 s]: the label returns to the reach segment of that half (0 or 5), or
with ``drop_policy: fail`` the trial fails as ``dropped``. A tube below the board or off it: failed,
``tube_lost``. Labels only move forward otherwise.

Completion time runs from the first operator motion to the 8 -> done predicate.

Termination (:meth:`PickAndPlaceTask.termination`, after each control step, in this order):
success at the done predicate; the task's own failures (``tube_lost``, ``dropped``);
``rcm_violation`` when the shaft is farther than ``rcm_fail_m`` from the trocar point;
``timeout`` at ``timeout_s``. Physics that diverge end the trial as ``unstable_physics``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from contracts.labels import CARRY_SEGMENTS, REACH_FOR
from contracts.outcomes import SUCCESS, Outcome
from study.sim.apparatus import Apparatus, PegRef
from study.sim.geometry import norm


@dataclass
class TaskState:
    segment: int = 0
    done: bool = False
    failed: Optional[str] = None
    drops: int = 0
    transitions: list[tuple[float, int, int]] = field(default_factory=list)


class PickAndPlaceTask:
    """Tracks the ground-truth segment of one trial (left peg ``origin``, right peg ``target``)."""

    def __init__(self, apparatus: Apparatus, origin: PegRef, target: PegRef) -> None:
        self.ap = apparatus
        self.cfg = apparatus.cfg.task
        self.origin = origin
        self.target = target
        b = apparatus.cfg.board
        self._clearance = b.tube_inner_radius_m - b.peg_radius_m + 0.0005
        self._grip_open = apparatus.cfg.grasp.release_rad
        self._seat_tilt = np.deg2rad(self.cfg.seat_tilt_deg)
        self.state = TaskState()
        self._loose_since: Optional[float] = None
        self._held = False
        #: the predicate that ends each segment
        self._advance = {
            0: self.near_tube,
            1: self.lifted,
            2: lambda: self.over(self.target),
            3: lambda: self.released_on(self.target),
            4: self.at_centre,
            5: self.near_tube,
            6: self.lifted,
            7: lambda: self.over(self.origin),
            8: lambda: self.released_on(self.origin),
        }

    # --- predicates ---------------------------------------------------------------------------
    def seated_on(self, peg: PegRef) -> bool:
        ap = self.ap
        if ap.grasped:
            return False
        c = ap.tube_position
        horiz = np.hypot(c[0] - peg.position[0], c[1] - peg.position[1])
        return (horiz <= self._clearance
                and ap.tube_tilt() <= self._seat_tilt
                and ap.tube_bottom_height() <= self.cfg.seat_height_m)

    def seated_anywhere(self) -> bool:
        return any(self.seated_on(p) for side in self.ap.pegs.values() for p in side)

    def near_tube(self) -> bool:
        return self.ap.grasp_distance() <= self.cfg.grasp_zone_m

    def lifted(self) -> bool:
        return self.ap.grasped and self.ap.tube_bottom_height() >= self.cfg.lift_m

    def over(self, peg: PegRef) -> bool:
        c = self.ap.tube_position
        return self.ap.grasped and np.hypot(c[0] - peg.position[0],
                                            c[1] - peg.position[1]) <= self.cfg.place_zone_m

    def released_on(self, peg: PegRef) -> bool:
        return self.seated_on(peg) and self.ap.grip >= self._grip_open

    def at_centre(self) -> bool:
        return norm(self.ap.tip_position - self.ap.view_centre) <= self.cfg.return_radius_m

    def tube_lost(self) -> bool:
        c = self.ap.tube_position
        return c[2] < -0.02 or abs(c[0]) > 0.13 or abs(c[1]) > 0.10

    # --- update -------------------------------------------------------------------------------
    def update(self, t: float) -> list[str]:
        """Advance the ground truth after a control step; returns event names."""
        s = self.state
        if s.done or s.failed:
            return []
        events: list[str] = []
        if self.tube_lost():
            s.failed = "tube_lost"
            return ["tube_lost"]
        seg = s.segment
        # drops: a tube that was held and is now neither held nor seated on any peg
        if self.ap.grasped:
            self._held = True
        if (self._held and seg in CARRY_SEGMENTS and not self.ap.grasped
                and not self.seated_anywhere()):
            if self._loose_since is None:
                self._loose_since = t
            elif t - self._loose_since >= self.cfg.drop_time_s:
                s.drops += 1
                self._loose_since = None
                self._held = False
                events.append("drop")
                if self.cfg.drop_policy == "fail":
                    s.failed = "dropped"
                    return events
                self._goto(t, REACH_FOR[seg])
                return events
        else:
            self._loose_since = None
        if self._advance[seg]():
            if seg == 8:
                s.done = True
                s.transitions.append((t, 8, -1))
                events.append("task_complete")
            else:
                self._goto(t, seg + 1)
                events.append(f"segment_{seg + 1}")
        return events

    def _goto(self, t: float, seg: int) -> None:
        self.state.transitions.append((t, self.state.segment, seg))
        self.state.segment = seg

    # --- termination --------------------------------------------------------------------------
    def termination(self, t: float, rcm_error: float) -> Optional[Outcome]:
        """How the trial ends after a control step, or None while it goes on.

        Parameters
        ----------
        t : float
            Simulated time after the step, s.
        rcm_error : float
            The shaft's distance from the trocar point after the step, m.

        Returns
        -------
        Outcome or None
        """
        s = self.state
        if s.done:
            return SUCCESS
        if s.failed:
            return Outcome("failed", s.failed)
        if rcm_error > self.cfg.rcm_fail_m:
            return Outcome("failed", "rcm_violation")
        if t >= self.cfg.timeout_s:
            return Outcome("failed", "timeout")
        return None

    @staticmethod
    def unstable_physics() -> Outcome:
        """The outcome of a trial whose physics diverged."""
        return Outcome("failed", "unstable_physics")
