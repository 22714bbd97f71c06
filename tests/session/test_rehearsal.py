"""A rehearsal of a person's session (`study run ... operator=keyboard rehearse=true`): a
scripted participant presses every key in the real window (SDL's dummy driver here; the window
under a real X server is tested in tests/station/test_station_x11.py), through every screen,
the trial and the on-screen NASA-TLX; the records go to the rehearsal's own study. (The order
of the screens over a session of several blocks is tested in tests/session/test_runner.py.)"""
import io

import pytest
from harness_helpers import scripted_answers

from contracts.errors import ConfigError
from study.config import compose, to_object
from study.session.runner import default_player, run_participant
from study.sim.measures import orientation_corrections
from study.sim.result import read_result
from study.storage import StudyStore

BLOCKS = "protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true}]"
REHEARSAL = ["operator=keyboard", "rehearse=true", "rehearse_pace_s=0", "consent=confirmed",
             "+metadata.age_band=18-24", "+metadata.handedness=right",
             "+metadata.surgical_experience=none", "+metadata.teleoperation_experience=none",
             "operator.window.width=320", "operator.window.height=240",
             "operator.window.render_width=160", "operator.window.render_height=120",
             "operator.window.display_hz=10",
             "apparatus.frames.enabled=false", "apparatus.realtime=false",
             BLOCKS]


def _cfg(tmp_path, *extra):
    return to_object(compose("run", ["study=pilot", "participant=P01",
                                     f"storage.root={tmp_path}", *REHEARSAL, *extra]), "run")


def test_a_rehearsal_runs_the_whole_session_through_the_window(tmp_path):
    made = {}

    def make(cfg, participant, out):
        made["player"] = default_player(cfg, participant, out, rehearse_pace_s=0.0,
                                        rehearse_realtime=False)
        return made["player"]

    out = io.StringIO()
    res = run_participant(_cfg(tmp_path), player=make, ask=scripted_answers([]), out=out)
    text = out.getvalue()
    assert "records go to study pilot-rehearsal" in text
    assert res["trials_run"] == 1
    assert not (tmp_path / "pilot").exists()          # nothing in the study itself
    rehearsal = made["player"].rehearsal
    assert rehearsal.ready_presses >= 4   # welcome, instructions, ready and complete screens
    with StudyStore.open(tmp_path, "pilot-rehearsal", create=False) as store:
        trials = store.trials_table()
        session = store.latest_session("P01")
        (form,) = store.tlx_forms(session.id, 1)
    assert session.status == "completed"
    assert list(trials.outcome) == ["success"]
    assert (trials.orientation_corrections > 0).all()       # measured from the recording
    for row in trials.itertuples():     # the same count recomputed from the trial's file
        result = read_result(tmp_path / "pilot-rehearsal" / row.trial_file, skip=("frames",))
        assert orientation_corrections(result) == row.orientation_corrections
        assert result.paced_realtime is False     # rehearse_realtime=false: simulator speed
    (answered,) = rehearsal.answers
    assert form["entered_by"] == "participant"
    assert {k: form[k] for k in answered["ratings"]} == answered["ratings"]
    assert "NASA-TLX block 1: review" in text              # the terminal follows the form


def test_only_a_rehearsal_may_leave_the_wall_clock(tmp_path):
    with pytest.raises(ConfigError, match=r"^rehearse_realtime=False is invalid: a person's "
                                        r"trials run on the wall clock"):
        to_object(compose("run", ["study=pilot", "participant=P01", "operator=keyboard",
                                  "rehearse_realtime=false"]), "run")
    cfg = _cfg(tmp_path)       # a rehearsal's default: its trials on the wall clock
    assert cfg.rehearse_realtime is True


def test_a_rehearsal_needs_the_keyboard():
    with pytest.raises(ConfigError, match=r"^rehearse=True is invalid: a rehearsal's scripted "
                                        r"participant presses keys: use it with "
                                        r"operator=keyboard \(not operator=gamepad\)"):
        to_object(compose("run", ["study=pilot", "participant=P01", "operator=gamepad",
                                  "rehearse=true"]), "run")


def test_the_scripted_participant_presses_ready_but_leaves_a_pause_to_the_experimenter():
    from study.sim.operators.config import DeviceOperatorConfig
    from study.station import Station
    from study.station._pygame import pygame
    from study.station.rehearsal import RehearsalParticipant

    cfg = DeviceOperatorConfig(kind="keyboard")
    cfg.window.width, cfg.window.height = 160, 120
    st = Station(cfg, max_wait_s=5.0)
    try:
        st.autopilot = RehearsalParticipant(0, pace_s=0.0)
        pygame.event.clear()
        st.waits += 1                                      # the experimenter's pause
        st.autopilot.on_wait(st, 10.0, "paused")
        assert st.pump() == [] and st.autopilot.ready_presses == 0
        assert st.wait(lambda: None, lambda a: "ready" if "ready" in a else None) == "ready"
        assert st.autopilot.ready_presses == 1             # any other waiting screen goes on
    finally:
        st.close()
