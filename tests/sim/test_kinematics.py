"""The arm is the Kinova Gen3 of the published DH table, and the RCM IK keeps the shaft in the
trocar while the tip follows commands."""
import mujoco
import numpy as np

from study.sim.scene import GEN3_DH


def _dh_fk(q):
    """Independent forward kinematics from the standard DH table (facts.md)."""
    def T(alpha, d, theta):
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        return np.array([[ct, -st * ca, st * sa, 0], [st, ct * ca, -ct * sa, 0],
                         [0, sa, ca, d], [0, 0, 0, 1]])
    M = T(np.pi, 0.0, 0.0)
    for (alpha, d, off), qi in zip(GEN3_DH, q):
        M = M @ T(alpha, d, qi + off)
    return M


def test_arm_matches_the_dh_table(apparatus):
    m, d = apparatus.model, mujoco.MjData(apparatus.model)
    base = d.body("arm_base")
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 7)
        d.qpos[:7] = q
        mujoco.mj_kinematics(m, d)
        Rb = d.xmat[m.body("arm_base").id].reshape(3, 3)
        pb = d.xpos[m.body("arm_base").id]
        M = _dh_fk(q)
        flange = d.site("flange")
        np.testing.assert_allclose(Rb.T @ (flange.xpos - pb), M[:3, 3], atol=1e-9)
        np.testing.assert_allclose(Rb.T @ flange.xmat.reshape(3, 3), M[:3, :3], atol=1e-9)
    del base


def test_rcm_holds_under_fast_commands(apparatus):
    """Random jogging at full tip speed with brisk rotations (harsher than any operator)."""
    ap = apparatus
    worst = []
    for seed in range(4):
        ap.reset(ap.pegs["left"][0])
        rng = np.random.default_rng(seed)
        w_rcm = 0.0
        for k in range(400):  # 8 s, a new random command every 0.5 s
            if k % 25 == 0:
                v = rng.normal(size=3)
                v *= ap.cfg.robot.max_tip_speed / np.linalg.norm(v)
                w = rng.normal(size=3) * 0.5
            ap.step(v, w, 0.3)
            w_rcm = max(w_rcm, ap.rcm_error())
        worst.append(w_rcm)
    assert max(worst) < 0.002, worst
    # the tip goes where it is commanded (servo lag only)
    assert ap.tip_error() < 0.004


def test_tip_follows_a_commanded_pose(apparatus):
    ap = apparatus
    ap.reset(ap.pegs["left"][0])
    p0 = ap.tip_position
    for _ in range(50):  # 1 s at 2 cm/s along x
        ap.step(np.array([0.02, 0.0, 0.0]), np.zeros(3), 0.0)
    for _ in range(25):
        ap.step(np.zeros(3), np.zeros(3), 0.0)
    np.testing.assert_allclose(ap.tip_position - p0, [0.02, 0.0, 0.0], atol=5e-4)
