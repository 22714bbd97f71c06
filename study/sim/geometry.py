"""Small rotation helpers (numpy only), so the rest of the simulator reads as geometry.

They run every control step, so they avoid numpy's argument handling where it costs more than the
arithmetic, and compute exactly what the numpy functions they stand for compute (bit for bit):
:func:`norm` is ``np.linalg.norm`` of a float array, :func:`clamp` is ``np.clip`` of a scalar and
:func:`trace` is ``np.trace`` of a 3x3 matrix.
"""
from __future__ import annotations

import numpy as np

_I3 = np.eye(3)
_I3.flags.writeable = False


def norm(v: np.ndarray) -> np.floating:
    """Euclidean norm of a float array (Frobenius for a matrix), as ``np.linalg.norm(v)``.

    Parameters
    ----------
    v : ndarray
        A float array.

    Returns
    -------
    numpy.float64
    """
    x = v.ravel(order="K")
    return np.sqrt(x.dot(x))


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``, as ``np.clip`` of a scalar (NaN and signed zeros alike).

    Parameters
    ----------
    x, lo, hi : float

    Returns
    -------
    float
    """
    return min(max(x, lo), hi)


def trace(R: np.ndarray) -> np.floating:
    """Trace of a 3x3 matrix, summed as ``np.trace`` sums (from 0.0, in order).

    Parameters
    ----------
    R : ndarray
        (3, 3).

    Returns
    -------
    numpy.float64
    """
    return 0.0 + R[0, 0] + R[1, 1] + R[2, 2]


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z) with w >= 0."""
    R = np.asarray(R, dtype=float)
    t = trace(R)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s,
                      (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s,
                      (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s,
                      (R[1, 2] + R[2, 1]) / s])
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s,
                      (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= norm(q)
    return q if q[0] >= 0 else -q


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotvec_to_mat(v: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation by |v| about v."""
    v = np.asarray(v, dtype=float)
    a = norm(v)
    if a < 1e-12:
        return np.eye(3)
    k = v / a
    K = np.zeros((3, 3))   # the cross-product matrix of k
    K[0, 1], K[0, 2], K[1, 2] = -k[2], k[1], -k[0]
    K[1, 0], K[2, 0], K[2, 1] = k[2], -k[1], k[0]
    return _I3 + np.sin(a) * K + (1 - np.cos(a)) * (K @ K)


def mat_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotvec_to_mat` (angle in [0, pi])."""
    R = np.asarray(R, dtype=float)
    c = clamp((trace(R) - 1) / 2, -1.0, 1.0)
    a = np.arccos(c)
    if a < 1e-9:
        return 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.pi - a < 1e-6:
        # axis from the symmetric part
        M = (R + np.eye(3)) / 2
        k = np.sqrt(np.clip(np.diag(M), 0, None))
        i = int(np.argmax(k))
        k[:] = M[i] / k[i]
        return a * k / norm(k)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * np.sin(a))
    return a * w


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking R to R_target."""
    return mat_to_rotvec(R_target @ R.T)


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors, rad."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    c = np.dot(a, b) / (norm(a) * norm(b) + 1e-15)
    return float(np.arccos(clamp(c, -1.0, 1.0)))


def frame_from_axes(opening: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """Rotation whose column 2 is ``approach`` and column 0 is ``opening`` made orthogonal to it."""
    z = np.asarray(approach, float)
    z = z / np.linalg.norm(z)
    x = np.asarray(opening, float) - np.dot(opening, z) * z
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def slerp_mat(R0: np.ndarray, R1: np.ndarray, s: float) -> np.ndarray:
    """Rotation a fraction ``s`` of the way from R0 to R1 (geodesic)."""
    return rotvec_to_mat(s * mat_to_rotvec(R1 @ R0.T)) @ R0
