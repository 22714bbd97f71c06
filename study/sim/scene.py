"""The MJCF of the apparatus, built from the configuration: arena (board, pegs, lights, endoscope
camera), the Kinova Gen3 arm from its published DH table, the wristed surgical tool and the tube.

Design choices (documented in docs/apparatus.md):
- The arm's bodies follow the standard DH table of the Kinova Gen3 user guide (facts.md), one body
  per joint, capsule links; gravity is compensated (``gravcomp``) as the real arm's controller does,
  and position servos track the IK's joint targets.
- Arm and tool geoms take no part in contacts: the tool cannot knock the tube, and holding comes
  only from a weld equality switched on at a valid grasp and off at release. Contact physics is
  kept where the task needs it: the tube against pegs and board, so a released tube seats only
  when it is aligned.
- The tube is a short hollow cylinder (12 box staves) that slides over a capsule peg; the clearance
  and length set how much tilt still seats.
- No mocap body or equality constraint touches the shaft: only the IK keeps the RCM.
"""
from __future__ import annotations

import numpy as np

from study.sim.config import ApparatusConfig
from study.sim.geometry import mat_to_quat, rot_x, rot_z

#: Kinova Gen3 7-DOF standard DH (alpha, d, theta offset), facts.md; base->1 is fixed.
GEN3_BASE_ALPHA = np.pi
GEN3_DH: tuple[tuple[float, float, float], ...] = (
    (np.pi / 2, -0.2848, 0.0),
    (np.pi / 2, -0.0118, np.pi),
    (np.pi / 2, -0.4208, np.pi),
    (np.pi / 2, -0.0128, np.pi),
    (np.pi / 2, -0.3143, np.pi),
    (np.pi / 2, 0.0, np.pi),
    (np.pi, -0.1674, np.pi),
)
#: Joint limits (rad): j2, j4, j6 limited; j1, j3, j5, j7 continuous.
GEN3_LIMITS: dict[int, float] = {1: 2.24, 3: 2.57, 5: 2.09}

ARM_JOINTS = tuple(f"joint_{i + 1}" for i in range(7))
WRIST_JOINTS = ("wrist_pitch", "wrist_yaw")
JAW_JOINTS = ("jaw_left", "jaw_right")
#: Distance from the last wrist joint to the jaw centre (the tool tip site), m.
JAW_CENTRE_M = 0.010
WRIST_LINK_M = 0.008
GRIP_MAX_RAD = 0.7
N_STAVES = 12
#: The site group of the participant's marks (``apparatus.view.mark_target``): MuJoCo renders
#: site groups 0-2 by default, so ``Apparatus.render`` (the recorded frames) never shows them;
#: only the station's window turns this group on.
MARK_GROUP = 4
#: Radius of a peg's halo on the board, m (the tube's outer radius is 5.5 mm).
MARK_RADIUS_M = 0.0095


def _q(R: np.ndarray) -> str:
    return " ".join(f"{v:.9g}" for v in mat_to_quat(R))


def _v(v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _arm_xml(cfg: ApparatusConfig) -> tuple[str, str]:
    """The arm as nested bodies ending in the flange, and its actuators."""
    rc = cfg.robot
    radii = (0.045, 0.045, 0.04, 0.04, 0.035, 0.035, 0.035)
    masses = (1.4, 1.2, 1.2, 0.9, 0.7, 0.7, 0.5)
    open_tags: list[str] = []
    close_tags: list[str] = []
    offsets = [off for (_, _, off) in GEN3_DH]
    # base -> link1: the fixed base->1 transform, then link1's theta offset
    R_in = rot_x(GEN3_BASE_ALPHA) @ rot_z(offsets[0])
    pos_in = np.zeros(3)
    for i, (alpha, d, _) in enumerate(GEN3_DH):
        name = f"link_{i + 1}"
        lim = GEN3_LIMITS.get(i)
        rng = f'limited="true" range="{-lim} {lim}"' if lim else 'limited="false"'
        geom = (f'<geom type="capsule" fromto="0 0 0 0 0 {d:.6g}" size="{radii[i]}" '
                f'mass="{masses[i]}" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>'
                if abs(d) > 1e-6 else
                f'<geom type="sphere" size="{radii[i]}" mass="{masses[i]}" contype="0" '
                f'conaffinity="0" rgba="0.55 0.57 0.6 1"/>')
        open_tags.append(
            f'<body name="{name}" pos="{_v(pos_in)}" quat="{_q(R_in)}" gravcomp="1">'
            f'<joint name="joint_{i + 1}" type="hinge" axis="0 0 1" {rng} damping="2" '
            f'armature="0.1"/>{geom}')
        close_tags.append("</body>")
        pos_in = np.array([0.0, 0.0, d])
        R_in = rot_x(alpha) @ (rot_z(offsets[i + 1]) if i + 1 < 7 else np.eye(3))
    flange = (f'<body name="flange" pos="{_v(pos_in)}" quat="{_q(R_in)}" gravcomp="1">'
              f'<site name="flange" size="0.004"/>' + _tool_xml(cfg) + "</body>")
    body = "".join(open_tags) + flange + "".join(reversed(close_tags))
    acts = "".join(
        f'<position name="act_{j}" joint="{j}" kp="{rc.servo_kp}" kv="{rc.servo_kv}" '
        f'ctrllimited="false"/>' for j in ARM_JOINTS)
    return body, acts


def _tool_xml(cfg: ApparatusConfig) -> str:
    """Tool mount, shaft along the flange z axis, wrist pitch (x) and yaw (y), two jaws opening
    in the x-z plane. Jaw frame: x the opening axis, z the approach axis (out of the jaws)."""
    L = cfg.robot.shaft_length_m
    jaw = ('<geom type="box" size="0.0012 0.0015 0.0055" pos="0 0 0.0055" mass="0.002" '
           'contype="0" conaffinity="0" rgba="0.75 0.75 0.78 1"/>')
    return (
        '<geom type="cylinder" size="0.03 0.02" pos="0 0 0.02" mass="0.3" contype="0" '
        'conaffinity="0" rgba="0.2 0.2 0.22 1"/>'
        f'<body name="shaft" pos="0 0 0.04" gravcomp="1">'
        f'<geom name="shaft" type="capsule" fromto="0 0 0 0 0 {L - 0.04:.6g}" size="0.004" '
        'mass="0.05" contype="0" conaffinity="0" rgba="0.3 0.3 0.33 1"/>'
        f'<site name="shaft_top" pos="0 0 0" size="0.002"/>'
        f'<site name="shaft_end" pos="0 0 {L - 0.04:.6g}" size="0.002"/>'
        f'<body name="wrist_pitch" pos="0 0 {L - 0.04:.6g}" gravcomp="1">'
        '<joint name="wrist_pitch" type="hinge" axis="1 0 0" limited="true" range="-1.4 1.4" '
        'damping="0.002" armature="0.0005"/>'
        f'<geom type="capsule" fromto="0 0 0 0 0 {WRIST_LINK_M}" size="0.0035" mass="0.005" '
        'contype="0" conaffinity="0" rgba="0.35 0.35 0.4 1"/>'
        f'<body name="wrist_yaw" pos="0 0 {WRIST_LINK_M}" gravcomp="1">'
        '<joint name="wrist_yaw" type="hinge" axis="0 1 0" limited="true" range="-1.4 1.4" '
        'damping="0.002" armature="0.0005"/>'
        '<body name="jaw_base" pos="0 0 0" gravcomp="1">'
        '<geom type="sphere" size="0.003" mass="0.002" contype="0" conaffinity="0" '
        'rgba="0.35 0.35 0.4 1"/>'
        f'<site name="tip" pos="0 0 {JAW_CENTRE_M}" size="0.0012" rgba="1 0.2 0.2 0"/>'
        '<body name="jaw_left" gravcomp="1"><joint name="jaw_left" type="hinge" axis="0 -1 0" '
        f'limited="true" range="0 {GRIP_MAX_RAD}" damping="0.0005" armature="0.0001"/>'
        f'<body pos="0.0012 0 0">{jaw}</body></body>'
        '<body name="jaw_right" gravcomp="1"><joint name="jaw_right" type="hinge" axis="0 1 0" '
        f'limited="true" range="0 {GRIP_MAX_RAD}" damping="0.0005" armature="0.0001"/>'
        f'<body pos="-0.0012 0 0">{jaw}</body></body>'
        '</body></body></body></body>'
    )


def _wrist_actuators() -> str:
    return (
        '<position name="act_wrist_pitch" joint="wrist_pitch" kp="2" kv="0.05"/>'
        '<position name="act_wrist_yaw" joint="wrist_yaw" kp="2" kv="0.05"/>'
        '<position name="act_jaw_left" joint="jaw_left" kp="0.3" kv="0.004"/>'
        '<position name="act_jaw_right" joint="jaw_right" kp="0.3" kv="0.004"/>'
    )


def _tube_xml(cfg: ApparatusConfig) -> str:
    b = cfg.board
    r_mid = 0.5 * (b.tube_inner_radius_m + b.tube_outer_radius_m)
    half_t = 0.5 * (b.tube_outer_radius_m - b.tube_inner_radius_m)
    half_w = r_mid * np.tan(np.pi / N_STAVES) * 1.02
    half_l = 0.5 * b.tube_length_m
    mass = b.tube_mass_kg / N_STAVES
    staves = []
    for k in range(N_STAVES):
        a = 2 * np.pi * k / N_STAVES
        pos = (r_mid * np.cos(a), r_mid * np.sin(a), 0.0)
        staves.append(
            f'<geom type="box" size="{half_t:.6g} {half_w:.6g} {half_l:.6g}" pos="{_v(pos)}" '
            f'quat="{_q(rot_z(a))}" mass="{mass:.6g}" friction="0.9 0.005 0.0001" '
            f'rgba="0.95 0.45 0.1 1" condim="3"/>')
    return ('<body name="tube" pos="0 0 0.5"><freejoint name="tube"/>' + "".join(staves) +
            '<site name="tube_centre" size="0.001"/></body>')


def _board_xml(cfg: ApparatusConfig) -> str:
    b = cfg.board
    parts = ['<geom name="board" type="box" size="0.12 0.09 0.005" pos="0 0 -0.005" '
             'rgba="0.55 0.62 0.58 1" friction="0.8 0.005 0.0001"/>']
    for side, pegs in (("left", b.left_pegs), ("right", b.right_pegs)):
        for k, (x, y) in enumerate(pegs):
            top = b.peg_height_m - b.peg_radius_m
            parts.append(
                f'<geom name="peg_{side}_{k}" type="capsule" fromto="{x} {y} 0 {x} {y} {top:.6g}" '
                f'size="{b.peg_radius_m}" rgba="0.15 0.35 0.75 1" friction="0.5 0.005 0.0001"/>')
    return "".join(parts)


def mark_site(side: str, k: int) -> str:
    """The name of peg ``k``'s halo on ``side`` (``left``, ``right``)."""
    return f"mark_{side}_{k}"


def _marks_xml(cfg: ApparatusConfig) -> str:
    """The participant's marks: a flat halo under each peg and a small sphere at the view centre,
    all invisible (alpha 0) until the station colours them, in :data:`MARK_GROUP`. Sites have no
    mass and no contacts, so the physics is the same with or without them."""
    if not cfg.view.mark_target:
        return ""
    b = cfg.board
    parts = []
    for side, pegs in (("left", b.left_pegs), ("right", b.right_pegs)):
        for k, (x, y) in enumerate(pegs):
            parts.append(f'<site name="{mark_site(side, k)}" type="cylinder" '
                         f'size="{MARK_RADIUS_M} 0.0004" pos="{x} {y} 0.0005" '
                         f'group="{MARK_GROUP}" rgba="0 0 0 0"/>')
    parts.append(f'<site name="mark_centre" type="sphere" size="0.003" '
                 f'pos="{_v(b.view_centre)}" group="{MARK_GROUP}" rgba="0 0 0 0"/>')
    return "".join(parts)


def _camera_xml(cfg: ApparatusConfig) -> str:
    """An endoscope-like camera above the board on the arm's side, looking down at it."""
    eye = np.array([0.0, -0.115, 0.19])
    target = np.array([0.0, 0.008, 0.0])
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return f'<camera name="endoscope" pos="{_v(eye)}" xyaxes="{_v(right)} {_v(up)}" fovy="50"/>'


def build_scene_xml(cfg: ApparatusConfig) -> str:
    """The complete MJCF for ``cfg``."""
    rc = cfg.robot
    base_R = rot_z(np.deg2rad(rc.base_yaw_deg))
    arm, arm_acts = _arm_xml(cfg)
    noslip = f' noslip_iterations="{cfg.noslip_iterations}"' if cfg.noslip_iterations else ""
    return f"""<mujoco model="assistance_apparatus">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{cfg.timestep}" integrator="implicitfast" cone="elliptic"
          impratio="5"{noslip}/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="{max(640, cfg.frames.width)}" offheight="{max(480, cfg.frames.height)}"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35" specular="0.1 0.1 0.1"/>
  </visual>
  <default><geom solref="0.004 1" solimp="0.95 0.99 0.0005"/></default>
  <worldbody>
    <light name="top" pos="0 0 0.6" dir="0 0 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <light name="side" pos="0.3 0.3 0.4" dir="-0.5 -0.5 -0.6" diffuse="0.25 0.25 0.25"
           castshadow="false"/>
    <geom name="floor" type="plane" size="1 1 0.01" pos="0 0 -0.3" rgba="0.3 0.3 0.3 1"
          contype="0" conaffinity="0"/>
    {_board_xml(cfg)}
    {_camera_xml(cfg)}
    {_marks_xml(cfg)}
    <site name="trocar" pos="{_v(rc.trocar)}" size="0.003" rgba="0.1 0.9 0.1 0.6"/>
    <body name="arm_base" pos="{_v(rc.base_position)}" quat="{_q(base_R)}">
      <geom type="cylinder" size="0.05 0.02" pos="0 0 0.02" contype="0" conaffinity="0"
            rgba="0.2 0.2 0.2 1"/>
      {arm}
    </body>
    {_tube_xml(cfg)}
  </worldbody>
  <equality>
    <weld name="grasp" body1="jaw_base" body2="tube" active="false" solref="0.005 1"/>
  </equality>
  <actuator>
    {arm_acts}
    {_wrist_actuators()}
  </actuator>
</mujoco>"""
