"""The kinematic sample a trial records at each control step and the segmenter reads: its fields
in column order and their units (the trial file's ``kinematics`` array, N x 14)."""
from __future__ import annotations

#: The fields, in column order: tip position, linear and angular velocity (world frame), the
#: tool's orientation as a unit quaternion (w, x, y, z), the jaw opening.
KINEMATIC_FIELDS: tuple[str, ...] = (
    "tip_x", "tip_y", "tip_z",
    "vel_x", "vel_y", "vel_z",
    "angvel_x", "angvel_y", "angvel_z",
    "quat_w", "quat_x", "quat_y", "quat_z",
    "grip",
)
#: Their units, in the same order.
KINEMATIC_UNITS: tuple[str, ...] = (("m",) * 3 + ("m/s",) * 3 + ("rad/s",) * 3 + ("1",) * 4
                                    + ("rad",))
