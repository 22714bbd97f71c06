"""Shared fixtures of the segmenter tests: tiny synthetic demonstrations and a tiny config, and
one fitted model reused across tests (fitting is the slow part)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from segmenter.config import (AutoencoderConfig, ClusteringConfig, EvaluationConfig,
                              SegmenterConfig, VisualConfig)
from segmenter.synthetic import SEGMENTS, make_demonstrations

torch.set_num_threads(1)


def tiny_config(**kw) -> SegmenterConfig:
    """32x32 frames, one short backbone epoch, a small autoencoder: seconds, not minutes."""
    base = dict(
        preset="tiny",
        visual=VisualConfig(image_size=32, epochs=2, frames_per_epoch=300, batch_size=32),
        autoencoder=AutoencoderConfig(code_dim=12, hidden=[64, 64, 64], epochs=15),
        clustering=ClusteringConfig(visual_k_max=9, kinematic_k_max=3, flat_k_max=10,
                                    min_cluster_frames=5, max_iter=60),
        evaluation=EvaluationConfig(n_test=3, tolerance_s=1.0, latency_frames=50),
    )
    base.update(kw)
    return SegmenterConfig(**base)


@pytest.fixture(scope="session")
def segments() -> list[str]:
    return list(SEGMENTS)


@pytest.fixture(scope="session")
def demos():
    """8 demonstrations, 32x32 frames at 5 Hz, one in five carries with a drop."""
    return make_demonstrations(8, seed=3, image_size=32, frame_hz=5.0, duration_scale=0.7,
                               p_drop=0.2)


@pytest.fixture(scope="session")
def config() -> SegmenterConfig:
    return tiny_config()


@pytest.fixture(scope="session")
def fitted(demos, segments, config):
    """A hierarchical Segmenter fit on the first 5 demonstrations (the last 3 are unseen)."""
    from segmenter.model import Segmenter

    return Segmenter(config, method="hierarchical").fit(demos[:5], segments)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
