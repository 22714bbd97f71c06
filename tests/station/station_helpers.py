"""Helpers for the station tests (the real window, under SDL's dummy video driver)."""
from study.sim.operators.config import DeviceOperatorConfig
from study.station._pygame import pygame

#: No wait for the participant lasts longer than this in a test (a missing event fails fast).
MAX_WAIT_S = 5.0


def small_cfg(kind: str = "keyboard", **kw) -> DeviceOperatorConfig:
    cfg = DeviceOperatorConfig(kind=kind, **kw)
    w = cfg.window
    w.width, w.height, w.render_width, w.render_height = 160, 120, 160, 120
    w.display_hz = 10.0
    return cfg


def key(k: int, down: bool = True) -> None:
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=k, mod=0))


def start() -> None:
    """The participant presses Space on the ready screen."""
    key(pygame.K_SPACE)
