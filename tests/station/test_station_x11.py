"""The participant's window on a real X server (Xvfb), with MuJoCo's default EGL renderer: the
window opens, the ready screen and the running view show the scene and the overlay, keys sent
through the server (xdotool) drive it, and one whole trial is done by scripted key input.

The other station tests use SDL's dummy driver; these are the ones that open a real window.
"""
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from study.trialfile import read_trial
from xserver import XServer, require_tools

HERE = Path(__file__).parent


@pytest.fixture
def xserver():
    require_tools()
    xs = XServer()
    yield xs
    xs.close()


def _scene_shown(img: np.ndarray) -> bool:
    """Not black: the endoscope view fills most of the window with lit, varied pixels."""
    return img.mean() > 30 and img.std() > 15


def _text_pixels(region: np.ndarray) -> int:
    """Near-white pixels (the overlay's and banners' text is drawn in (235, 235, 235))."""
    return int(np.sum(np.all(region > 215, axis=-1)))


@pytest.mark.parametrize("gl", ["egl", "glfw"])
def test_keyboard_trial_in_a_real_x_window(xserver, tmp_path, gl):
    """`study trial operator=keyboard` as a user runs it, on an X display, with MuJoCo rendering
    through EGL (the default) or GLFW: ready screen, Space, the running view with its overlay, a
    held key moves the tool, Escape twice aborts; the trial file records it."""
    env = xserver.env(MUJOCO_GL=gl, PYOPENGL_PLATFORM="egl" if gl == "egl" else "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "study.cli", "trial", "operator=keyboard", "origin=0", "target=1",
         "seed=3", "assistance=none", "apparatus.frames.enabled=false", "out=t"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        win = xserver.window_of(proc)
        xserver.focus(win)
        time.sleep(1.0)
        ready = xserver.screenshot(win)
        assert ready.shape[:2] == (480, 640)
        assert _scene_shown(ready)
        h, w = ready.shape[:2]
        # the banner "Trial 1 / Press Space when ready" in the middle of the dimmed view
        assert _text_pixels(ready[h // 3: 2 * h // 3, w // 4: 3 * w // 4]) > 100
        xserver.key("space")
        time.sleep(1.5)
        running = xserver.screenshot(win)
        assert _scene_shown(running)
        assert running.mean() > ready.mean() + 5          # no longer dimmed
        # the overlay: a dark translucent box in the top-left corner with text in it
        box = running[4:60, 4:150]
        assert _text_pixels(box) > 50
        assert _text_pixels(running[h // 3: 2 * h // 3, w // 4: 3 * w // 4]) < 20  # banner gone
        xserver.xdotool("keydown", "d")
        time.sleep(1.0)
        xserver.xdotool("keyup", "d")
        xserver.key("Escape", "Escape")
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    (path,) = (tmp_path / "t").glob("*.trial.zip")
    rec = read_trial(path)
    m = rec.manifest
    assert m["outcome"] == {"kind": "aborted", "reason": "experimenter"}
    assert m["paced_realtime"] is True
    stats = m["operator_stats"]
    assert stats["input"] == "keyboard" and stats["keyboard"]["key_presses"] >= 1
    assert stats["view_frames"] >= 20
    # holding D moved the tip to the right of the view: it travelled a few centimetres
    pos = rec.arrays["kinematics"][:, :3]
    assert np.linalg.norm(pos[-1] - pos[0]) > 0.01


@pytest.mark.slow
def test_scripted_keys_through_x_complete_a_whole_trial(xserver, tmp_path):
    """A closed-loop key policy whose every press goes through the X server does the whole seed
    task in a real window; the complete screen shows, and Space there goes on."""
    out = tmp_path / "x11.trial.zip"
    env = xserver.env(MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
    proc = subprocess.Popen([sys.executable, str(HERE / "x11_scripted_trial.py"),
                             xserver.display, str(out)], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        win = xserver.window_of(proc)
        xserver.focus(win)
        time.sleep(0.5)
        xserver.key("space")
        line = proc.stdout.readline()          # blocks until the trial is over
        assert line.strip() == "complete-screen", proc.stderr.read()
        time.sleep(1.0)
        complete = xserver.screenshot(win)
        assert _scene_shown(complete)
        h, w = complete.shape[:2]
        assert _text_pixels(complete[h // 4: 3 * h // 4, :]) > 50   # "Trial 1 of 1 complete"
        xserver.key("space")
        rest, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    res = json.loads(rest.strip().splitlines()[-1])
    assert res["outcome"] == {"kind": "success", "reason": "completed"}, res
    assert res["segments"] == list(range(9))
    assert res["go_on"] is True
    assert res["key_presses"] > 20 and 10 < res["completion_time_s"] < 90
    assert read_trial(out).manifest["outcome"]["kind"] == "success"


@pytest.mark.parametrize("display", [None, ":987"])
def test_a_session_without_a_screen_stops_before_anything_is_asked(tmp_path, display):
    """`study run ... operator=keyboard` where no screen can be opened: one line naming what is
    missing, exit status 2, no prompt, no study folder."""
    env = {k: v for k, v in __import__("os").environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    if display:
        env["DISPLAY"] = display
    r = subprocess.run([sys.executable, "-m", "study.cli", "run", "study=s", "participant=P01",
                        "operator=keyboard"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("study run: error: operator=keyboard needs a screen")
    assert ("neither DISPLAY nor WAYLAND_DISPLAY is set" if display is None
            else f"DISPLAY='{display}' could not be opened") in last
    assert r.stdout == "" and not (tmp_path / "studies").exists()


@pytest.mark.slow
def test_a_rehearsal_from_the_command_line_with_piped_answers(xserver, tmp_path):
    """`study run ... operator=keyboard rehearse=true allow_piped_input=true` as a lab rehearses:
    the experimenter's answers (consent, the participant fields) come from a pipe, the scripted
    participant presses every key in the real window (screens, the trial, the on-screen
    NASA-TLX), and the records land in the rehearsal's study, completed."""
    env = xserver.env(MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
    answers = tmp_path / "answers.txt"
    answers.write_text("yes\n1\n1\n1\n1\n")   # consent, then each field's first choice
    proc = subprocess.Popen(
        [sys.executable, "-m", "study.cli", "run", "study=pilot", "participant=P01",
         "operator=keyboard", "rehearse=true", "rehearse_pace_s=0.2", "rehearse_realtime=false",
         "allow_piped_input=true",
         "apparatus.frames.enabled=false", "apparatus.realtime=false",
         "protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true}]"],
        cwd=tmp_path, env=env, stdin=answers.open(), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        win = xserver.window_of(proc, timeout=120)
        time.sleep(0.5)
        shot = xserver.screenshot(win)
        assert shot.shape[:2] == (480, 640) and shot.std() > 5   # a page, not a blank window
        out, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "records go to study pilot-rehearsal" in out
    assert "P01: session 1 finished" in out
    from study.storage import StudyStore

    assert not (tmp_path / "studies" / "pilot").exists()
    with StudyStore.open(tmp_path / "studies", "pilot-rehearsal", create=False) as store:
        trials = store.trials_table()
        (form,) = store.tlx_table().itertuples()
        participant = store.get_participant("P01")
    assert list(trials.outcome) == ["success"]
    assert form.entered_by == "participant" and 0 <= form.wwl <= 100
    assert participant.consent_method == "prompt" and participant.metadata["handedness"]
