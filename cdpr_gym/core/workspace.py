"""Workspace analysis: the sampled wrench-feasible workspace (WFW) of one CDPR and its ellipsoid fit.

A position is wrench-feasible at an orientation when every wrench of the wrench set (gravity compensation plus
each haptic force vertex) lies in the available wrench zonotope {W·f : f_min ≤ f ≤ f_max}. The test is exact
(hyperplane shifting, the capacity margin of CASPR/ARACHNIS): for every 5 columns of W the normal c to them
bounds the zonotope by |cᵀ(w − W·f_mid)| ≤ Σ_i |cᵀ w_i|·(f_max − f_min)/2.
The zero-orientation workspace holds the platform at zero orientation; the orientation workspace allows any
sampled orientation within ±`orientation_range`. Pure numpy: progress goes to a callback, plots are the
command's (cdpr_gym.studies.plots).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable

import numpy as np

from cdpr_gym.core.geometry import GRAVITY, CdprGeometry
from cdpr_gym.core.kinematics import rotation_xyz, structure_matrix

__all__ = ["WorkspaceResult", "wrench_set", "capacity_margin", "analyse_workspace", "fit_ellipsoid"]


def wrench_set(geometry: CdprGeometry, haptic_force: float, orientation: np.ndarray | None = None) -> np.ndarray:
    """Wrench vertices (7, 6) the cables must supply: gravity compensation alone and plus ±haptic_force (N)
    along x, y, z. The gravity moment acts at the centre of mass rotated by `orientation` (rad)."""
    R = rotation_xyz(np.zeros(3) if orientation is None else orientation)
    up = np.array([0.0, 0.0, geometry.mass * GRAVITY])
    base = np.concatenate([up, np.cross(R @ geometry.com, up)])
    forces = np.vstack([np.zeros(3), np.kron(np.eye(3), [[1.0], [-1.0]]) * haptic_force])
    return base + np.hstack([forces, np.zeros((7, 3))])


def _facet_normals(W: np.ndarray) -> np.ndarray:
    """Unit normals (N, C, 6) to every 5 columns of W (N, 6, m) (generalised cross product)."""
    N, n, m = W.shape
    combos = np.array(list(itertools.combinations(range(m), n - 1)))
    sub = W[:, :, combos]  # (N, 6, C, 5)
    sub = np.moveaxis(sub, 2, 1)  # (N, C, 6, 5)
    rows = np.array([[r for r in range(n) if r != k] for k in range(n)])  # (6, 5)
    minors = sub[:, :, rows, :]  # (N, C, 6, 5, 5)
    c = np.linalg.det(minors) * (-1.0) ** np.arange(n)
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    return np.where(norm > 1e-12, c / np.maximum(norm, 1e-300), 0.0)


def capacity_margin(
    geometry: CdprGeometry, poses: np.ndarray, wrenches: np.ndarray, chunk: int = 2048, rows: int = 6
) -> np.ndarray:
    """Capacity margin (N, N·m) at each pose (N, 6) for the wrench vertices (V, 6): ≥ 0 ⇔ wrench-feasible.
    rows=3 tests the force rows only (the force margin of a platform whose moments the cables' passive stiffness
    balances, cdpr_gym.core.stiffness)."""
    poses = np.atleast_2d(poses)
    wrenches = np.atleast_2d(wrenches)[:, :rows]
    out = np.empty(len(poses))
    lo, hi = geometry.f_min, geometry.f_max
    for s in range(0, len(poses), chunk):
        W = structure_matrix(geometry, poses[s : s + chunk])[:, :rows]  # (n, rows, m)
        c = _facet_normals(W)  # (n, C, 6)
        cw = np.einsum("ncj,nji->nci", c, W)  # (n, C, m)
        reach = np.abs(cw).sum(-1) * 0.5 * (hi - lo)  # (n, C)
        centre = cw.sum(-1) * 0.5 * (hi + lo)  # cᵀ W f_mid
        cv = np.einsum("ncj,vj->ncv", c, wrenches)  # (n, C, V)
        margin = reach[..., None] - np.abs(cv - centre[..., None])
        valid = np.linalg.norm(c, axis=-1) > 0.5
        margin = np.where(valid[..., None], margin, np.inf)
        out[s : s + chunk] = margin.min(axis=(1, 2))
    return out


@dataclasses.dataclass
class WorkspaceResult:
    """Sampled workspace. points (P, 3) m grid; spacing m; zero_orientation (P,) and orientation (P,) masks;
    volumes in litres; ellipsoid radii (3,) m of the largest axis-aligned ellipsoid of the fixture's aspect
    centred at home inside the zero-orientation workspace; fixture_inside: the configured fixture fits."""

    points: np.ndarray
    spacing: float
    zero_orientation: np.ndarray
    orientation: np.ndarray
    zero_orientation_litres: float
    orientation_litres: float
    ellipsoid_radii: np.ndarray
    fixture_margin: float
    fixture_inside: bool

    def summary(self) -> dict:
        """JSON-ready numbers."""
        return {
            "zero_orientation_litres": round(self.zero_orientation_litres, 2),
            "orientation_litres": round(self.orientation_litres, 2),
            "ellipsoid_radii_m": [round(float(r), 4) for r in self.ellipsoid_radii],
            "fixture_scale_margin": round(self.fixture_margin, 3),
            "fixture_inside": bool(self.fixture_inside),
            "grid_spacing_m": self.spacing,
            "points": int(len(self.points)),
        }


def fit_ellipsoid(points: np.ndarray, feasible: np.ndarray, centre: np.ndarray, aspect: np.ndarray) -> float:
    """Largest scale s such that every sampled point inside the ellipsoid (centre, s·aspect) is feasible."""
    d = np.sqrt((((points - centre) / aspect) ** 2).sum(1))
    bad = d[~feasible]
    return float(bad.min()) if bad.size else float(d.max())


def analyse_workspace(
    geometry: CdprGeometry,
    spacing: float = 0.02,
    haptic_force: float = 5.0,
    orientation_range: float = np.deg2rad(15.0),
    orientation_samples: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> WorkspaceResult:
    """Sample the box pose_lower..pose_upper at `spacing` (m) and test wrench feasibility (see module doc).

    haptic_force: largest fixture force (N) to render anywhere; the orientation workspace tries a grid of
    orientation_samples per axis over ±orientation_range (rad). progress(done, total) is called after each
    sampled orientation."""

    lo, hi = geometry.pose_lower[:3], geometry.pose_upper[:3]
    axes = [np.arange(lo[k] + spacing / 2, hi[k], spacing) for k in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    poses = np.hstack([points, np.zeros_like(points)])
    zero = capacity_margin(geometry, poses, wrench_set(geometry, haptic_force)) >= 0
    # orientation workspace: any sampled orientation (3^k grid within ±range) is feasible
    orient = zero.copy()
    angles = np.linspace(-orientation_range, orientation_range, orientation_samples)
    grid = list(itertools.product(angles, repeat=3))
    for done, o in enumerate(grid, start=1):
        o = np.array(o)
        todo = ~orient
        if np.any(o) and todo.any():
            p = np.hstack([points[todo], np.tile(o, (int(todo.sum()), 1))])
            orient[np.flatnonzero(todo)] = capacity_margin(geometry, p, wrench_set(geometry, haptic_force, o)) >= 0
        if progress is not None:
            progress(done, len(grid))
    cell = spacing**3 * 1000.0
    centre = geometry.home_pose[:3]
    aspect = geometry.fixture_radii / geometry.fixture_radii.max()
    scale = fit_ellipsoid(points, zero, centre, aspect)
    fixture_scale = fit_ellipsoid(points, zero, centre, geometry.fixture_radii)
    return WorkspaceResult(
        points=points,
        spacing=spacing,
        zero_orientation=zero,
        orientation=orient,
        zero_orientation_litres=float(zero.sum() * cell),
        orientation_litres=float(orient.sum() * cell),
        ellipsoid_radii=scale * aspect,
        fixture_margin=fixture_scale - 1.0,
        fixture_inside=fixture_scale > 1.0,
    )
