import pytest

from study.sim.apparatus import Apparatus
from study.sim.config import ApparatusConfig, AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.sim.operators import make_operator
from study.sim.operators.config import SyntheticOperatorConfig


@pytest.fixture(scope="session")
def apparatus_cfg():
    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    return cfg


@pytest.fixture(scope="session")
def apparatus(apparatus_cfg):
    ap = Apparatus(apparatus_cfg)
    yield ap
    ap.close()


@pytest.fixture(scope="session")
def run_trial(apparatus):
    """Run (and cache) a synthetic trial: (origin, target, seed, mode, source, trial_index)."""
    cache = {}

    def _run(origin=0, target=0, seed=0, mode="none", source="oracle", trial_index=0,
             segmenter=None, on_step=None):
        key = (origin, target, seed, mode, source, trial_index)
        if key in cache and segmenter is None and on_step is None:
            return cache[key]
        op = make_operator(SyntheticOperatorConfig(), apparatus, origin, target)
        rec = run_episode(apparatus, TrialSpec(f"t{seed}", origin, target, seed, mode,
                                               trial_index),
                          op, AssistanceConfig(mode=mode, source=source), segmenter=segmenter,
                          on_step=on_step)
        if segmenter is None and on_step is None:
            cache[key] = rec
        return rec

    return _run
