"""Find your gamepad's axis and button numbers: ``python -m study.station.padtest``.

Opens a small window, lists the connected joysticks and prints every axis move (beyond 0.3 from
rest), button and hat event with its index, so ``protocols/operator/gamepad.yaml`` can be mapped
to the pad at hand. Close the window or press Escape to stop; ``--seconds`` stops it by itself.
"""
from __future__ import annotations

import argparse
import time

from study.station import _pygame

pygame = _pygame.pygame


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m study.station.padtest", description=__doc__)
    ap.add_argument("--seconds", type=float, default=None)
    a = ap.parse_args(argv)
    _pygame.init()
    pygame.display.set_mode((320, 120))
    pygame.display.set_caption("padtest: move sticks, press buttons; Esc quits")
    pads = {}
    for i in range(pygame.joystick.get_count()):
        js = pygame.joystick.Joystick(i)
        pads[js.get_instance_id()] = js
        print(f"joystick {i}: {js.get_name()!r}, {js.get_numaxes()} axes, "
              f"{js.get_numbuttons()} buttons, {js.get_numhats()} hats")
    if not pads:
        print("no joystick connected (plug one in: it is listed when it arrives)")
    last: dict[tuple, float] = {}
    t0 = time.perf_counter()
    while a.seconds is None or time.perf_counter() - t0 < a.seconds:
        for ev in pygame.event.get():
            if ev.type == pygame.QUIT or (ev.type == pygame.KEYDOWN and ev.key == pygame.K_ESCAPE):
                return
            if ev.type == pygame.JOYDEVICEADDED:
                js = pygame.joystick.Joystick(ev.device_index)
                pads[js.get_instance_id()] = js
                print(f"connected: {js.get_name()!r} (device {ev.device_index})")
            elif ev.type == pygame.JOYDEVICEREMOVED:
                pads.pop(ev.instance_id, None)
                print(f"disconnected: instance {ev.instance_id}")
            elif ev.type == pygame.JOYAXISMOTION:
                k = (ev.instance_id, ev.axis)
                if abs(ev.value - last.get(k, ev.value)) >= 0.3 or abs(ev.value) > 0.95:
                    print(f"axis {ev.axis}: {ev.value:+.2f}")
                    last[k] = ev.value
                last.setdefault(k, ev.value)
            elif ev.type == pygame.JOYBUTTONDOWN:
                print(f"button {ev.button} down")
            elif ev.type == pygame.JOYHATMOTION:
                print(f"hat {ev.hat}: {ev.value}")
        time.sleep(0.01)


if __name__ == "__main__":
    main()
