"""The session runner (`run_participant`) in-process, with a real SQLite study and a fake trial
player in place of the simulator: every rule of the session's records (order, counterbalancing,
files, metrics, NASA-TLX forms, interruption, experimenter stop, crash and resume) without a
physics step. A few end-to-end tests with real subprocesses and the real simulator stay in
test_run_session.py and test_crash_safety.py."""
import functools
import io
from dataclasses import replace

import pytest

from contracts.outcomes import Outcome
from harness_helpers import fake_result, form_answers, scripted_answers
from study.config import compose, to_object
from study.errors import UserError
from study.session.runner import missing_forms, run_participant
from study.storage import StudyStore
from study.sim.measures import trial_measures
from study.sim.result import read_result
from study.trialfile import file_sha256, read_trial

SMALL = ["protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
         "{phase:test,condition:assisted_oracle,trials:2,tlx:true}]"]
FAILED = Outcome("failed", "timeout")
INTERRUPTED = Outcome("aborted", "interrupted")


@functools.lru_cache(maxsize=None)
def _composed(extra: tuple):
    return to_object(compose("run", ["study=s", "participant=P01", "verbose=true", *SMALL,
                                     *extra]), "run")


def _cfg(tmp_path, participant="P01", *extra):
    """The run's config as `study run` composes it (composed once per set of overrides)."""
    cfg = _composed(tuple(extra))
    return replace(cfg, participant=participant,
                   storage=replace(cfg.storage, root=str(tmp_path)))


class ScriptedPlayer:
    """Plays each trial by the next entry of ``script``: an Outcome, ``(Outcome, go_on)``, or an
    exception to raise (a crash); after the script, every trial succeeds. Records what it was
    asked to play."""

    def __init__(self, script=(), log=None):
        self.script = list(script)
        self.played = [] if log is None else log
        self.closed = False

    def play(self, trial):
        self.played.append(trial)
        step = self.script.pop(0) if self.script else None
        if isinstance(step, BaseException):
            raise step
        go_on = True
        if isinstance(step, tuple):
            step, go_on = step
        time_s = 30.0 + trial.seq
        return fake_result(trial.episode, step, completion_time_s=time_s), go_on

    def close(self):
        self.closed = True


def _players(*scripts):
    """A player factory for successive runs, and the log of every trial played."""
    log, made = [], []
    scripts = list(scripts)

    def make(cfg, participant, out):
        p = ScriptedPlayer(scripts.pop(0) if scripts else (), log)
        made.append(p)
        return p

    return make, log, made


def _trials(tmp_path):
    with StudyStore.open(tmp_path, "s", create=False) as store:
        return store.trials_table(), store.tlx_table(), store.latest_session("P01")


def test_a_synthetic_session_records_every_trial_with_its_file_and_measures(tmp_path):
    make, log, made = _players()
    out = io.StringIO()
    res = run_participant(_cfg(tmp_path), player=make, out=out)
    assert res == {"participant": "P01", "session": 1, "trials_run": 4}
    assert made[0].closed
    trials, tlx, session = _trials(tmp_path)
    assert session.status == "completed"
    assert list(trials.sort_values("seq").condition) == ["unassisted"] * 2 + ["assisted_oracle"] * 2
    assert list(trials.sort_values("seq").completion_time_s) == [31.0, 32.0, 33.0, 34.0]
    # the player got each trial's pegs, seed, condition and the condition's assistance
    assert [t.episode.condition for t in log] == list(trials.sort_values("seq").condition)
    assert [t.assistance.mode for t in log] == ["none", "none", "assist", "assist"]
    assert all(t.segmenter is None for t in log)          # the oracle needs no segmenter
    assert [t.episode.seed for t in log] == list(trials.sort_values("seq").seed)
    for row in trials.itertuples():
        path = tmp_path / "s" / row.trial_file
        assert file_sha256(path) == row.file_sha256
        manifest = read_trial(path).manifest
        assert manifest["software"] == {"test": "fake_result"}
        assert manifest["outcome"]["kind"] == row.outcome == "success"
        # stored at trial end, measured from the recording (not the operator's own count)
        assert row.orientation_corrections == trial_measures(read_result(path)) \
            .orientation_corrections
    assert len(tlx) == 2 and tlx.synthetic.all()           # the model's forms, one per block
    assert "trial 4 of 4" in out.getvalue() and "session 1 finished" in out.getvalue()


def test_a_study_file_another_session_is_creating_is_joined_not_refused(tmp_path):
    # what a --multirun's first job leaves for a second while it gives the new file its schema
    (tmp_path / "s").mkdir(mode=0o700)
    (tmp_path / "s" / "study.sqlite").touch(mode=0o600)
    make, _, _ = _players()
    assert run_participant(_cfg(tmp_path), player=make, out=io.StringIO())["trials_run"] == 4
    trials, _, session = _trials(tmp_path)
    assert len(trials) == 4 and session.status == "completed"


def test_counterbalancing_and_shared_trials_follow_the_participant_index(tmp_path):
    for pid in ("P01", "P02"):
        make, log, _ = _players()
        run_participant(_cfg(tmp_path, pid), player=make, out=io.StringIO())
        by_condition = {}
        for t in log:
            by_condition.setdefault(t.episode.condition, []).append(
                (t.episode.origin, t.episode.target, t.episode.seed))
        assert sorted(by_condition["unassisted"]) == sorted(by_condition["assisted_oracle"])
        first = log[0].episode.condition
        assert first == {"P01": "unassisted", "P02": "assisted_oracle"}[pid]


def test_a_failed_trial_is_final_and_the_session_goes_on(tmp_path):
    make, log, _ = _players([FAILED])
    res = run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    assert res["trials_run"] == 4
    trials, _, session = _trials(tmp_path)
    assert session.status == "completed"
    assert list(trials.sort_values("seq").outcome) == ["failed"] + ["success"] * 3
    assert trials.sort_values("seq").completion_time_s.isna().tolist() == [True] + [False] * 3


def test_an_interrupted_trial_pauses_and_resume_runs_it_again_with_its_seed(tmp_path):
    make, log, _ = _players([None, INTERRUPTED])
    with pytest.raises(KeyboardInterrupt):
        run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    trials, _, session = _trials(tmp_path)
    assert session.status == "running"
    assert list(trials.sort_values("seq").outcome) == ["success", "aborted"]
    with pytest.raises(UserError, match="resume=true"):
        run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    res = run_participant(_cfg(tmp_path, "P01", "resume=true"), player=make, out=io.StringIO())
    assert res["trials_run"] == 3
    interrupted, again = log[1], log[2]
    assert again.episode.seed == interrupted.episode.seed
    assert again.episode.trial_id.endswith("-a2")
    trials, tlx, session = _trials(tmp_path)
    assert session.status == "completed" and len(tlx) == 2
    final = trials[trials.outcome != "aborted"]
    assert len(final) == 4 and set(final.outcome) == {"success"}


def test_the_experimenter_stopping_keeps_the_trial_and_resume_goes_on(tmp_path):
    make, log, _ = _players([(None, False)])
    res = run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    assert res["stopped"] and res["trials_run"] == 1
    trials, _, session = _trials(tmp_path)
    assert session.status == "running" and list(trials.outcome) == ["success"]
    res = run_participant(_cfg(tmp_path, "P01", "resume=true"), player=make, out=io.StringIO())
    assert res["trials_run"] == 3
    assert [t.seq for t in log] == [1, 2, 3, 4]            # nothing played twice


def test_a_crash_mid_trial_loses_only_that_attempt_and_resume_records_it(tmp_path):
    make, log, made = _players([None, RuntimeError("the process died here")])
    with pytest.raises(RuntimeError):
        run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    assert made[0].closed                                  # the player is released all the same
    trials, _, session = _trials(tmp_path)
    assert list(trials.outcome) == ["success"]             # the start was recorded, not a row
    out = io.StringIO()
    res = run_participant(_cfg(tmp_path, "P01", "resume=true"), player=make, out=out)
    assert "was interrupted; recorded as aborted, run again" in out.getvalue()
    assert res["trials_run"] == 3
    trials, _, session = _trials(tmp_path)
    aborted = trials[trials.outcome == "aborted"]
    assert list(aborted.reason) == ["crash"] and aborted.trial_file.isna().all()
    assert session.status == "completed"


def test_a_finished_session_is_not_rerun_and_new_session_starts_another(tmp_path):
    make, log, _ = _players()
    run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    with pytest.raises(UserError, match="already finished session 1"):
        run_participant(_cfg(tmp_path), player=make, out=io.StringIO())
    res = run_participant(_cfg(tmp_path, "P01", "new_session=true"), player=make,
                          out=io.StringIO())
    assert res["session"] == 2 and res["trials_run"] == 4
    with StudyStore.open(tmp_path, "s", create=False) as store:
        assert [s.number for s in store.sessions()] == [1, 2]
        plans = [s.plan for s in store.sessions()]
    assert plans[0]["n_trials"] == plans[1]["n_trials"] == 4


def test_resume_of_a_participant_never_enrolled_enrols_nobody(tmp_path):
    make, log, _ = _players()
    with pytest.raises(UserError, match="participant P07 has no session to resume in study s "
                                        r"\(never enrolled\)"):
        run_participant(_cfg(tmp_path, "P07", "resume=true"), player=make, out=io.StringIO())
    assert log == []
    with StudyStore.open(tmp_path, "s", create=True) as store:
        assert store.get_participant("P07") is None


# -- a person's session: the experimenter's answers at the prompt --------------------------

PERSON = ["operator=keyboard", "consent=confirmed", "+metadata.age_band=18-24",
          "+metadata.handedness=right", "+metadata.surgical_experience=none",
          "+metadata.teleoperation_experience=none"]


def test_a_persons_forms_are_asked_after_each_block_and_stored_as_entered(tmp_path):
    make, log, _ = _players()
    asked = []

    def ensure():
        asked.append("checked")

    answers = form_answers(0, 1) + form_answers(0, 2)
    res = run_participant(_cfg(tmp_path, "P01", *PERSON), player=make,
                          ask=scripted_answers(answers),
                          out=io.StringIO(), ensure_prompt_possible=ensure)
    assert res["trials_run"] == 4 and asked                 # prompts were checked possible
    trials, tlx, session = _trials(tmp_path)
    assert session.status == "completed"
    assert len(tlx) == 2 and not tlx.synthetic.any()
    assert set(tlx.source) == {"cli"}
    assert (tlx.mental == 50).all()


def test_a_persons_interrupted_form_is_missing_until_resume_asks_it_first(tmp_path):
    make, log, _ = _players()
    out = io.StringIO()
    with pytest.raises(KeyboardInterrupt):
        run_participant(_cfg(tmp_path, "P01", *PERSON), player=make,
                        ask=scripted_answers(["50", KeyboardInterrupt]), out=out)
    assert "NASA-TLX for block 1 not saved" in out.getvalue()
    with StudyStore.open(tmp_path, "s", create=False) as store:
        session = store.latest_session("P01")
        assert missing_forms(store, session.id) == [1]
    out = io.StringIO()
    res = run_participant(_cfg(tmp_path, "P01", *PERSON, "resume=true"), player=make,
                          ask=scripted_answers(form_answers(0, 1) + form_answers(0, 2)), out=out)
    text = out.getvalue()
    assert text.index("NASA-TLX for block 1 is missing") < text.index("trial 3 of 4")
    assert res["trials_run"] == 2
    _, tlx, session = _trials(tmp_path)
    assert session.status == "completed" and sorted(tlx.block) == [1, 2]


def test_a_protocol_stored_before_a_key_existed_reads_as_its_default(tmp_path):
    """A study begun before the schema had ``tlx`` or ``trial_seeds`` goes on: the keys it
    predates take their defaults, and a different value is still refused."""
    import json
    from dataclasses import asdict

    from study.protocol.schema import with_schema_defaults

    given = json.loads(json.dumps(asdict(_cfg(tmp_path).protocol), default=str))
    old = {k: v for k, v in given.items() if k not in ("tlx", "trial_seeds")}
    assert with_schema_defaults(old) == given
    changed = dict(old, n_left_pegs=given["n_left_pegs"] + 1)
    assert with_schema_defaults(changed) != given


class ScreenPlayer(ScriptedPlayer):
    """A person's player with the participant's screens: records each screen it is asked to
    show, in order, beside the trials it plays."""

    def __init__(self, events):
        super().__init__()
        self.events = events

    def play(self, trial):
        self.events.append(f"trial {trial.seq}")
        return super().play(trial)

    def show_instructions(self, phase):
        self.events.append(f"instructions {phase}")
        return True

    def show_rest(self, seconds):
        self.events.append(f"rest {seconds:g}")
        return True

    def show_questionnaire(self, block):
        self.events.append(f"questionnaire {block}")

    def show_end(self):
        self.events.append("end")


def test_a_persons_screens_come_in_the_sessions_order(tmp_path):
    """Each phase's instructions before its first trial, the questionnaire screen while a form
    is taken at the prompt, a rest between blocks (the protocol's time), the end screen last."""
    events = []
    blocks = ("protocol.blocks=[{phase:familiarisation,condition:unassisted,trials:1,tlx:false},"
              "{phase:test,condition:unassisted,trials:2,tlx:true}]")
    cfg = _cfg(tmp_path, "P01", *PERSON, blocks, "protocol.rest_between_blocks_s=30",
               "protocol.tlx.where=experimenter_prompt")
    run_participant(cfg, player=lambda *a: ScreenPlayer(events),
                    ask=scripted_answers(form_answers(0, 2)), out=io.StringIO())
    assert events == ["instructions familiarisation", "trial 1", "rest 30", "instructions test",
                      "trial 2", "trial 3", "questionnaire 2", "end"]


def test_a_window_closed_at_the_instructions_stops_before_the_trial(tmp_path):
    events = []

    class Closed(ScreenPlayer):
        def show_instructions(self, phase):
            super().show_instructions(phase)
            return False

    res = run_participant(_cfg(tmp_path, "P01", *PERSON), player=lambda *a: Closed(events),
                          ask=scripted_answers([]), out=io.StringIO())
    assert res["stopped"] and res["trials_run"] == 0 and events == ["instructions test"]
    _, _, session = _trials(tmp_path)
    assert session.status == "running"        # resume=true goes on from the first trial
