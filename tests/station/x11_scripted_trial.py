"""One whole trial at the station on a real X display, driven by key presses sent through the X
server with xdotool: run by ``test_station_x11.py`` as its own process (``DISPLAY`` set, SDL's
dummy driver off). The test presses Space on the ready screen; from then on the scripted
participant's keys go through the X server. The script prints ``complete-screen`` when the
trial-complete screen is up, and the test presses Space there too.

Usage: python x11_scripted_trial.py DISPLAY OUT_FILE
"""
import json
import sys

from study.sim.apparatus import Apparatus
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.sim.episode import TrialSpec
from study.sim.operators.config import DeviceOperatorConfig
from study.station import DeviceOperator, Station, run_station_trial
from study.station.scripted import KeyDriver, ScriptedParticipant, XdotoolKeys
from study.trialfile import write_trial


def main(display: str, out: str) -> None:
    acfg = ApparatusConfig()
    acfg.frames.enabled = False
    acfg.task.timeout_s = 120.0
    ap = Apparatus(acfg)
    cfg = DeviceOperatorConfig(kind="keyboard")
    w = cfg.window
    w.width, w.height, w.render_width, w.render_height = 320, 240, 320, 240
    w.display_hz = 10.0
    op = DeviceOperator(cfg, ap, Station(cfg, max_wait_s=120.0))
    keys = XdotoolKeys(display)
    participant = ScriptedParticipant(ap, 1, 2)
    driver = KeyDriver(participant, op.station, cfg, send=keys)
    done = [False]

    def on_step(t, info):
        if done[0]:
            return
        driver.on_step(t, info)
        if info["segment"] == 8 and ap.grip > 0.25:   # the tube is released on its peg
            done[0] = True
            driver.release_all()

    complete_screen = op.station.complete_screen

    def announced_complete_screen(manifest):
        print("complete-screen", flush=True)
        return complete_screen(manifest)

    op.station.complete_screen = announced_complete_screen

    record, go_on = run_station_trial(ap, TrialSpec("x11", 1, 2, 0), op, AssistanceConfig(),
                                      k=1, n=1, on_step=on_step)
    write_trial(out, record)
    m = record.manifest
    print(json.dumps({"outcome": m["outcome"], "go_on": go_on,
                      "segments": [s for _, s, _ in m["segment_transitions"]],
                      "completion_time_s": m["completion_time_s"],
                      "key_presses": m["operator_stats"]["keyboard"]["key_presses"],
                      "phase": participant.phase}))
    op.station.close()
    ap.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
