"""Tension distribution: cable tensions f in [f_min, f_max] with W·f = w, and tension → motor current.

W is the structure matrix (6, m), or its force rows (3, m) when only the translational force is regulated (the
moments then come from the cables' passive stiffness, cdpr_gym.core.stiffness). f_m is the preferred tension
pattern (default the mid-range; a pretension): its null-space part is the internal force the solution keeps.
Improved closed form (Pott, CK 2013; CASPR `id_cf_icfm`): f = f_m + W⁺(w − W·f_m); while a tension is out of
bounds, fix the most violating cable at its bound, move its wrench to the right-hand side and re-solve with the
rest (≤ m − 6 reductions). When that fails (w outside the available wrench set, or the closed form gives up),
a bounded least-squares fallback returns tensions within the bounds whose wrench is nearest to w — NNLS on
f − f_min with cables that exceed f_max fixed there and the rest re-solved (exact while no upper bound is
active, near-nearest otherwise) — and says whether w itself was reached.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import nnls

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.errors import ValidationError

__all__ = ["TensionResult", "distribute_tensions", "tensions_to_currents", "currents_to_tensions"]

_posv = lapack.get_lapack_funcs("posv", dtype=np.float64)


@dataclasses.dataclass(slots=True)
class TensionResult:
    """tensions (m,) N, always within [f_min, f_max]; feasible: W·f = w reached (within `wrench_tol`);
    wrench_error: ‖W·f − w‖ (N, N·m); method: 'closed_form' or 'least_squares'."""

    tensions: np.ndarray
    feasible: bool
    wrench_error: float
    method: str


def _closed_form(W: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, f_m: np.ndarray,
                 tol: float) -> np.ndarray | None:
    rank, m = W.shape
    f = idx = None  # all cables free until the first one is fixed at a bound
    Wf, rhs, lo_f, hi_f = W, w, lo, hi
    while True:
        _, y, info = _posv(Wf @ Wf.T, rhs - Wf @ f_m)
        if info != 0:
            return None
        f_free = f_m + Wf.T @ y
        below = lo_f - f_free
        above = f_free - hi_f
        viol = np.maximum(below, above)
        k = int(viol.argmax())
        if viol[k] <= tol:
            if idx is None:  # the common case: no cable at a bound (hot path)
                return f_free if viol[k] <= 0.0 else np.minimum(np.maximum(f_free, lo_f), hi_f)
            f[idx] = np.minimum(np.maximum(f_free, lo_f), hi_f)
            return f
        if len(f_free) <= rank:
            return None
        if idx is None:
            f, idx = np.empty(m), np.arange(m)
        i = idx[k]
        f[i] = lo[i] if below[k] > above[k] else hi[i]
        rhs = rhs - W[:, i] * f[i]
        keep = np.arange(len(idx)) != k
        idx, Wf, f_m, lo_f, hi_f = idx[keep], Wf[:, keep], f_m[keep], lo_f[keep], hi_f[keep]


def distribute_tensions(
    W: np.ndarray,
    wrench: np.ndarray,
    f_min: float | np.ndarray,
    f_max: float | np.ndarray,
    wrench_tol: float = 1e-6,
    preferred: np.ndarray | None = None,
) -> TensionResult:
    """Tensions for the platform wrench `wrench` (k,) [N, N·m] given the structure matrix W (k, m): all six rows,
    or the force rows (k = 3). preferred (m,) N: the tension pattern f_m kept in the null space (default the
    mid-range).

    Never raises for an infeasible wrench: it returns the nearest feasible tensions with feasible=False.
    Raises ValidationError when a limit is not finite or f_min >= f_max for some cable.
    """
    W = np.asarray(W, dtype=float)
    w = np.asarray(wrench, dtype=float)
    if W.ndim != 2 or W.shape[0] not in (3, 6) or w.shape != (W.shape[0],):
        raise ValueError(f"distribute_tensions: W must be (6, m) or (3, m) and wrench (6,) or (3,) to match, got "
                         f"{W.shape} and {w.shape}")
    m = W.shape[1]
    lo, hi = np.asarray(f_min, dtype=float), np.asarray(f_max, dtype=float)
    lo = np.full(m, lo) if lo.ndim == 0 else lo
    hi = np.full(m, hi) if hi.ndim == 0 else hi
    # f_max − f_min is inf or NaN exactly when a limit is not finite
    if not all(0.0 < d < math.inf for d in (hi - lo).tolist()):
        finite = np.isfinite(lo).all() and np.isfinite(hi).all()
        why = "f_min must be below f_max" if finite else "must be finite"
        raise ValidationError(f"distribute_tensions: tension limits: {why}, got f_min={f_min}, f_max={f_max}")
    f_m = 0.5 * (lo + hi) if preferred is None else np.minimum(np.maximum(preferred, lo), hi)
    f = _closed_form(W, w, lo, hi, f_m, 1e-9)
    if f is not None:
        r = W @ f - w
        err = math.sqrt(float(r @ r))  # NaN or inf when W or w is not finite
        if err <= wrench_tol * max(1.0, *map(abs, w.tolist())):
            return TensionResult(f, True, err, "closed_form")
    if not math.isfinite(float(W.sum()) + float(w.sum())):
        return TensionResult(lo.copy(), False, math.inf, "invalid")
    f = _nearest_feasible(W, w, lo, hi, f_m)
    err = float(np.linalg.norm(W @ f - w))
    return TensionResult(f, err <= 1e-3 * max(1.0, float(np.abs(w).max())), err, "least_squares")


def _nearest_feasible(W: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, mid: np.ndarray,
                      eps: float = 1e-6) -> np.ndarray:
    """min ‖W f − w‖² + ε‖f − f_m‖² over lo ≤ f ≤ hi (ε keeps the answer unique), by NNLS on f − lo with
    cables above hi fixed at hi."""
    m = W.shape[1]
    f = lo.copy()
    free = np.ones(m, dtype=bool)
    s_eps = np.sqrt(eps)
    for _ in range(m):
        Wf = W[:, free]
        k = int(free.sum())
        A = np.vstack([Wf, s_eps * np.eye(k)])
        rhs = w - W[:, ~free] @ f[~free] - Wf @ lo[free]
        b = np.concatenate([rhs, s_eps * (mid[free] - lo[free])])
        x, _ = nnls(A, b, maxiter=50 * m)
        f[free] = lo[free] + x
        over = free & (f > hi)
        if not over.any():
            break
        f[over] = hi[over]
        free &= ~over
        if not free.any():
            break
    return np.minimum(np.maximum(f, lo), hi)


def tensions_to_currents(
    tensions: np.ndarray, geometry: CdprGeometry, current_limit: float | None = None
) -> np.ndarray:
    """Spool motor currents (A) for cable tensions (N): I = f·r/k_t, clipped to [0, current_limit] (default: the
    geometry's). The one tension → current conversion (core and Dynamixel driver).

    Non-finite tensions: NaN → f_min (pretension), +inf → f_max, −inf → f_min; finite ones are converted as given.
    """
    f = np.asarray(tensions, dtype=float)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.where(f == math.inf, geometry.f_max, geometry.f_min))
    limit = geometry.current_limit if current_limit is None else current_limit
    return np.clip(f * (geometry.spool_radius / geometry.torque_constant), 0.0, limit)


def currents_to_tensions(currents: np.ndarray, geometry: CdprGeometry) -> np.ndarray:
    """Cable tensions (N) for spool currents (A): f = I·k_t/r."""
    return np.asarray(currents, dtype=float) * geometry.torque_constant / geometry.spool_radius
