"""Forward kinematics: the platform pose from cable lengths by bounded Levenberg–Marquardt.

min_q ‖l − l_q(q)‖²  s.t.  q_min ≤ q ≤ q_max, with l = l0 + Δl, analytic Jacobian dl/dq, projected
(box-constrained) LM steps. Start: the previous pose (warm) or the paper's coarse start (workspace centre,
zero orientation). From a coarse start plain LM can land in a wrong local minimum (e.g. roll flipped, mm
off, small but non-zero residual). The twisted radial presets (cdpr_<side>_twisted*.yaml) observe the
orientation weakly, so some wrong minima lie even below the measurement noise (residual ~1e-6..3e-5 m, up to 3 cm
off). A coarse-start solve that does not reach an exact fit therefore restarts from orientation seeds and keeps the
lowest residual; it never reports `converged` while that residual stays above the expected measurement noise.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from scipy.linalg import lapack

from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_vectors, cross, euler_rate_matrix, rotation_entries

__all__ = ["ForwardKinematics", "FkResult", "FkBatchResult"]

_posv = lapack.get_lapack_funcs("posv", dtype=np.float64)  # Cholesky solve of the 6×6 normal equations


@dataclasses.dataclass(slots=True)
class FkResult:
    """One solve. pose (6,) m/rad; residual: RMS length residual, m; restarts: extra seeds tried."""

    pose: np.ndarray
    converged: bool
    iterations: int
    residual: float
    restarts: int = 0


@dataclasses.dataclass
class FkBatchResult:
    """A batch of N solves: pose (N, 6), converged (N,), iterations (N,), residual (N,) m RMS."""

    pose: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray


def _orientation_seeds(step: float) -> np.ndarray:
    """Orientation restart seeds: each axis and each pair at ±step, rad."""
    seeds = []
    for k in (1, 2):
        for axes in itertools.combinations(range(3), k):
            for signs in itertools.product((-1.0, 1.0), repeat=k):
                s = np.zeros(3)
                s[list(axes)] = np.array(signs) * step
                seeds.append(s)
    return np.array(seeds)


class ForwardKinematics:
    """Bounded LM forward kinematics for one CDPR.

    tol: stop when the step is below tol (m / rad). residual_tol: largest RMS length residual (m) that
    counts as converged (default: 3 encoder counts, the expected noise level). exact_tol: RMS residual (m) above
    which a coarse-start solve tries the restart seeds (default residual_tol; layouts with wrong minima below the
    noise level, the twisted presets, need ~1e-9 m on noise-free lengths — with noisy lengths every seed then
    runs, too slow for a control loop's coarse restarts). translation_only: solve
    x, y, z with the orientation held at `orientation` (rad, default zero).
    """

    def __init__(
        self,
        geometry: CdprGeometry,
        tol: float = 1e-10,
        max_iterations: int = 50,
        residual_tol: float | None = None,
        translation_only: bool = False,
        orientation: np.ndarray | None = None,
        restart_step: float = 0.35,
        exact_tol: float | None = None,
    ) -> None:
        self.geometry = geometry
        self.tol = float(tol)
        self.max_iterations = int(max_iterations)
        self.residual_tol = float(3.0 * geometry.encoder_resolution if residual_tol is None else residual_tol)
        self.exact_tol = self.residual_tol if exact_tol is None else min(float(exact_tol), self.residual_tol)
        self.translation_only = bool(translation_only)
        self.orientation = np.zeros(3) if orientation is None else np.asarray(orientation, dtype=float).copy()
        self.lower = geometry.pose_lower.copy()
        self.upper = geometry.pose_upper.copy()
        self.coarse_start = np.concatenate([geometry.home_pose[:3], np.zeros(3)])
        self.seeds = _orientation_seeds(restart_step)
        self._A = np.ascontiguousarray(geometry.anchors)
        self._B = np.ascontiguousarray(geometry.attachments)
        m = geometry.m
        self._skew_B = geometry.attachment_skew
        # l_i² = c_i + K_i·[|p|², p, Rᵀp, vec(R)]: one matmul per residual evaluation (hot path)
        ab9 = np.einsum("ij,ik->ijk", self._A, self._B).reshape(m, 9)
        c = (self._A**2).sum(1) + (self._B**2).sum(1)
        self._K = np.hstack([np.ones((m, 1)), -2.0 * self._A, 2.0 * self._B, -2.0 * ab9, c[:, None]])  # (m, 17)
        self._bounds = list(zip(self.lower.tolist(), self.upper.tolist(), strict=True))
        self.reuse_radius = 2e-3  # m / rad: reuse a cached Jacobian (chord steps) this close to its pose
        self._cache: tuple[list, np.ndarray] | None = None  # (pose of J, (JᵀJ)⁻¹Jᵀ)
        self._n = 3 if translation_only else 6

    # ------------------------------------------------------------ single pose
    def _evaluate(self, q: np.ndarray, l_meas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Length residual r = l_q(q) − l (m,) and Jacobian dl/dq (m, n), with few numpy calls (hot path)."""
        a, b, c = q[3:6].tolist()
        R = np.array(rotation_entries(a, b, c)).reshape(3, 3)
        ab = self._B @ R.T + (q[:3] - self._A)
        length = np.sqrt((ab * ab).sum(1))
        n = ab / length[:, None]  # dl/dq_t
        if self.translation_only:
            return length - l_meas, n
        # dl_i/dθ = (R·B_i × n_i)ᵀ·E = (B_i × Rᵀn_i)ᵀ·E_body, E_body = Rᵀ·E (XYZ Euler, body rates)
        cb, sb, cc, sc = math.cos(b), math.sin(b), math.cos(c), math.sin(c)
        e_body = np.array((cb * cc, sc, 0.0, -cb * sc, cc, 0.0, sb, 0.0, 1.0)).reshape(3, 3)
        bxm = (self._skew_B @ (n @ R).ravel()).reshape(-1, 3)
        J = np.empty((n.shape[0], 6))
        J[:, :3] = n
        J[:, 3:] = bxm @ e_body
        return length - l_meas, J

    def _residual(self, q: list, l_meas: np.ndarray) -> np.ndarray:
        """Length residual only, for a pose given as 6 floats, from the squared-length expansion (one matmul)."""
        x, y, z, a, b, c = q
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(a, b, c)
        v = np.array(
            (x * x + y * y + z * z, x, y, z,
             r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z, r02 * x + r12 * y + r22 * z,
             r00, r01, r02, r10, r11, r12, r20, r21, r22, 1.0)
        )
        return np.sqrt(self._K @ v) - l_meas

    def _remember(self, q: np.ndarray, J: np.ndarray) -> None:
        A = J.T @ J
        A.flat[:: self._n + 1] *= 1.0 + 1e-12
        _, pinv, info = _posv(A, J.T)
        self._cache = (q.tolist(), pinv) if info == 0 else None

    def _chord(self, l_meas: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float, int] | None:
        """Gauss–Newton steps (the λ → 0 end of LM) with a Jacobian evaluated at most once: the cached one when
        it is within `reuse_radius` of q0, else a fresh one at q0. None when the steps stop contracting.
        The pose lives in Python floats here: for 6 numbers that is cheaper than numpy calls (hot path)."""
        n = self._n
        bounds = self._bounds[:n]
        q = q0.tolist()
        q[:n] = [lo if v < lo else hi if v > hi else v for v, (lo, hi) in zip(q, bounds)]  # clamp to bounds
        cache = self._cache
        if cache is None or max(abs(a - b) for a, b in zip(cache[0][:n], q)) > self.reuse_radius:
            qa = np.array(q)
            r, J = self._evaluate(qa, l_meas)
            self._remember(qa, J)
            if self._cache is None:
                return None
        else:
            r = self._residual(q, l_meas)
        pinv = self._cache[1]
        cost = float(r @ r)
        last = math.inf
        tol = self.tol
        for it in range(1, 9):
            x = (pinv @ r).tolist()
            size = max(map(abs, x))
            if size < tol or (it > 1 and size * size < tol * last):  # this step or (linear rate) the next is < tol
                q[:n] = [v - dv for v, dv in zip(q, x)]
                return np.array(q), cost, it
            if size > 0.25 * last:  # not contracting fast enough: let LM take over
                return None
            qn = q.copy()
            qn[:n] = [lo if (u := v - dv) < lo else hi if u > hi else u for v, dv, (lo, hi) in zip(q, x, bounds)]
            rn = self._residual(qn, l_meas)
            cn = float(rn @ rn)
            if cn > cost:
                return None
            q, r, cost, last = qn, rn, cn, size
        return None

    def _lm(self, l_meas: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float, int]:
        """Projected LM from q0; returns (pose, cost = Σr² (m²), iterations)."""
        fast = self._chord(l_meas, q0)
        if fast is not None:
            return fast
        n = self._n
        lo, hi = self.lower[:n], self.upper[:n]
        q = q0.copy()
        q[:n] = np.minimum(np.maximum(q[:n], lo), hi)
        r, J = self._evaluate(q, l_meas)
        cost = float(r @ r)
        lam = 1e-6
        tol = self.tol
        it = 0
        while it < self.max_iterations and lam < 1e10:
            it += 1
            A = J.T @ J
            A.flat[:: n + 1] *= 1.0 + lam
            _, x, info = _posv(A, J.T @ r)
            if info != 0:
                lam = max(lam, 1e-9) * 10.0
                continue
            qn = q.copy()
            qn[:n] = np.minimum(np.maximum(q[:n] - x, lo), hi)
            if float(np.abs(x).max()) < tol:
                self._remember(qn, J)
                return qn, cost, it  # the remaining change is below tol: accept without re-evaluating
            rn, Jn = self._evaluate(qn, l_meas)
            cn = float(rn @ rn)
            if cn <= cost:
                stuck = float(np.abs(qn[:n] - q[:n]).max()) < tol  # the step was clipped away by a bound
                q, r, J, cost = qn, rn, Jn, cn
                lam = max(lam * 0.1, 1e-12)
                if stuck:
                    break
            else:
                lam *= 10.0
        self._remember(q, J)
        return q, cost, it

    def solve(self, lengths: np.ndarray, initial: np.ndarray | None = None) -> FkResult:
        """Pose from absolute cable lengths (m,) m. initial: warm-start pose (6,); None → coarse start.

        Never raises on a bad solve: NaN lengths or a wrong minimum give converged=False. Orientation-seed
        restarts run from the coarse start only, while the fit is not exact (`exact_tol`): the lowest residual
        wins (with noisy lengths every seed runs). A warm start sits in the true basin, and a failed warm solve
        (e.g. a slack cable) must stay cheap inside a 1 kHz loop.
        """
        l_meas = np.asarray(lengths, dtype=float)
        m = self.geometry.m
        q0 = self.coarse_start if initial is None else np.asarray(initial, dtype=float)  # read-only below
        if q0.shape != (6,) or not math.isfinite(sum(q0.tolist())):  # builtin sum: cheaper on tiny arrays
            q0 = self.coarse_start.copy()
            if initial is not None:
                return FkResult(q0, False, 0, math.inf)
        if l_meas.shape != (m,) or not math.isfinite(sum(l_meas.tolist())):
            return FkResult(q0.copy(), False, 0, math.inf)
        if self.translation_only:
            q0 = np.concatenate([q0[:3], self.orientation])
        q, cost, iters = self._lm(l_meas, q0)
        restarts = 0
        if initial is None and not self.translation_only and cost > m * self.exact_tol**2:
            # Maybe a wrong basin: restart from orientation seeds around the best position found so far.
            best = (cost, q)
            for seed in self.seeds:
                restarts += 1
                qr, cr, ir = self._lm(l_meas, np.concatenate([best[1][:3], seed]))
                iters += ir
                if cr < best[0]:
                    best = (cr, qr)
                if best[0] <= m * self.exact_tol**2:
                    break
            cost, q = best
        rms = math.sqrt(cost / m)
        return FkResult(q, rms <= self.residual_tol, iters, rms, restarts)

    # ------------------------------------------------------------------ batch
    def solve_batch(self, lengths: np.ndarray, initial: np.ndarray | None = None) -> FkBatchResult:
        """Vectorised LM over N length vectors (N, m); initial (N, 6) or None (coarse start).

        Poses whose fit stays above exact_tol are re-solved one by one (with restarts from the coarse start).
        """
        L = np.atleast_2d(np.asarray(lengths, dtype=float))
        N, m = L.shape
        n = self._n
        q = np.tile(self.coarse_start, (N, 1)) if initial is None else np.array(initial, dtype=float).reshape(N, 6)
        if self.translation_only:
            q[:, 3:] = self.orientation
        bad = ~np.all(np.isfinite(L), axis=1) | ~np.all(np.isfinite(q), axis=1)
        Ls = np.where(bad[:, None], 1.0, L)
        qs = np.where(bad[:, None], self.coarse_start, q)
        qs[:, :n] = np.clip(qs[:, :n], self.lower[:n], self.upper[:n])

        def resid_jac(qq, ll):
            ab = cable_vectors(self.geometry, qq)
            ln = np.linalg.norm(ab, axis=-1)
            nn = ab / ln[..., None]
            if n == 3:
                return ln - ll, nn
            rb = ab - qq[:, None, :3] + self._A
            Jo = cross(rb, nn) @ euler_rate_matrix(qq[:, 3:])
            return ln - ll, np.concatenate([nn, Jo], axis=-1)

        r, J = resid_jac(qs, Ls)
        cost = np.einsum("ij,ij->i", r, r)
        lam = np.full(N, 1e-3)
        iters = np.zeros(N, dtype=int)
        active = ~bad
        eye = np.eye(n)
        for _ in range(self.max_iterations * 4):
            if not active.any():
                break
            idx = np.flatnonzero(active)
            Ja, ra = J[idx], r[idx]
            A = np.einsum("nij,nik->njk", Ja, Ja)
            g = np.einsum("nij,ni->nj", Ja, ra)
            D = np.einsum("nii->ni", A) + 1e-12
            step = np.linalg.solve(A + lam[idx, None, None] * D[:, :, None] * eye, -g[..., None])[..., 0]
            qn = qs[idx].copy()
            qn[:, :n] = np.clip(qn[:, :n] + step, self.lower[:n], self.upper[:n])
            rn, Jn = resid_jac(qn, Ls[idx])
            cn = np.einsum("ij,ij->i", rn, rn)
            ok = cn <= cost[idx]
            acc = idx[ok]
            dq = np.einsum("ij,ij->i", qn[ok, :n] - qs[acc, :n], qn[ok, :n] - qs[acc, :n])
            qs[acc], r[acc], J[acc], cost[acc] = qn[ok], rn[ok], Jn[ok], cn[ok]
            lam[acc] = np.maximum(lam[acc] * 0.1, 1e-12)
            lam[idx[~ok]] *= 10.0
            iters[acc] += 1
            done = np.zeros(N, dtype=bool)
            done[acc[(dq < self.tol**2) | (cn[ok] < 1e-30)]] = True
            done[idx[~ok][lam[idx[~ok]] > 1e12]] = True
            done[iters >= self.max_iterations] = True
            active &= ~done
        rms = np.sqrt(cost / m)
        rms[bad] = np.inf
        for i in np.flatnonzero(~bad & (rms > self.exact_tol)):
            res = self.solve(L[i], None if initial is None else qs[i])
            if res.residual < rms[i]:
                qs[i], rms[i] = res.pose, res.residual
            iters[i] += res.iterations
        return FkBatchResult(qs, rms <= self.residual_tol, iters, rms)

    def __repr__(self) -> str:
        return f"ForwardKinematics({self.geometry.name!r}, tol={self.tol}, residual_tol={self.residual_tol:.2e})"

