"""A real X server for the station's window tests: Xvfb on a free display, keys sent with xdotool
(the XTEST extension, as a keyboard's reach the server), screenshots read back from the server.

`make setup` installs Xvfb and xdotool (Debian's xvfb and xdotool). Without them a test is skipped
with the reason, except under CI (``CI`` set), where their absence is a failure.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from typing import Optional

import numpy as np
import pytest

TOOLS = ("Xvfb", "xdotool")


def require_tools() -> None:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        msg = f"{', '.join(missing)} not installed (make setup installs Debian's xvfb, xdotool)"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)


class XServer:
    """Xvfb on the first free display number (``-displayfd``)."""

    def __init__(self, width: int = 1024, height: int = 768) -> None:
        r, w = os.pipe()
        self.proc = subprocess.Popen(
            ["Xvfb", "-displayfd", str(w), "-screen", "0", f"{width}x{height}x24",
             "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        os.close(w)
        with os.fdopen(r) as f:
            number = f.readline().strip()
        if not number:
            self.proc.kill()
            raise RuntimeError("Xvfb did not report a display number")
        self.display = f":{number}"

    def env(self, **extra: str) -> dict:
        """The environment of a program on this display (SDL's dummy driver removed)."""
        env = {k: v for k, v in os.environ.items() if k not in ("SDL_VIDEODRIVER",
                                                                "WAYLAND_DISPLAY")}
        env.update(DISPLAY=self.display, **extra)
        return env

    def xdotool(self, *args: str, timeout: float = 20.0) -> str:
        r = subprocess.run(["xdotool", *args], env=self.env(), capture_output=True, text=True,
                           timeout=timeout)
        if r.returncode != 0:
            raise RuntimeError(f"xdotool {' '.join(args)}: {r.stderr.strip()}")
        return r.stdout

    def window_of(self, proc: subprocess.Popen, timeout: float = 60.0) -> str:
        """The id of ``proc``'s first window, waiting until it is mapped."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if proc.poll() is not None:
                raise RuntimeError(f"the program ended (status {proc.returncode}) before its "
                                   f"window opened")
            try:
                out = self.xdotool("search", "--onlyvisible", "--pid", str(proc.pid),
                                   timeout=5)
            except RuntimeError:
                out = ""
            if out.split():
                return out.split()[0]
            time.sleep(0.2)
        raise TimeoutError(f"no window of pid {proc.pid} within {timeout} s")

    def focus(self, window: str) -> None:
        self.xdotool("windowfocus", "--sync", window)

    def key(self, *keys: str) -> None:
        self.xdotool("key", "--delay", "60", *keys)

    def screenshot(self, window: Optional[str] = None) -> np.ndarray:
        """The screen (or one window's area) as an (H, W, 3) uint8 array."""
        from PIL import ImageGrab

        img = np.asarray(ImageGrab.grab(xdisplay=self.display).convert("RGB"))
        if window is None:
            return img
        geo = dict(line.split("=") for line in
                   self.xdotool("getwindowgeometry", "--shell", window).split())
        x, y, w, h = (int(geo[k]) for k in ("X", "Y", "WIDTH", "HEIGHT"))
        return img[y:y + h, x:x + w]

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
