"""Rotation conventions of the follower: XYZ Euler angles with R = Rx(roll)·Ry(pitch)·Rz(yaw), quaternions w,x,y,z."""

from __future__ import annotations

import numpy as np


def euler_xyz_to_mat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix (3×3) R = Rx(roll)·Ry(pitch)·Rz(yaw), angles in rad."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cp * cy, -cp * sy, sp],
            [cr * sy + sr * sp * cy, cr * cy - sr * sp * sy, -sr * cp],
            [sr * sy - cr * sp * cy, sr * cy + cr * sp * sy, cr * cp],
        ]
    )


def mat_to_euler_xyz(mat: np.ndarray) -> np.ndarray:
    """XYZ Euler angles [roll, pitch, yaw] (rad) of a rotation matrix; pitch in [-pi/2, pi/2]."""
    mat = np.asarray(mat).reshape(3, 3)
    pitch = np.arcsin(np.clip(mat[0, 2], -1.0, 1.0))
    roll = np.arctan2(-mat[1, 2], mat[2, 2])
    yaw = np.arctan2(-mat[0, 1], mat[0, 0])
    return np.array([roll, pitch, yaw])


def quat_wxyz_to_mat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3×3) of a unit quaternion given as w, x, y, z (MuJoCo order)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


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
