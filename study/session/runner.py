"""``study run``: a participant's session, trial by trial, crash-safe.

The flow: enrol the participant (pseudonymous ID, the protocol's metadata fields, informed
consent; synthetic participants without prompts), derive the session plan (counterbalanced block
order, shared peg pairs and seeds) and store it before the first trial, then for each planned
trial: record its start, run it, write and sync its trial file, commit its row. A session
interrupted anywhere loses at most the trial in progress: ``resume=true`` records that attempt as
aborted and runs it again with the same seed, then continues at the next unfinished trial.
After a block with a NASA-TLX form the form is taken: for a person at the prompt, for a synthetic
participant from the documented response model (marked as model output).
"""
from __future__ import annotations

import re
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
from omegaconf import MISSING

from contracts.errors import require, require_finite_range
from contracts.files import model_file
from contracts.outcomes import Outcome
from study.errors import UserError
from study.faults import kill_point
from study.protocol.participants import enrol
from study.protocol.schema import ProtocolConfig, with_schema_defaults
from study.session.conditions import needs_segmenter
from study.session.lock import SessionLock
from study.session.trials import (SimulatedTrials, StationTrials, TrialPlayer,
                                  trial_to_play)
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.storage.config import StorageConfig, check_study_name
from study.session.model_forms import model_form


@dataclass
class RunConfig:
    """``study run study=NAME participant=ID``."""

    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: str = MISSING
    #: The participant's pseudonymous ID (e.g. P01).
    participant: str = MISSING
    protocol: ProtocolConfig = MISSING
    apparatus: ApparatusConfig = MISSING
    operator: Any = MISSING
    assistance: AssistanceConfig = MISSING
    storage: StorageConfig = MISSING
    #: Counterbalancing index; default: the number in the ID minus one (P01 -> 0, P02 -> 1).
    participant_index: Optional[int] = None
    #: The study's seed: plans, synthetic skills and TLX model variation derive from it.
    seed: int = 0
    #: Segmenter model file; default ``<storage.root>/<study>/segmenter.pt`` (``study fit``).
    model: str = ""
    #: Continue an interrupted session: the attempt in progress is recorded as aborted and run
    #: again with the same seed.
    resume: bool = False
    #: Start another session for a participant who has finished one.
    new_session: bool = False
    #: Take a session over from an owner whose heartbeat stopped but who cannot be shown gone
    #: (another host, or a live pid): only when that process is known to be dead or stopped.
    takeover: bool = False
    #: ``confirmed`` records that the experimenter confirmed informed consent on the command line.
    consent: str = ""
    #: The protocol's participant fields, e.g. ``metadata.age_band=18-24``.
    metadata: dict = field(default_factory=dict)
    #: Synthetic participants: SD of the log skill across participants.
    skill_sd: float = 0.2
    #: Print a line per trial.
    verbose: bool = True
    #: For a person: the experimenter's live view of the trial in the terminal (never shown in
    #: the participant's window).
    experimenter_view: bool = True
    #: Read the experimenter's answers (consent, participant fields, NASA-TLX at the prompt)
    #: from a pipe or file instead of a terminal, as ``study tlx`` does (a rehearsal, a script).
    allow_piped_input: bool = False
    #: Rehearse a person's session: a scripted participant presses the keys in the real window
    #: (screens, trials, the on-screen NASA-TLX), with ``operator=keyboard``. Its records go to
    #: the study ``<study>-rehearsal``, never to the study itself; assisted trials use the
    #: study's own segmenter model.
    rehearse: bool = False
    #: In a rehearsal: how long each waiting screen stays up before the scripted participant
    #: goes on, s, [0, 60] (its form keys come at a tenth of it).
    rehearse_pace_s: float = 1.0
    #: In a rehearsal: run its trials on the wall clock as a person's are (true), or as fast as
    #: the simulator (false: the whole session's screens, trials and records in seconds).
    rehearse_realtime: bool = True

    def __post_init__(self) -> None:
        check_study_name(self.study)
        require(bool(self.participant), "participant", self.participant,
                 "required: participant=ID (a pseudonym such as P01)")
        if isinstance(self.protocol, ProtocolConfig):   # the ID names files: checked first
            from contracts.errors import ConfigError
            from study.protocol.participants import check_participant_id

            try:
                check_participant_id(self.participant, self.protocol.participant_id_pattern)
            except UserError as exc:
                raise ConfigError(str(exc)) from None
        if self.participant_index is not None:
            require_finite_range("participant_index", self.participant_index, 0, 99999)
        # the plan's seeds are seed + 1000 x (session - 1) + ...: bounded well inside 2**32
        require_finite_range("seed", self.seed, 0, 2**31 - 1)
        require(self.consent in ("", "confirmed"), "consent", self.consent,
                 "allowed: confirmed (the experimenter confirmed informed consent)")
        require(0 <= self.skill_sd <= 1, "skill_sd", self.skill_sd, "must be in [0, 1]")
        require_finite_range("rehearse_pace_s", self.rehearse_pace_s, 0, 60, unit="s")
        require(self.rehearse or self.rehearse_realtime, "rehearse_realtime",
                self.rehearse_realtime, "a person's trials run on the wall clock; only a "
                "rehearsal's scripted participant (rehearse=true) can run them faster")
        if self.rehearse:
            kind = getattr(self.operator, "kind", "")
            require(kind == "keyboard", "rehearse", self.rehearse,
                    f"a rehearsal's scripted participant presses keys: use it with "
                    f"operator=keyboard (not operator={kind})")
            require(len(rehearsal_study(self.study)) <= 64, "study", self.study,
                    f"too long for its rehearsal study {rehearsal_study(self.study)!r} "
                    f"(at most 64 characters)")

    @property
    def synthetic(self) -> bool:
        return getattr(self.operator, "kind", "") == "synthetic"


def rehearsal_study(study: str) -> str:
    """The study a rehearsal of ``study`` records into: ``<study>-rehearsal``."""
    return f"{study}-rehearsal"


def rehearsal_config(cfg: RunConfig) -> RunConfig:
    """A rehearsal's config: its records in :func:`rehearsal_study`, the study's own model."""
    return replace(cfg, study=rehearsal_study(cfg.study), model=cfg.model or str(model_path(cfg)),
                   rehearse=False, rehearse_realtime=True)   # the player has its pace and clock


def default_index(participant: str) -> int:
    m = re.search(r"(\d+)$", participant)
    if not m:
        raise UserError(f"participant={participant!r}: no number at its end to derive the "
                        f"counterbalancing index from; pass participant_index=K")
    return max(0, int(m.group(1)) - 1)


def model_path(cfg) -> Path:
    return model_file(cfg.storage.root, cfg.study, cfg.model)


def load_online_segmenter(path: Path):
    """The study's fitted segmenter as an online predictor, or one clear line on how to make it."""
    from segmenter import ModelFileError, SegmenterError, load_model

    if not path.exists():
        raise UserError(f"no segmenter model at {path}: assisted trials need one; train it with "
                        f"'study fit study=NAME demos=DIR' (demonstrations from 'study demos'), "
                        f"or deploy an evaluated one with 'study evaluate ... deploy=true'")
    try:
        model = load_model(path)
    except (ModelFileError, SegmenterError) as exc:
        raise UserError(f"{path}: {exc}; retrain it with 'study fit'") from None
    import torch

    torch.set_num_threads(1)      # one participant per worker: one thread for the segmenter
    return model.online()


def synthetic_skill(study_seed: int, index: int, sd: float) -> float:
    rng = np.random.default_rng([study_seed, index, 7])
    return float(np.clip(np.exp(rng.normal(0.0, sd)), 0.3, 3.0))


def run_participant(cfg: RunConfig, *, ask=input, out=None,
                    ensure_prompt_possible: Optional[Callable[[], None]] = None,
                    player: Optional[Callable[..., TrialPlayer]] = None) -> dict:
    """Run (or resume) one participant's session.

    Parameters
    ----------
    cfg : RunConfig
    ask : callable
        ``ask(prompt) -> str``, the experimenter's answers (consent, metadata, NASA-TLX).
    out : file, optional
        Where progress and prompts go (default stdout).
    ensure_prompt_possible : callable, optional
        Called before the first prompt; raises when nobody can answer (the CLI refuses inside a
        multirun job or without a terminal). Default: no check.
    player : callable, optional
        ``player(cfg, participant, out) -> TrialPlayer``, who plays the trials (default
        :func:`default_player`: the simulator for a synthetic participant, the station for a
        person). The runner records every trial a player returns exactly as it records the
        simulator's.

    Returns
    -------
    dict
        ``participant``, ``session``, ``trials_run`` (and ``stopped`` when it stopped early).
    """
    ensure = ensure_prompt_possible or (lambda: None)
    from study.protocol import check_participant_id, make_plan, plan_lines, plan_rng
    from study.storage import DB_NAME, StudyStore

    # the ID names files (the lock, the trial files): checked before anything is opened
    check_participant_id(cfg.participant, cfg.protocol.participant_id_pattern)
    out = out or sys.stdout
    say = (lambda s: print(s, file=out, flush=True)) if cfg.verbose else (lambda s: None)
    make_player = player or default_player
    if cfg.rehearse:
        if player is None:
            make_player = partial(default_player, rehearse_pace_s=cfg.rehearse_pace_s,
                                  rehearse_realtime=cfg.rehearse_realtime)
        cfg = rehearsal_config(cfg)
        say(f"rehearsal: a scripted participant presses the keys in the window; its records go "
            f"to study {cfg.study}")
    index = cfg.participant_index if cfg.participant_index is not None else \
        default_index(cfg.participant)
    if cfg.resume and not (Path(cfg.storage.root) / cfg.study / DB_NAME).is_file():
        raise UserError(f"participant {cfg.participant} has no session to resume in study "
                        f"{cfg.study} (never enrolled); the study has no records under "
                        f"{cfg.storage.root} yet: run without resume=true to enrol them")
    if not cfg.synthetic and player is None:
        # a person's session: fail before anything is asked or recorded when no screen opens
        from study.station import require_display

        require_display(cfg.operator.kind)
    _require_study_protocol(cfg)
    conditions = sorted({b.condition for b in cfg.protocol.blocks})
    segmenter = None
    if needs_segmenter(conditions):
        segmenter = load_online_segmenter(model_path(cfg))   # fail before anything is recorded
    store = StudyStore.from_config(cfg.storage, cfg.study, create=not cfg.resume)
    lock = SessionLock(store.folder, cfg.participant)
    heartbeat = None
    session = None
    try:
        p = store.get_participant(cfg.participant)
        if p is None and cfg.resume:
            raise UserError(f"participant {cfg.participant} has no session to resume in study "
                            f"{cfg.study} (never enrolled); run without resume=true to enrol "
                            f"them")
        lock.acquire()   # one owner per participant's session, released when this process ends
        p = store.get_participant(cfg.participant)
        if p is None:
            p = enrol(store, cfg.participant, index=index, protocol=cfg.protocol,
                      synthetic=cfg.synthetic, metadata=cfg.metadata,
                      consent_confirmed=cfg.consent == "confirmed", ask=ask, out=out,
                      ensure_prompt_possible=ensure)
        elif p.index != index and cfg.participant_index is not None:
            raise UserError(f"participant {cfg.participant} was enrolled with index {p.index}, "
                            f"not {index}")
        session = store.latest_session(cfg.participant)
        if session is not None and session.status == "running":
            if not cfg.resume:
                raise UserError(f"participant {cfg.participant} has session {session.number} in "
                                f"progress; pass resume=true to continue it")
            store.claim_session(session.id, takeover=cfg.takeover)
            heartbeat = _heartbeat(store, session.id)
            _resume(store, session, cfg, say)
        elif session is not None and not cfg.new_session:
            raise UserError(f"participant {cfg.participant} has already finished session "
                            f"{session.number}; pass new_session=true to start another")
        else:
            number = 1 if session is None else session.number + 1
            plan = make_plan(cfg.protocol, p.index, plan_rng(cfg.seed + 1000 * (number - 1),
                                                            p.index),
                             participant=cfg.participant, study_seed=cfg.seed)
            session = store.start_session(cfg.participant, plan,
                                          config=_snapshot(cfg), code_version=None)
            store.claim_session(session.id)
            heartbeat = _heartbeat(store, session.id)
            kill_point("session_stored")
            store.checkpoint()   # the enrolment and the plan in the database file itself
            say(f"{cfg.study}: {cfg.participant} session {session.number}, "
                f"{plan['n_trials']} trials")
            for line in plan_lines(plan):
                say("  " + line)
        run = SessionRun(store, session.id, cfg, p, ask=ask, out=out, say=say,
                         ensure_prompt_possible=ensure)
        return _run_trials(run, segmenter, make_player)
    finally:
        if heartbeat is not None:
            heartbeat.stop()
        if session is not None:
            try:
                store.release_session(session.id)
            except Exception:  # noqa: BLE001 - a full disk: the owner's pid is gone anyway
                pass
        lock.release()
        store.close()


def _heartbeat(store, session_id: int):
    from study.session.heartbeat import Heartbeat

    return Heartbeat(store.db_path, session_id, store._owned[session_id]).start()


def _resume(store, session, cfg: RunConfig, say) -> None:
    """Before a session goes on: temporary files cut off mid-write are removed, trials whose
    intact file was written but whose row was not committed (or was lost with the write-ahead
    log) are recorded from their files, and the attempt still in progress is recorded as
    aborted (it is run again with the same seed)."""
    from study.session.recovery import promote_complete_temporaries, recover_session
    from study.storage.store import TRIALS_DIR
    from study.trialfile import remove_stale_partial_writes

    for spec in promote_complete_temporaries(store, session):
        say(f"resume: {spec.label()}'s trial file was written whole before the crash and is "
            f"linked into place as {spec.file_rel}")
    for tmp in remove_stale_partial_writes(store.folder / TRIALS_DIR / cfg.participant):
        say(f"resume: removed {tmp.name}, a trial file cut off mid-write (never recorded)")
    rec = recover_session(store, session, actor="harness (recovery: study run resume=true)",
                          why="resume: trial recorded from its intact file")
    for r in rec.recovered:
        say(f"resume: {r.spec.label()} was completed and its file written, but {r.describe()}; "
            f"recorded from {r.spec.file_rel} (audit log: recovery)")
    for f, why in rec.refused:
        say(f"resume: {f} was not recorded: {why}")
    for u in rec.unrecoverable:
        say(f"resume: {u.file} is kept as it is and not recorded: {u.message}")
    if rec.wal_lost:
        say("resume: the database had lost its write-ahead log (records after its last "
            "checkpoint); the trials above were rebuilt from their files")
        for block in rec.forms_missing:
            say(f"resume: block {block}'s NASA-TLX form is not in the database: if it was "
                "entered, it was lost with the write-ahead log; it is taken again now")
    aborted = store.mark_aborted_in_progress(session.id, "crash")
    for spec in aborted:
        say(f"resume: {spec.label()} was interrupted; recorded as aborted, run again")
    store.checkpoint()


def _require_study_protocol(cfg: RunConfig) -> None:
    """Every session of a study follows the protocol its first session stored."""
    import json

    from study.storage import DB_NAME, StudyStore
    from study.storage.database import holds_records

    if not holds_records(Path(cfg.storage.root) / cfg.study / DB_NAME):
        return   # no study yet, or one being created: no session has stored a protocol
    with StudyStore.from_config(cfg.storage, cfg.study, create=False) as store:
        sessions = store.sessions()
        stored = store.session_config(sessions[0].id).get("protocol") if sessions else None
    given = json.loads(json.dumps(asdict(cfg.protocol), default=str))
    if stored is not None and with_schema_defaults(stored) != given:
        name = stored.get("name", "?")
        raise UserError(f"study {cfg.study} follows protocol {name!r} as its first session "
                        f"stored it, and this call composes a different one ({given.get('name')!r}"
                        f"{'' if name != given.get('name') else ' with other settings'}); run "
                        f"it with protocol={name} and the same protocol.* keys, or use another "
                        f"study=")


def _snapshot(cfg: RunConfig) -> dict:
    d = asdict(cfg)
    d["operator"] = asdict(cfg.operator)
    return d


def default_player(cfg: RunConfig, participant, out, *,
                   rehearse_pace_s: Optional[float] = None,
                   rehearse_realtime: bool = True) -> TrialPlayer:
    """The player of a participant's trials: the simulator for a synthetic participant (with the
    participant's skill), the station for a person.

    Parameters
    ----------
    cfg : RunConfig
    participant : study.storage.records.Participant
        The enrolled participant (its index sets a synthetic participant's skill).
    out : file
        Where a person's experimenter view goes.
    rehearse_pace_s : float, optional
        A rehearsal: a scripted participant presses the person's keys, each waiting screen up
        for this long (:class:`study.station.rehearsal.RehearsalParticipant`).
    rehearse_realtime : bool
        A rehearsal's trials on the wall clock (default), or as fast as the simulator.

    Returns
    -------
    TrialPlayer
    """
    if cfg.synthetic:
        skill = cfg.operator.skill * synthetic_skill(cfg.seed, participant.index, cfg.skill_sd)
        return SimulatedTrials(cfg.apparatus, replace(cfg.operator, skill=skill))
    rehearsal = None
    if rehearse_pace_s is not None:
        from study.station.rehearsal import RehearsalParticipant

        rehearsal = RehearsalParticipant([cfg.seed, participant.index], pace_s=rehearse_pace_s)
    return StationTrials(cfg.apparatus, cfg.operator, out=out,
                         experimenter_view=cfg.experimenter_view, protocol=cfg.protocol,
                         rehearsal=rehearsal,
                         wall_clock=rehearsal is None or rehearse_realtime)


@dataclass
class SessionRun:
    """What every step of one run of a session shares: the study's store, the session, the
    config, the enrolled participant, the experimenter's prompt and output, and who plays the
    trials (set once the player exists)."""

    store: Any
    session_id: int
    cfg: RunConfig
    participant: Any
    ask: Callable[[str], str]
    out: Any
    say: Callable[[str], None]
    ensure_prompt_possible: Callable[[], None]
    player: Optional[TrialPlayer] = None


def _run_trials(run: SessionRun, segmenter, make_player) -> dict:
    from study.closed_loop import study_tolerance

    store, session_id, cfg, say = run.store, run.session_id, run.cfg, run.say
    tolerance_s = study_tolerance(store.folder)   # of the closed-loop measures
    player = run.player = make_player(cfg, run.participant, run.out)
    t_session = time.perf_counter()
    done = 0
    phase = None   # of the trial before: a new phase gets its instructions first
    try:
        _take_missing_tlx(run)
        while True:
            nxt = store.next_unfinished_trial(session_id)
            if nxt is not None and nxt.phase != phase:
                if not _screen(player, "show_instructions", nxt.phase, default=True):
                    say("  the participant's window was closed at the instructions; continue "
                        "the session with resume=true")
                    raise SessionStopped("window_closed")
                phase = nxt.phase
            spec = store.begin_trial(session_id)
            if spec is None:
                break
            record, go_on = player.play(trial_to_play(spec, cfg.participant, cfg.assistance,
                                                      segmenter))
            outcome = record.outcome
            if outcome.kind == "aborted" and (outcome.reason == "interrupted" or not go_on):
                _commit(store, spec, outcome, record, tolerance_s)
                say(f"  trial {spec.seq} of {spec.n_trials}: aborted ({outcome.reason}); the "
                    f"session stops here; continue it with resume=true")
                if outcome.reason == "interrupted":
                    raise KeyboardInterrupt
                raise SessionStopped(outcome.reason)
            _commit(store, spec, outcome, record, tolerance_s)
            done += 1
            ct = record.completion_time_s
            say(f"  trial {spec.seq} of {spec.n_trials} ({spec.phase}, {spec.condition}): "
                f"{outcome.kind}{'' if ct is None else f' in {ct:.1f} s'}"
                f"{'' if spec.attempt == 1 else f' (attempt {spec.attempt})'}; "
                f"{_elapsed_and_left(time.perf_counter() - t_session, done, spec)}")
            if spec.is_last_of_block and spec.block_tlx and outcome.kind != "aborted":
                _take_tlx(run, spec.block)
            if spec.is_last_of_block and outcome.kind != "aborted":
                store.checkpoint()   # the block's records and form in the database file itself
                kill_point("checkpoint_done")
            if not go_on:
                say("  the experimenter stopped the session; continue it with resume=true")
                raise SessionStopped("experimenter")
            if (spec.is_last_of_block and outcome.kind != "aborted" and spec.rest_after_s > 0
                    and spec.seq < spec.n_trials):
                say(f"  rest of {spec.rest_after_s:.0f} s before the next block")
                if not _screen(player, "show_rest", spec.rest_after_s, default=True):
                    say("  the participant's window was closed during the rest; continue the "
                        "session with resume=true")
                    raise SessionStopped("window_closed")
        session = store.session(session_id)
        remaining = store.next_unfinished_trial(session_id)
        if remaining is None and session.status == "running":
            _take_missing_tlx(run)
            store.finish_session(session_id)
            store.checkpoint()
            kill_point("checkpoint_done")
            say(f"{cfg.participant}: session {session.number} finished")
            _screen(player, "show_end")
    except SessionStopped:
        return {"participant": cfg.participant, "session": store.session(session_id).number,
                "trials_run": done, "stopped": True}
    finally:
        player.close()
    return {"participant": cfg.participant, "session": session.number, "trials_run": done}


def _screen(player, name: str, *args, default=None):
    """Show one of the participant's screens (``show_instructions``, ``show_rest``,
    ``show_end``, ...) where the player has them (a scripted player in a test may not)."""
    show = getattr(player, name, None)
    return default if show is None else show(*args)


def _elapsed_and_left(elapsed: float, done: int, spec) -> str:
    """``elapsed 120 s, about 240 s left``: the trials still planned at this run's pace."""
    left = elapsed / max(done, 1) * max(spec.n_trials - spec.seq, 0)
    return f"elapsed {elapsed:.0f} s" + (f", about {left:.0f} s left" if left > 0 else "")


class SessionStopped(Exception):
    """The session stops early (Ctrl-C, the experimenter); it is continued with resume=true."""


def _commit(store, spec, outcome: Outcome, record, tolerance_s: float) -> None:
    """Write the trial file (synced, hashed, verified, linked into place), then commit the row
    that refers to it with its checksum and the trial's measures. An aborted attempt with no
    steps has no file."""
    from study.sim.measures import trial_measures
    from study.trialfile import write_and_verify

    if outcome.kind == "aborted" and not record.n_steps:
        store.commit_trial(spec, outcome)
        return
    written = write_and_verify(spec.file_path, record)
    store.commit_trial(spec, outcome, completion_time_s=record.completion_time_s,
                       trial_file=spec.file_rel, file_sha256=written.file_sha256,
                       metrics=trial_measures(record, tolerance_s).to_dict())
    kill_point("trial_row_committed")


def _take_tlx(run: SessionRun, block: int) -> None:
    """The NASA-TLX form of a block just over: the response model's for a synthetic participant;
    for a person, on the participant's screen (``protocol.tlx.where: participant_screen``, the
    default) or at the experimenter's prompt. An interrupted form (Ctrl-C, end of input, the
    window closed) pauses the session: it stops with KeyboardInterrupt and the form is asked
    first on ``resume=true`` (or entered with ``study tlx``)."""
    store, session_id, cfg, say = run.store, run.session_id, run.cfg, run.say
    if cfg.synthetic:
        try:
            res = model_form(store, session_id, block)
        except UserError as exc:  # the model needs a finished trial of the block
            say(f"  NASA-TLX after block {block}: no model form ({exc})")
            return
        say(f"  NASA-TLX after block {block}: model form stored ({res.status})")
        kill_point("tlx_form_stored")
        return
    from study.tlx import presentation_rng, run_form

    spec = store.tlx_form_spec(session_id)
    rng = presentation_rng(cfg.seed, run.participant.index, block)
    title = f"NASA-TLX for the block just finished (block {block})"
    if _on_screen(run):
        from study.station.tlx_screen import take_form_on_screen

        say(f"  NASA-TLX for block {block}: on the participant's screen")
        form = take_form_on_screen(run.player, spec, rng, title,
                                   progress=lambda step: say(f"  NASA-TLX block {block}: "
                                                             f"{step}"))
        entered_by = "participant"
    else:
        run.ensure_prompt_possible()
        _screen(run.player, "show_questionnaire", block)   # the window says a form is taken
        form = run_form(rng, ask=run.ask, out=run.out, title=title, spec=spec)
        entered_by = "experimenter"
    if form is None:
        say(f"  NASA-TLX for block {block} not saved: the session pauses here. Continue it with "
            f"resume=true (the form is asked first), or enter the form with 'study tlx "
            f"study={cfg.study} participant={cfg.participant} block={block}'")
        raise KeyboardInterrupt
    store.add_tlx(session_id, block, form, source="cli", entered_by=entered_by)
    kill_point("tlx_form_stored")


def _on_screen(run: SessionRun) -> bool:
    """Whether a person's form is taken on their screen (the protocol says so and the player
    has a window)."""
    if run.player is None:
        return False
    from study.station.tlx_screen import takes_form_on_screen

    return takes_form_on_screen(run.cfg.protocol.tlx.where, run.player)


def missing_forms(store, session_id) -> list[int]:
    """Blocks that are over whose NASA-TLX form the protocol asks for and none is stored."""
    session = store.session(session_id)
    nxt = store.next_unfinished_trial(session_id)
    blocks = []
    for b in session.plan["blocks"]:
        if nxt is not None and b["block"] == nxt.block:
            break
        if b["tlx"] and not store.tlx_forms(session_id, b["block"]):
            blocks.append(b["block"])
    return blocks


def _take_missing_tlx(run: SessionRun) -> None:
    """Forms of blocks already over that are missing (a form interrupted before a resume)."""
    for block in missing_forms(run.store, run.session_id):
        if not run.cfg.synthetic:
            run.say(f"  NASA-TLX for block {block} is missing: it is taken now")
        _take_tlx(run, block)
