"""Follower rotation helpers (quaternions w,x,y,z; rotation errors). XYZ Euler angles with R = Rx·Ry·Rz come from
`cdpr_gym.core.kinematics` (rotation_xyz, euler_from_rotation)."""

from __future__ import annotations

import numpy as np


def yaw_to_quat_wxyz(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by yaw (rad) about the world z axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, world frame) that turns `current` into `target` (both 3×3)."""
    err = target @ current.T
    cos = np.clip((np.trace(err) - 1.0) / 2.0, -1.0, 1.0)
    axis = np.array([err[2, 1] - err[1, 2], err[0, 2] - err[2, 0], err[1, 0] - err[0, 1]])
    sin = np.linalg.norm(axis) / 2.0
    angle = np.arctan2(sin, cos)
    if sin < 1e-9:
        if cos > 0:
            return np.zeros(3)
        # 180 degrees: axis from the symmetric part
        sym = (err + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(sym)))
        axis = sym[:, k] / np.sqrt(max(sym[k, k], 1e-12))
        return np.pi * axis
    return angle * axis / (2.0 * sin)
