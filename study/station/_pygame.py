"""Imports pygame quietly and initialises only what the station uses (display, joystick, font):
``pygame.init()`` would also open audio, which prints ALSA errors on machines without sound.

Two SDL settings matter beside MuJoCo's offscreen renderer:

- ``SDL_FRAMEBUFFER_ACCELERATION=0``: on X11, SDL would otherwise back the window's surface with
  an OpenGL texture, leaving a GLX context current on the main thread; libglvnd then refuses to
  make MuJoCo's EGL context current (``EGL_BAD_ACCESS`` in ``eglMakeCurrent``) and a GLFW context
  never appears. The station only blits pixels, so the plain X11 framebuffer is all it needs.
- ``SDL_NO_SIGNAL_HANDLERS=1``: Ctrl-C stays with Python (see below).
"""
from __future__ import annotations

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
os.environ.setdefault("SDL_FRAMEBUFFER_ACCELERATION", "0")
# Leave SIGINT/SIGTERM to Python: SDL would turn them into a window-close event, and Ctrl-C in the
# terminal must record the trial as aborted, reason "interrupted".
os.environ.setdefault("SDL_NO_SIGNAL_HANDLERS", "1")

import pygame  # noqa: E402

#: SDL video drivers that show nothing on a screen.
HEADLESS_DRIVERS = ("offscreen", "dummy")


class NoDisplayError(RuntimeError):
    """No screen could be opened for the participant's window."""


def init() -> None:
    """Initialise the display, joystick and font modules.

    Raises
    ------
    NoDisplayError
        When SDL found no screen and fell back to a driver that shows nothing, unless that driver
        was asked for with ``SDL_VIDEODRIVER`` (headless tests do).
    """
    if not pygame.display.get_init():
        if not os.environ.get("SDL_VIDEODRIVER") and not (os.environ.get("DISPLAY") or
                                                          os.environ.get("WAYLAND_DISPLAY")):
            raise NoDisplayError(_no_display_reason())
        pygame.display.init()
        driver = pygame.display.get_driver()
        if driver in HEADLESS_DRIVERS and os.environ.get("SDL_VIDEODRIVER") != driver:
            pygame.display.quit()
            raise NoDisplayError(_no_display_reason())
    if not pygame.joystick.get_init():
        pygame.joystick.init()
    if not pygame.font.get_init():
        pygame.font.init()


def _no_display_reason() -> str:
    x = os.environ.get("DISPLAY")
    wl = os.environ.get("WAYLAND_DISPLAY")
    if not x and not wl:
        return "neither DISPLAY nor WAYLAND_DISPLAY is set"
    named = ", ".join(f"{k}={v!r}" for k, v in (("DISPLAY", x), ("WAYLAND_DISPLAY", wl)) if v)
    return f"{named} could not be opened"
