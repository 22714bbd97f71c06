"""Small torch helpers shared by the learned parts: seeded initialisation without touching the
global RNG, and seeded mini-batch orders (every random choice comes from an explicit seed)."""
from __future__ import annotations

import contextlib
from typing import Iterator

import numpy as np
import torch


@contextlib.contextmanager
def seeded_torch(seed: int) -> Iterator[None]:
    """Run a block (e.g. module construction) with torch's global RNG seeded, then restore it."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed) % (2 ** 63))
        yield


def batch_orders(n: int, batch_size: int, rng: np.random.Generator) -> Iterator[np.ndarray]:
    """Index batches of one shuffled epoch."""
    order = rng.permutation(n)
    for start in range(0, n, batch_size):
        yield order[start:start + batch_size]
