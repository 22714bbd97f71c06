"""A person's session through the runner (`run_participant`), with the experimenter's answers
scripted: consent comes before every other question, an interrupted NASA-TLX form pauses the
session (KeyboardInterrupt; asked first on resume), and nothing is recorded before consent.

The participant's window runs under SDL's dummy driver (tests/conftest.py); each trial times out
after half a second of simulated time, so no key input is needed; the forms are taken at the
experimenter's prompt (the on-screen form is tested in tests/station/test_tlx_screen.py)."""
import io

import pytest
from harness_helpers import form_answers, scripted_answers

from study.config import compose, to_object
from study.errors import UserError
from study.session.runner import missing_forms, run_participant
from study.storage import StudyStore

ONE_BLOCK = ["protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true}]"]
PERSON = ["operator=keyboard", "operator.window.ready_screen=false",
          "operator.window.complete_screen=false",
          "operator.window.instruction_screens=false", "protocol.tlx.where=experimenter_prompt",
          "operator.window.width=160",
          "operator.window.height=120", "operator.window.render_width=160",
          "operator.window.render_height=120", "apparatus.frames.enabled=false",
          "apparatus.realtime=false", "apparatus.task.timeout_s=0.5"]
META = ["+metadata.age_band=18-24", "+metadata.handedness=right",
        "+metadata.surgical_experience=none", "+metadata.teleoperation_experience=none"]


def _cfg(tmp_path, *extra):
    return to_object(compose("run", ["study=s", "participant=P01",
                                     f"storage.root={tmp_path}", *ONE_BLOCK, *PERSON,
                                     *extra]), "run")


def test_consent_is_asked_before_anything_else(tmp_path):
    out = io.StringIO()
    with pytest.raises(UserError, match="consent was not confirmed"):
        run_participant(_cfg(tmp_path), ask=scripted_answers(["y", "no"]), out=out)
    text = out.getvalue()
    assert "type the whole word yes" in text          # 'y' was asked again, not taken as no
    assert "Handedness" not in text and "age_band" not in text   # no field was asked
    with StudyStore.open(tmp_path, "s", create=True) as store:
        assert store.get_participant("P01") is None


def test_an_interrupted_form_pauses_the_session_and_is_asked_on_resume(tmp_path):
    cfg = _cfg(tmp_path, "consent=confirmed", *META)
    out = io.StringIO()
    with pytest.raises(KeyboardInterrupt):
        run_participant(cfg, ask=scripted_answers(["50", KeyboardInterrupt]), out=out)
    assert "NASA-TLX for block 1 not saved: the session pauses here" in out.getvalue()
    with StudyStore.open(tmp_path, "s", create=False) as store:
        session = store.latest_session("P01")
        assert session.status == "running"           # not finished with a form missing
        assert missing_forms(store, session.id) == [1]
        index = store.get_participant("P01").index
    out = io.StringIO()
    res = run_participant(_cfg(tmp_path, "resume=true"),
                          ask=scripted_answers(form_answers(index, 1)), out=out)
    assert "NASA-TLX for block 1 is missing: it is taken now" in out.getvalue()
    assert res["trials_run"] == 0
    with StudyStore.open(tmp_path, "s", create=False) as store:
        session = store.latest_session("P01")
        assert session.status == "completed"
        (form,) = store.tlx_forms(session.id, 1)
        assert form["source"] == "cli" and not missing_forms(store, session.id)


def test_the_experimenter_view_follows_the_trial_in_the_terminal(tmp_path):
    """Not a terminal here, so the view writes plain lines: the trial, the clock, the true
    segment, what the assistance acts on and whether it is engaged; then the outcome."""
    cfg = _cfg(tmp_path, "consent=confirmed", *META, "protocol.blocks=[{phase:test,"
               "condition:assisted_oracle,trials:1,tlx:false}]")
    out = io.StringIO()
    run_participant(cfg, ask=scripted_answers([]), out=out)
    lines = [x for x in out.getvalue().splitlines() if "[experimenter]" in x]
    assert len(lines) >= 2
    assert "P01 trial 1 of 1 (test, assisted_oracle): t " in lines[0]
    assert "segment reach_left" in lines[0] and "assistance acts on reach_left" in lines[0]
    assert lines[-1].endswith("failed (timeout)")


def test_the_live_panel_names_the_state():
    from study.session.experimenter_view import ExperimenterView

    class Tty(io.StringIO):
        def isatty(self):
            return True

    view = ExperimenterView(Tty())
    view.begin("P01 trial 2 of 12 (test, assisted)")
    view.on_step(3.0, {"segment": 1, "assist": True, "predicted": 1, "first_motion_t": 0.5})
    assert view.live is not None
    text = view.line()
    assert text == ("P01 trial 2 of 12 (test, assisted): t 3.0 s, completion clock 2.5 s, "
                    "segment grasp_left, assistance acts on grasp_left, assistance engaged")
    view.end("success (completed)")
    assert view.live is None and "experimenter (not shown" in view.out.getvalue()
