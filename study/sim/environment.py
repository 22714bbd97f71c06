"""One trial as an environment: :meth:`TrialEnvironment.reset`, then
:meth:`TrialEnvironment.step` until the task ends the trial.

A control step: the operator perceives (the tool, the tube and, when wanted, the latest endoscope
frame, rendered at ``apparatus.frames.hz`` whenever someone needs frames) -> the operator's command
-> the assistance's orientation override, from the segment in effect (:mod:`.segment_feed`) ->
physics -> the task's update of the ground truth -> the recorder. After each step the task decides
whether the trial is over (:meth:`study.sim.task.PickAndPlaceTask.termination`); the operator may
abort it (:class:`study.sim.spec.AbortTrial`, Ctrl-C).
"""
from __future__ import annotations

import platform
from dataclasses import asdict
from typing import Callable, Optional

import numpy as np

from contracts.interfaces import Command, OnlineSegmenter, Operator, Perception
from contracts.outcomes import Outcome
from study.sim.apparatus import Apparatus, UnstablePhysics
from study.sim.assistance import Assistance
from study.sim.config import AssistanceConfig
from study.sim.pacing import WallClock
from study.sim.recorder import TrialRecorder
from study.sim.result import TrialResult
from study.sim.segment_feed import SegmentFeed
from study.sim.spec import AbortTrial, TrialSpec
from study.sim.task import PickAndPlaceTask

StepObserver = Callable[[float, dict], None]


class TrialEnvironment:
    """The apparatus, the operator, the assistance and the task of one trial.

    Parameters
    ----------
    apparatus : Apparatus
        The simulated station (reset by :meth:`reset`).
    spec : TrialSpec
        Pegs, seed, condition and place in the session.
    operator : Operator
        Who commands the tool.
    assistance_cfg : AssistanceConfig
        The assistance (``mode: none`` for an unassisted trial).
    segmenter : OnlineSegmenter, optional
        Drives the assistance when ``assistance_cfg.source`` is ``segmenter``.
    on_step : callable, optional
        ``on_step(t, info)`` after every control step (see :func:`study.sim.episode.run_episode`).
    """

    def __init__(self, apparatus: Apparatus, spec: TrialSpec, operator: Operator,
                 assistance_cfg: AssistanceConfig,
                 segmenter: Optional[OnlineSegmenter] = None,
                 on_step: Optional[StepObserver] = None) -> None:
        self.ap = apparatus
        self.spec = spec
        self.operator = operator
        self.assistance_cfg = assistance_cfg
        self.segmenter = segmenter
        self.on_step = on_step
        self.frames_cfg = apparatus.cfg.frames
        self.wants_frames = bool(getattr(operator, "wants_frames", False))

    # --- lifecycle ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Set up a new trial: apparatus, task, assistance, segment feed, operator, recorder."""
        ap, spec, fc = self.ap, self.spec, self.frames_cfg
        ap.reset(ap.pegs["left"][spec.origin])
        self.origin, self.target = ap.pegs["left"][spec.origin], ap.pegs["right"][spec.target]
        self.task = PickAndPlaceTask(ap, self.origin, self.target)
        self.assist = Assistance(self.assistance_cfg, self.origin, self.target, ap.view_centre,
                                 ap.dt)
        self.feed = SegmentFeed(self.assistance_cfg, self.segmenter,
                                lambda: self.task.state.segment)
        self.feed.reset()
        self.operator.reset(spec.trial_index, np.random.default_rng(spec.seed))
        self.need_frames = fc.enabled or self.wants_frames or self.feed.reads_frames
        self.frame_period = 1.0 / fc.hz
        self.next_frame_t = 0.0
        self.frame: Optional[np.ndarray] = None
        self.recorder = TrialRecorder(fc.enabled, (fc.height, fc.width))
        self.t_first: Optional[float] = None
        self.shown = False
        self.clock = WallClock(ap.cfg.realtime, ap.dt)
        self.clock.start()

    def run(self) -> TrialResult:
        """Reset, step until the trial ends, and return its result.

        Returns
        -------
        TrialResult
        """
        self.reset()
        outcome: Optional[Outcome] = None
        try:
            while outcome is None:
                outcome = self.step()
        except UnstablePhysics:
            outcome = self.task.unstable_physics()
        except AbortTrial as exc:
            outcome = Outcome("aborted", exc.reason)
        except KeyboardInterrupt:
            outcome = Outcome("aborted", "interrupted")
        return self.result(outcome)

    # --- one control step ---------------------------------------------------------------------
    def step(self) -> Optional[Outcome]:
        """Run one control step.

        Returns
        -------
        Outcome or None
            How the trial ended, None while it goes on.

        Raises
        ------
        UnstablePhysics, AbortTrial, KeyboardInterrupt
            Passed on to :meth:`run`, which records them as the outcome.
        """
        ap, rec, task = self.ap, self.recorder, self.task
        t = ap.time
        perception = self._perceive(t)
        cmd: Command = self.operator.act(perception)
        if self.t_first is None and cmd.is_motion():
            self.t_first = t
            rec.event(t, "first_motion")
        predicted, override = self._assist(t, cmd)
        for name in ap.step(cmd.linear_velocity, cmd.angular_velocity, cmd.grip, override):
            rec.event(ap.time, name)
        for name in task.update(ap.time):
            rec.event(ap.time, name)
        kin, label, rcm = ap.kinematics(), task.state.segment, ap.rcm_error()
        rec.step(ap.time, kin, label, rcm, ap.tip_error(), override is not None, predicted)
        if self.on_step is not None:
            self.on_step(ap.time, {"segment": task.state.segment, "assist": self.shown,
                                   "predicted": predicted, "first_motion_t": self.t_first})
        self.clock.pace(ap.time)
        return task.termination(ap.time, rcm)

    def _perceive(self, t: float) -> Perception:
        """Render (and record, and feed the online segmenter) a frame when one is due; what the
        operator perceives now."""
        ap, fc = self.ap, self.frames_cfg
        if self.need_frames and t + 1e-9 >= self.next_frame_t:
            self.frame = ap.render(fc.width, fc.height)
            self.next_frame_t += self.frame_period
            kin = ap.kinematics()
            label = self.task.state.segment
            if self.feed.reads_frames:
                predicted, timings = self.feed.read_frame(self.frame, kin, t)
                self.recorder.frame(t, label, kin, self.frame, predicted, timings)
            else:
                self.recorder.frame(t, label, kin, self.frame)
        self.feed.observe_truth(t)
        return Perception(
            t=t, tool_position=ap.tip_position, tool_rotation=ap.tip_rotation, grip=ap.grip,
            tube_position=ap.tube_position, tube_rotation=ap.tube_rotation,
            frame=self.frame if self.wants_frames else None)

    def _assist(self, t: float, cmd: Command) -> tuple[int, Optional[np.ndarray]]:
        """The segment in effect and the assistance's orientation override (None: the
        operator's); logs the assistance engaging and releasing as shown."""
        predicted = self.feed.at(t)
        override, shown = self.assist.step(predicted, self.ap.R_des, cmd.angular_velocity) \
            if predicted >= 0 else (None, False)
        if shown and not self.shown:
            self.recorder.event(t, "assist_engaged")
        elif self.shown and not shown:
            self.recorder.event(t, "assist_released")
        self.shown = shown
        return predicted, override

    # --- the end ------------------------------------------------------------------------------
    def result(self, outcome: Outcome) -> TrialResult:
        """The trial's result once it has ended with ``outcome``.

        Parameters
        ----------
        outcome : Outcome

        Returns
        -------
        TrialResult
        """
        wall = self.clock.elapsed()
        ap, spec, fc, state = self.ap, self.spec, self.frames_cfg, self.task.state
        cfg = ap.cfg
        t_end = ap.time
        arrays = self.recorder.arrays()
        stepped = self.recorder.n_steps > 0
        return TrialResult(
            trial_id=spec.trial_id, seed=int(spec.seed), condition=spec.condition,
            trial_index=int(spec.trial_index), origin=int(spec.origin), target=int(spec.target),
            origin_xy=tuple(self.origin.position[:2].tolist()),
            target_xy=tuple(self.target.position[:2].tolist()),
            outcome=outcome,
            completion_time_s=(t_end - self.t_first) if (outcome.is_success and
                                                         self.t_first is not None) else None,
            t_first_motion_s=self.t_first, duration_s=t_end, wall_time_s=wall,
            realtime_factor=(t_end / wall) if wall > 0 else None,
            paced_realtime=bool(cfg.realtime),
            below_realtime_stretches_s=self.clock.below_realtime,
            rcm_error_max_m=float(np.max(arrays["rcm_error"])) if stepped else None,
            tip_error_max_m=float(np.max(arrays["tip_error"])) if stepped else None,
            drops=state.drops, grasp_attempts=ap.grasp_attempts,
            grasp_failures=ap.failed_grasps, grasp_log=list(ap.grasp_log),
            operator_stats=dict(getattr(self.operator, "stats", {})),
            assistance=asdict(self.assistance_cfg),
            segment_transitions=[list(x) for x in state.transitions],
            kinematics_hz=cfg.control_hz, frames_hz=fc.hz if fc.enabled else None,
            physics_hz=1.0 / cfg.timestep,
            frame_size=(fc.height, fc.width) if fc.enabled else None,
            software={"python": platform.python_version()}, extra=spec.extra, arrays=arrays)
