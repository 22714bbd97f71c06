"""The apparatus as entities with explicit lifecycle (after dm_control's composer): the compiled
scene, the arm + tool under RCM IK, the tube, the grasp, and the endoscope camera.

``Apparatus`` owns the MuJoCo model and data. Per control step the caller hands it the commanded
tip velocity, orientation rate and grip (after any assistance override); it integrates the
commanded tip pose, runs one RCM IK step, sets the servo targets, steps the physics and updates
the grasp. It knows nothing of operators, conditions, labels, files or databases.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from study.sim.config import ApparatusConfig  # noqa: E402
from study.sim.geometry import (  # noqa: E402
    angle_between, clamp, frame_from_axes, mat_to_quat, norm, rotation_error, rotvec_to_mat,
)
from study.sim.rcm_ik import RcmIK, RcmKinematics, solve_home  # noqa: E402
from study.sim.scene import (  # noqa: E402
    ARM_JOINTS, GRIP_MAX_RAD, JAW_JOINTS, WRIST_JOINTS, build_scene_xml,
)


_DIVERGENCE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                        mujoco.mjtWarning.mjWARN_BADQACC)


_all, _any = np.logical_and.reduce, np.logical_or.reduce   # x.all(), x.any() of a vector


class UnstablePhysics(RuntimeError):
    """The physics diverged (NaN state or a MuJoCo warning); the trial fails with this reason."""


@dataclass(frozen=True)
class PegRef:
    """A peg by side and index, with its position (x, y of the axis, z of the board top)."""

    side: str
    index: int
    position: np.ndarray


@lru_cache(maxsize=8)
def _compiled(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


@lru_cache(maxsize=8)
def _home(xml: str, trocar: tuple, tip: tuple, opening: tuple) -> tuple:
    model = _compiled(xml)
    kin = RcmKinematics(model, np.array(trocar))
    tip_a = np.array(tip)
    approach = tip_a - np.array(trocar)
    q = solve_home(kin, tip_a, frame_from_axes(np.array(opening), approach))
    return tuple(q)


class Apparatus:
    """One simulated apparatus; reuse it across trials with :meth:`reset`."""

    def __init__(self, cfg: ApparatusConfig) -> None:
        self.cfg = cfg
        self.xml = build_scene_xml(cfg)
        self.model = _compiled(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.kin = RcmKinematics(m, np.array(cfg.robot.trocar))
        self.trocar = np.array(cfg.robot.trocar, float)
        self.view_centre = np.array(cfg.board.view_centre, float)
        self.q_home = np.array(_home(self.xml, tuple(cfg.robot.trocar),
                                     tuple(cfg.board.view_centre), (1.0, 0.0, 0.0)))
        self.ik = RcmIK(self.kin, damping=1e-3, rcm_gain=cfg.robot.ik_rcm_gain,
                        pose_gain=cfg.robot.ik_pose_gain, q_posture=self.q_home)
        self._qadr = np.array([m.joint(j).qposadr[0] for j in ARM_JOINTS + WRIST_JOINTS])
        self._dadr = np.array([m.joint(j).dofadr[0] for j in ARM_JOINTS + WRIST_JOINTS])
        self._jaw_qadr = np.array([m.joint(j).qposadr[0] for j in JAW_JOINTS])
        self._jaw_q = tuple(int(a) for a in self._jaw_qadr)
        self._act_arm = np.array([m.actuator(f"act_{j}").id for j in ARM_JOINTS + WRIST_JOINTS])
        self._act_jaw = np.array([m.actuator(f"act_{j}").id for j in JAW_JOINTS])
        self._kv_kp = np.array([m.actuator_gainprm[a, 0] for a in self._act_arm])
        self._kv = -np.array([m.actuator_biasprm[a, 2] for a in self._act_arm])
        #: the servo's velocity feedforward gain kv / kp per joint
        self._ff_gain = self._kv / self._kv_kp
        self._tube_qadr = m.joint("tube").qposadr[0]
        self._tube_dadr = m.joint("tube").dofadr[0]
        self._tube_body = m.body("tube").id
        self._jaw_body = m.body("jaw_base").id
        self._tip_site = m.site("tip").id
        self._shaft_top = m.site("shaft_top").id
        self._shaft_end = m.site("shaft_end").id
        self._weld = m.equality("grasp").id
        self._camera = m.camera("endoscope").id
        self._views(self.data)
        self._divergence = np.array([int(w) for w in _DIVERGENCE_WARNINGS])
        rc = cfg.robot
        self._workspace = (np.asarray(rc.workspace_min, float), np.asarray(rc.workspace_max, float))
        self.dt = 1.0 / cfg.control_hz
        self.substeps = cfg.substeps
        b = cfg.board
        self.pegs = {
            "left": [PegRef("left", i, np.array([x, y, 0.0])) for i, (x, y) in
                     enumerate(b.left_pegs)],
            "right": [PegRef("right", i, np.array([x, y, 0.0])) for i, (x, y) in
                      enumerate(b.right_pegs)],
        }
        self.tube_r_mid = 0.5 * (b.tube_inner_radius_m + b.tube_outer_radius_m)
        self.tube_half_len = 0.5 * b.tube_length_m
        self._renderer: mujoco.Renderer | None = None
        self._renderer_size: tuple[int, int] | None = None
        self.reset(self.pegs["left"][0])

    def _views(self, d: mujoco.MjData) -> None:
        """Views into ``d`` of what every control step reads (MuJoCo updates them in place)."""
        self._qpos = d.qpos
        self._tip_xpos = d.site_xpos[self._tip_site]
        self._top_xpos = d.site_xpos[self._shaft_top]
        self._end_xpos = d.site_xpos[self._shaft_end]
        self._jaw_xmat = d.xmat[self._jaw_body].reshape(3, 3)
        self._tube_xpos = d.xpos[self._tube_body]
        self._tube_xmat = d.xmat[self._tube_body].reshape(3, 3)
        self._warnings = d.warning.number

    # --- lifecycle -------------------------------------------------------------------------
    def reset(self, tube_peg: PegRef) -> None:
        """Tool at the view centre in its neutral orientation, tube seated on ``tube_peg``."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._qadr] = self.q_home
        d.qpos[self._jaw_qadr] = 0.0
        d.ctrl[self._act_arm] = self.q_home
        d.ctrl[self._act_jaw] = 0.0
        self.place_tube(tube_peg)
        d.eq_active[self._weld] = 0
        self.q_des = self.q_home.copy()
        self.qdot_des = np.zeros_like(self.q_des)
        mujoco.mj_forward(m, d)
        self.kin.set(self.q_des)
        p, R = self.kin.tip_pose()
        self.p_des, self.R_des = p, R
        self.grip_target = 0.0
        self.grasped = False
        self.grasp_attempts = 0
        self.failed_grasps = 0
        #: One entry per grasp attempt: time, valid, distance and orientation errors.
        self.grasp_log: list[dict] = []
        self.time = 0.0
        self._prev_tip = p.copy()
        self._prev_R = R.copy()
        self.tip_velocity = np.zeros(3)
        self.tip_angular_velocity = np.zeros(3)
        self._was_closed = True

    def place_tube(self, peg: PegRef) -> None:
        """Put the tube seated, axis vertical, on ``peg`` (start of a trial only)."""
        d = self.data
        a = self._tube_qadr
        d.qpos[a:a + 3] = peg.position + np.array([0.0, 0.0, self.tube_half_len + 1e-4])
        d.qpos[a + 3:a + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[self._tube_dadr:self._tube_dadr + 6] = 0.0

    # --- state ---------------------------------------------------------------------------
    @property
    def tip_position(self) -> np.ndarray:
        return self._tip_xpos.copy()

    @property
    def tip_rotation(self) -> np.ndarray:
        return self._jaw_xmat.copy()

    @property
    def grip(self) -> float:
        """The jaws' mean angle, rad (summed from 0.0 as ``np.mean`` sums)."""
        q = self._qpos
        a, b = self._jaw_q
        return float((0.0 + q[a] + q[b]) / 2)

    @property
    def tube_position(self) -> np.ndarray:
        return self._tube_xpos.copy()

    @property
    def tube_rotation(self) -> np.ndarray:
        return self._tube_xmat.copy()

    @property
    def tube_axis(self) -> np.ndarray:
        return self.tube_rotation[:, 2]

    def tube_bottom_height(self) -> float:
        """Height above the board of the tube's lowest rim point, m."""
        ax = self.tube_axis
        c = self.tube_position
        # lowest point of the two rim circles
        tilt_extent = self.tube_r_mid * np.sqrt(max(0.0, 1.0 - ax[2] ** 2))
        return float(min(c[2] - self.tube_half_len * abs(ax[2]) - tilt_extent,
                         c[2] + self.tube_half_len * abs(ax[2]) - tilt_extent))

    def tube_tilt(self) -> float:
        """Angle of the tube axis from vertical (either direction), rad."""
        return float(np.arccos(np.clip(abs(self.tube_axis[2]), 0.0, 1.0)))

    def rcm_error(self) -> float:
        """Distance of the *measured* shaft line from the trocar point, m."""
        top = self._top_xpos
        shaft = self._end_xpos - top
        a = shaft / norm(shaft)
        v = self.trocar - top
        return float(norm(v - a * np.dot(v, a)))

    def tip_error(self) -> float:
        return float(norm(self.p_des - self._tip_xpos))

    def kinematics(self) -> np.ndarray:
        """The 14-d kinematic sample of the trial file (tip pos, lin vel, ang vel, quat, grip)."""
        return np.concatenate([self._tip_xpos, self.tip_velocity, self.tip_angular_velocity,
                               mat_to_quat(self._jaw_xmat), [self.grip]])

    # --- grasp -----------------------------------------------------------------------------
    def grasp_distance(self) -> float:
        """Distance of the jaw centre from the tube's grasp rim line, m."""
        return self._rim_offset()[0]

    def _rim_offset(self) -> tuple[float, np.ndarray, float, np.ndarray]:
        """(distance to the grasp rim line, the jaw centre's radial offset from the tube axis,
        its length, the tube axis pointing up)."""
        tip = self.tip_position
        c = self.tube_position
        ax = self.tube_axis
        if ax[2] < 0:
            ax = -ax
        rel = tip - c
        h = float(np.dot(rel, ax))
        radial = rel - h * ax
        r = float(norm(radial))
        # the rim line: wall mid-radius, just below the top of the tube
        rim_h = self.tube_half_len - 0.003
        dist = float(np.hypot(r - self.tube_r_mid, max(0.0, abs(h - rim_h) - 0.0025)))
        return dist, radial, r, ax

    def grasp_check(self) -> tuple[bool, float, float, float]:
        """Whether closing jaws now would capture the tube: (valid, distance to the grasp rim,
        approach angle error, opening angle error)."""
        g = self.cfg.grasp
        R = self.tip_rotation
        dist, radial, r, ax = self._rim_offset()
        u = radial / r if r > 1e-9 else np.array([1.0, 0.0, 0.0])
        approach_err = angle_between(R[:, 2], -ax)
        opening_err = angle_between(R[:, 0], u)
        opening_err = min(opening_err, np.pi - opening_err)  # jaws are symmetric
        valid = (dist <= g.capture_radius_m
                 and approach_err <= np.deg2rad(g.approach_tol_deg)
                 and opening_err <= np.deg2rad(g.opening_tol_deg))
        return valid, dist, approach_err, opening_err

    def _update_grasp(self) -> list[str]:
        """Switch the weld on at a valid grasp (jaws just closed) and off at release."""
        events: list[str] = []
        g = self.cfg.grasp
        grip = self.grip
        closed = grip <= g.closed_rad
        if not self.grasped and closed and not self._was_closed:
            self.grasp_attempts += 1
            valid, dist, app_err, open_err = self.grasp_check()
            self.grasp_log.append({"t": round(self.time, 4), "valid": bool(valid),
                                   "distance_m": dist, "approach_error_rad": app_err,
                                   "opening_error_rad": open_err})
            if valid:
                self._attach()
                events.append("grasp")
            else:
                self.failed_grasps += 1
                events.append("grasp_failed")
        elif self.grasped and grip >= g.release_rad:
            self.data.eq_active[self._weld] = 0
            self.grasped = False
            events.append("release")
        self._was_closed = closed
        return events

    def _attach(self) -> None:
        m, d = self.model, self.data
        # relative pose of the tube in the jaw frame, at the moment of the grasp
        Rj = d.xmat[self._jaw_body].reshape(3, 3)
        pj = d.xpos[self._jaw_body]
        Rt = d.xmat[self._tube_body].reshape(3, 3)
        pt = d.xpos[self._tube_body]
        rel_p = Rj.T @ (pt - pj)
        rel_q = mat_to_quat(Rj.T @ Rt)
        m.eq_data[self._weld, 0:3] = 0.0
        m.eq_data[self._weld, 3:6] = rel_p
        m.eq_data[self._weld, 6:10] = rel_q
        m.eq_data[self._weld, 10] = 1.0
        d.eq_active[self._weld] = 1
        self.grasped = True

    # --- stepping --------------------------------------------------------------------------
    def step(self, linear_velocity: np.ndarray, angular_velocity: np.ndarray,
             grip: float, orientation_override: np.ndarray | None = None) -> list[str]:
        """Advance one control step. ``orientation_override`` (a rotation) replaces the
        commanded orientation this step (the assistance); the operator keeps position."""
        rc = self.cfg.robot
        dt = self.dt
        v = np.asarray(linear_velocity, float)
        speed = norm(v)
        if speed > rc.max_tip_speed:
            v = v * (rc.max_tip_speed / speed)
        w = np.asarray(angular_velocity, float)
        wn = norm(w)
        if wn > rc.max_angular_speed:
            w = w * (rc.max_angular_speed / wn)
        p_new = (self.p_des + v * dt).clip(*self._workspace)
        v = (p_new - self.p_des) / dt
        self.p_des = p_new
        if orientation_override is not None:
            R_new = np.asarray(orientation_override, float)
            w = np.zeros(3)
        else:
            R_new = rotvec_to_mat(w * dt) @ self.R_des
        self.R_des = R_new
        self.q_des, self.qdot_des = self.ik.step(self.q_des, self.p_des, self.R_des, v, w, dt)
        d = self.data
        d.ctrl[self._act_arm] = self.q_des + self._ff_gain * self.qdot_des
        self.grip_target = float(clamp(grip, 0.0, GRIP_MAX_RAD))
        d.ctrl[self._act_jaw] = self.grip_target
        mujoco.mj_step(self.model, d, nstep=self.substeps)
        if not _all(np.isfinite(self._qpos)) or _any(self._warnings[self._divergence]):
            raise UnstablePhysics("physics diverged (bad accelerations or non-finite state)")
        self.time += dt
        tip = self.tip_position
        R = self.tip_rotation
        self.tip_velocity = (tip - self._prev_tip) / dt
        self.tip_angular_velocity = rotation_error(R, self._prev_R) / dt
        self._prev_tip, self._prev_R = tip, R
        return self._update_grasp()

    # --- camera ----------------------------------------------------------------------------
    def render(self, width: int, height: int) -> np.ndarray:
        """The endoscope view as (height, width, 3) uint8: the one render path for demos and
        live trials alike."""
        if self._renderer is None or self._renderer_size != (width, height):
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
            self._renderer_size = (width, height)
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
