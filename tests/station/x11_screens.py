"""Every participant screen of the station on a real X display, captured from the X server: run
by ``test_station_screens.py`` as its own process (``DISPLAY`` set, SDL's dummy driver off).

Each screen is drawn by the real code, then the screen is grabbed from the X server
(``ImageGrab.grab(xdisplay=...)``) and saved as ``OUT/NAME.png``; the strings each screen drew
(``Station.last_texts``) go to ``OUT/texts.json``, and the projected positions of the marked pegs
to ``OUT/marks.json``. The help overlay is toggled by H pressed through the X server (xdotool).

Usage: python x11_screens.py DISPLAY OUT_DIR
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from study.protocol.schema import InstructionsConfig
from study.sim.apparatus import Apparatus
from study.sim.config import ApparatusConfig
from study.sim.operators.config import DeviceOperatorConfig
from study.station import DeviceOperator, Station
from study.station.scripted import XdotoolKeys

CJK_A = "任务：把管子从黄色的桩移到绿色的桩。"
CJK_B = "休息一下，下一组试验马上开始。"


class NoPads:
    """A joystick API with no gamepad plugged in (the diagram needs none)."""

    def get_count(self):
        return 0


def project(ap, point, w, h):
    """Pixel (x, y) of world ``point`` in the endoscope view of size w x h."""
    m, d = ap.model, ap.data
    cam = m.camera("endoscope").id
    pos, R = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
    p = R.T @ (np.asarray(point) - pos)           # camera frame: x right, y up, -z forward
    f = 0.5 * h / np.tan(np.deg2rad(m.cam_fovy[cam]) / 2)
    return float(w / 2 + f * p[0] / -p[2]), float(h / 2 - f * p[1] / -p[2])


def main(display: str, out_dir: str) -> None:
    from PIL import ImageGrab

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    texts: dict[str, list[str]] = {}
    W, H = 640, 480

    def window_box() -> tuple:
        import pygame

        win = str(pygame.display.get_wm_info()["window"])
        r = subprocess.run(["xdotool", "getwindowgeometry", "--shell", win],
                           env=dict(os.environ, DISPLAY=display), capture_output=True,
                           text=True, check=True)
        geo = dict(line.split("=") for line in r.stdout.split())
        x, y = int(geo["X"]), int(geo["Y"])
        return (x, y, x + int(geo["WIDTH"]), y + int(geo["HEIGHT"]))

    def grab(name: str, st: Station) -> None:
        time.sleep(0.3)
        img = ImageGrab.grab(xdisplay=display).convert("RGB").crop(window_box())
        img.save(out / f"{name}.png", optimize=True)
        texts[name] = list(st.last_texts)

    cfg = DeviceOperatorConfig(kind="keyboard")
    cfg.window.display_hz = 10.0
    acfg = ApparatusConfig()
    acfg.frames.enabled = False
    ap = Apparatus(acfg)
    st = Station(cfg, max_wait_s=30.0)
    op = DeviceOperator(cfg, ap, st)
    op.set_task(1, 2)

    # the phase screens
    st.show_phase_screen("welcome")
    grab("welcome", st)
    st.show_phase_screen("instructions", phase="familiarisation")
    grab("instructions_familiarisation", st)
    st.show_phase_screen("instructions", phase="test")
    grab("instructions_test", st)

    # the ready screen of a practice trial: the operator's own, drawn once
    st.phase = "familiarisation"
    st.set_trial(1, 12)
    st.wait = lambda draw, handle, hz=30.0, screen="": (draw(), grab("ready", st),
                                                       handle(["ready"]))[2]
    ap.reset(ap.pegs["left"][1])
    op.reset(0, np.random.default_rng(0))
    del st.wait   # the class's own wait from here on

    # the running view, marks on; the help overlay toggled by H through the X server
    overlay = op._overlay(None)
    st.show_view(ap, overlay)
    grab("trial_view", st)
    keys = XdotoolKeys(display)
    import pygame

    def press_h() -> bool:
        keys(True, pygame.K_h)
        keys(False, pygame.K_h)
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 10:
            acts = st.pump()
            if "help" in acts:
                st.toggle_help(acts)
                return True
            time.sleep(0.05)
        return False

    toggles = {"on": press_h()}
    toggles["visible_after_first"] = st.help_visible
    st.show_view(ap, overlay)
    grab("help_overlay", st)
    toggles["off"] = press_h()
    toggles["visible_after_second"] = st.help_visible
    st.show_view(ap, overlay)
    grab("help_hidden", st)

    # marks: where the pegs' halos are in the view
    rw, rh = cfg.window.render_width, cfg.window.render_height
    marks = {}
    for name, peg, dx in (("origin", ap.pegs["left"][1], 0.0075),
                          ("target", ap.pegs["right"][2], 0.0075)):
        x, y = project(ap, peg.position + np.array([dx, 0.0, 0.0009]), rw, rh)
        marks[name] = [x * W / rw, y * H / rh]
    rgba = ap.model.site_rgba
    marks["current_rgba"] = [float(v) for v in rgba[ap.model.site("mark_left_1").id]]
    marks["goal_rgba"] = [float(v) for v in rgba[ap.model.site("mark_right_2").id]]

    # the same view with apparatus.view.mark_target off
    st.close()
    ap.close()
    acfg2 = ApparatusConfig()
    acfg2.frames.enabled = False
    acfg2.view.mark_target = False
    ap2 = Apparatus(acfg2)
    st2 = Station(cfg, max_wait_s=30.0)
    op2 = DeviceOperator(cfg, ap2, st2)
    op2.set_task(1, 2)
    st2.wait = lambda draw, handle, hz=30.0, screen="": handle(["ready"])
    ap2.reset(ap2.pegs["left"][1])
    op2.reset(0, np.random.default_rng(0))
    st2.set_trial(1, 12)
    st2.phase = "familiarisation"
    st2.show_view(ap2, op2._overlay(None))
    grab("trial_view_unmarked", st2)

    # pause, trial complete (a failed trial: its reason never shows), rest, questionnaire, end
    # the pause screen as the operator's pause loop draws it (once)
    op2.paused = "experimenter"
    st2.wait = lambda draw, handle, hz=30.0, screen="": (draw(), grab("paused", st2), "resumed")[2]
    op2._pause_loop()
    notes: list[str] = []
    st2.experimenter = notes.append
    st2.wait = lambda draw, handle, hz=30.0, screen="": (draw(), grab("complete", st2), "go")[2]
    st2.complete_screen({"outcome": {"kind": "failed", "reason": "timeout"},
                         "completion_time_s": None})
    del st2.wait
    st2.show_phase_screen("rest", seconds=95)
    grab("rest", st2)
    st2.questionnaire_screen(2)
    grab("questionnaire", st2)
    st2.show_phase_screen("end")
    grab("end", st2)

    # gamepad: the instructions with the pad drawn
    st2.close()
    gcfg = DeviceOperatorConfig(kind="gamepad")
    st3 = Station(gcfg, max_wait_s=30.0, joystick_api=NoPads())
    st3.show_phase_screen("instructions", phase="test")
    grab("instructions_gamepad", st3)
    st3.help_visible = True
    st3.show_screen([("Trial 4 of 12", (235, 235, 235))])
    grab("help_overlay_gamepad", st3)
    st3.close()

    # non-Latin text: two different CJK texts on the same page
    for i, txt in enumerate((CJK_A, CJK_B)):
        st4 = Station(cfg, max_wait_s=30.0, instructions=InstructionsConfig(end_title=txt,
                                                                           end=txt))
        st4.show_phase_screen("end")
        grab(f"cjk_{i}", st4)
        notes_cjk = list(st4.font_notes)
        st4.close()

    (out / "texts.json").write_text(json.dumps(texts, ensure_ascii=False, indent=1))
    (out / "marks.json").write_text(json.dumps(
        {"marks": marks, "toggles": toggles, "notes": notes, "font_notes": notes_cjk,
         "size": [W, H]}, indent=1))
    ap2.close()
    print("done", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
