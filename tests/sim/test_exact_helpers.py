"""The simulator's per-step helpers compute exactly what the numpy functions they stand for
compute, bit for bit (signed zeros and NaN included), so that using them changes no trial."""
import struct

import numpy as np
import pytest

from study.sim.geometry import clamp, norm, trace
from study.sim.rcm_ik import dls_pinv


def _bits(x) -> str:
    return struct.pack("<d", float(x)).hex()


def _same(a, b) -> bool:
    return _bits(a) == _bits(b) or (np.isnan(a) and np.isnan(b))


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def _awkward(rng, shape, n):
    """Random arrays of mixed magnitudes with signed zeros and cancelling entries."""
    for i in range(n):
        x = rng.standard_normal(shape) * 10.0 ** rng.integers(-18, 4)
        flat = x.reshape(-1)
        if i % 3 == 0:
            flat[rng.integers(flat.size)] = -0.0
        if i % 5 == 0:
            flat[:] = -0.0
        if i % 7 == 0 and flat.size > 1:
            flat[1] = -flat[0]
        yield x


def test_norm_is_np_linalg_norm(rng):
    for shape in ((3,), (4,), (6,), (3, 3)):
        for x in _awkward(rng, shape, 400):
            assert _same(norm(x), np.linalg.norm(x))
            assert _same(norm(x.T), np.linalg.norm(x.T))
    col = rng.standard_normal((3, 3))[:, 2]   # a strided view
    assert _same(norm(col), np.linalg.norm(col))


def test_clamp_is_np_clip_of_a_scalar(rng):
    values = [*rng.uniform(-2.0, 2.0, 2000), -1.0, 1.0, 0.0, -0.0, 0.7, np.inf, -np.inf, np.nan]
    for lo, hi in ((-1.0, 1.0), (0.0, 0.7), (-0.0, 0.7), (0.0, 0.0), (-0.0, 0.0)):
        for x in values:
            for v in (x, np.float64(x)):
                assert _same(clamp(v, lo, hi), np.clip(v, lo, hi)), (v, lo, hi)


def test_trace_is_np_trace(rng):
    for R in _awkward(rng, (3, 3), 3000):
        assert _same(trace(R), np.trace(R))


def test_mean_of_two_jaws_is_np_mean(rng):
    """Apparatus.grip sums the two jaw angles from 0.0, as np.mean does."""
    for q in _awkward(rng, (2,), 3000):
        assert _same((0.0 + q[0] + q[1]) / 2, np.mean(q))


def test_dls_pinv_is_the_damped_formula_with_np_linalg_inv(rng):
    for m, n in ((3, 9), (6, 9), (9, 9), (3, 7), (6, 8)):
        for _ in range(50):
            J = rng.standard_normal((m, n))
            JJt = J @ J.T
            JJt[np.diag_indices_from(JJt)] += 1e-3 ** 2
            want = J.T @ np.linalg.inv(JJt)
            got = dls_pinv(J, 1e-3)
            assert got.tobytes() == want.tobytes()
