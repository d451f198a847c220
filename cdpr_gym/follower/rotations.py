"""Follower rotation helpers (quaternions w,x,y,z; rotation errors). XYZ Euler angles with R = Rx·Ry·Rz come from
`cdpr_gym.core.kinematics` (rotation_xyz, euler_from_rotation)."""

from __future__ import annotations

import math

import numpy as np


def yaw_to_quat_wxyz(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by yaw (rad) about the world z axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, world frame) that turns `current` into `target` (both 3×3)."""
    err = target @ current.T
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = err.ravel().tolist()  # scalar math: cheaper than numpy here
    cos = min(1.0, max(-1.0, (e00 + e11 + e22 - 1.0) / 2.0))
    ax, ay, az = e21 - e12, e02 - e20, e10 - e01
    sin = math.sqrt(ax * ax + ay * ay + az * az) / 2.0
    if sin < 1e-9:
        if cos > 0:
            return np.zeros(3)
        # 180 degrees: axis from the symmetric part
        sym = (err + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(sym)))
        axis = sym[:, k] / np.sqrt(max(sym[k, k], 1e-12))
        return np.pi * axis
    return np.array((ax, ay, az)) * (math.atan2(sin, cos) / (2.0 * sin))
