"""Tension-induced (geometric) stiffness and passive rotation of a CDPR platform with constant-tension cables.

With current-mode spool motors every cable is a constant-tension element, so the platform's stiffness is
K = −∂(W(q)·f)/∂q at constant f (Behzadipour & Khajepour, J. Mech. Des. 128(1), 2006). Closed form per cable,
with r_i = R·B_i, u_i the unit pull, L_i the length, P_i = I − u_i u_iᵀ and small world-axis rotations θ:

    K_tt = Σ f_i/L_i · P_i                      K_tθ = −Σ f_i/L_i · P_i [r_i]×
    K_θt = Σ f_i/L_i · [r_i]× P_i               K_θθ = Σ f_i ((u_i·r_i) I − r_i u_iᵀ − [r_i]× P_i [r_i]× / L_i)

(the Euler-angle columns are the θ columns times E(q_o)). A cable that leaves its attachment away from the
centre (u_i·r_i > 0) adds a restoring moment; a crossed one (u_i·r_i < 0) removes one. With the platform held
at its control point (the gimbal's RCM: the operator gives force, never torque) its orientation is stable when
the symmetric part of K_θθ plus gravity's pendulum term is positive definite. Pure numpy.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from cdpr_gym.core.geometry import GRAVITY, CdprGeometry
from cdpr_gym.core.kinematics import cable_vectors, euler_rate_matrix, rotation_xyz, structure_matrix
from cdpr_gym.core.statics import gravity_wrench
from cdpr_gym.core.workspace import capacity_margin, wrench_set

__all__ = [
    "geometric_stiffness",
    "gravity_rotational_stiffness",
    "rotational_stiffness",
    "min_rotational_stiffness",
    "nominal_tensions",
    "passive_rotation",
    "PassiveResult",
    "analyse_passive",
]


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]× (..., 3, 3) of v (..., 3)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], -2)


def geometric_stiffness(geometry: CdprGeometry, pose: np.ndarray, tensions: np.ndarray) -> np.ndarray:
    """K = −∂(W(q)·f)/∂q (..., 6, 6) [N/m, N/rad, N·m/m, N·m/rad] at pose(s) q (..., 6) (Euler XYZ) for
    constant tensions f (..., m) N."""
    pose = np.asarray(pose, dtype=float)
    f = np.asarray(tensions, dtype=float)
    ab = cable_vectors(geometry, pose)  # (..., m, 3)
    L = np.linalg.norm(ab, axis=-1)
    u = -ab / L[..., None]
    r = np.einsum("...jk,ik->...ij", rotation_xyz(pose[..., 3:6]), geometry.attachments)
    P = np.eye(3) - u[..., :, None] * u[..., None, :]
    S = _skew(r)
    g = (f / L)[..., None, None]
    K_tt = (g * P).sum(-3)
    K_tr = -(g * P @ S).sum(-3)
    K_rt = (g * S @ P).sum(-3)
    ur = (u * r).sum(-1)[..., None, None]
    K_rr = (f[..., None, None] * (ur * np.eye(3) - r[..., :, None] * u[..., None, :]) - g * S @ P @ S).sum(-3)
    E = euler_rate_matrix(pose[..., 3:6])
    top = np.concatenate([K_tt, K_tr @ E], -1)
    bottom = np.concatenate([K_rt, K_rr @ E], -1)
    return np.concatenate([top, bottom], -2)


def gravity_rotational_stiffness(geometry: CdprGeometry, pose: np.ndarray) -> np.ndarray:
    """Gravity's rotational stiffness (..., 3, 3) N·m/rad about the control point: −∂τ_g/∂θ with
    τ_g = (R·com) × (0, 0, −m g); positive (a pendulum) for a centre of mass below the control point."""
    pose = np.asarray(pose, dtype=float)
    rc = rotation_xyz(pose[..., 3:6]) @ geometry.com
    weight = np.array([0.0, 0.0, -geometry.mass * GRAVITY])
    # δτ = (δθ × rc) × F = [F]×[rc]× δθ
    return -(_skew(np.broadcast_to(weight, rc.shape)) @ _skew(rc))


def rotational_stiffness(geometry: CdprGeometry, pose: np.ndarray, tensions: np.ndarray,
                         gravity: bool = True) -> np.ndarray:
    """Symmetric rotational stiffness (..., 3, 3) N·m/rad with the control point held: sym(K_θθ) in world-axis
    rotations, plus gravity's term when `gravity`."""
    pose = np.asarray(pose, dtype=float)
    K = geometric_stiffness(geometry, pose, tensions)[..., 3:, 3:] @ np.linalg.inv(euler_rate_matrix(pose[..., 3:6]))
    if gravity:
        K = K + gravity_rotational_stiffness(geometry, pose)
    return 0.5 * (K + np.swapaxes(K, -1, -2))


def min_rotational_stiffness(geometry: CdprGeometry, pose: np.ndarray, tensions: np.ndarray,
                             gravity: bool = True) -> np.ndarray:
    """Smallest eigenvalue (...,) N·m/rad of `rotational_stiffness`: > 0 ⇔ passively stable orientation."""
    return np.linalg.eigvalsh(rotational_stiffness(geometry, pose, tensions, gravity))[..., 0]


def nominal_tensions(
    geometry: CdprGeometry,
    points: np.ndarray,
    pretension: float | np.ndarray | None = None,
    force: np.ndarray | None = None,
    moments: bool = False,
) -> np.ndarray:
    """Tensions (N, m) N the core's 'nominal' tension mode gives at positions (N, 3) m: the structure matrix of
    the nominal (zero) orientation, the force rows only (moments=False: the seed's mode, moments left to the
    cables' passive stiffness) or all six with the gravity moment (moments=True), for gravity compensation plus
    the cable force `force` (3,) N. pretension (scalar, (m,) or per position (N, m)) N: the preferred tensions whose
    null-space part is kept (default mid-range). Unbounded closed form f = f_p + W⁺(w − W·f_p), clipped to
    [f_min, f_max]."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    rows = 6 if moments else 3
    W = structure_matrix(geometry, np.hstack([points, np.zeros_like(points)]))[:, :rows]  # (N, rows, m)
    w = gravity_wrench(geometry, np.zeros(6))[:rows].copy()
    if force is not None:
        w[:3] += np.asarray(force, dtype=float)
    mid = 0.5 * (geometry.f_min + geometry.f_max)
    fp = mid if pretension is None else np.asarray(pretension, dtype=float)
    fp = np.broadcast_to(fp, (len(points), geometry.m))
    rhs = w - np.einsum("nji,ni->nj", W, fp)
    f = fp + np.einsum("nji,nj->ni", W, np.linalg.solve(W @ np.swapaxes(W, -1, -2), rhs[..., None])[..., 0])
    return np.clip(f, geometry.f_min, geometry.f_max)


def passive_rotation(
    geometry: CdprGeometry,
    points: np.ndarray,
    tensions: np.ndarray | Callable[[np.ndarray], np.ndarray],
    steps: int = 400,
    gain: float = 0.05,
    limit: float = math.radians(60.0),
) -> np.ndarray:
    """Settled orientation (N, 3) rad (XYZ Euler) of the platform held at positions (N, 3) m with no orientation
    control: the cables keep the given tensions (N, m) N (or tensions(poses (N, 6)) → (N, m), e.g. a mode that
    re-solves at the tilted pose), gravity acts at the centre of mass. Overdamped relaxation θ̇ = gain·τ(θ)
    (rad per N·m per step) from zero orientation, so it settles only in a stable equilibrium; NaN rows ran past
    `limit` (tipped over) or did not settle."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    weight = np.array([0.0, 0.0, -geometry.mass * GRAVITY])
    theta = np.zeros_like(points)
    alive = np.ones(len(points), dtype=bool)
    tau = np.zeros_like(points)
    for _ in range(steps):
        poses = np.hstack([points, theta])
        f = tensions(poses) if callable(tensions) else np.asarray(tensions, dtype=float)
        W = structure_matrix(geometry, poses)
        moment = np.einsum("nji,ni->nj", W[:, 3:], f)
        tau = moment + np.cross(rotation_xyz(theta) @ geometry.com, weight)
        dtheta = np.einsum("nij,nj->ni", np.linalg.inv(euler_rate_matrix(theta)), gain * tau)
        theta = np.where(alive[:, None], theta + np.clip(dtheta, -0.05, 0.05), theta)
        alive &= np.abs(theta).max(-1) < limit
    settled = alive & (np.linalg.norm(tau, axis=-1) < 1e-3)
    return np.where(settled[:, None], theta, np.nan)


@dataclasses.dataclass
class PassiveResult:
    """Passive orientation of the 'nominal' tension mode at sampled positions. points (P, 3) m; min_stiffness (P,)
    N·m/rad at the nominal orientation; rotation (P, 3) rad, the settled XYZ Euler angles (NaN: tipped over);
    rotation_deg (P,) its angle; force_margin (P,) N, the force capacity margin at the settled orientation for
    gravity plus ±haptic_force (≥ 0: renderable); in_fixture (P,) the points inside the fixture ellipsoid."""

    points: np.ndarray
    min_stiffness: np.ndarray
    rotation: np.ndarray
    rotation_deg: np.ndarray
    force_margin: np.ndarray
    in_fixture: np.ndarray

    def summary(self, limit_deg: float = 15.0) -> dict:
        """JSON-ready numbers over the fixture ellipsoid (and the whole grid's passive fraction)."""
        fx = self.in_fixture
        below = np.nan_to_num(self.rotation_deg, nan=np.inf) < limit_deg
        return {
            "passive_below_15_fraction_fixture": round(float(below[fx].mean()), 4),
            "passive_below_15_fraction_grid": round(float(below.mean()), 4),
            "passive_rotation_deg_fixture_max": round(float(np.nan_to_num(self.rotation_deg[fx], nan=np.inf).max()), 2),
            "min_rotational_stiffness_fixture": round(float(self.min_stiffness[fx].min()), 3),
            "force_margin_fixture_min_N": round(float(np.nan_to_num(self.force_margin[fx], nan=-np.inf).min()), 3),
            "fixture_renderable_at_passive_orientation": bool(np.all(self.force_margin[fx] >= 0) and below[fx].all()),
        }


def analyse_passive(
    geometry: CdprGeometry,
    points: np.ndarray,
    haptic_force: float = 5.0,
    pretension: float | np.ndarray | None = None,
) -> PassiveResult:
    """Evaluate the 'nominal' tension mode (translational gravity compensation at the nominal orientation, constant
    pretension, no orientation hold) at positions (P, 3) m: stiffness, settled orientation, and the force margin
    for ±haptic_force (N) at that orientation."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    f = nominal_tensions(geometry, points, pretension)
    k = min_rotational_stiffness(geometry, np.hstack([points, np.zeros_like(points)]), f)
    theta = passive_rotation(geometry, points, f)
    deg = np.degrees(np.linalg.norm(theta, axis=-1))
    margin = np.full(len(points), np.nan)
    ok = np.isfinite(deg)
    if ok.any():
        margin[ok] = capacity_margin(geometry, np.hstack([points[ok], theta[ok]]), wrench_set(geometry, haptic_force),
                                     rows=3)
    level = (((points - geometry.home_pose[:3]) / geometry.fixture_radii) ** 2).sum(-1)
    return PassiveResult(points, k, theta, deg, margin, level <= 1.0)
