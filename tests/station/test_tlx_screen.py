"""The NASA-TLX on the participant's screen (study.station.tlx_screen).

Fast tests drive the real form loop under SDL's dummy driver with posted events (keys, mouse
clicks, a gamepad's hat and buttons); the X11 tests run the form in its own process on Xvfb and
fill it in through the X server with xdotool, key presses and mouse clicks, as a person's keyboard
and mouse reach it. ``TLX_SCREENSHOTS=DIR`` saves the scale, comparison and review screens of the
X11 keyboard run as PNGs in DIR (docs/station/ holds the committed ones).
"""
import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from contracts.errors import ConfigError
from contracts.tlx_form import TlxFormSpec
from station_helpers import small_cfg
from study.station._pygame import pygame
from study.station.tlx_screen import (ScreenForm, run_screen_form, take_form_on_screen,
                                      takes_form_on_screen)
from study.station.window import StationTimeout
from study.tlx.scales import KEYS, Pick, TlxForm, presentation, presentation_rng

HERE = Path(__file__).parent
TITLE = "NASA-TLX for the block just finished (block 2)"


def _cfg(kind="keyboard", w=640, h=480):
    cfg = small_cfg(kind)
    cfg.window.width, cfg.window.height = w, h
    return cfg


def post_key(k, mod=0):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=mod))
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=k, mod=mod))


def post_click(pos):
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=pos, button=1))
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=pos, button=1))


def scale_presses(value, step):
    """Arrow presses that set a scale to ``value``: the first puts the mark at 50."""
    n = int(round((value - 50) / step))
    return [pygame.K_RIGHT] * (1 + max(n, 0)) + [pygame.K_LEFT] * max(-n, 0)


def pick_presses(left, right, chosen):
    return [pygame.K_LEFT if chosen == left else pygame.K_RIGHT]


RATINGS = {"mental": 65, "physical": 30, "temporal": 50, "performance": 0, "effort": 100,
           "frustration": 45}


def choose(left, right):
    """The scripted participant's pick: the scale earlier in KEYS."""
    return left if KEYS.index(left) < KEYS.index(right) else right


def expected_form(spec, ratings, seed):
    picks = ()
    if spec.weighted:
        picks = tuple(Pick(i, a, b, choose(a, b))
                      for i, (a, b) in enumerate(presentation(np.random.default_rng(seed)), 1))
    if spec.per_scale:
        return TlxForm(ratings, picks, spec)
    from dataclasses import replace
    full = TlxForm(ratings, picks, replace(spec, record="scales"))
    return TlxForm.score_only(full.wwl if spec.weighted else full.raw_tlx, spec)


def post_whole_form(spec, ratings, seed, *, unset_returns=0):
    step = spec.step or 1
    for _ in range(unset_returns):
        post_key(pygame.K_RETURN)       # refused: the scale is not set
    for k in KEYS:
        for key in scale_presses(ratings[k], step):
            post_key(key)
        post_key(pygame.K_RETURN)
    if spec.weighted:
        for a, b in presentation(np.random.default_rng(seed)):
            post_key(pygame.K_RETURN)   # refused: no side chosen yet
            post_key(pick_presses(a, b, choose(a, b))[0])
            post_key(pygame.K_RETURN)


@pytest.mark.parametrize("form_id", ["weighted-step5-scales", "weighted-step1-scales",
                                     "raw-step5-scales", "raw-step1-scales",
                                     "weighted-continuous-scales", "weighted-step5-score",
                                     "raw-step1-score"])
def test_keys_fill_in_the_form_as_pressed(make_station, form_id):
    spec = TlxFormSpec.from_id(form_id)
    ratings = dict(RATINGS, temporal=47 if spec.step != 5 else 50)
    st = make_station(_cfg())
    post_whole_form(spec, ratings, 7, unset_returns=3)
    post_key(pygame.K_RETURN)           # review: Save has the focus
    steps = []
    form = run_screen_form(st, spec, np.random.default_rng(7), title=TITLE,
                           progress=steps.append)
    assert form == expected_form(spec, ratings, 7)
    assert form.spec == spec and form.to_dict()["tlx_form"] == form_id
    n_pairs = 15 if spec.weighted else 0
    assert steps == ([f"scale {i} of 6" for i in range(1, 7)]
                     + [f"comparison {i} of 15" for i in range(1, n_pairs + 1)] + ["review"])


def test_the_comparisons_come_in_the_rngs_order_as_the_prompt_records_them(make_station):
    """The same Generator as the prompt form's (presentation_rng): same order, same sides, the
    picks stored as Pick(order, left, right, chosen)."""
    from study.tlx.form import run_form

    spec = TlxFormSpec()
    st = make_station(_cfg())
    # the participant picks the left box each time
    for k in KEYS:
        for key in scale_presses(RATINGS[k], 5):
            post_key(key)
        post_key(pygame.K_TAB)
    for _ in range(15):
        post_key(pygame.K_a)            # the station's x_neg key
        post_key(pygame.K_SPACE)        # the station's ready key
    post_key(pygame.K_SPACE)
    form = run_screen_form(st, spec, presentation_rng(11, 3, 2), title=TITLE)
    shown = presentation(presentation_rng(11, 3, 2))
    assert [(p.order, p.left, p.right, p.chosen) for p in form.picks] == [
        (i, a, b, a) for i, (a, b) in enumerate(shown, 1)]
    # the prompt form given the same answers stores the same form
    answers = [str(RATINGS[k]) for k in KEYS] + ["1"] * 15 + ["y"]
    it = iter(answers)
    import io
    prompt = run_form(presentation_rng(11, 3, 2), ask=lambda _: next(it), out=io.StringIO(),
                      spec=spec)
    assert prompt == form


def test_a_scale_cannot_be_passed_unset_and_back_keeps_the_values(make_station):
    st = make_station(_cfg())
    spec = TlxFormSpec(weighting="raw")
    for _ in range(4):
        post_key(pygame.K_RETURN)
    post_key(pygame.K_RIGHT)            # mental 50
    post_key(pygame.K_RETURN)
    post_key(pygame.K_RETURN)           # physical unset: stays
    post_key(pygame.K_BACKSPACE)        # back to mental, still 50
    post_key(pygame.K_END)              # mental 100
    post_key(pygame.K_RETURN)
    for k in KEYS[1:]:
        post_key(pygame.K_HOME)         # 0
        post_key(pygame.K_TAB)
    post_key(pygame.K_RETURN)
    steps = []
    form = run_screen_form(st, spec, np.random.default_rng(0), title=TITLE,
                           progress=steps.append)
    assert form.ratings == {"mental": 100, **{k: 0 for k in KEYS[1:]}}
    assert steps[:4] == ["scale 1 of 6", "scale 2 of 6", "scale 1 of 6", "scale 2 of 6"]


def test_the_review_screens_change_goes_back(make_station):
    st = make_station(_cfg())
    spec = TlxFormSpec(weighting="raw", resolution="step1")
    ratings = dict(RATINGS)
    post_whole_form(spec, ratings, 0)
    post_key(pygame.K_LEFT)             # review: focus on Change
    post_key(pygame.K_RETURN)           # back to scale 1, values kept
    post_key(pygame.K_RIGHT)            # mental 66
    for _ in range(6):
        post_key(pygame.K_RETURN)       # through the six scales, then the review again
    post_key(pygame.K_3)                # change the third scale only
    post_key(pygame.K_PAGEUP)           # temporal 60
    post_key(pygame.K_RETURN)           # straight back to the review
    post_key(pygame.K_RETURN)           # Save
    steps = []
    form = run_screen_form(st, spec, np.random.default_rng(0), title=TITLE,
                           progress=steps.append)
    assert form.ratings == dict(ratings, mental=66, temporal=60)
    assert steps[6:] == ["review"] + [f"scale {i} of 6" for i in range(1, 7)] + [
        "review", "scale 3 of 6", "review"]


def test_mouse_clicks_fill_in_the_form(make_station):
    st = make_station(_cfg())
    spec = TlxFormSpec()
    sf = ScreenForm(st, spec, np.random.default_rng(5), title=TITLE)
    lay = sf.layout()
    line = lay["line"]
    values = {"mental": 35, "physical": 70, "temporal": 0, "performance": 100, "effort": 55,
              "frustration": 10}
    post_click(lay["next"].center)      # refused: the scale is not set
    for k in KEYS:
        x = line.left + line.width * (values[k] + 1.2) / 100   # a little off the mark: snapped
        post_click((int(x), line.top - 10))
        post_click(lay["next"].center)
    for a, b in sf.pairs:
        post_click(lay["left" if choose(a, b) == a else "right"].center)
        post_click(lay["next"].center)
    post_click(lay["rows"][1].center)   # review: change physical
    post_click((line.left + line.width // 5, line.top - 5))    # 20
    post_click(lay["next"].center)
    post_click(lay["save"].center)
    form = sf.run()
    assert form == expected_form(spec, dict(values, physical=20), 5)


def test_continuous_click_lands_on_a_tenth(make_station):
    st = make_station(_cfg())
    spec = TlxFormSpec(resolution="continuous", weighting="raw")
    sf = ScreenForm(st, spec, np.random.default_rng(0), title=TITLE)
    line = sf.layout()["line"]
    for _ in KEYS:
        post_click((line.left + int(line.width * 0.3333), line.top - 10))
        post_key(pygame.K_RETURN)
    post_key(pygame.K_RETURN)
    form = sf.run()
    v = form.ratings["mental"]
    assert isinstance(v, float) and abs(v - 33.3) < 0.3 and round(v, 1) == v


def test_a_gamepad_fills_in_the_form(make_station):
    from test_station_gamepad import FakeJoystickAPI, button

    cfg = _cfg("gamepad")
    st = make_station(cfg, joystick_api=FakeJoystickAPI())
    ready, back = cfg.gamepad.buttons["ready"], cfg.gamepad.buttons["pause"]
    spec = TlxFormSpec(weighting="raw")

    def hat(x, y):
        pygame.event.post(pygame.event.Event(pygame.JOYHATMOTION, instance_id=0, hat=0,
                                             value=(x, y)))

    def press(b):
        button(b)
        button(b, down=False)

    press(ready)                        # refused: unset
    for i, _ in enumerate(KEYS):
        hat(1, 0)                       # 50
        hat(0, 0)
        if i == 0:
            hat(-1, 0)                  # 45
            hat(0, 0)
        press(ready)
    press(back)                         # back to the last scale
    hat(1, 0)                           # 55
    press(ready)
    press(ready)                        # Save
    form = run_screen_form(st, spec, np.random.default_rng(0), title=TITLE)
    assert form.ratings == dict({k: 50 for k in KEYS}, mental=45, frustration=55)


def test_escape_twice_window_close_and_ctrl_c_save_nothing(make_station, monkeypatch):
    st = make_station(_cfg())
    post_key(pygame.K_RIGHT)
    post_key(pygame.K_ESCAPE)
    post_key(pygame.K_ESCAPE)
    assert run_screen_form(st, TlxFormSpec(), np.random.default_rng(0), title=TITLE) is None
    # one Escape then another key goes on
    pygame.event.clear()
    post_key(pygame.K_ESCAPE)
    post_key(pygame.K_RIGHT)
    post_key(pygame.K_ESCAPE)
    for k in KEYS:
        post_key(pygame.K_RIGHT)
        post_key(pygame.K_RETURN)
    post_key(pygame.K_RETURN)
    form = run_screen_form(st, TlxFormSpec(weighting="raw"), np.random.default_rng(0),
                           title=TITLE)
    assert form.ratings == dict({k: 50 for k in KEYS}, mental=55)
    pygame.event.clear()
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    assert run_screen_form(st, TlxFormSpec(), np.random.default_rng(0), title=TITLE) is None
    assert st.closed_by_user
    st.closed_by_user = False

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(ScreenForm, "draw", interrupted)
    assert run_screen_form(st, TlxFormSpec(), np.random.default_rng(0), title=TITLE) is None
    assert not st.keyboard.held


def test_no_input_times_out_in_tests(make_station):
    st = make_station(_cfg())
    st.max_wait_s = 0.3
    with pytest.raises(StationTimeout, match="scale 1 of 6"):
        run_screen_form(st, TlxFormSpec(), np.random.default_rng(0), title=TITLE)


def test_the_runners_entry_and_where_the_form_is_taken(make_station):
    st = make_station(_cfg())

    class Player:
        def window(self):
            return st

    for k in KEYS:
        post_key(pygame.K_RIGHT)
        post_key(pygame.K_RETURN)
    post_key(pygame.K_RETURN)
    form = take_form_on_screen(Player(), TlxFormSpec(weighting="raw"), np.random.default_rng(0),
                               TITLE)
    assert form.raw_tlx == 50
    assert takes_form_on_screen("participant_screen", Player())
    assert not takes_form_on_screen("experimenter_prompt", Player())
    assert not takes_form_on_screen("participant_screen", object())   # simulated trials


def test_protocol_tlx_where_is_validated_and_defaults_to_the_screen():
    from study.protocol.schema import TlxFormConfig

    assert TlxFormConfig().where == "participant_screen"
    assert TlxFormConfig(where="experimenter_prompt").spec() == TlxFormSpec()
    with pytest.raises(ConfigError, match=r"^protocol.tlx.where='screen' is invalid: allowed: "
                                          r"participant_screen, experimenter_prompt$"):
        TlxFormConfig(where="screen")


# --- on a real X server ---------------------------------------------------------------------


@pytest.fixture
def xserver():
    from xserver import XServer, require_tools

    require_tools()
    xs = XServer()
    yield xs
    xs.close()


class FormProcess:
    """x11_tlx_form.py on the X server, its progress lines read as they come."""

    def __init__(self, xs, form_id, seed, out):
        self.xs = xs
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "x11_tlx_form.py"), form_id, str(seed), str(out)],
            env=xs.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self.win = xs.window_of(self.proc)
        xs.focus(self.win)

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.strip())

    def expect(self, step, timeout=30.0):
        line = self.lines.get(timeout=timeout)
        assert line == step, (line, step)
        time.sleep(0.15)   # the screen is drawn before the next keys come

    def shot(self, name):
        folder = os.environ.get("TLX_SCREENSHOTS")
        img = self.xs.screenshot(self.win)
        if folder:
            from PIL import Image

            Path(folder).mkdir(parents=True, exist_ok=True)
            Image.fromarray(img).save(Path(folder) / name)
        return img

    def finish(self):
        try:
            self.proc.wait(timeout=30)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
        assert self.proc.returncode == 0, self.proc.stderr.read()


def _key_names(keys):
    names = {pygame.K_RIGHT: "Right", pygame.K_LEFT: "Left"}
    return [names[k] for k in keys]


def test_a_participant_fills_in_the_form_by_keys_on_x11(xserver, tmp_path):
    spec = TlxFormSpec()
    out = tmp_path / "form.json"
    fp = FormProcess(xserver, spec.id, 4, out)
    fp.expect("scale 1 of 6")
    unset = fp.shot("tlx-scale-unset.png")
    assert unset.shape[:2] == (480, 640) and unset.mean() > 200      # the white page
    xserver.key("Return")                                           # refused: unset
    for i, k in enumerate(KEYS):
        if i:
            fp.expect(f"scale {i + 1} of 6")
        xserver.key(*_key_names(scale_presses(RATINGS[k], 5)))
        if i == 0:
            time.sleep(0.3)
            marked = fp.shot("tlx-scale.png")
            assert np.sum(np.all(marked == (200, 30, 30), axis=-1)) > 50   # the red mark
        xserver.key("Tab" if i % 2 else "Return")
    for j, (a, b) in enumerate(presentation(np.random.default_rng(4))):
        fp.expect(f"comparison {j + 1} of 15")
        xserver.key("d" if choose(a, b) == b else "a")
        if j == 6:
            time.sleep(0.3)
            fp.shot("tlx-comparison.png")
        xserver.key("space")
    fp.expect("review")
    time.sleep(0.3)
    fp.shot("tlx-review.png")
    xserver.key("Left", "Return")                                   # Change
    fp.expect("scale 1 of 6")
    xserver.key("Right", "Return")                                  # mental 70
    for i in range(2, 7):
        fp.expect(f"scale {i} of 6")
        xserver.key("Return")
    fp.expect("review")
    xserver.key("Return")
    fp.expect("done")
    fp.finish()
    got = json.loads(out.read_text())
    want = expected_form(spec, dict(RATINGS, mental=70), 4)
    assert got["ratings"] == want.ratings
    assert got["picks"] == [p.to_dict() for p in want.picks]
    assert got["wwl"] == pytest.approx(want.wwl)


def test_a_participant_fills_in_a_raw_step1_form_by_mouse_on_x11(xserver, tmp_path):
    spec = TlxFormSpec(resolution="step1", weighting="raw")
    out = tmp_path / "form.json"
    fp = FormProcess(xserver, spec.id, 0, out)

    class Fake:      # the layout of a 640x480 window
        class screen:  # noqa: N801
            @staticmethod
            def get_size():
                return (640, 480)

    lay = ScreenForm(Fake, spec, np.random.default_rng(0), title=TITLE).layout()
    line = lay["line"]
    values = {"mental": 12, "physical": 88, "temporal": 50, "performance": 3, "effort": 64,
              "frustration": 27}

    def click(pos):
        xserver.xdotool("mousemove", "--window", fp.win, str(int(pos[0])), str(int(pos[1])),
                        "click", "1")

    for i, k in enumerate(KEYS):
        fp.expect(f"scale {i + 1} of 6")
        click(lay["next"].center)                                    # refused: unset
        click((line.left + line.width * values[k] / 100 + 0.5, line.top - 12))
        click(lay["next"].center)
    fp.expect("review")
    click(lay["save"].center)
    fp.expect("done")
    fp.finish()
    got = json.loads(out.read_text())
    assert got["ratings"] == values and got["picks"] == [] and got["tlx_form"] == spec.id
