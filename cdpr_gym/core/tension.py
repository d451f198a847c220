"""Tension distribution: cable tensions f in [f_min, f_max] with W·f = w, and tension → motor current.

Improved closed form (Pott, CK 2013; CASPR `id_cf_icfm`): f = f_m + W⁺(w − W·f_m); while a tension is out of
bounds, fix the most violating cable at its bound, move its wrench to the right-hand side and re-solve with the
rest (≤ m − 6 reductions). When that fails, a bounded least-squares fallback returns the feasible tensions whose
wrench is nearest to w, and says whether w itself was reached.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import lsq_linear

from cdpr_gym.core.geometry import CdprGeometry

__all__ = ["TensionResult", "distribute_tensions", "tensions_to_currents", "currents_to_tensions"]

_posv = lapack.get_lapack_funcs("posv", dtype=np.float64)


@dataclasses.dataclass
class TensionResult:
    """tensions (m,) N, always within [f_min, f_max]; feasible: W·f = w reached (within `wrench_tol`);
    wrench_error: ‖W·f − w‖ (N, N·m); method: 'closed_form' or 'least_squares'."""

    tensions: np.ndarray
    feasible: bool
    wrench_error: float
    method: str


def _closed_form(W: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float) -> np.ndarray | None:
    m = W.shape[1]
    rank = W.shape[0]
    free = np.ones(m, dtype=bool)
    f = np.empty(m)
    rhs = w.astype(float).copy()
    f_m = 0.5 * (lo + hi)
    for _ in range(m - rank + 1):
        Wf = W[:, free]
        _, y, info = _posv(Wf @ Wf.T, rhs - Wf @ f_m[free])
        if info != 0:
            return None
        f_free = f_m[free] + Wf.T @ y
        below = lo[free] - f_free
        above = f_free - hi[free]
        viol = np.maximum(below, above)
        k = int(np.argmax(viol))
        if viol[k] <= tol:
            f[free] = np.minimum(np.maximum(f_free, lo[free]), hi[free])
            return f
        if free.sum() <= rank:
            return None
        idx = np.flatnonzero(free)[k]
        f[idx] = lo[idx] if below[k] > above[k] else hi[idx]
        rhs -= W[:, idx] * f[idx]
        free[idx] = False
    return None


def distribute_tensions(
    W: np.ndarray,
    wrench: np.ndarray,
    f_min: float | np.ndarray,
    f_max: float | np.ndarray,
    wrench_tol: float = 1e-6,
) -> TensionResult:
    """Tensions for the platform wrench `wrench` (6,) [N, N·m] given the structure matrix W (6, m).

    Never raises for an infeasible wrench: it returns the nearest feasible tensions with feasible=False.
    """
    W = np.asarray(W, dtype=float)
    w = np.asarray(wrench, dtype=float)
    if W.ndim != 2 or W.shape[0] != 6 or w.shape != (6,):
        raise ValueError(f"distribute_tensions: W must be (6, m) and wrench (6,), got {W.shape} and {w.shape}")
    m = W.shape[1]
    lo = np.broadcast_to(np.asarray(f_min, dtype=float), (m,))
    hi = np.broadcast_to(np.asarray(f_max, dtype=float), (m,))
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(w))):
        f = lo.copy()
        return TensionResult(f, False, float("inf"), "invalid")
    f = _closed_form(W, w, lo, hi, 1e-9)
    if f is not None:
        err = float(np.linalg.norm(W @ f - w))
        if err <= wrench_tol * max(1.0, float(np.abs(w).max())):
            return TensionResult(f, True, err, "closed_form")
    # Nearest feasible: min ‖W f − w‖² + ε‖f − f_m‖² within bounds (ε keeps the answer unique).
    eps = 1e-6
    A = np.vstack([W, np.sqrt(eps) * np.eye(m)])
    b = np.concatenate([w, np.sqrt(eps) * 0.5 * (lo + hi)])
    sol = lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-12)
    f = np.minimum(np.maximum(sol.x, lo), hi)
    err = float(np.linalg.norm(W @ f - w))
    return TensionResult(f, err <= 1e-3 * max(1.0, float(np.abs(w).max())), err, "least_squares")


def tensions_to_currents(tensions: np.ndarray, geometry: CdprGeometry) -> np.ndarray:
    """Spool motor currents (A) for cable tensions (N): I = f·r/k_t, always clipped to [0, current_limit]."""
    f = np.nan_to_num(np.asarray(tensions, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(f * geometry.spool_radius / geometry.torque_constant, 0.0, geometry.current_limit)


def currents_to_tensions(currents: np.ndarray, geometry: CdprGeometry) -> np.ndarray:
    """Cable tensions (N) for spool currents (A): f = I·k_t/r."""
    return np.asarray(currents, dtype=float) * geometry.torque_constant / geometry.spool_radius
