"""Who plays a session's trials: the simulator for a synthetic participant, the station for a
person.

The session runner (``study.session.runner``) owns the records: it enrols, plans, records each
trial's start, writes its file and commits its row. What happens between a trial's start and its
end is a :class:`TrialPlayer`'s job: :class:`SimulatedTrials` runs the episode headless with the
synthetic operator, :class:`StationTrials` runs it in the participant's window with the ready and
trial-complete screens. The runner takes any object with the same two methods, which is how its
tests drive a whole session without the simulator; the session's screens between trials
(:meth:`StationTrials.show_instructions`, ``show_rest``, ``show_questionnaire``, ``show_end``)
are no-ops in :class:`SimulatedTrials`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Optional, Protocol

from study.session.conditions import assistance_for
from study.session.experimenter_view import ExperimenterView
from study.sim.config import AssistanceConfig
from study.sim.result import TrialResult
from study.sim.spec import TrialSpec as EpisodeSpec


@dataclass(frozen=True)
class TrialToPlay:
    """One planned trial as a player receives it.

    Attributes
    ----------
    episode : study.sim.spec.TrialSpec
        Pegs, the operator's seed, the condition and the trial's place in the session.
    assistance : AssistanceConfig
        The condition's assistance (``mode: none`` for an unassisted trial).
    segmenter : OnlineSegmenter or None
        Drives the assistance when the condition's assistance reads the segmenter.
    seq, n_trials : int
        The trial's place in the session (trial ``seq`` of ``n_trials``).
    phase : str
        ``familiarisation`` or ``test``.
    """

    episode: EpisodeSpec
    assistance: AssistanceConfig
    segmenter: Any
    seq: int
    n_trials: int
    phase: str


class TrialPlayer(Protocol):
    """Plays the trials of one session."""

    def play(self, trial: TrialToPlay) -> tuple[TrialResult, bool]:
        """Run one trial to its end. Returns its result (an aborted attempt included) and whether
        the session goes on (False when the experimenter stopped it)."""

    def close(self) -> None:
        """Release what the player holds (the simulator, the window)."""

    def show_instructions(self, phase: str) -> bool:
        """Before the first trial of a phase: the welcome (first time only) and the phase's
        instructions, until the participant is ready. Returns whether the session goes on."""
        return True

    def show_rest(self, seconds: float) -> bool:
        """A rest of ``seconds`` with its countdown, returning when it is over. Returns whether
        the session goes on."""
        return True

    def show_questionnaire(self, block: int) -> None:
        """While block ``block``'s NASA-TLX form is taken at the experimenter's prompt: show
        "please fill in the questionnaire" (returns at once)."""

    def show_end(self) -> None:
        """The session is over: the end screen."""


def trial_to_play(spec, participant_id: str, assistance_cfg: AssistanceConfig,
                  segmenter) -> TrialToPlay:
    """The player's view of the trial the store has just started (``StudyStore.begin_trial``).

    Parameters
    ----------
    spec : study.storage.records.StartedTrial
        The started trial: block, trial, attempt, pegs, seed, condition, place in the session.
    participant_id : str
        The participant's pseudonymous ID.
    assistance_cfg : AssistanceConfig
        The study's assisted mode; the condition decides what of it applies.
    segmenter : OnlineSegmenter or None
        The study's online segmenter (only passed on where the condition reads it).

    Returns
    -------
    TrialToPlay
    """
    assist = assistance_for(spec.condition, assistance_cfg)
    episode = EpisodeSpec(trial_id=spec.trial_id,
                          origin=spec.peg_from, target=spec.peg_to, seed=spec.seed,
                          condition=spec.condition, trial_index=spec.seq - 1,
                          extra={"participant": participant_id, "block": spec.block,
                                 "phase": spec.phase, "attempt": spec.attempt})
    return TrialToPlay(episode=episode, assistance=assist,
                       segmenter=segmenter if assist.source == "segmenter" else None,
                       seq=spec.seq, n_trials=spec.n_trials, phase=spec.phase)


class SimulatedTrials:
    """Trials of a synthetic participant: the episode runs headless, as fast as it can.

    Parameters
    ----------
    apparatus_cfg : ApparatusConfig
    operator_cfg : SyntheticOperatorConfig
        With the participant's skill already applied.
    """

    def __init__(self, apparatus_cfg, operator_cfg) -> None:
        from study.sim.apparatus import Apparatus

        self.apparatus = Apparatus(apparatus_cfg)
        self.operator_cfg = operator_cfg

    def play(self, trial: TrialToPlay) -> tuple[TrialResult, bool]:
        from study.operators import make_operator
        from study.sim.episode import run_episode

        ep = trial.episode
        operator = make_operator(self.operator_cfg, self.apparatus, ep.origin, ep.target)
        return run_episode(self.apparatus, ep, operator, trial.assistance,
                           segmenter=trial.segmenter), True

    # a synthetic participant needs no screens
    def show_instructions(self, phase: str) -> bool:
        return True

    def show_rest(self, seconds: float) -> bool:
        return True

    def show_questionnaire(self, block: int) -> None:
        return None

    def show_end(self) -> None:
        return None

    def close(self) -> None:
        self.apparatus.close()


def _both(first, second):
    """One step callback calling two."""
    def on_step(t, info):
        first(t, info)
        second(t, info)
    return on_step


class StationTrials:
    """Trials of a person at the station: the ready screen, "trial k of n", the trial in the
    participant's window paced to real time, the trial-complete screen. The segmenter runs in its
    own thread, so its real latency is the assistance's delay (none is added). The experimenter's
    live view of each trial goes to ``out`` (a terminal panel, plain lines elsewhere).

    Parameters
    ----------
    apparatus_cfg : ApparatusConfig
    operator_cfg : a device operator's config (keyboard, gamepad, network)
    out : file
        Where the experimenter's live view goes.
    experimenter_view : bool
        Show the live view.
    protocol : ProtocolConfig, optional
        The study's protocol: the participant's texts (``instructions``) and whether the
        assistance's state is shown (``show_assistance_state``); the defaults without it.
    rehearsal : RehearsalParticipant, optional
        A scripted participant who presses the keys (``study run ... rehearse=true``): every
        screen, trial and on-screen form as at a real session, its keys posted into the window.
    wall_clock : bool
        Trials paced to the wall clock (a person's always are); False only with ``rehearsal``
        (``rehearse_realtime=false``): the trials run as fast as the simulator.

    Raises
    ------
    UserError
        No screen for the participant's window (checked here, before the session asks or records
        anything).
    """

    def __init__(self, apparatus_cfg, operator_cfg, *, out, experimenter_view: bool = True,
                 protocol=None, rehearsal=None, wall_clock: bool = True) -> None:
        from study.sim.apparatus import Apparatus
        from study.station import require_display

        if not wall_clock and rehearsal is None:
            raise ValueError("a person's trials run on the wall clock: wall_clock=False is "
                             "for a rehearsal's scripted participant")
        require_display(operator_cfg.kind)
        self.wall_clock = wall_clock
        self.apparatus = Apparatus(apparatus_cfg if wall_clock
                                   else replace(apparatus_cfg, realtime=False))
        self.operator_cfg = operator_cfg
        self.out = out
        self.experimenter_view = experimenter_view
        self.instructions = getattr(protocol, "instructions", None)
        self.show_assistance_state = bool(getattr(protocol, "show_assistance_state", False))
        self.rehearsal = rehearsal
        self._welcomed = False

    def station(self):
        """The participant's window (the process's one), with this study's texts."""
        from study.station.window import shared_station

        st = shared_station(self.operator_cfg)
        if getattr(st, "_instructions_of", None) is not self:
            st.set_instructions(self.instructions)
            st._instructions_of = self
        st.show_assistance_state = self.show_assistance_state
        st.experimenter = self._note
        st.autopilot = self.rehearsal
        return st

    def _note(self, line: str) -> None:
        view = getattr(self, "_view", None)
        if view is not None:
            view.note(line)
        else:
            self.out.write(f"  [station] {line}\n")
            self.out.flush()

    def show_instructions(self, phase: str) -> bool:
        st = self.station()
        if not self.operator_cfg.window.instruction_screens:   # shown, not waited on
            st.show_phase_screen("instructions", phase=phase)
            self._welcomed = True
            return True
        go_on = st.instructions_screens(phase, welcome=not self._welcomed)
        self._welcomed = True
        return go_on

    def show_rest(self, seconds: float) -> bool:
        if seconds <= 0:
            return True
        return self.station().rest_screen(seconds)

    def show_questionnaire(self, block: int) -> None:
        self.station().questionnaire_screen(block)
        self._note(f"the participant's window asks for the questionnaire (block {block})")

    def show_end(self) -> None:
        self.station().end_screen()

    def play(self, trial: TrialToPlay) -> tuple[TrialResult, bool]:
        from study.operators import make_operator
        from study.station.session import run_station_trial

        ep = trial.episode
        st = self.station()
        operator = make_operator(self.operator_cfg, self.apparatus, ep.origin, ep.target,
                                 wall_clock=self.wall_clock)
        assist = trial.assistance
        if trial.segmenter is not None:
            assist = replace(assist, prediction_delay_s=0.0)
        view = ExperimenterView(self.out) if self.experimenter_view else None
        self._view = view
        if view is not None:
            view.keys = (f"{st.key_names('pause')}: pause / resume, {st.key_names('abort')} "
                         f"twice: abort the trial")
            view.begin(f"{ep.extra['participant']} trial {trial.seq} of {trial.n_trials} "
                       f"({trial.phase}, {ep.condition})")
        on_step = None if view is None else view.on_step
        release = None
        if self.rehearsal is not None:   # the scripted participant's keys, step by step
            drive, release = self.rehearsal.trial_driver(self.apparatus, st, self.operator_cfg,
                                                         ep.origin, ep.target)
            on_step = drive if view is None else _both(view.on_step, drive)
        record: Optional[TrialResult] = None
        try:
            record, go_on = run_station_trial(
                self.apparatus, ep, operator, assist, trial.segmenter, k=trial.seq,
                n=trial.n_trials, on_step=on_step, phase=trial.phase)
        finally:
            if release is not None:
                release()
            self._view = None
            if view is not None:
                o = None if record is None else record.outcome
                view.end("stopped" if o is None else f"{o.kind} ({o.reason})")
        return record, go_on

    def window(self):
        """The participant's window (the process's station window, the one the trials use;
        opened here when no trial has run yet, as on a resume that takes a form first): where
        :func:`study.station.tlx_screen.take_form_on_screen` shows the NASA-TLX."""
        from study.station import shared_station

        return shared_station(self.operator_cfg)

    def close(self) -> None:
        self.apparatus.close()
