"""Station tests: the real window code under SDL's dummy video driver (tests/conftest.py sets it),
trials in simulated time (apparatus.realtime false) unless a test says otherwise, a small view so
rendering is cheap, and every wait for the participant bounded."""
import os

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from study.sim.apparatus import Apparatus  # noqa: E402
from study.sim.config import ApparatusConfig  # noqa: E402
from study.station import DeviceOperator, Station  # noqa: E402
from study.station._pygame import pygame  # noqa: E402
from station_helpers import MAX_WAIT_S, small_cfg  # noqa: E402


@pytest.fixture(scope="session")
def apparatus():
    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    cfg.task.timeout_s = 90.0
    ap = Apparatus(cfg)
    yield ap
    ap.close()


@pytest.fixture
def make_station():
    """make_station(cfg, **kw) -> Station; closed after the test."""
    made = []

    def _make(cfg=None, **kw):
        st = Station(cfg or small_cfg(), max_wait_s=MAX_WAIT_S, **kw)
        pygame.event.clear()
        made.append(st)
        return st

    yield _make
    for st in made:
        st.close()


@pytest.fixture
def operator(apparatus, make_station):
    """operator(cfg=None, **station_kw) -> DeviceOperator on the shared apparatus."""

    def _make(cfg=None, **kw):
        cfg = cfg or small_cfg()
        return DeviceOperator(cfg, apparatus, make_station(cfg, **kw))

    return _make
