"""Statics of the platform: the gravity wrench the cables hold, and whether a geometry can hold its home pose."""

from __future__ import annotations

import numpy as np

from cdpr_gym.core.geometry import GRAVITY, CdprGeometry
from cdpr_gym.core.kinematics import rotation_entries, structure_matrix
from cdpr_gym.core.tension import distribute_tensions
from cdpr_gym.errors import ConfigError

__all__ = ["gravity_wrench", "check_home_statics"]


def gravity_wrench(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """Cable wrench (6,) [N, N·m] about the control point that holds platform + gimbal against gravity."""
    mg = geometry.mass * GRAVITY
    r00, r01, r02, r10, r11, r12, _, _, _ = rotation_entries(*np.asarray(pose, dtype=float)[3:6].tolist())
    cx, cy, cz = geometry.com.tolist()
    ax, ay = r00 * cx + r01 * cy + r02 * cz, r10 * cx + r11 * cy + r12 * cz  # arm R·com, world
    return np.array((0.0, 0.0, mg, ay * mg, -ax * mg, 0.0))  # moment = arm × (0, 0, mg)


def check_home_statics(geometry: CdprGeometry) -> CdprGeometry:
    """The geometry, or a ConfigError naming the field when its cables cannot hold the platform at home_pose:
    a rank-deficient structure matrix (`<name>.anchors`) or no tensions in [f_min, f_max] against gravity
    (`<name>.mass`). Every device and controller built from a geometry checks it."""
    g, p = geometry, geometry.name or "geometry"
    W = structure_matrix(g, g.home_pose)
    sv = np.linalg.svd(W, compute_uv=False)
    if sv[-1] < 1e-6 * sv[0]:
        raise ConfigError(f"{p}.anchors: structure matrix at home_pose is rank deficient (σ_min={sv[-1]:.2e})")
    hold = distribute_tensions(W, gravity_wrench(g, g.home_pose), g.f_min, g.f_max)
    if not hold.feasible:
        raise ConfigError(
            f"{p}.mass: tensions in [f_min, f_max] = [{g.f_min}, {g.f_max}] N cannot hold the platform's "
            f"{g.mass} kg at home_pose (wrench error {hold.wrench_error:.3g}); lower mass or raise f_max"
        )
    return geometry
