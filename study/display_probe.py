"""Whether the participant's window could open, asked before pygame is imported.

``study run`` with a person refuses at once when no screen is there, before any heavier check
(the segmenter model, the study folder) and before pygame or the simulator is imported. An X
display named in ``DISPLAY`` is opened and closed again through libX11 (``XOpenDisplay``), so a
display that is set but not running is named as such; the station checks again with pygame
where the window opens.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
from typing import Optional

#: Where pygame finds a screen: a video driver asked for by name, or an X or Wayland display.
SCREEN_VARS = ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY")


def no_screen_reason() -> Optional[str]:
    """Why no screen can be opened for the participant's window, or None where one may be.

    Returns
    -------
    str or None
        ``"neither DISPLAY nor WAYLAND_DISPLAY is set"``, ``"DISPLAY=':9' could not be
        opened"``, or None (a driver asked for by name, a Wayland display, an X display that
        answered, or no libX11 to ask with: the station decides).
    """
    if os.environ.get("SDL_VIDEODRIVER") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return "neither DISPLAY nor WAYLAND_DISPLAY is set"
    return None if _x_display_opens(display) else f"DISPLAY={display!r} could not be opened"


def _x_display_opens(display: str) -> bool:
    name = ctypes.util.find_library("X11")
    if name is None:
        return True   # cannot ask here; pygame asks when the window opens
    try:
        x11 = ctypes.CDLL(name)
    except OSError:
        return True
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return False
    x11.XCloseDisplay(handle)
    return True
