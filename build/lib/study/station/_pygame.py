"""Imports pygame quietly and initialises only what the station uses (display, joystick, font):
``pygame.init()`` would also open audio, which prints ALSA errors on machines without sound."""
from __future__ import annotations

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
# Leave SIGINT/SIGTERM to Python: SDL would turn them into a window-close event, and Ctrl-C in the
# terminal must record the trial as aborted, reason "interrupted".
os.environ.setdefault("SDL_NO_SIGNAL_HANDLERS", "1")

import pygame  # noqa: E402


def init() -> None:
    if not pygame.display.get_init():
        pygame.display.init()
    if not pygame.joystick.get_init():
        pygame.joystick.init()
    if not pygame.font.get_init():
        pygame.font.init()
