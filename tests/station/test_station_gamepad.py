"""Gamepad mapping with injected joystick events (real pygame events through the real window
code; only the device enumeration is a fake object behind pygame.joystick's small interface)."""
import threading
import time

import numpy as np
import pytest

from station_helpers import key, small_cfg, start
from study.sim.config import AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.station._pygame import pygame
from study.station.inputs import shape


class FakePad:
    def __init__(self, instance_id: int, name: str = "Fake pad") -> None:
        self.instance_id, self.name = instance_id, name

    def init(self) -> None:
        pass

    def get_instance_id(self) -> int:
        return self.instance_id

    def get_name(self) -> str:
        return self.name


class FakeJoystickAPI:
    """pygame.joystick's get_count / Joystick, over a list of plugged-in pads."""

    def __init__(self, n: int = 1) -> None:
        self.pads = [FakePad(i) for i in range(n)]

    def get_count(self) -> int:
        return len(self.pads)

    def Joystick(self, i: int) -> FakePad:  # noqa: N802 - pygame's name
        return self.pads[i]


def axis(a: int, v: float, iid: int = 0) -> None:
    pygame.event.post(pygame.event.Event(pygame.JOYAXISMOTION, instance_id=iid, axis=a, value=v))


def button(b: int, down: bool = True, iid: int = 0) -> None:
    pygame.event.post(pygame.event.Event(pygame.JOYBUTTONDOWN if down else pygame.JOYBUTTONUP,
                                         instance_id=iid, button=b))


def test_dead_zone_and_response_curve():
    assert shape(0.1, 0.12, 1.5) == 0.0
    assert shape(-0.12, 0.12, 1.5) == 0.0
    assert shape(1.0, 0.12, 1.5) == 1.0 and shape(-1.0, 0.12, 1.5) == -1.0
    assert shape(0.56, 0.12, 1.5) == pytest.approx(0.5 ** 1.5)
    assert shape(0.56, 0.12, 1.0) == pytest.approx(0.5)
    xs = np.linspace(0.0, 1.0, 50)
    assert np.all(np.diff([shape(x, 0.12, 1.5) for x in xs]) >= 0)  # monotonic


def _gamepad_trial(apparatus, operator, script, steps, api=None):
    cfg = small_cfg("gamepad")
    op = operator(cfg, joystick_api=api or FakeJoystickAPI())
    cmds = {}
    n = [0]

    def on_step(t, info):
        n[0] += 1
        cmds[n[0]] = (op.last_command, apparatus.tip_rotation)
        for f in script.get(n[0], []):
            f()
        if n[0] == steps:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)

    start()
    rec = run_episode(apparatus, TrialSpec("pad", 0, 0, 0), op, AssistanceConfig(),
                      on_step=on_step)
    return op, rec, cmds


def test_axes_triggers_and_buttons_map_to_the_same_commands(apparatus, operator):
    script = {
        2: [lambda: axis(0, 1.0)],                                  # left stick right
        4: [lambda: axis(0, 0.08)],                                 # inside the dead zone
        6: [lambda: axis(0, 0.56), lambda: axis(1, -1.0)],          # half, and stick up
        8: [lambda: axis(0, 0.0), lambda: axis(1, 0.0), lambda: axis(5, 1.0)],  # right trigger
        10: [lambda: axis(5, -1.0), lambda: button(5)],             # RB: roll +
        12: [lambda: button(5, False), lambda: button(2), lambda: axis(0, 1.0)],  # X held: slow
        14: [lambda: button(2, False), lambda: axis(0, 0.0), lambda: axis(0, 1.0, iid=7)],
        16: [lambda: button(1)],                                    # B: open the jaws
        20: [lambda: button(1, False)],
    }
    op, rec, c = _gamepad_trial(apparatus, operator, script, 24)
    cfg = op.cfg
    s, dz, ex = cfg.linear_speed, cfg.deadzone, cfg.gamepad.exponent
    v = {k: c[k][0].linear_velocity for k in c}
    assert np.allclose(v[1], 0)
    assert np.allclose(v[3], [s, 0, 0])
    assert np.allclose(v[5], 0)                                     # dead zone
    assert np.allclose(v[7], [s * shape(0.56, dz, ex), s, 0])       # curve; y inverted
    assert np.allclose(v[9], [0, 0, s])                             # trigger raises the tip
    w11, R10 = c[11][0].angular_velocity, c[10][1]
    assert np.allclose(v[11], 0) and np.allclose(w11, cfg.angular_speed * R10[:, 2], atol=0.02)
    assert np.allclose(v[13], [s * cfg.slow_factor, 0, 0])          # slow button
    assert np.allclose(v[15], 0)                                    # another pad is ignored
    g = [c[k][0].grip for k in range(17, 23)]
    assert g[0] == pytest.approx(cfg.grip_rate * apparatus.dt) and np.all(np.diff(g[:4]) > 0)
    assert g[4] == g[5] == g[3]  # released: the jaws hold
    assert rec.manifest["operator_stats"]["input"] == "gamepad"


def test_unplugging_pauses_the_trial_and_says_so(apparatus, operator):
    api = FakeJoystickAPI()
    shown = []
    state = {}

    def unplug():
        api.pads.clear()
        pygame.event.post(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=0))

    def participant():
        time.sleep(0.3)
        state["paused"] = op_ref[0].paused
        button(7)               # Start: ignored, no pad
        key(pygame.K_SPACE)     # Space: refused while the pad is missing
        time.sleep(0.3)
        state["still"] = op_ref[0].paused
        api.pads.append(FakePad(1))
        pygame.event.post(pygame.event.Event(pygame.JOYDEVICEADDED, device_index=0))
        time.sleep(0.2)
        button(7, iid=1)        # Start on the pad that came back resumes

    op_ref = []
    script = {2: [lambda: axis(0, 1.0)], 10: [unplug, lambda: threading.Thread(
        target=participant).start()], 12: [lambda: axis(0, 1.0, iid=1)]}
    cfg = small_cfg("gamepad")
    op = operator(cfg, joystick_api=api)
    op_ref.append(op)
    real_show = op.station.show_screen
    op.station.show_screen = lambda lines, *a, **k: (shown.append([s for s, _ in lines]),
                                                     real_show(lines, *a, **k))
    cmds = {}
    n = [0]

    def on_step(t, info):
        n[0] += 1
        cmds[n[0]] = op.last_command.linear_velocity.copy()
        for f in script.get(n[0], []):
            f()
        if n[0] == 16:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)

    start()
    rec = run_episode(apparatus, TrialSpec("unplug", 0, 0, 0), op, AssistanceConfig(),
                      on_step=on_step)
    assert state["paused"] == "device" and state["still"] == "device"
    assert any("Gamepad disconnected: trial paused" in ln for lines in shown for ln in lines)
    assert any("Reconnect the gamepad to go on" in ln for lines in shown for ln in lines)
    # motion stopped at the unplug (the pad's state is forgotten) and came back with the new pad
    assert np.allclose(cmds[11], 0) and np.allclose(cmds[13], [cfg.linear_speed, 0, 0])
    s = rec.manifest["operator_stats"]
    assert s["pauses"][0]["cause"] == "device" and s["pauses"][0]["wall_s"] > 0.5
    assert s["gamepad"] == {"disconnects": 1, "connects": 1}
    assert rec.manifest["outcome"] == {"kind": "aborted", "reason": "experimenter"}


def test_aborting_while_unplugged_records_a_device_abort(apparatus, operator):
    api = FakeJoystickAPI()

    def unplug():
        api.pads.clear()
        pygame.event.post(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=0))
        key(pygame.K_ESCAPE)
        key(pygame.K_ESCAPE)

    op, rec, _ = _gamepad_trial(apparatus, operator, {5: [unplug]}, 1000, api=api)
    assert rec.manifest["outcome"] == {"kind": "aborted", "reason": "device"}
    assert len(rec.arrays["t"]) == 5


def test_no_gamepad_the_ready_screen_waits_for_one(apparatus, operator):
    api = FakeJoystickAPI(0)
    op = operator(small_cfg("gamepad"), joystick_api=api)
    assert not op.station.gamepad.connected

    def plug():
        time.sleep(0.3)
        api.pads.append(FakePad(3))
        pygame.event.post(pygame.event.Event(pygame.JOYDEVICEADDED, device_index=0))
        time.sleep(0.1)
        button(7, iid=3)

    key(pygame.K_SPACE)  # refused: no gamepad yet
    th = threading.Thread(target=plug)
    th.start()
    t0 = time.perf_counter()
    n = [0]

    def on_step(t, info):
        n[0] += 1
        if n[0] == 2:
            key(pygame.K_ESCAPE)
            key(pygame.K_ESCAPE)

    rec = run_episode(apparatus, TrialSpec("np", 0, 0, 0), op, AssistanceConfig(),
                      on_step=on_step)
    th.join()
    assert time.perf_counter() - t0 >= 0.35  # it waited for the pad and its Start button
    assert op.station.gamepad.connected and len(rec.arrays["t"]) == 2
