"""The participant's screens on a real X server (Xvfb), captured from the server: welcome,
instructions with the device's controls drawn (keyboard and gamepad), the ready screen, the
running view with its marked pegs (and without them), the help overlay toggled by H through the
X server, pause, trial complete, rest, questionnaire, end, and text in a non-Latin script. The
strings each screen drew (``Station.last_texts``) carry no experimenter information.

Besides: the recorded frames of a synthetic trial are bit-identical with the marks on and off,
and the instruction texts are validated. ``DOCS=1`` copies the captured screens to
docs/station/.
"""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from contracts.errors import ConfigError
from study.protocol.schema import InstructionsConfig, ProtocolConfig
from xserver import XServer, require_tools

HERE = Path(__file__).parent
DOCS = HERE.parents[1] / "docs" / "station"
SCREENS = ("welcome", "instructions_familiarisation", "instructions_test", "ready",
           "trial_view", "help_overlay", "help_hidden", "trial_view_unmarked", "paused",
           "complete", "rest", "questionnaire", "end", "instructions_gamepad",
           "help_overlay_gamepad", "cjk_0", "cjk_1")
#: What only the experimenter may see: outcomes, reasons, the keys that stop or abort.
EXPERIMENTER_WORDS = ("Reason", "timeout", "failed", "aborted", "Escape", "Esc", "stop the session",
                      "Abort", "[experimenter]")


def _capture(out):
    xs = XServer()
    try:
        r = subprocess.run([sys.executable, str(HERE / "x11_screens.py"), xs.display, str(out)],
                           env=xs.env(MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl",
                                      SDL_AUDIODRIVER="dummy"),
                           capture_output=True, text=True, timeout=300)
    finally:
        xs.close()
    return r


@pytest.fixture(scope="module")
def screens(tmp_path_factory):
    require_tools()
    out = tmp_path_factory.mktemp("screens")
    r = _capture(out)
    if r.returncode != 0 and "could not be opened" in r.stderr:
        # the X server itself went away during the capture (seen once in four full runs with
        # another worker's Xvfb beside it): capture again on a fresh one, and say so
        print(f"x11_screens: the X server was lost ({r.stderr.strip().splitlines()[-1]}); "
              "capturing again on a fresh one", file=sys.stderr)
        r = _capture(out)
    assert r.returncode == 0 and "done" in r.stdout, r.stderr[-3000:]
    imgs = {n: np.asarray(Image.open(out / f"{n}.png").convert("RGB")) for n in SCREENS}
    texts = json.loads((out / "texts.json").read_text())
    info = json.loads((out / "marks.json").read_text())
    if os.environ.get("DOCS"):
        DOCS.mkdir(exist_ok=True)
        for n in SCREENS:
            shutil.copy(out / f"{n}.png", DOCS / f"{n}.png")
    return imgs, texts, info


def _text_pixels(region: np.ndarray) -> int:
    return int(np.sum(np.all(region > 200, axis=-1)))


def test_every_screen_is_drawn_with_its_text(screens):
    imgs, texts, _ = screens
    blank = np.zeros((480, 640, 3), np.uint8)
    for name in SCREENS:
        img = imgs[name]
        assert img.shape == (480, 640, 3), name
        assert img.mean() > 12 and img.std() > 10, f"{name} is black"
        # the title region differs from an empty page, and some text is drawn
        assert np.abs(img[:80].astype(int) - blank[:80]).mean() > 5 or \
            _text_pixels(img[150:330]) > 100, name
        assert texts[name], name
    ins = InstructionsConfig()
    assert texts["welcome"][0] == ins.welcome_title and any("Grasp the tube" in t
                                                              for t in texts["welcome"])
    assert texts["instructions_familiarisation"][0] == ins.familiarisation_title
    assert texts["instructions_test"][0] == ins.test_title
    assert texts["rest"][0] == ins.rest_title and "1:35" in texts["rest"]
    assert texts["questionnaire"][0] == ins.questionnaire_title
    assert texts["end"][0] == ins.end_title


def test_the_controls_are_drawn_for_the_device(screens):
    """The keyboard's key caps with their labels; the gamepad's buttons with theirs."""
    _, texts, _ = screens
    kb = texts["instructions_familiarisation"]
    for cap, label in (("W", "away"), ("S", "toward"), ("A", "left"), ("D", "right"),
                       ("R", "up"), ("F", "down"), ("Q", "open jaws"), ("E", "close jaws"),
                       ("Space", "start"), ("H", "help")):
        assert cap in kb and label in kb, (cap, label)
    pad = texts["instructions_gamepad"]
    for name in ("A", "B", "X", "Y", "LB", "RB", "LT", "RT", "Back", "Start"):
        assert name in pad, name
    assert "move the tool" in pad and "turn the wrist" in pad and "close jaws" in pad
    assert "help" in pad and "pause" in pad      # Back: help; pause moved to Guide


def test_the_ready_screen_says_what_to_do_and_how(screens):
    imgs, texts, _ = screens
    ready = texts["ready"]
    ins = InstructionsConfig()
    assert any("Practice trial" in t for t in ready) and "Trial 1 of 12 - Practice trial" in ready
    assert ins.task_short.split(",")[0] in " ".join(ready)
    assert "Press Space to start" in ready and "H: show the controls" in ready
    h, w = imgs["ready"].shape[:2]
    assert _text_pixels(imgs["ready"][h // 3: 2 * h // 3, w // 6: 5 * w // 6]) > 300


def test_the_help_overlay_toggles_with_h(screens):
    imgs, texts, info = screens
    t = info["toggles"]
    assert t == {"on": True, "visible_after_first": True, "off": True,
                 "visible_after_second": False}
    assert "Controls" in texts["help_overlay"] and "W" in texts["help_overlay"]
    assert "Controls" not in texts["help_hidden"] and "H: show the controls" in \
        texts["help_hidden"]
    diff = np.abs(imgs["help_overlay"].astype(int) - imgs["help_hidden"].astype(int))
    assert diff.mean() > 10                          # the panel covers most of the view
    assert "Controls" in texts["help_overlay_gamepad"] and "Back" in texts["help_overlay_gamepad"]


def test_no_experimenter_information_on_the_participants_screen(screens):
    _, texts, info = screens
    for name in SCREENS:
        drawn = " ".join(texts[name])
        for word in EXPERIMENTER_WORDS:
            assert word not in drawn, (name, word, drawn)
    assert texts["complete"][:2] == ["Trial 1 of 12", "Trial complete"]
    # the failed trial's outcome and the session keys went to the experimenter instead
    assert info["notes"] == ["Trial 1 of 12: failed (timeout); Space: next trial, Escape: "
                             "stop the session"]
    assert "Paused" in texts["paused"] and "Please wait" in texts["paused"]
    assert not any("Assistance" in t for n in SCREENS for t in texts[n])


def test_the_pegs_are_marked_where_marking_is_on(screens):
    """At the origin peg's halo (beside the tube) and the target peg's, the marked view has the
    marks' yellow and green; the unmarked view has the board there."""
    imgs, _, info = screens
    on, off = imgs["trial_view"].astype(int), imgs["trial_view_unmarked"].astype(int)
    for name, hue in (("origin", "yellow"), ("target", "green")):
        x, y = (int(round(v)) for v in info["marks"][name])
        a = on[y - 2:y + 3, x - 2:x + 3].reshape(-1, 3).mean(0)
        b = off[y - 2:y + 3, x - 2:x + 3].reshape(-1, 3).mean(0)
        assert np.abs(a - b).sum() > 60, (name, a, b)
        if hue == "yellow":
            assert a[0] > b[0] + 20 and a[2] < b[2], (name, a, b)     # more red, less blue
        else:
            assert a[1] > a[0] + 30 and a[1] > a[2] + 30, (name, a, b)
        assert abs(b[1] - b[0]) < 40                                 # the grey-green board
    assert info["marks"]["current_rgba"][:3] == pytest.approx([1.0, 0.78, 0.1], abs=1e-3)
    assert info["marks"]["goal_rgba"][:3] == pytest.approx([0.2, 0.9, 0.3], abs=1e-3)


def test_non_latin_text_renders_with_glyphs(screens):
    """Two different CJK strings draw different pixels (boxes would look alike), and no note
    about missing glyphs was made."""
    imgs, texts, info = screens
    if info["font_notes"] and not os.environ.get("CI"):
        pytest.skip(f"no CJK font installed (make setup installs fonts-wqy-microhei): "
                    f"{info['font_notes'][0]}")
    a, b = imgs["cjk_0"].astype(int), imgs["cjk_1"].astype(int)
    assert np.abs(a - b)[:120].mean() > 3
    assert _text_pixels(imgs["cjk_0"][:120]) > 300
    assert info["font_notes"] == []


def test_recorded_frames_are_identical_with_marking_on_and_off():
    """A synthetic trial recording frames: the same frames, bit for bit, and the same
    kinematics, with the marks coloured in the model and with no marks at all."""
    from study.operators import make_operator
    from study.sim.apparatus import Apparatus
    from study.sim.config import ApparatusConfig, AssistanceConfig
    from study.sim.episode import TrialSpec, run_episode
    from study.sim.operators.config import SyntheticOperatorConfig

    runs = []
    for mark in (True, False):
        cfg = ApparatusConfig()
        cfg.view.mark_target = mark
        cfg.task.timeout_s = 4.0
        ap = Apparatus(cfg)
        if mark:   # coloured as the station colours them: still not in the recorded frames
            ap.model.site_rgba[[ap.model.site(f"mark_left_{k}").id for k in range(3)]] = \
                (1, 0.78, 0.1, 0.65)
            ap.model.site_rgba[ap.model.site("mark_centre").id] = (0.3, 0.75, 1.0, 0.6)
        op = make_operator(SyntheticOperatorConfig(), ap, 1, 2)
        rec = run_episode(ap, TrialSpec("mark", 1, 2, 5), op, AssistanceConfig())
        runs.append(rec.arrays)
        ap.close()
    on, off = runs
    assert on["frames"].shape[0] > 10
    assert np.array_equal(on["frames"], off["frames"])
    assert np.array_equal(on["kinematics"], off["kinematics"])


def test_instruction_texts_are_validated():
    with pytest.raises(ConfigError, match=r"protocol.instructions.ready='Press \{go\}' is "
                                          r"invalid: unknown placeholder \{go\}"):
        InstructionsConfig(ready="Press {go}")
    with pytest.raises(ConfigError, match=r"protocol.instructions.end=.* found \\x1b"):
        InstructionsConfig(end="Bye\x1b[2J")
    with pytest.raises(ConfigError, match="protocol.instructions.rest_title"):
        InstructionsConfig(rest_title="two\nlines")
    with pytest.raises(ConfigError, match="protocol.instructions.task=.* at most 1000"):
        InstructionsConfig(task="x" * 1001)
    with pytest.raises(ConfigError, match="protocol.instructions.legend.open"):
        InstructionsConfig(legend=type(InstructionsConfig().legend)(open="o" * 30))
    ins = InstructionsConfig(task="第一行\n第二行", rest="休息 {seconds}")
    assert ins.format("rest", seconds="1:00") == "休息 1:00"
    from study.protocol.schema import BlockConfig
    p = ProtocolConfig(name="t", blocks=[BlockConfig(phase="test", condition="unassisted",
                                                    trials=1)])
    assert p.show_assistance_state is False and p.instructions == InstructionsConfig()
