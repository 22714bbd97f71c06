"""One NASA-TLX form on the participant's screen on a real X display, filled in by key presses or
mouse clicks sent through the X server (xdotool): run by ``test_tlx_screen.py`` as its own
process (``DISPLAY`` set, SDL's dummy driver off). Each step's progress line ("scale 3 of 6",
...) is printed as the screen opens, so the test knows when to send the next keys; the saved
form (or null) is written to OUT_FILE as JSON.

Usage: python x11_tlx_form.py FORM_ID SEED OUT_FILE
"""
import json
import sys

import numpy as np

from contracts.tlx_form import TlxFormSpec
from study.sim.operators.config import DeviceOperatorConfig
from study.station import Station
from study.station.tlx_screen import run_screen_form


def main(form_id: str, seed: int, out: str) -> None:
    cfg = DeviceOperatorConfig(kind="keyboard")
    station = Station(cfg, max_wait_s=60.0)
    form = run_screen_form(station, TlxFormSpec.from_id(form_id), np.random.default_rng(seed),
                           title="NASA-TLX for the block just finished (block 2)",
                           progress=lambda step: print(step, flush=True))
    with open(out, "w") as f:
        json.dump(None if form is None else {**form.to_dict(), "score": form.score}, f)
    print("done", flush=True)
    station.close()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
