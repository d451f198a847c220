"""CDPR inverse kinematics: rotation, cable vectors, lengths, structure matrix and length Jacobian.

Pose q = [x, y, z, rx, ry, rz] (m, rad), R = Rx(rx)·Ry(ry)·Rz(rz) (the paper's XYZ Euler angles).
Cable i runs from anchor A_i (world) to attachment B_i (platform): AB_i = q_t + R·B_i − A_i.
Every function accepts one pose (6,) or a batch (N, 6) and keeps that leading shape.
"""

from __future__ import annotations

import math

import numpy as np

from cdpr_gym.core.geometry import CdprGeometry

__all__ = [
    "rotation_entries",
    "rotation_xyz",
    "euler_rate_matrix",
    "cable_vectors",
    "cable_lengths",
    "unit_vectors",
    "structure_matrix",
    "length_jacobian",
    "euler_entries",
    "euler_from_rotation",
    "cross",
]


def rotation_entries(a: float, b: float, c: float) -> tuple[float, ...]:
    """The 9 entries (row-major) of R = Rx(a)·Ry(b)·Rz(c), angles in rad, in scalar math (the hot paths' form)."""
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return (cb * cc, -cb * sc, sb, ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb,
            sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb)


def rotation_xyz(angles: np.ndarray) -> np.ndarray:
    """Rotation matrix R = Rx(a)·Ry(b)·Rz(c) for Euler angles (..., 3) rad → (..., 3, 3)."""
    angles = np.asarray(angles, dtype=float)
    if angles.shape == (3,):  # one pose: scalar trig is much cheaper than array ops (hot path)
        return np.array(rotation_entries(*angles.tolist())).reshape(3, 3)
    ca, cb, cc = np.cos(angles[..., 0]), np.cos(angles[..., 1]), np.cos(angles[..., 2])
    sa, sb, sc = np.sin(angles[..., 0]), np.sin(angles[..., 1]), np.sin(angles[..., 2])
    R = np.empty(angles.shape[:-1] + (3, 3))
    R[..., 0, 0] = cb * cc
    R[..., 0, 1] = -cb * sc
    R[..., 0, 2] = sb
    R[..., 1, 0] = ca * sc + sa * sb * cc
    R[..., 1, 1] = ca * cc - sa * sb * sc
    R[..., 1, 2] = -sa * cb
    R[..., 2, 0] = sa * sc - ca * sb * cc
    R[..., 2, 1] = sa * cc + ca * sb * sc
    R[..., 2, 2] = ca * cb
    return R


def euler_rate_matrix(angles: np.ndarray) -> np.ndarray:
    """E(angles) (..., 3, 3) with world angular velocity ω = E·[ṙx, ṙy, ṙz] for XYZ Euler angles."""
    angles = np.asarray(angles, dtype=float)
    ca, sa = np.cos(angles[..., 0]), np.sin(angles[..., 0])
    cb, sb = np.cos(angles[..., 1]), np.sin(angles[..., 1])
    E = np.zeros(angles.shape[:-1] + (3, 3))
    E[..., 0, 0] = 1.0
    E[..., 0, 2] = sb
    E[..., 1, 1] = ca
    E[..., 1, 2] = -sa * cb
    E[..., 2, 1] = sa
    E[..., 2, 2] = ca * cb
    return E


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (3); several times faster than np.cross on small arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _rotated_attachments(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """R·B_i in world axes, (..., m, 3)."""
    R = rotation_xyz(pose[..., 3:6])
    return np.einsum("...jk,ik->...ij", R, geometry.attachments)


def cable_vectors(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """AB_i = q_t + R·B_i − A_i (..., m, 3), m: from anchor to platform attachment."""
    pose = np.asarray(pose, dtype=float)
    return pose[..., None, 0:3] + _rotated_attachments(geometry, pose) - geometry.anchors


def cable_lengths(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """Cable lengths ‖AB_i‖ (..., m), m."""
    return np.linalg.norm(cable_vectors(geometry, pose), axis=-1)


def unit_vectors(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """u_i (..., m, 3): unit vectors from the platform attachment toward the anchor (cable pull)."""
    ab = cable_vectors(geometry, pose)
    return -ab / np.linalg.norm(ab, axis=-1, keepdims=True)


def structure_matrix(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """W (..., 6, m), column i = [u_i; (R·B_i) × u_i]: the cable wrench on the platform is W·f."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape == (6,):
        return _structure_matrix_one(geometry, pose)
    rb = _rotated_attachments(geometry, pose)
    ab = pose[..., None, 0:3] + rb - geometry.anchors
    u = -ab / np.linalg.norm(ab, axis=-1, keepdims=True)
    return np.swapaxes(np.concatenate([u, cross(rb, u)], axis=-1), -1, -2)


def _structure_matrix_one(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """W (6, m) of one pose in scalar math: for a handful of cables that is cheaper than numpy's per-call cost
    (hot path). u_i = (A_i − q_t − R·B_i)/‖·‖, moment (R·B_i) × u_i."""
    x, y, z, a, b, c = pose.tolist()
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(a, b, c)
    columns: list[float] = []
    for (ax, ay, az), (bx, by, bz) in geometry.points:
        px, py, pz = r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz, r20 * bx + r21 * by + r22 * bz
        ux, uy, uz = ax - x - px, ay - y - py, az - z - pz
        k = 1.0 / math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux * k, uy * k, uz * k
        columns += (ux, uy, uz, py * uz - pz * uy, pz * ux - px * uz, px * uy - py * ux)
    return np.array(columns).reshape(-1, 6).T


def length_jacobian(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """Analytic dl/dq (..., m, 6) w.r.t. q = [x, y, z, rx, ry, rz], including the Euler-rate map.

    dl_i/dq = −[u_i; (R·B_i) × u_i]ᵀ · blockdiag(I, E(q_o)), i.e. L = −Wᵀ·T(q_o).
    """
    pose = np.asarray(pose, dtype=float)
    W = structure_matrix(geometry, pose)
    E = euler_rate_matrix(pose[..., 3:6])
    Wt = np.swapaxes(W, -1, -2)
    return -np.concatenate([Wt[..., 0:3], Wt[..., 3:6] @ E], axis=-1)


def euler_entries(r00: float, r01: float, r02: float, r12: float, r22: float) -> tuple[float, float, float]:
    """XYZ Euler angles (rad) of R = Rx·Ry·Rz from the five entries they depend on, in scalar math."""
    return math.atan2(-r12, r22), math.asin(min(1.0, max(-1.0, r02))), math.atan2(-r01, r00)


def euler_from_rotation(R: np.ndarray) -> np.ndarray:
    """XYZ Euler angles (..., 3) rad of R = Rx·Ry·Rz (..., 3, 3); ry in [−π/2, π/2]."""
    R = np.asarray(R, dtype=float)
    if R.shape == (3, 3):
        (r00, r01, r02), (_, _, r12), (_, _, r22) = R.tolist()
        return np.array(euler_entries(r00, r01, r02, r12, r22))
    ry = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    rx = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    rz = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([rx, ry, rz], axis=-1)
