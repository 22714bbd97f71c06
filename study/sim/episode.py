"""One trial: operator input -> controller (RCM IK, assistance override) -> physics -> recorder.

:func:`run_episode` plays a trial of the apparatus with an operator and, in assisted trials, an
online segmenter whose predictions drive the assistance after a simulated delay (so compute time
never gives the assistance a head start). It returns a :class:`study.sim.result.TrialResult`;
writing it is the trial-file module's job (``study.trialfile.write_trial``).

The pieces: :class:`study.sim.environment.TrialEnvironment` (the loop),
:class:`study.sim.task.PickAndPlaceTask` (ground truth and termination),
:class:`study.sim.segment_feed.SegmentFeed` (the segment the assistance acts on),
:class:`study.sim.recorder.TrialRecorder` (arrays and events) and
:class:`study.sim.pacing.WallClock` (wall time; with ``apparatus.realtime`` the loop is paced to
the wall clock, a person's trials, and stretches that fell below real time are flagged).
"""
from __future__ import annotations

from typing import Callable, Optional

from contracts.interfaces import OnlineSegmenter, Operator
from study.sim.apparatus import Apparatus
from study.sim.config import AssistanceConfig
from study.sim.environment import TrialEnvironment
from study.sim.recorder import EVENT_NAMES
from study.sim.result import TrialResult
from study.sim.spec import AbortTrial, TrialSpec

__all__ = ["run_episode", "TrialSpec", "AbortTrial", "TrialResult", "EVENT_NAMES"]


def run_episode(apparatus: Apparatus, spec: TrialSpec, operator: Operator,
                assistance_cfg: AssistanceConfig,
                segmenter: Optional[OnlineSegmenter] = None,
                on_step: Optional[Callable[[float, dict], None]] = None) -> TrialResult:
    """Run one trial to success, failure or abort; return its result.

    Parameters
    ----------
    apparatus : Apparatus
        The simulated station; reset for the trial.
    spec : TrialSpec
        Pegs, the operator's seed, condition and place in the session.
    operator : Operator
        Who commands the tool; it may raise :class:`AbortTrial` (or Ctrl-C) to abort.
    assistance_cfg : AssistanceConfig
        The assistance; ``mode: none`` for an unassisted trial.
    segmenter : OnlineSegmenter, optional
        Drives the assistance when ``assistance_cfg.source`` is ``segmenter`` (required then).
    on_step : callable, optional
        ``on_step(t, info)`` after every control step, with ``info``: ``segment`` (the true
        segment id), ``assist`` (whether the assistance shows as active), ``predicted`` (the
        segment the assistance acts on, -1 when none drives it) and ``first_motion_t`` (when the
        completion-time clock started, None before the first motion). Only the session's
        observers read it; the operator never does.

    Returns
    -------
    TrialResult
        Outcome, times, measures and arrays; ``.manifest`` is the trial file's manifest.

    Raises
    ------
    ValueError
        An assisted trial driven by a segmenter without one.
    """
    return TrialEnvironment(apparatus, spec, operator, assistance_cfg, segmenter=segmenter,
                            on_step=on_step).run()
