"""Calibration of the initial cable lengths l0 (l = l0 + Δl), optionally with anchor corrections.

- `l0_from_home`: l0 from a known pose (the home pose) and the Δl read there.
- `self_calibrate`: l0 (and optionally anchor corrections) from K sampled Δl vectors by least squares over
  [l0; q_1..q_K; δA], exploiting the m − 6 redundant cables (Lau 2018; CASPR `ComputeInitialLengths`, blocks
  [I, −L(q_k)]). Anchor corrections have a Gaussian prior of `anchor_sigma` (m), which also fixes the gauge
  (a rigid motion of all anchors and poses leaves the lengths unchanged). Optionally per-spool scale errors s_i
  (the true winding radius off the nominal one: l = l0 + (1 + s_i)·Δl) with a Gaussian prior of `scale_sigma`.
  The priors also hold the directions the motion observes weakly: e.g. with a platform whose orientation barely
  changes over the motion, an orientation offset of every pose trades against moving each anchor with its
  attachment, so `noise_sigma` (the residuals' level) sets how far the unmodelled length errors push them.
  Solved by Levenberg–Marquardt with the poses eliminated per step (Schur complement).
"""

from __future__ import annotations

import dataclasses

import numpy as np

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
    max_iter: int = 200,
    ftol: float = 1e-12,
    xtol: float = 1e-12,
) -> CalibrationResult:
    """Estimate l0 from K ≥ 4 sampled Δl (K, m) taken while the handle moves through the workspace.

    l0_guess defaults to the home-pose lengths (the motion started near home). With anchors=True the anchor
    positions are estimated too, each coordinate with prior σ = anchor_sigma about the nominal value;
    noise_sigma (m) weighs the length residuals against that prior. With spool_scale=True each spool's scale
    error s_i (l = l0 + (1 + s_i)·Δl) is estimated too, prior σ = scale_sigma. initial_poses (K, 6): the sample
    poses to start from (e.g. FK warm-started along the motion), default FK from the coarse start. Stops after
    max_iter steps, or once a step lowers the cost by ≤ ftol of it or moves no parameter by more than xtol
    (relative; poses absolute); success: it stopped so, not on max_iter.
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
    ns = m if spool_scale else 0
    P = m + ns + (3 * m if anchors else 0)  # the shared parameters [l0; s; δA]
    prior = np.zeros(P)  # 1/σ of each shared parameter's Gaussian prior (l0: none)
    prior[m : m + ns] = 1.0 / scale_sigma
    prior[m + ns :] = 1.0 / anchor_sigma
    eye6 = np.eye(6)

    def unpack(p):
        sc = p[m : m + ns] if spool_scale else np.zeros(m)
        dA = p[m + ns :].reshape(m, 3) if anchors else np.zeros((m, 3))
        return p[:m], sc, geometry.replace(anchors=A0 + dA, validate=False)

    def residuals(p, q):
        l0_, sc, g = unpack(p)
        return (cable_lengths(g, q) - l0_ - (1.0 + sc) * dl) / noise_sigma, prior * p

    def cost_of(r, rp):
        return 0.5 * float(np.sum(r * r) + np.sum(rp * rp))

    # Levenberg–Marquardt on [l0; s; δA] and the K poses. The normal equations are block-arrow shaped (each pose
    # couples only to its own m lengths and to the shared parameters), so each step eliminates the poses' 6×6
    # blocks (Schur complement) and solves a P×P system: O(K) per step instead of a dense (6K + P)² one.
    p = np.concatenate([l0, np.zeros(P - m)])
    r, rp = residuals(p, poses)
    cost, lam, converged = cost_of(r, rp), 1e-3, False
    for _ in range(max_iter):
        _, sc, g = unpack(p)
        Jq = length_jacobian(g, poses) / noise_sigma  # (K, m, 6)
        Jp = np.zeros((K, m, P))
        Jp[:, :, :m] = -np.eye(m) / noise_sigma
        if spool_scale:
            Jp[:, np.arange(m), m + np.arange(m)] = -dl / noise_sigma
        if anchors:
            ab = cable_vectors(g, poses)
            n = ab / np.linalg.norm(ab, axis=-1, keepdims=True)  # dl_i/dA_i = −n_i
            Jp[:, np.arange(m)[:, None], m + ns + 3 * np.arange(m)[:, None] + np.arange(3)] = -n / noise_sigma
        Hqq = np.einsum("kia,kib->kab", Jq, Jq)
        Hqp = np.einsum("kia,kip->kap", Jq, Jp)
        Hpp = np.einsum("kip,kiq->pq", Jp, Jp) + np.diag(prior**2)
        bq = np.einsum("kia,ki->ka", Jq, r)
        bp = np.einsum("kip,ki->p", Jp, r) + prior * rp
        dq_diag, dp_diag = np.einsum("kaa->ka", Hqq), np.diag(Hpp)
        while lam < 1e12:
            inv = np.linalg.inv(Hqq + lam * dq_diag[:, :, None] * eye6)
            HpqI = np.einsum("kap,kab->kpb", Hqp, inv)
            S = Hpp + lam * np.diag(dp_diag) - np.einsum("kpa,kaq->pq", HpqI, Hqp)
            try:
                dp = np.linalg.solve(S, np.einsum("kpa,ka->p", HpqI, bq) - bp)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            dq = -np.einsum("kab,kb->ka", inv, bq + np.einsum("kap,p->ka", Hqp, dp))
            r_new, rp_new = residuals(p + dp, poses + dq)
            cost_new = cost_of(r_new, rp_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                break
            lam *= 10.0
        else:  # no damping gives a descent step: at the minimum (to rounding)
            converged = True
            break
        step_small = np.abs(dp).max() <= xtol * (1.0 + np.abs(p).max()) and np.abs(dq).max() <= xtol
        p, poses, r, rp = p + dp, poses + dq, r_new, rp_new
        decrease, cost = cost - cost_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        if decrease <= ftol * cost or step_small:
            converged = True
            break
    l0_, sc, g = unpack(p)
    q = poses
    rms = float(np.sqrt(np.mean((cable_lengths(g, q) - l0_ - (1.0 + sc) * dl) ** 2)))
    return CalibrationResult(l0_, g.anchors.copy(), q, rms, converged, 1.0 + sc if spool_scale else None)
