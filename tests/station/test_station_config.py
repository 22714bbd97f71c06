"""The operator configs in protocols/, their checks, make_operator, and `study trial` with a
device operator as a user runs it."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from contracts.errors import ConfigError
from contracts.interfaces import Operator
from study.config import compose, to_object
from study.operators import make_operator
from study.sim.apparatus import Apparatus
from study.sim.config import ApparatusConfig
from study.sim.operators import make_operator as sim_make_operator
from study.sim.operators.config import (
    DEFAULT_KEY_MAP, DeviceOperatorConfig, GamepadConfig, StationWindowConfig,
)
from study.station import DeviceOperator, resolve_key_map
from study.station._pygame import init
from study.trialfile import read_trial

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols" / "operator"


def test_documented_key_map_is_the_default():
    doc = yaml.safe_load((PROTOCOLS / "keyboard.yaml").read_text())["key_map"]
    assert doc == DEFAULT_KEY_MAP
    gp = yaml.safe_load((PROTOCOLS / "gamepad.yaml").read_text())["gamepad"]
    d = GamepadConfig()
    assert (gp["axes"], gp["triggers"], gp["buttons"]) == (d.axes, d.triggers, d.buttons)


@pytest.mark.parametrize("name", ["keyboard", "gamepad", "network"])
def test_operator_configs_compose(name):
    cfg = to_object(compose("trial", [f"operator={name}", "operator.window.display_hz=30",
                                      "operator.key_map.open=[z]"]))
    op = cfg.operator
    assert isinstance(op, DeviceOperatorConfig) and op.kind == name
    assert op.window.display_hz == 30 and op.key_map["open"] == ["z"]
    assert op.key_map["close"] == ["e"]


@pytest.mark.parametrize("override, message", [
    ("operator.deadzone=1.5", "operator.deadzone=1.5 is invalid"),
    ("operator.translation_frame=camera", "operator.translation_frame='camera' is invalid"),
    ("operator.window.display_hz=0", "operator.window.display_hz=0.0 is invalid"),
    ("operator.gamepad.axes.x=up", "operator.gamepad.axes.x='up' is invalid"),
    ("operator.gamepad.buttons.ready=-2", "operator.gamepad.buttons.ready=-2 is invalid"),
    ("operator.network.port=70000", "operator.network.port=70000 is invalid"),
])
def test_bad_values_are_one_line_naming_the_key(override, message):
    with pytest.raises(ConfigError) as exc:
        to_object(compose("trial", ["operator=gamepad", override]))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_key_map_checks():
    init()
    with pytest.raises(ConfigError, match="operator.key_map.open='nokey' is invalid: not a key"):
        resolve_key_map({"open": ["nokey"]})
    with pytest.raises(ConfigError, match="operator.key_map.open='d' is invalid: the key is "
                                          "already bound to 'x_pos'"):
        resolve_key_map({"open": "d"})
    with pytest.raises(ConfigError, match="operator.key_map.jump"):
        DeviceOperatorConfig(key_map={"jump": "j"})
    with pytest.raises(ConfigError, match="operator.window.render_width"):
        StationWindowConfig(render_width=4)


def test_make_operator_builds_the_station_and_paces_a_person_in_real_time(capsys):
    """study.operators.make_operator injects the station's device operator into the simulation's
    make_operator; the simulation alone refuses a device config instead of opening a window."""
    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    ap = Apparatus(cfg)
    oc = DeviceOperatorConfig()
    oc.window.render_width, oc.window.render_height = 160, 120
    with pytest.raises(TypeError, match="person's device"):
        sim_make_operator(oc, ap, 0, 0)
    op = make_operator(oc, ap, 0, 0)
    try:
        assert isinstance(op, DeviceOperator) and isinstance(op, Operator)
        assert op.wants_frames is False and ap.cfg.realtime is True
        assert "pacing the trial to the wall clock" in capsys.readouterr().err
        assert make_operator(oc, ap, 0, 0).station is op.station  # one window per session
    finally:
        op.close()
        ap.close()


def test_render_size_beyond_the_offscreen_buffer_is_refused(make_station):
    from study.errors import UserError

    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    oc = DeviceOperatorConfig()
    oc.window.render_width = 1280
    ap = Apparatus(cfg)
    try:
        with pytest.raises(UserError, match="operator.window.render_width=1280 is invalid: at "
                                            "most 640"):
            make_station(oc).attach(ap)
    finally:
        ap.close()


def test_study_trial_with_the_keyboard_runs_in_the_window(tmp_path):
    """`study trial operator=keyboard apparatus.realtime=true` as a user runs it (headless: SDL's
    dummy driver; no ready screen, so nobody has to press a key, and a short timeout)."""
    env = dict(os.environ, MUJOCO_GL="egl", SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    r = subprocess.run(
        [sys.executable, "-m", "study.cli", "trial", "operator=keyboard", "apparatus.realtime=true",
         "apparatus.task.timeout_s=0.6", "operator.window.ready_screen=false",
         "apparatus.frames.enabled=false", "out=t"],
        cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    (path,) = (tmp_path / "t").glob("*.trial.zip")
    m = read_trial(path).manifest
    assert m["outcome"] == {"kind": "failed", "reason": "timeout"}
    assert m["paced_realtime"] is True and m["wall_time_s"] >= 0.55
    assert m["operator_stats"]["input"] == "keyboard" and m["operator_stats"]["view_frames"] >= 10
