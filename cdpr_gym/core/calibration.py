"""Calibration of the initial cable lengths l0 (l = l0 + Δl), optionally with anchor corrections.

- `l0_from_home`: l0 from a known pose (the home pose) and the Δl read there.
- `self_calibrate`: l0 (and optionally anchor corrections) from K sampled Δl vectors by least squares over
  [l0; q_1..q_K; δA], exploiting the m − 6 redundant cables (Lau 2018; CASPR `ComputeInitialLengths`, blocks
  [I, −L(q_k)]). Anchor corrections have a Gaussian prior of `anchor_sigma` (m), which also fixes the gauge
  (a rigid motion of all anchors and poses leaves the lengths unchanged). Optionally per-spool scale errors s_i
  (the true winding radius off the nominal one: l = l0 + (1 + s_i)·Δl) with a Gaussian prior of `scale_sigma`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import least_squares

from cdpr_gym.core.fk import ForwardKinematics
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_lengths, cable_vectors, length_jacobian

__all__ = ["CalibrationResult", "l0_from_home", "self_calibrate"]


def l0_from_home(geometry: CdprGeometry, delta_l: np.ndarray | None = None, pose: np.ndarray | None = None):
    """l0 (m,) m such that l0 + delta_l equals the cable lengths at `pose` (default: home pose)."""
    pose = geometry.home_pose if pose is None else np.asarray(pose, dtype=float)
    dl = np.zeros(geometry.m) if delta_l is None else np.asarray(delta_l, dtype=float)
    return cable_lengths(geometry, pose) - dl


@dataclasses.dataclass
class CalibrationResult:
    """l0 (m,) m; anchors (m, 3) m (corrected, or as given); poses (K, 6) estimated sample poses;
    residual_rms: RMS length residual, m; success: the solver converged; spool_scale (m,): 1 + s_i, the factor
    from the encoders' Δl to the cable length change (None: not estimated, 1)."""

    l0: np.ndarray
    anchors: np.ndarray
    poses: np.ndarray
    residual_rms: float
    success: bool
    spool_scale: np.ndarray | None = None

    def lengths(self, delta_l: np.ndarray) -> np.ndarray:
        """Calibrated cable lengths (..., m) m from encoder readings Δl (..., m) m."""
        scale = 1.0 if self.spool_scale is None else self.spool_scale
        return self.l0 + scale * np.asarray(delta_l, dtype=float)

    def geometry(self, geometry: CdprGeometry) -> CdprGeometry:
        """`geometry` with the calibrated anchors."""
        return geometry.replace(anchors=self.anchors)


def self_calibrate(
    geometry: CdprGeometry,
    delta_l: np.ndarray,
    l0_guess: np.ndarray | None = None,
    anchors: bool = False,
    anchor_sigma: float = 2e-3,
    noise_sigma: float = 1e-5,
    spool_scale: bool = False,
    scale_sigma: float = 0.03,
    initial_poses: np.ndarray | None = None,
) -> CalibrationResult:
    """Estimate l0 from K ≥ 4 sampled Δl (K, m) taken while the handle moves through the workspace.

    l0_guess defaults to the home-pose lengths (the motion started near home). With anchors=True the anchor
    positions are estimated too, each coordinate with prior σ = anchor_sigma about the nominal value;
    noise_sigma (m) weighs the length residuals against that prior. With spool_scale=True each spool's scale
    error s_i (l = l0 + (1 + s_i)·Δl) is estimated too, prior σ = scale_sigma. initial_poses (K, 6): the sample
    poses to start from (e.g. FK warm-started along the motion), default FK from the coarse start.
    """
    dl = np.atleast_2d(np.asarray(delta_l, dtype=float))
    K, m = dl.shape
    if m != geometry.m:
        raise ValueError(f"self_calibrate: delta_l has {m} cables, geometry has {geometry.m}")
    if K < 4 or not np.all(np.isfinite(dl)):
        raise ValueError(f"self_calibrate: need ≥ 4 finite Δl samples, got {K}")
    l0 = l0_from_home(geometry) if l0_guess is None else np.asarray(l0_guess, dtype=float)
    fk = ForwardKinematics(geometry, residual_tol=np.inf)
    poses = fk.solve_batch(l0 + dl).pose if initial_poses is None else np.array(initial_poses, dtype=float)
    A0 = geometry.anchors
    na = 3 * m if anchors else 0
    ns = m if spool_scale else 0
    a0 = m + 6 * K + ns  # first anchor column

    def unpack(x):
        dA = x[a0:].reshape(m, 3) if anchors else np.zeros((m, 3))
        sc = x[m + 6 * K : a0] if spool_scale else np.zeros(m)
        return x[:m], x[m : m + 6 * K].reshape(K, 6), geometry.replace(anchors=A0 + dA, validate=False), dA, sc

    def fun(x):
        l0_, q, g, dA, sc = unpack(x)
        r = [(cable_lengths(g, q) - l0_ - (1.0 + sc) * dl).ravel() / noise_sigma]
        if spool_scale:
            r.append(sc / scale_sigma)
        if anchors:
            r.append(dA.ravel() / anchor_sigma)
        return np.concatenate(r)

    def jac(x):
        _, q, g, _, _ = unpack(x)
        J = np.zeros((K * m + ns + na, a0 + na))
        L = length_jacobian(g, q)  # (K, m, 6)
        rows = np.arange(K * m)
        J[rows, np.tile(np.arange(m), K)] = -1.0
        for k in range(K):
            J[k * m : (k + 1) * m, m + 6 * k : m + 6 * k + 6] = L[k]
        if spool_scale:
            J[rows, m + 6 * K + np.tile(np.arange(m), K)] = -dl.ravel()
            J[K * m : K * m + ns, m + 6 * K : a0] = np.eye(ns) * (noise_sigma / scale_sigma)
        if anchors:
            ab = cable_vectors(g, q)
            n = ab / np.linalg.norm(ab, axis=-1, keepdims=True)  # dl/dA_i = −n_i
            for k in range(K):
                for i in range(m):
                    J[k * m + i, a0 + 3 * i : a0 + 3 * i + 3] = -n[k, i]
            J[K * m + ns :, a0:] = np.eye(na) * (noise_sigma / anchor_sigma)
        J[: K * m] /= noise_sigma
        return J

    x0 = np.concatenate([l0, poses.ravel(), np.zeros(ns + na)])
    sol = least_squares(fun, x0, jac=jac, method="trf", x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                        max_nfev=200)
    l0_, q, g, _, sc = unpack(sol.x)
    rms = float(np.sqrt(np.mean((cable_lengths(g, q) - l0_ - (1.0 + sc) * dl) ** 2)))
    return CalibrationResult(l0_, g.anchors.copy(), q, rms, bool(sol.success), 1.0 + sc if spool_scale else None)
