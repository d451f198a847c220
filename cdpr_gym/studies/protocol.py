"""The seed paper's evaluation (Cheng & Hughes) rerun on the simulated master, one function per figure.

- `displacement`: Fig. 6, FK displacement error relative to the start pose over static poses along a random walk
  through the fixture ellipsoid, uncalibrated (home l0, nominal anchors) and self-calibrated (l0, anchors and
  spool scales from a short motion that also twists the platform, cdpr_gym.core.calibration.self_calibrate, with
  the winding and stretch compensated), against the true and the tracked handle position.
- `orientation_from_coarse_guess`: Fig. 7, the FK platform orientation solved from the coarse start vs the truth.
- `passive_workspace`: Fig. 5a, the settled passive orientation of the seed's tension mode over the workspace,
  and Table I's used / overall volumes.
- `haptic_trace`: the wall's vibrating force on the operator's hand vs time.
- `max_force`: the largest force the cables render in every direction at home (Table I's "Max Force").

The static poses come from the MuJoCo master with the error model (cdpr_gym.core.errors_model): each pose is placed
at the passive equilibrium orientation of its (true) cables' tensions, held by the operator's hand spring and
settled a few milliseconds before the encoders are read. Units SI, angles rad.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.core.calibration import l0_from_home, self_calibrate
from cdpr_gym.core.errors_model import compensate_delta_l
from cdpr_gym.core.fk import ForwardKinematics
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import structure_matrix
from cdpr_gym.core.stiffness import analyse_passive, nominal_tensions, passive_rotation
from cdpr_gym.core.workspace import capacity_margin, wrench_set
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import HoldTarget, VirtualHand

__all__ = [
    "PAPER", "CALIBRATION", "CALIBRATION_TWIST", "StaticSamples", "fixture_walk", "twist_pretension", "measure_static",
    "displacement_errors", "displacement",
    "orientation_from_coarse_guess", "passive_workspace", "haptic_trace", "max_force", "error_summary",
]

#: The seed paper's numbers (text, Fig. 5a, Fig. 6, Table I) and its hardware facts.
PAPER = {
    "used_l": 30.0, "overall_l": 35.0, "passive_below_15deg_fraction": 0.985, "displacement_below_4mm_fraction": 0.80,
    "samples": 9000, "max_force_n": 25.0, "dof": 8, "link_delay_s": (0.05, 0.10), "anchor_error_m": 2e-3,
    "tracker_error_m": 1.2e-3, "pitch_yaw_error_deg": 10.0,
}


#: self_calibrate options of the evaluation: anchors and spool scales with the priors of the paper's tolerances
#: (U(±2 mm) → σ 1.15 mm; U(±0.2 mm) on 8.5 mm → σ 1.4 %), length residuals weighed at the level the point-outlet
#: model leaves: 20 µm, between the fitted RMS (2–5 µm: a count is 13 µm) and its misfit at the true anchors (the
#: swivelling pulleys, ≈ 30 µm RMS). At 0.2 mm the prior outweighed the data and the anchors barely moved.
CALIBRATION = {"anchors": True, "spool_scale": True, "anchor_sigma": 1.15e-3, "scale_sigma": 0.014,
               "noise_sigma": 2e-5}

#: Peak (N) of the yaw-moment tension pattern the calibration motion adds (`twist_pretension`): the default layout's
#: platform turns ±5° with it; on its own its passive yaw varies by < 1° over the motion, which leaves the
#: platform's orientation offset (traded against the anchors) weakly observed.
CALIBRATION_TWIST = 4.0


def fixture_walk(geometry: CdprGeometry, n: int, rng: np.random.Generator, step: float = 0.005,
                 scale: float = 1.0) -> np.ndarray:
    """n positions (n, 3) m of a smooth random walk (≈ step m apart) from home (the first) through the fixture
    ellipsoid shrunk by `scale`: an operator sweeping the handle over the workspace from the calibration pose."""
    centre, radii = geometry.home_pose[:3], geometry.fixture_radii * scale
    out = np.empty((n, 3))
    x, v = np.zeros(3), rng.normal(size=3)
    out[0] = centre
    for k in range(1, n):
        v = 0.9 * v + 0.45 * rng.normal(size=3)
        x_new = x + step * v / max(np.linalg.norm(v), 1e-9) / radii
        if np.linalg.norm(x_new) > 1.0:  # bounce off the ellipsoid (unit-sphere coordinates)
            v = -v
            x_new = x
        x = x_new
        out[k] = centre + x * radii
    return out


@dataclasses.dataclass
class StaticSamples:
    """Static measurement poses of one hand: handle (N, 3) m true position; tracked (N, 3) m as the tracker sees
    it; pose (N, 6) the true platform pose; delta_l (N, m) m the encoder readings; tensions (N, m) N the commanded
    ones; tipped (N,) bool: no passive equilibrium within 60° (placed level instead)."""

    handle: np.ndarray
    tracked: np.ndarray
    pose: np.ndarray
    delta_l: np.ndarray
    tensions: np.ndarray
    tipped: np.ndarray


def _equilibrium(master: SimMaster, side: str, points: np.ndarray,
                 pretension: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Winch tensions (N, m) N of the seed's mode at `points` (N, 3) (nominal geometry; pretension (N, m) N: the
    preferred tensions, default mid-range), the true platform's passive orientation (N, 3) rad under them, and a
    tipped mask (N,)."""
    tensions = nominal_tensions(master.geometry[side], points, pretension)
    theta = passive_rotation(master.true_geometry[side], points, tensions)
    tipped = ~np.isfinite(theta).all(-1)
    return tensions, np.where(tipped[:, None], 0.0, theta), tipped


def measure_static(master: SimMaster, points: dict[str, np.ndarray], settle_steps: int = 30,
                   pretension: dict[str, np.ndarray] | None = None) -> dict:
    """Encoder readings at static poses: points[side] (N, 3) m for both hands (equal N), each placed at its passive
    equilibrium under the seed's mode (pretension[side] (N, m) N: its preferred tensions per pose, default
    mid-range), held by the operator's hand and settled `settle_steps` physics steps. {side: StaticSamples}."""
    n = len(points[SIDES[0]])
    plan = {s: _equilibrium(master, s, points[s], None if pretension is None else pretension[s]) for s in SIDES}
    holds = {s: HoldTarget(np.zeros(8)) for s in SIDES}
    master.reset()
    master.pre_step.clear()
    for s in SIDES:
        VirtualHand(master, s, holds[s])
    out = {s: {"handle": [], "tracked": [], "pose": [], "delta_l": []} for s in SIDES}
    hands = {s: master.hand(s) for s in SIDES}
    for k in range(n):
        for s in SIDES:
            p = points[s][k]
            tensions, theta, _ = plan[s]
            master.set_pose(s, np.concatenate([p, theta[k]]))
            master.data.ctrl[hands[s].winches] = tensions[k]
            holds[s].target[:3] = p
        master.step(settle_steps)
        readings = master.read()
        for s, r in zip(SIDES, readings, strict=True):
            out[s]["handle"].append(master.handle_pose(s)[0])
            out[s]["tracked"].append(master.tracked_position(s))
            out[s]["pose"].append(master.true_pose(s))
            out[s]["delta_l"].append(r.delta_l)
    master.pre_step.clear()
    return {s: StaticSamples(*(np.array(out[s][f]) for f in ("handle", "tracked", "pose", "delta_l")),
                             tensions=plan[s][0], tipped=plan[s][2]) for s in SIDES}


def _fk_track(fk: ForwardKinematics, lengths: np.ndarray) -> np.ndarray:
    """FK poses (N, 6) along a motion: the first from the coarse start, each next warm-started from the last."""
    poses = np.empty((len(lengths), 6))
    prev = None
    for k, lv in enumerate(lengths):
        prev = fk.solve(lv, prev).pose
        poses[k] = prev
    return poses


def displacement_errors(fk_pos: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """|(p_k − p_0) − (t_k − t_0)| (N−1,) m: the displacement error relative to the start pose (the seed's Fig. 6)."""
    return np.linalg.norm((fk_pos[1:] - fk_pos[0]) - (truth[1:] - truth[0]), axis=-1)


def error_summary(err: np.ndarray) -> dict:
    """Fractions under 2 and 4 mm, median and 95th percentile (m) of displacement errors (m)."""
    return {"below_2mm_fraction": round(float(np.mean(err < 2e-3)), 4),
            "below_4mm_fraction": round(float(np.mean(err < 4e-3)), 4),
            "median_m": round(float(np.median(err)), 6), "p95_m": round(float(np.percentile(err, 95)), 6),
            "poses": int(err.size)}


def twist_pretension(geometry: CdprGeometry, n: int, rng: np.random.Generator, amplitude: float) -> np.ndarray:
    """Preferred tensions (n, m) N for a calibration motion that turns the platform: mid-range plus the pattern of
    the cables' yaw moments at home (max |offset| = 1), scaled by U(±amplitude) N per pose. The force rows of the
    seed's mode remove the pattern's force, so its moment turns the passive platform (the default layout: ≈ 1.2°
    per N); 0: mid-range, no twist."""
    mid = 0.5 * (geometry.f_min + geometry.f_max)
    yaw = structure_matrix(geometry, geometry.home_pose)[5]
    return mid + rng.uniform(-amplitude, amplitude, (n, 1)) * (yaw / max(np.abs(yaw).max(), 1e-12))


def displacement(master: SimMaster, poses_per_hand: int, seed: int = 0, calibration_samples: int = 120,
                 calibration_step: float = 0.03, calibration_scale: float = 1.0,
                 calibration_options: dict | None = None, calibration_twist: float = CALIBRATION_TWIST) -> dict:
    """Fig. 6 on `master` (with its error model): per hand poses_per_hand poses of a walk from home through the
    fixture, and a self-calibration motion (calibration_samples poses ≈ calibration_step m apart within the fixture
    shrunk by calibration_scale, the tensions' pretension twisting the platform by up to calibration_twist N of
    `twist_pretension`; 0: mid-range). Uncalibrated: home l0, nominal anchors and spools. Calibrated: `self_calibrate`
    (CALIBRATION options: l0, anchors, spool scales) on Δl compensated for the model's winding and cable stretch
    under the commanded tensions (`compensate_delta_l`, the datasheet values).

    Returns {"uncalibrated"|"calibrated": {"true"|"tracked": errors (N,) m}, "samples": {side: StaticSamples},
    "calibration": {side: CalibrationResult}, "fk": {"uncalibrated"|"calibrated": {side: poses (N, 6)}}}."""
    rng = np.random.default_rng(seed)
    walks = {s: fixture_walk(master.geometry[s], poses_per_hand, rng) for s in SIDES}
    short = {s: fixture_walk(master.geometry[s], calibration_samples, rng, step=calibration_step,
                             scale=calibration_scale) for s in SIDES}
    samples = measure_static(master, walks)
    twist = {s: twist_pretension(master.geometry[s], calibration_samples, rng, calibration_twist) for s in SIDES}
    cal_samples = measure_static(master, short, pretension=twist)
    errs = {c: {"true": [], "tracked": []} for c in ("uncalibrated", "calibrated")}
    fk_poses = {c: {} for c in errs}
    calibration = {}
    for s in SIDES:
        g, smp = master.geometry[s], samples[s]
        dl_cal = compensate_delta_l(cal_samples[s].delta_l, g, master.errors, cal_samples[s].tensions)
        track = _fk_track(ForwardKinematics(g), l0_from_home(g) + dl_cal)
        cal = self_calibrate(g, dl_cal, initial_poses=track, **(calibration_options or CALIBRATION))
        calibration[s] = cal
        dl = compensate_delta_l(smp.delta_l, g, master.errors, smp.tensions)
        setups = {"uncalibrated": (g, l0_from_home(g) + smp.delta_l), "calibrated": (cal.geometry(g), cal.lengths(dl))}
        for name, (geom, lengths) in setups.items():
            poses = _fk_track(ForwardKinematics(geom), lengths)
            fk_poses[name][s] = poses
            errs[name]["true"].append(displacement_errors(poses[:, :3], smp.handle))
            errs[name]["tracked"].append(displacement_errors(poses[:, :3], smp.tracked))
    errors = {c: {k: np.concatenate(v) for k, v in d.items()} for c, d in errs.items()}
    return {**errors, "samples": samples, "calibration": calibration, "fk": fk_poses}


def orientation_from_coarse_guess(geometry: CdprGeometry, l0: np.ndarray, samples: StaticSamples,
                                  n: int | None = None) -> dict:
    """Fig. 7: FK from the coarse start (workspace centre, zero orientation) for each of the first n samples.
    {"estimated": (n, 3), "true": (n, 3) rad XYZ Euler, "error_deg": (n, 3) per axis, "position_error_m": (n,)}."""
    n = len(samples.pose) if n is None else min(n, len(samples.pose))
    fk = ForwardKinematics(geometry)
    est = np.array([fk.solve(l0 + dl).pose for dl in samples.delta_l[:n]])
    true = samples.pose[:n]
    return {"estimated": est[:, 3:], "true": true[:, 3:], "error_deg": np.degrees(est[:, 3:] - true[:, 3:]),
            "position_error_m": np.linalg.norm(est[:, :3] - samples.handle[:n], axis=-1)}


def passive_workspace(geometry: CdprGeometry, spacing: float, fixture_points: int, rng: np.random.Generator,
                      haptic_force: float = 5.0) -> tuple[dict, dict, object]:
    """Fig. 5a and Table I's workspace in the seed's mode (constant pretension, translational gravity compensation
    at the nominal orientation, no orientation hold; cdpr_gym.core.stiffness.analyse_passive): the settled passive
    orientation on a grid (`spacing` m) of the pose box and on `fixture_points` uniform points of the fixture
    ellipsoid. Overall workspace: grid points that settle and render gravity ± haptic_force N at that orientation;
    used: the fixture's share of those within 10° (the seed's near-zero-orientation threshold).
    Returns (passive_rotation summary, workspace summary, the grid's PassiveResult for the slices)."""
    lo, hi = geometry.pose_lower[:3], geometry.pose_upper[:3]
    axes = [np.arange(lo[k] + spacing / 2, hi[k], spacing) for k in range(3)]
    grid = analyse_passive(geometry, np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3),
                           haptic_force)
    feasible = np.isfinite(grid.rotation_deg) & (grid.force_margin >= 0)
    unit = rng.normal(size=(fixture_points, 3))
    unit *= (rng.uniform(size=(fixture_points, 1)) ** (1 / 3)) / np.linalg.norm(unit, axis=1, keepdims=True)
    fix = analyse_passive(geometry, geometry.home_pose[:3] + unit * geometry.fixture_radii, haptic_force)
    deg = np.nan_to_num(fix.rotation_deg, nan=np.inf)
    fix_ok = np.isfinite(fix.rotation_deg) & (fix.force_margin >= 0)
    fixture_l = 4 / 3 * np.pi * float(np.prod(geometry.fixture_radii)) * 1000
    passive = {
        "below_15deg_fraction": round(float(np.mean(deg < 15)), 4), "points": fixture_points,
        "below_10deg_fraction": round(float(np.mean(deg < 10)), 4),
        "overall_below_15deg_fraction": (round(float(np.mean(grid.rotation_deg[feasible] < 15)), 4)
                                         if feasible.any() else None),
        "max_deg": round(float(deg.max()), 2), "tipped_fraction": round(float(np.mean(~np.isfinite(deg))), 4)}
    workspace = {"used_l": round(fixture_l * float(np.mean(fix_ok & (deg <= 10))), 2),
                 "overall_l": round(float(feasible.sum()) * spacing**3 * 1000.0, 2), "grid_spacing_m": spacing,
                 "fixture_l": round(fixture_l, 2)}
    return passive, workspace, grid


def max_force(geometry: CdprGeometry, rows: int = 3, tol: float = 0.01) -> float:
    """Largest force (N) the cables render along every ±x, ±y, ±z at home besides gravity compensation (bisection
    on the capacity margin; rows=3: the seed's mode, moments left to the passive stiffness)."""
    pose = geometry.home_pose[None]
    lo, hi = 0.0, geometry.f_max * geometry.m
    if capacity_margin(geometry, pose, wrench_set(geometry, 0.0), rows=rows)[0] < 0:
        return 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok = capacity_margin(geometry, pose, wrench_set(geometry, mid), rows=rows)[0] >= 0
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def haptic_trace(seconds: float = 4.0, push: float = 0.05, controller_options: dict | None = None,
                 master_options: dict | None = None) -> dict:
    """The virtual wall's force on the operator: the left hand moves from home up through the fixture's top
    (c + push m) and back while the core loop runs at 500 Hz. {"t": (T,) s, "felt": (T, 3) N on the hand (through
    the hand's spring), "commanded": (T, 3) N the core's haptic force (cable wrench less gravity compensation),
    "inside": (T,) bool, "tensions": (T, m) N}."""
    from cdpr_gym.core.statics import gravity_wrench
    from cdpr_gym.master.device import HandCommand
    from cdpr_gym.master.sim.hand import hand_target_at
    from cdpr_gym.teleop.cycle import make_controller
    from cdpr_gym.teleop.targets import WaypointTrajectory

    master = SimMaster(**(master_options or {}))
    ctl = make_controller((master.geometry["left"], master.geometry["right"]), np.zeros(16),
                          **(controller_options or {}))
    g = master.geometry["left"]
    x0 = hand_target_at(master, "left")
    out_pt = x0.copy()
    out_pt[2] += g.fixture_radii[2] + push
    traj = WaypointTrajectory(np.array([x0, out_pt, x0]), max_speed=0.3, holds=[0.2, 1.5, 0.5])
    op = VirtualHand(master, "left", traj)
    VirtualHand(master, "right")
    steps = int(min(seconds, traj.duration + 0.5) / master.timestep)
    log = {"t": [], "felt": [], "commanded": [], "inside": [], "tensions": []}
    every = 2
    for _ in range(0, steps, every):
        out = ctl.cycle(master.read())
        master.write(HandCommand(out.left.tensions), HandCommand(out.right.tensions))
        master.step(every)
        log["t"].append(master.time)
        log["felt"].append(op.felt_force.copy())
        log["commanded"].append(out.left.wrench[:3] - gravity_wrench(g, out.left.pose)[:3])
        log["inside"].append(out.left.inside)
        log["tensions"].append(master.cable_tensions("left"))
    return {k: np.array(v) for k, v in log.items()}
