"""Grasping needs aligned jaws; a released tube seats on a peg only when aligned (contact
physics, no teleport). Driven by a scripted controller straight on the apparatus."""
import numpy as np
import pytest

from study.sim.assistance import target_orientation
from study.sim.geometry import rotation_error, rotvec_to_mat
from study.sim.task import PickAndPlaceTask


def _drive(ap, goal, R_goal, grip, steps=150, gain=4.0):
    for _ in range(steps):
        v = np.clip(gain * (goal - ap.tip_position), -0.05, 0.05)
        w = np.clip(gain * rotation_error(R_goal, ap.tip_rotation), -1.0, 1.0)
        ap.step(v, w, grip)


def _grasp_pose(ap, peg):
    """Rim point facing the view centre and the matching jaw orientation."""
    R = target_orientation(peg, ap.view_centre)
    c = ap.tube_position
    rim = c + np.array([0, 0, ap.tube_half_len - 0.003]) + R[:, 0] * ap.tube_r_mid
    return rim, R


def _grasp(ap, peg, tilt_deg=0.0):
    rim, R = _grasp_pose(ap, peg)
    R = rotvec_to_mat(np.deg2rad(tilt_deg) * R[:, 1]) @ R
    _drive(ap, rim + np.array([0, 0, 0.02]), R, 0.55)
    _drive(ap, rim, R, 0.55)
    events = []
    for _ in range(40):
        events += ap.step(np.zeros(3), np.zeros(3), 0.0)
    return events


def test_aligned_grasp_holds_the_tube(apparatus):
    ap = apparatus
    peg = ap.pegs["left"][1]
    ap.reset(peg)
    assert "grasp" in _grasp(ap, peg)
    assert ap.grasped
    z0 = ap.tube_position[2]
    _drive(ap, ap.tip_position + np.array([0, 0, 0.04]), ap.R_des, 0.0, steps=100)
    for _ in range(150):  # hold 3 s: the tube must not creep out of the jaws
        ap.step(np.zeros(3), np.zeros(3), 0.0)
    assert ap.grasped
    assert ap.tube_position[2] - z0 > 0.035


@pytest.mark.parametrize("tilt", [35.0, -35.0])
def test_misaligned_grasp_fails(apparatus, tilt):
    ap = apparatus
    peg = ap.pegs["left"][1]
    ap.reset(peg)
    events = _grasp(ap, peg, tilt_deg=tilt)
    assert "grasp_failed" in events and not ap.grasped
    assert ap.grasp_log[-1]["approach_error_rad"] > np.deg2rad(ap.cfg.grasp.approach_tol_deg)
    # lifting does not take the tube along
    z0 = ap.tube_position[2]
    _drive(ap, ap.tip_position + np.array([0, 0, 0.03]), ap.R_des, 0.0, steps=80)
    assert abs(ap.tube_position[2] - z0) < 1e-3


def _carry_and_release(ap, origin, target, tilt_deg):
    ap.reset(origin)
    assert "grasp" in _grasp(ap, origin)
    up = ap.tip_position + np.array([0, 0, 0.04])
    _drive(ap, up, ap.R_des, 0.0, steps=100)
    R_rel = target_orientation(target, ap.view_centre)
    # keep the jaw yaw it has (the tube is held on its +x wall); only tilt about y
    R_hold = ap.R_des
    R_goal = rotvec_to_mat(np.deg2rad(tilt_deg) * np.array([0.0, 1.0, 0.0])) @ R_hold
    offset = ap.tip_position - ap.tube_position
    above = np.array([target.position[0], target.position[1], 0.05]) + offset
    _drive(ap, above, R_goal, 0.0, steps=200)
    offset = ap.tip_position - ap.tube_position
    drop = np.array([target.position[0], target.position[1],
                     ap.cfg.board.peg_height_m + 0.004 + ap.tube_half_len]) + offset
    _drive(ap, drop, R_goal, 0.0, steps=150)
    for _ in range(100):  # open the jaws and wait 2 s
        ap.step(np.zeros(3), np.zeros(3), 0.55)
    del R_rel
    return PickAndPlaceTask(ap, origin, target)


def test_aligned_release_seats_by_contact(apparatus):
    ap = apparatus
    origin, target = ap.pegs["left"][0], ap.pegs["right"][2]
    task = _carry_and_release(ap, origin, target, tilt_deg=0.0)
    assert not ap.grasped
    assert task.seated_on(target)
    assert ap.tube_bottom_height() < 0.002


@pytest.mark.parametrize("tilt", [30.0, -30.0])
def test_misaligned_release_does_not_seat(apparatus, tilt):
    ap = apparatus
    origin, target = ap.pegs["left"][0], ap.pegs["right"][2]
    task = _carry_and_release(ap, origin, target, tilt_deg=tilt)
    assert not ap.grasped
    assert not task.seated_on(target)
