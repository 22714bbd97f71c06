"""RCM-constrained differential inverse kinematics (task priority, damped least squares).

Primary task: keep the shaft through the trocar. With ``a`` the shaft axis and ``p_c`` the shaft
point nearest the trocar ``p_t``, the RCM error is ``e1 = (I - a a^T)(p_t - p_c)`` and its Jacobian
``J1 = (I - a a^T) J_p(p_c)``. Secondary task: the tool-tip pose (position and jaw orientation),
solved in the null space of the first: ``dq = J1+ e1 + N1 (J2 N1)+ (e2 - J2 J1+ e1)``; a posture
term in the remaining null space keeps the arm away from its joint limits. The IK integrates its
own joint targets (it never reads the lagging measured joints, which would feed servo lag back),
and the servo command is ``q_des + (kv/kp) qdot_des`` (facts.md: this cut the RCM error ~10x).

Only this IK and the servos keep the RCM; nothing in the model constrains the shaft.
"""
from __future__ import annotations

import mujoco
import numpy as np

try:  # numpy's own LAPACK wrapper (numpy is pinned); np.linalg.inv calls the same routine
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - a numpy without the private module
    _umath_linalg = None

from study.sim.geometry import norm, rotation_error
from study.sim.scene import ARM_JOINTS, GEN3_LIMITS, WRIST_JOINTS

N_IK = len(ARM_JOINTS) + len(WRIST_JOINTS)  # 9 joints the IK moves
_ALL_ACTIVE = np.ones(N_IK, bool)
# x.max(), x.all() and x.any() of a vector, without the methods' argument handling
_peak, _all, _any = np.maximum.reduce, np.logical_and.reduce, np.logical_or.reduce


def _inverse(a: np.ndarray) -> np.ndarray:
    """``np.linalg.inv`` of a float64 matrix: the same LAPACK routine, without the wrapper's
    checks and error-state context (``J J^T + lambda^2 I`` is positive definite, never singular)."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.inv(a)
    return _umath_linalg.inv(a, signature="d->d")


def dls_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares pseudo-inverse J^T (J J^T + lambda^2 I)^-1.

    Parameters
    ----------
    J : ndarray
        An (m, n) Jacobian.
    damping : float
        lambda.

    Returns
    -------
    ndarray
        (n, m).
    """
    JJt = J @ J.T
    JJt.flat[::JJt.shape[0] + 1] += damping ** 2   # the diagonal
    return J.T @ _inverse(JJt)


class RcmKinematics:
    """Forward kinematics and Jacobians of the arm + wrist on a scratch ``MjData``."""

    def __init__(self, model: mujoco.MjModel, trocar: np.ndarray) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.trocar = np.asarray(trocar, float)
        self.qadr = np.array([model.joint(j).qposadr[0] for j in ARM_JOINTS + WRIST_JOINTS])
        self.dadr = np.array([model.joint(j).dofadr[0] for j in ARM_JOINTS + WRIST_JOINTS])
        self.shaft_top = model.site("shaft_top").id
        self.shaft_end = model.site("shaft_end").id
        self.tip = model.site("tip").id
        self.shaft_body = model.body("shaft").id
        self.jaw_body = model.body("jaw_base").id
        lo = np.full(N_IK, -np.inf)
        hi = np.full(N_IK, np.inf)
        for i, lim in GEN3_LIMITS.items():
            lo[i], hi[i] = -lim, lim
        for k, j in enumerate(WRIST_JOINTS):
            lo[7 + k], hi[7 + k] = model.joint(j).range
        self.lower, self.upper = lo, hi
        self._jp = np.zeros((3, model.nv))
        #: the tip Jacobian, position rows over rotation rows (mj_jac writes both halves)
        self._jac = np.zeros((6, model.nv))
        self._eye3 = np.eye(3)
        # views into the scratch data, read after each :meth:`set`
        d = self.data
        self._qpos = d.qpos
        self._top_xpos = d.site_xpos[self.shaft_top]
        self._end_xpos = d.site_xpos[self.shaft_end]
        self._tip_xpos = d.site_xpos[self.tip]
        self._jaw_xmat = d.xmat[self.jaw_body].reshape(3, 3)

    def set(self, q: np.ndarray) -> None:
        self._qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def rcm(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e1, J1, a): RCM error vector, its Jacobian (3 x 9) and the shaft axis."""
        top = self._top_xpos
        a = self._end_xpos - top
        a /= norm(a)
        pc = top + a * np.dot(self.trocar - top, a)
        P = self._eye3 - np.multiply(a[:, None], a[None, :])   # I - outer(a, a)
        e1 = P @ (self.trocar - pc)
        mujoco.mj_jac(self.model, self.data, self._jp, None, pc, self.shaft_body)
        return e1, P @ self._jp[:, self.dadr], a

    def tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self._tip_xpos.copy(), self._jaw_xmat.copy()

    def tip_jacobian(self) -> np.ndarray:
        jac = self._jac
        mujoco.mj_jac(self.model, self.data, jac[:3], jac[3:], self._tip_xpos, self.jaw_body)
        return jac[:, self.dadr]


class RcmIK:
    """One IK step per control step: joint targets that follow a commanded tip pose while the
    shaft stays in the trocar."""

    def __init__(self, kin: RcmKinematics, *, damping: float = 1e-3, rcm_gain: float = 30.0,
                 pose_gain: float = 8.0, posture_gain: float = 0.5,
                 q_posture: np.ndarray | None = None, max_joint_speed: float = 3.0) -> None:
        self.kin = kin
        self.damping = damping
        self.rcm_gain = rcm_gain
        self.pose_gain = pose_gain
        self.posture_gain = posture_gain
        self.q_posture = None if q_posture is None else np.asarray(q_posture, float)
        self.max_joint_speed = max_joint_speed
        self._eyes: dict[int, np.ndarray] = {}

    def step(self, q: np.ndarray, p_des: np.ndarray, R_des: np.ndarray, v_ff: np.ndarray,
             w_ff: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (q_next, qdot) moving the tip toward (p_des, R_des) with feedforward (v, w)."""
        kin = self.kin
        kin.set(q)
        e1, J1, _ = kin.rcm()
        p, R = kin.tip_pose()
        J2 = kin.tip_jacobian()
        x1 = self.rcm_gain * e1
        x2 = np.concatenate([v_ff + self.pose_gain * (p_des - p),
                             w_ff + self.pose_gain * rotation_error(R_des, R)])
        active = _ALL_ACTIVE.copy()
        for _ in range(4):
            dq = self._solve(J1, J2, x1, x2, q, active)
            q_next = q + dq * dt
            hit = active & ((q_next < kin.lower) | (q_next > kin.upper))
            if not _any(hit):
                break
            # a joint at its limit is locked and the tasks re-solved with the others, so the
            # RCM (first priority) is kept by the joints that can still move
            active &= ~hit
        q_next = q_next.clip(kin.lower, kin.upper)
        return q_next, (q_next - q) / dt

    def _eye(self, n: int) -> np.ndarray:
        eye = self._eyes.get(n)
        if eye is None:
            eye = self._eyes[n] = np.eye(n)
            eye.flags.writeable = False
        return eye

    def _solve(self, J1, J2, x1, x2, q, active) -> np.ndarray:
        every = _all(active)
        if every:   # no joint locked (the common case): the whole Jacobians
            J1a, J2a, n = J1, J2, N_IK
        else:
            a = np.flatnonzero(active)
            J1a, J2a = J1[:, a], J2[:, a]
            n = len(a)
        J1p = dls_pinv(J1a, self.damping)
        N1 = self._eye(n) - J1p @ J1a
        dq1 = J1p @ x1
        J2N1 = J2a @ N1
        dq2 = N1 @ (dls_pinv(J2N1, self.damping) @ (x2 - J2a @ dq1))
        if self.q_posture is not None and self.posture_gain > 0:
            J12 = np.concatenate((J1a, J2a))
            N12 = self._eye(n) - dls_pinv(J12, self.damping) @ J12
            dq_posture = self.q_posture - q if every else self.q_posture[a] - q[a]
            dq2 += N12 @ (self.posture_gain * dq_posture)
        # joint speed limit: slow the secondary (tip) task first, so the RCM keeps priority
        lim = self.max_joint_speed
        peak1 = _peak(np.abs(dq1)) if n else 0.0
        if peak1 >= lim:
            dqa = dq1 * (lim / peak1)
        else:
            dqa = dq1 + dq2
            if _peak(np.abs(dqa)) > lim:
                lo, hi = 0.0, 1.0
                for _ in range(20):  # largest scale of dq2 within the limit
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if _peak(np.abs(dq1 + mid * dq2)) <= lim else (lo, mid)
                dqa = dq1 + lo * dq2
        if every:
            return dqa
        dq = np.zeros(N_IK)
        dq[a] = dqa
        return dq

    def rcm_error(self, q: np.ndarray) -> float:
        self.kin.set(q)
        return float(np.linalg.norm(self.kin.rcm()[0]))


def solve_home(kin: RcmKinematics, tip: np.ndarray, R_tip: np.ndarray, *, seed: int = 0,
               n_guesses: int = 40, iters: int = 300) -> np.ndarray:
    """Arm joints (wrist straight) putting the jaw centre at ``tip`` with orientation ``R_tip``.

    Deterministic multi-start damped least squares; among the converged solutions the one farthest
    from the limited joints' limits wins. Raises if none converges (a bad arm placement).
    """
    rng = np.random.default_rng(seed)
    guesses = [np.array([0.0, 0.6, 0.0, 1.3, 0.0, 1.1, 1.5])]
    guesses += [rng.uniform(-2.0, 2.0, 7) for _ in range(n_guesses)]
    best: tuple[float, np.ndarray] | None = None
    for g in guesses:
        q = np.concatenate([g, [0.0, 0.0]])
        for _ in range(iters):
            kin.set(q)
            p, R = kin.tip_pose()
            e = np.concatenate([tip - p, rotation_error(R_tip, R)])
            if np.linalg.norm(e) < 1e-9:
                break
            dq = dls_pinv(kin.tip_jacobian()[:, :7], 1e-2) @ e
            q[:7] = np.clip(q[:7] + np.clip(dq, -0.3, 0.3), kin.lower[:7], kin.upper[:7])
        kin.set(q)
        p, R = kin.tip_pose()
        err = np.linalg.norm(tip - p) + np.linalg.norm(rotation_error(R_tip, R))
        if err > 1e-6:
            continue
        margin = min(kin.upper[i] - abs(q[i]) for i in GEN3_LIMITS)
        if best is None or margin > best[0]:
            best = (margin, q.copy())
    if best is None:
        raise RuntimeError("no arm configuration reaches the start pose; check apparatus.robot")
    return best[1]
