"""The experimenter's controls and the session screens: pause, abort, ready, complete, close."""
import threading
import time

import numpy as np
import pytest

from station_helpers import key, small_cfg, start
from study.sim.config import AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.station import StationTimeout, run_station_trial
from study.station._pygame import pygame
from study.trialfile import read_trial, write_trial


def _at_step(n_at: dict):
    """on_step that posts key events at given step numbers."""
    n = [0]

    def on_step(t, info):
        n[0] += 1
        for k, down in n_at.get(n[0], []):
            key(k, down)

    return on_step


def test_abort_key_records_the_trial_as_aborted_with_its_reason(apparatus, operator, tmp_path):
    op = operator()
    start()
    rec = run_episode(apparatus, TrialSpec("abort", 0, 0, 0), op, AssistanceConfig(),
                      on_step=_at_step({3: [(pygame.K_d, True)],
                                        30: [(pygame.K_ESCAPE, True), (pygame.K_ESCAPE, True)]}))
    m = rec.manifest
    assert m["outcome"] == {"kind": "aborted", "reason": "experimenter"}
    assert m["completion_time_s"] is None
    assert len(rec.arrays["t"]) == 30  # stopped at the step after the keys
    assert m["operator_stats"]["pauses"][0]["cause"] == "confirm_abort"
    # the record is a normal trial file
    path = tmp_path / "a.trial.zip"
    write_trial(path, rec)
    assert read_trial(path).manifest["outcome"]["reason"] == "experimenter"


def test_one_abort_press_asks_and_pause_resumes(apparatus, operator):
    """Escape once pauses with a question; P resumes and the trial goes on (no accidental abort)."""
    op = operator()
    start()

    def later():
        time.sleep(0.3)
        key(pygame.K_p)            # resume from the abort question
        time.sleep(0.2)
        key(pygame.K_ESCAPE)       # and then abort for real
        key(pygame.K_ESCAPE)

    th = threading.Thread(target=later)
    on = _at_step({10: [(pygame.K_ESCAPE, True)]})
    n = [0]

    def on_step(t, info):
        on(t, info)
        n[0] += 1
        if n[0] == 10:
            th.start()

    rec = run_episode(apparatus, TrialSpec("ask", 0, 0, 0), op, AssistanceConfig(),
                      on_step=on_step)
    th.join()
    assert rec.manifest["outcome"] == {"kind": "aborted", "reason": "experimenter"}
    pauses = rec.manifest["operator_stats"]["pauses"]
    assert pauses[0]["cause"] == "confirm_abort" and pauses[0]["wall_s"] >= 0.25
    assert len(rec.arrays["t"]) > 10  # it went on after the first question


def test_pause_stops_the_trial_clock(apparatus, operator):
    """A pause of ~0.4 s wall time adds no simulated time: the tool holds still, the completion
    clock excludes it, and the pause is recorded."""
    cfg = small_cfg()
    op = operator(cfg)
    start()
    t_before = {}

    def resume_later():
        time.sleep(0.4)
        key(pygame.K_p)

    n = [0]

    def on_step(t, info):
        n[0] += 1
        if n[0] == 5:
            key(pygame.K_d)
        if n[0] == 10:
            key(pygame.K_p)
            t_before["t"] = t
            t_before["wall"] = time.perf_counter()
            threading.Thread(target=resume_later).start()
        if n[0] == 11:
            t_before["after_t"] = t
            t_before["after_wall"] = time.perf_counter()
        if n[0] == 20:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)

    rec = run_episode(apparatus, TrialSpec("pause", 0, 0, 0), op, AssistanceConfig(),
                      on_step=on_step)
    assert t_before["after_wall"] - t_before["wall"] >= 0.35
    assert t_before["after_t"] - t_before["t"] == pytest.approx(apparatus.dt)
    s = rec.manifest["operator_stats"]
    assert s["pauses"][0] == {"t": pytest.approx(t_before["t"]), "cause": "experimenter",
                              "wall_s": pytest.approx(0.4, abs=0.2)}
    assert s["pauses"][1]["cause"] == "confirm_abort"  # the abort at the end
    assert s["paused_s"] == pytest.approx(0.4, abs=0.2)
    # the held key was forgotten at the pause: no motion after it until pressed again
    v = rec.arrays["kinematics"][12:, 3:6]
    assert np.abs(v).max() < 0.01


def test_abort_on_the_ready_screen(apparatus, operator):
    op = operator()
    key(pygame.K_ESCAPE)
    key(pygame.K_SPACE)      # cancels the question
    key(pygame.K_ESCAPE)
    key(pygame.K_ESCAPE)     # confirmed
    rec = run_episode(apparatus, TrialSpec("ready", 0, 0, 0), op, AssistanceConfig())
    assert rec.manifest["outcome"] == {"kind": "aborted", "reason": "experimenter"}
    assert len(rec.arrays["t"]) == 0


def test_ready_screen_waits_for_the_participant(apparatus, operator):
    op = operator()
    op.station.max_wait_s = 0.3
    with pytest.raises(StationTimeout):
        run_episode(apparatus, TrialSpec("wait", 0, 0, 0), op, AssistanceConfig())


def test_closing_the_window_aborts_and_stops_the_session(apparatus, operator):
    op = operator()
    start()
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    rec, go_on = run_station_trial(apparatus, TrialSpec("quit", 0, 0, 0), op, AssistanceConfig(),
                                   k=2, n=3)
    assert rec.manifest["outcome"] == {"kind": "aborted", "reason": "window_closed"}
    assert go_on is False


@pytest.mark.parametrize("answer, go_on", [(pygame.K_SPACE, True), (pygame.K_ESCAPE, False)])
def test_complete_screen_goes_on_or_stops_the_session(apparatus, operator, answer, go_on):
    op = operator()
    start()
    n = [0]

    def on_step(t, info):
        n[0] += 1
        if n[0] == 3:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)
            threading.Timer(0.3, key, (answer,)).start()  # on the complete screen

    rec, cont = run_station_trial(apparatus, TrialSpec("c", 0, 0, 0), op, AssistanceConfig(),
                                  k=1, n=1, on_step=on_step)
    assert rec.manifest["outcome"]["kind"] == "aborted"
    assert cont is go_on


def test_screens_can_be_switched_off(apparatus, operator):
    cfg = small_cfg()
    cfg.window.ready_screen = False
    cfg.window.complete_screen = False
    cfg.window.show_time = False
    op = operator(cfg)
    rec, go_on = run_station_trial(
        apparatus, TrialSpec("off", 0, 0, 0), op, AssistanceConfig(),
        on_step=_at_step({4: [(pygame.K_ESCAPE, True), (pygame.K_ESCAPE, True)]}))
    assert rec.manifest["outcome"]["kind"] == "aborted" and go_on is True
    assert not any(s.startswith("Time") for s, _ in op._overlay(None))
