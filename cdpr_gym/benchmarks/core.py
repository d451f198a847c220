"""`cdpr bench core`: the master core against its anchors, measured in the same run.

- FK, one hand, warm start along a 1 kHz hand trajectory, tolerance 1e-10 m: ours vs
  `scipy.optimize.least_squares` (method 'trf', same bounds, same analytic Jacobian), same accuracy checked.
- FK from the coarse start (centre, zero orientation) on random workspace poses: ours vs the same scipy call.
- Tension distribution (gravity + haptic force, 8 cables): ours vs scipy `linprog` (HiGHS) feasibility, and the
  50 µs target.
- Full master cycle for both hands (FK + fixture + mapping + tensions): vs the 0.5 ms target.
Cases: {"case", "ours", "anchor", "unit", "ratio"}; ratio = anchor / ours (> 1: we are faster).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares, linprog

from cdpr_gym.core import (
    CdprGeometry,
    DualController,
    ForwardKinematics,
    HandController,
    HandMapping,
    cable_lengths,
    distribute_tensions,
    gravity_wrench,
    length_jacobian,
    structure_matrix,
)

__all__ = ["run", "hand_trajectory"]


def hand_trajectory(g: CdprGeometry, seconds: float = 2.0, rate: float = 1000.0) -> np.ndarray:
    """A smooth operator-hand trajectory (N, 6) inside the fixture, peak speed ≈ 0.5 m/s, sampled at `rate`."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    p = g.home_pose[:3] + np.c_[0.15 * np.sin(np.pi * t), 0.1 * np.sin(1.4 * np.pi * t), 0.2 * np.sin(0.8 * np.pi * t)]
    o = np.c_[0.1 * np.sin(0.6 * np.pi * t), 0.05 * np.sin(t), 0.08 * np.cos(t)]
    return np.hstack([p, o])


def _timed(fn, items) -> tuple[np.ndarray, list]:
    times, out = [], []
    for item in items:
        t0 = time.perf_counter()
        out.append(fn(item))
        times.append(time.perf_counter() - t0)
    return np.array(times) * 1e6, out


def _scipy_fk(g: CdprGeometry, lengths: np.ndarray, x0: np.ndarray):
    return least_squares(
        lambda q: cable_lengths(g, q) - lengths,
        np.clip(x0, g.pose_lower, g.pose_upper),
        jac=lambda q: length_jacobian(g, q),
        bounds=(g.pose_lower, g.pose_upper),
        method="trf",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    )


def _case(name: str, ours: float, anchor: float, unit: str = "us") -> dict:
    return {"case": name, "ours": round(float(ours), 3), "anchor": round(float(anchor), 3), "unit": unit,
            "ratio": round(float(anchor / ours), 2)}


def bench_fk_warm(g: CdprGeometry, n: int = 1000) -> dict:
    """Warm-started FK along the hand trajectory; both solvers start from the previous true pose."""
    poses = hand_trajectory(g)[:n]
    lengths = cable_lengths(g, poses)
    fk = ForwardKinematics(g)
    starts = np.vstack([poses[:1], poses[:-1]])
    pairs = list(zip(lengths, starts))
    fk.solve(*pairs[0])
    ours_t, ours = _timed(lambda p: fk.solve(p[0], p[1]).pose, pairs)
    ref_t, ref = _timed(lambda p: _scipy_fk(g, p[0], p[1]).x, pairs[:300])
    err_ours = float(np.abs(np.array(ours)[:, :3] - poses[:, :3]).max())
    err_ref = float(np.abs(np.array(ref)[:, :3] - poses[:300, :3]).max())
    case = _case("fk_warm_start_1hand", np.median(ours_t), np.median(ref_t))
    case.update(max_position_error_m={"ours": err_ours, "anchor": err_ref}, tol_m=1e-10)
    return case


def bench_fk_coarse(g: CdprGeometry, n: int = 300) -> dict:
    """FK from the coarse start on random poses within the fixture, |q_o| ≤ 10°."""
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = g.home_pose[:3] + d * g.fixture_radii * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    o = rng.uniform(-1, 1, (n, 3)) * np.deg2rad(10.0) / np.sqrt(3)
    poses = np.hstack([p, o])
    lengths = cable_lengths(g, poses)
    fk = ForwardKinematics(g)
    coarse = fk.coarse_start
    ours_t, ours = _timed(lambda l: fk.solve(l).pose, lengths)
    ref_t, ref = _timed(lambda l: _scipy_fk(g, l, coarse).x, lengths[:150])
    case = _case("fk_coarse_start_1hand", np.median(ours_t), np.median(ref_t))
    case.update(
        found_true_pose={"ours": float(np.mean(np.abs(np.array(ours) - poses).max(1) < 1e-8)),
                         "anchor": float(np.mean(np.abs(np.array(ref) - poses[:150]).max(1) < 1e-8))}
    )
    return case


def bench_tensions(g: CdprGeometry, n: int = 500) -> list[dict]:
    """Tensions for gravity + a 3 N haptic force at trajectory poses, in the rows the geometry's tension mode
    solves: the force rows at the nominal orientation ('nominal', the default layout), all six ('measured')."""
    poses = hand_trajectory(g)[:: max(1, 2000 // n)][:n]
    poses[:, 3:] = 0.0
    rows = 3 if g.tension_mode == "nominal" else 6
    rng = np.random.default_rng(1)
    items = []
    for q in poses:
        f = rng.normal(size=3)
        w = gravity_wrench(g, q) + np.r_[3.0 * f / np.linalg.norm(f), 0, 0, 0]
        items.append((structure_matrix(g, q)[:rows], w[:rows]))
    ours_t, ours = _timed(lambda it: distribute_tensions(it[0], it[1], g.f_min, g.f_max), items)
    bounds = [(g.f_min, g.f_max)] * g.m
    ref_t, _ = _timed(lambda it: linprog(np.ones(g.m), A_eq=it[0], b_eq=it[1], bounds=bounds, method="highs"),
                      items[:200])
    med = np.median(ours_t)
    c1 = _case("tension_distribution_vs_linprog", med, np.median(ref_t))
    c1["feasible_fraction"] = float(np.mean([r.feasible for r in ours]))
    return [c1, _case("tension_distribution_vs_target_50us", med, 50.0)]


def bench_master_cycle(n: int = 1000) -> dict:
    """DualController.cycle (FK + fixture + mapping + tensions, both hands) along the hand trajectory."""
    from cdpr_gym.master.device import HandReading

    hands = []
    for side in ("left", "right"):
        g = CdprGeometry.default(side)
        home = np.r_[g.home_pose[:3], 0, 0, 0, 1.0, 0.0]
        hands.append((g, HandController(g, HandMapping(home))))
    ctrl = DualController(hands[0][1], hands[1][1])
    trajs = [hand_trajectory(g)[:n] for g, _ in hands]
    dls = [cable_lengths(g, tr) - c.l0 for (g, c), tr in zip(hands, trajs)]
    readings = [
        (HandReading(k * 1e-3, dls[0][k], np.zeros(8, int), np.zeros(5)),
         HandReading(k * 1e-3, dls[1][k], np.zeros(8, int), np.zeros(5)))
        for k in range(n)
    ]
    times, _ = _timed(ctrl.cycle, readings)
    return _case("master_cycle_both_hands_vs_target_500us", np.median(times), 500.0)


def run() -> list[dict]:
    """All core cases (takes ~10 s)."""
    g = CdprGeometry.default("left")
    return [bench_fk_warm(g), bench_fk_coarse(g), *bench_tensions(g), bench_master_cycle()]
