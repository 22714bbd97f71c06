"""Keyboard input through the real window code: posted KEYDOWN/KEYUP events."""
import numpy as np
import pytest

from station_helpers import key, small_cfg, start
from study.sim.config import AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.station import DeviceOperator, run_station_trial
from study.station._pygame import pygame
from study.station.scripted import KeyDriver, ScriptedParticipant


def test_scripted_keys_complete_a_whole_trial(apparatus, operator):
    """A closed-loop key policy (held keys only) does the whole seed task in the window."""
    op = operator()
    st = op.station
    participant = ScriptedParticipant(apparatus, 1, 2)
    driver = KeyDriver(participant, st, op.cfg)

    def on_step(t, info):
        driver.on_step(t, info)
        if info["segment"] == 8 and apparatus.grip > 0.25:
            key(pygame.K_SPACE)  # the last one is read by the trial-complete screen

    start()
    rec, go_on = run_station_trial(apparatus, TrialSpec("keys", 1, 2, 0), op, AssistanceConfig(),
                                   k=1, n=6, on_step=on_step)
    m = rec.manifest
    assert m["outcome"] == {"kind": "success", "reason": "completed"}, participant.phase
    assert 10 < m["completion_time_s"] < 60
    assert [s for _, s, _ in m["segment_transitions"]] == list(range(9))
    stats = m["operator_stats"]
    assert stats["input"] == "keyboard" and stats["keyboard"]["key_presses"] > 20
    # the view was shown at the steady rate: one frame every control_hz / display_hz steps
    assert stats["view_frames"] == pytest.approx(len(rec.arrays["t"]) / op.frame_every, abs=1)
    # the window shows the scene (not a blank surface)
    assert np.asarray(pygame.surfarray.pixels3d(st.screen)).std() > 5
    # the overlay knew the trial and the assistance state; Space on the complete screen goes on
    assert st.trial_label() == "Trial 1 of 6" and st.assist_shown is False
    assert go_on is True


def _hold(apparatus, op, press_at, release_at, k=pygame.K_d, steps=40):
    """Run a short trial holding ``k`` from step ``press_at`` to ``release_at``; return the
    commands and commanded tip positions per step."""
    cmds, p_des = [], []
    n = [0]

    def on_step(t, info):
        cmds.append(op.last_command)
        p_des.append(apparatus.p_des.copy())
        n[0] += 1
        if n[0] == press_at:
            key(k)
        if n[0] == release_at:
            key(k, down=False)
        if n[0] == steps:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)

    start()
    rec = run_episode(apparatus, TrialSpec("hold", 0, 0, 0), op, AssistanceConfig(),
                      on_step=on_step)
    return rec, cmds, np.array(p_des)


def test_holding_moves_continuously_and_release_stops_within_one_step(apparatus, operator):
    op = operator()
    rec, cmds, p = _hold(apparatus, op, press_at=5, release_at=25)
    # a key posted after step k acts in step k + 1; held, every step moves at linear_speed
    v = np.array([c.linear_velocity for c in cmds])
    assert np.allclose(v[:5], 0)
    assert np.allclose(v[5:25], [op.cfg.linear_speed, 0, 0])  # view x is world x here
    # released after step 25: the very next command is zero and the set point stops there
    assert np.allclose(v[25:], 0)
    assert np.allclose(p[25:], p[24])
    dx = p[24, 0] - p[4, 0]
    assert dx == pytest.approx(20 * op.cfg.linear_speed * apparatus.dt, rel=1e-6)
    assert rec.manifest["outcome"] == {"kind": "aborted", "reason": "experimenter"}


def test_modes_rotation_and_jaws(apparatus, operator):
    op = operator()
    start()
    seen = {}
    n = [0]
    script = {
        2: [(pygame.K_d, True), (pygame.K_LSHIFT, True)],     # slow
        4: [(pygame.K_LSHIFT, False), (pygame.K_LCTRL, True)],  # fast
        6: [(pygame.K_LCTRL, False), (pygame.K_d, False), (pygame.K_i, True)],  # pitch+
        8: [(pygame.K_i, False), (pygame.K_o, True)],          # roll+
        10: [(pygame.K_o, False), (pygame.K_q, True)],         # open jaws
        40: [(pygame.K_q, False)],
    }

    def on_step(t, info):
        n[0] += 1
        seen[n[0]] = (op.last_command, apparatus.tip_rotation)
        for k, down in script.get(n[0], []):
            key(k, down)
        if n[0] == 45:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)

    run_episode(apparatus, TrialSpec("modes", 0, 0, 0), op, AssistanceConfig(), on_step=on_step)
    c = op.cfg
    assert seen[3][0].linear_velocity[0] == pytest.approx(c.linear_speed * c.slow_factor)
    assert seen[5][0].linear_velocity[0] == pytest.approx(c.linear_speed * c.fast_factor)
    # pitch turns about the jaw-opening axis, roll about the approach axis (tool frame)
    w7, R6 = seen[7][0].angular_velocity, seen[6][1]
    assert np.allclose(w7, c.angular_speed * R6[:, 0], atol=0.02)
    w9, R8 = seen[9][0].angular_velocity, seen[8][1]
    assert np.allclose(w9, c.angular_speed * R8[:, 2], atol=0.02)
    # jaws ramp at grip_rate while held, up to grip_open_rad, and stay when released
    g = [seen[i][0].grip for i in range(11, 46)]
    assert g[0] == pytest.approx(c.grip_rate * apparatus.dt)
    assert np.all(np.diff(g) >= -1e-12) and max(g) == pytest.approx(c.grip_open_rad)
    assert g[-1] == pytest.approx(c.grip_open_rad)


def test_focus_loss_forgets_held_keys(make_station):
    st = make_station()
    key(pygame.K_d)
    st.pump()
    assert st.keyboard.intent().translate[0] == 1
    pygame.event.post(pygame.event.Event(pygame.WINDOWFOCUSLOST))
    st.pump()
    assert not st.keyboard.held and st.keyboard.intent().translate[0] == 0


def test_key_map_is_configurable(make_station):
    cfg = small_cfg(key_map={"x_pos": ["h"], "open": "z"})
    st = make_station(cfg)
    key(pygame.K_h)
    key(pygame.K_z)
    st.pump()
    it = st.keyboard.intent()
    assert it.translate[0] == 1 and it.grip == 1
    key(pygame.K_d)  # no longer bound
    st.pump()
    assert st.keyboard.actions() == {"x_pos", "open"}
    # left out actions keep their default keys
    assert st.keyboard.names["x_neg"] == ["a", "left"]


def test_paced_to_the_wall_clock_the_view_runs_at_its_steady_rate(make_station):
    """A short trial on the wall clock: frames come every control_hz / display_hz steps."""
    from study.sim.apparatus import Apparatus
    from study.sim.config import ApparatusConfig

    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    cfg.realtime = True
    cfg.task.timeout_s = 1.5
    ap = Apparatus(cfg)
    oc = small_cfg()
    oc.window.display_hz = 25
    op = DeviceOperator(oc, ap, make_station(oc))
    start()
    try:
        rec = run_episode(ap, TrialSpec("paced", 0, 0, 0), op, AssistanceConfig(),
                          on_step=lambda t, i: None)
    finally:
        ap.close()
    m = rec.manifest
    assert m["outcome"]["reason"] == "timeout" and m["wall_time_s"] >= 1.45
    ft = np.array(op.station.frame_times)
    fps = (len(ft) - 1) / (ft[-1] - ft[0])
    s = m["operator_stats"]
    assert s["view_frames"] + s["view_frames_skipped"] == pytest.approx(
        len(rec.arrays["t"]) / op.frame_every, abs=1)
    if s["view_frames_skipped"] == 0:
        assert fps == pytest.approx(25, rel=0.2)
    else:  # a busy machine: due frames were dropped to keep the tool on the wall clock
        assert fps >= 25 / 3 * 0.8


def test_the_view_scales_to_a_resized_window(apparatus, make_station):
    st = make_station()
    st.show_view(apparatus, [("Trial 1 of 1", (255, 255, 255))])
    pygame.display.set_mode((900, 600), pygame.RESIZABLE)  # what a resize leaves us with
    st.show_view(apparatus)
    px = pygame.surfarray.array3d(st.screen)  # (W, H, 3)
    assert px.shape[:2] == (900, 600)
    assert px[:40].max() == 0 and px[-40:].max() == 0  # bars left and right (aspect kept)
    assert px[100:800].std() > 5  # the view fills the middle


def test_a_slow_view_drops_frames_rather_than_slowing_the_tool(make_station):
    """If showing a frame takes longer than the control budget (a busy machine), due frames are
    dropped (at most two in a row) and the trial stays on the wall clock."""
    import time

    from study.sim.apparatus import Apparatus
    from study.sim.config import ApparatusConfig

    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    cfg.realtime = True
    cfg.task.timeout_s = 1.5
    ap = Apparatus(cfg)
    oc = small_cfg()
    oc.window.display_hz = 50
    st = make_station(oc)
    st.frame_hook = lambda img, t: time.sleep(0.045)  # each frame costs 2+ control steps
    op = DeviceOperator(oc, ap, st)
    start()
    try:
        rec = run_episode(ap, TrialSpec("slow", 0, 0, 0), op, AssistanceConfig())
    finally:
        ap.close()
    s = rec.manifest["operator_stats"]
    assert s["view_frames_skipped"] > 0.4 * s["view_frames"]
    assert s["view_frames"] >= len(rec.arrays["t"]) / 3 - 1  # never more than 2 dropped in a row
    # A view that blocked the loop would take >= 75 steps x 45 ms = 3.4 s of wall time for these
    # 1.5 s; dropping frames keeps it near 1.5 s. The bound leaves room for a loaded machine
    # (speed itself is measured by the benchmark, not asserted here).
    assert rec.manifest["wall_time_s"] < 2.6
