"""The seed paper's evaluation (Cheng & Hughes) end to end on the simulated master with the real device's error
sources (cdpr_gym.core.errors_model.ErrorModel.paper()): each figure's measurement (cdpr_gym.studies.protocol), its
plot (cdpr_gym.studies.plots), the markdown table (the paper's number beside ours) and the summary (`cdpr paper`).
The link-latency runs drive the scripted pick_place operator through the master with the controller defaults."""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.core.calibration import l0_from_home
from cdpr_gym.core.errors_model import ErrorModel
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import GIMBAL_JOINTS
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.registration import resolve_task
from cdpr_gym.studies import protocol
from cdpr_gym.studies.plots import plot_displacement_cdf, plot_haptic_trace, plot_orientation_estimates, plot_stiffness
from cdpr_gym.studies.protocol import PAPER
from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode

__all__ = ["LATENCIES", "run_study", "latency_runs", "table"]

#: the seed's wireless link delays and a direct link, s
LATENCIES = (0.0, 0.05, 0.1)


def _load() -> list[float]:
    """1/5/15-min load averages."""
    return [round(x, 2) for x in os.getloadavg()]


def _passive(g: CdprGeometry, spacing: float, points: int, seed: int, out: Path) -> dict:
    """Fig. 5a and Table I's workspace: the seed's mode on a grid and on the fixture ellipsoid."""
    rng = np.random.default_rng(seed)
    passive, workspace, grid = protocol.passive_workspace(g, spacing, points, rng)
    plot_stiffness(grid, g, spacing, str(out / "fig5a_passive_rotation.png"))
    return {"passive_rotation": passive, "workspace": workspace, "max_force_n": round(protocol.max_force(g), 2)}


def _displacement(g: CdprGeometry, geometries, poses: int, seed: int, out: Path) -> tuple[dict, dict]:
    """Fig. 6 on the sim master with the paper's error sources: the summary and the static samples."""
    master = SimMaster(geometries, errors=ErrorModel.paper(), seed=seed)
    disp = protocol.displacement(master, poses // 2 + 1, seed=seed)
    d = {}
    for c in ("uncalibrated", "calibrated"):
        d[c] = protocol.error_summary(disp[c]["true"])
        d[f"{c}_tracked"] = protocol.error_summary(disp[c]["tracked"])
    d["tipped_poses"] = int(sum(int(disp["samples"][s].tipped.sum()) for s in SIDES))
    plot_displacement_cdf({"uncalibrated vs truth": disp["uncalibrated"]["true"],
                           "uncalibrated vs tracker": disp["uncalibrated"]["tracked"],
                           "self-calibrated vs truth": disp["calibrated"]["true"],
                           "self-calibrated vs tracker": disp["calibrated"]["tracked"]},
                          str(out / "fig6_displacement_cdf.png"),
                          f"{g.name}: FK displacement error, paper error model ({d['calibrated']['poses']} poses)")
    return d, disp["samples"]


def _orientation(g: CdprGeometry, samples, n: int, out: Path) -> dict:
    """Fig. 7: FK's platform orientation from the coarse guess."""
    orient = protocol.orientation_from_coarse_guess(g, l0_from_home(g), samples["left"], n=n)
    plot_orientation_estimates(orient["error_deg"], str(out / "fig7_orientation_coarse_guess.png"),
                               f"{g.name}: FK platform orientation from the coarse guess (uncalibrated)")
    return {"samples": len(orient["error_deg"]),
            "abs_error_deg_p95": [round(float(x), 2) for x in np.percentile(np.abs(orient["error_deg"]), 95, axis=0)],
            "abs_error_deg_max": [round(float(x), 2) for x in np.abs(orient["error_deg"]).max(axis=0)],
            "position_error_m_p95": round(float(np.percentile(orient["position_error_m"], 95)), 5)}


def _haptic(geometries, controller: dict | None, out: Path) -> dict:
    """The haptic pulse trace at the wall: peaks, pulses (bursts of high commanded force < 20 ms apart merged)."""
    trace = protocol.haptic_trace(controller_options=controller,
                               master_options={"geometries": geometries} if geometries else None)
    felt = np.linalg.norm(trace["felt"], axis=1)
    cmd = np.linalg.norm(trace["commanded"], axis=1)
    outside = ~trace["inside"]
    high = cmd > 0.5 * (np.median(cmd[outside]) + cmd.max()) if outside.any() else np.zeros_like(cmd, bool)
    edges = np.flatnonzero(high[1:] & ~high[:-1])
    gaps = np.diff(trace["t"][edges]) if edges.size else np.zeros(0)
    plot_haptic_trace(trace["t"], trace["felt"], trace["commanded"], trace["inside"],
                      str(out / "haptic_wall_trace.png"))
    return {"peak_felt_n": round(float(felt.max()), 2), "peak_commanded_n": round(float(cmd.max()), 2),
            "pulses": int(edges.size and 1 + np.sum(gaps > 0.02)),
            "seconds_outside": round(float(outside.mean() * (trace["t"][-1] - trace["t"][0])), 2)}


def run_study(out: Path, expert_factory, geometries=None, poses: int = 9000, episodes: int = 20,
              spacing: float = 0.02, tension_mode: str | None = None, seed: int = 0, quick: bool = False) -> dict:
    """The whole evaluation into `out` (PNG figures, table.md); the summary (JSON-safe). geometries: (left, right)
    CdprGeometry (default: the shipped default layout); poses: displacement poses over both hands; episodes:
    pick_place episodes per link latency; spacing: workspace grid, m; tension_mode: the core's for the haptic and
    latency runs (default: the geometry's); quick: 300 orientation samples instead of 1000;
    expert_factory(task, control_dt=s): the scripted expert of the latency runs."""
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValidationError(f"--spacing must be a positive number of metres, got {spacing}")
    started, load0 = time.perf_counter(), _load()
    g = geometries[0] if geometries else CdprGeometry.default("left")
    controller = {"tension_mode": tension_mode} if tension_mode else None
    own = {"tension_mode": g.tension_mode, "orientation_hold": g.orientation_hold}
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"geometry": g.name, "controller": controller or own,
                     "errors": dataclasses.asdict(ErrorModel.paper()), "dof": 3 + len(GIMBAL_JOINTS)}
    timings = {}

    def timed(key: str, step, *a):
        t = time.perf_counter()
        result = step(*a)
        timings[key] = time.perf_counter() - t
        return result

    summary.update(timed("passive_workspace_s", _passive, g, spacing, max(9000, poses), seed, out))
    summary["displacement"], samples = timed("displacement_s", _displacement, g, geometries, poses, seed, out)
    summary["orientation"] = timed("orientation_s", _orientation, g, samples, 300 if quick else 1000, out)
    summary["haptic"] = timed("haptic_s", _haptic, geometries, controller, out)
    summary["latency"] = timed("latency_s", latency_runs, LATENCIES, episodes, seed, geometries, controller,
                               expert_factory)
    summary["timing"] = {k: round(v, 1) for k, v in timings.items()}
    summary["timing"]["total_s"] = round(time.perf_counter() - started, 1)
    summary["load_average"] = {"start": load0, "end": _load()}
    (out / "table.md").write_text(table(summary))
    return summary


def latency_runs(delays, episodes: int, seed: int, geometries, controller: dict | None, expert_factory) -> list[dict]:
    """Success rate and mean task time (s, successful episodes) of the scripted pick_place operator through the
    master for each master → follower link delay (s); expert_factory(task, control_dt=s) makes the expert."""
    env = gym.make(resolve_task("pick_place"), obs_type="state")
    base = env.unwrapped
    expert = expert_factory("pick_place", control_dt=base.control_dt)
    out = []
    try:
        for delay in delays:
            scripted = ScriptedTeleop(base, seed=seed, delay=delay, controller=controller,
                                 **({"geometries": geometries} if geometries else {}))
            wins, times = 0, []
            for ep in range(episodes):
                n, success = 0, False
                for _, info in teleop_episode(env, expert, scripted, seed + ep):
                    n, success = n + 1, bool(info["is_success"])
                if success:
                    wins += 1
                    times.append(n * base.control_dt)
            out.append({"delay_s": delay, "episodes": episodes, "success_rate": wins / episodes,
                        "task_time_s": round(sum(times) / len(times), 3) if times else None})
    finally:
        env.close()
    return out


def table(s: dict) -> str:
    """The study's markdown table: each item, the seed's number, ours."""
    d, p, w = s["displacement"], s["passive_rotation"], s["workspace"]
    unc, unc_t = d["uncalibrated"], d["uncalibrated_tracked"]
    pct = lambda x: "–" if x is None else f"{100 * x:.1f} %"  # noqa: E731
    mm = lambda x: f"{1e3 * x:.2f} mm"  # noqa: E731
    rows = [
        ("DoF per hand (Table I)", f"{PAPER['dof']}", f"{s['dof']} (3 CDPR translation + 5 gimbal joints)"),
        ("Used workspace (Table I, zero orientation)", f"{PAPER['used_l']:.0f} L",
         f"{w['used_l']:.1f} L (fixture ellipsoid, force-feasible, passive rotation ≤ 10°)"),
        ("Overall workspace (Table I)", f"{PAPER['overall_l']:.0f} L",
         f"{w['overall_l']:.1f} L (force-feasible and passively stable)"),
        ("Max force (Table I)", f"{PAPER['max_force_n']:.0f} N",
         f"{s['max_force_n']:.1f} N (every ±x/y/z at home, seed's mode)"),
        ("Passive rotation < 15° (Fig. 5a)", pct(PAPER["passive_below_15deg_fraction"]),
         f"{pct(p['below_15deg_fraction'])} of {p['points']} fixture points; {pct(p['overall_below_15deg_fraction'])} "
         f"of the overall workspace"),
        ("Displacement < 4 mm, uncalibrated, vs tracker (Fig. 6)", "> 80 %",
         f"{pct(unc_t['below_4mm_fraction'])} (median {mm(unc_t['median_m'])})"),
        ("Displacement < 4 mm, uncalibrated, vs truth", "–",
         f"{pct(unc['below_4mm_fraction'])} (median {mm(unc['median_m'])})"),
        ("Displacement < 2 mm, self-calibrated, vs truth", "– (goal ≥ 95 %)",
         f"{pct(d['calibrated']['below_2mm_fraction'])} (median {mm(d['calibrated']['median_m'])}, "
         f"p95 {mm(d['calibrated']['p95_m'])})"),
        ("Displacement < 2 mm, self-calibrated, vs tracker", "–", pct(d["calibrated_tracked"]["below_2mm_fraction"])),
        ("Displacement poses", f"> {PAPER['samples']}", f"{d['calibrated']['poses']}"),
        ("FK orientation error from the coarse guess (Fig. 7)",
         f"pitch/yaw within ~{PAPER['pitch_yaw_error_deg']:.0f}°",
         f"p95 roll/pitch/yaw {', '.join(f'{x:.1f}°' for x in s['orientation']['abs_error_deg_p95'])}"),
        ("Haptic wall force on the hand", "vibrating pulses toward the centre",
         f"{s['haptic']['pulses']} pulses in {s['haptic']['seconds_outside']:.1f} s outside; commanded peak "
         f"{s['haptic']['peak_commanded_n']:.1f} N, felt (through the hand) {s['haptic']['peak_felt_n']:.1f} N"),
    ]
    for lat in s["latency"]:
        t = "–" if lat["task_time_s"] is None else f"{lat['task_time_s']:.1f} s"
        rows.append((f"pick_place via master, link delay {lat['delay_s'] * 1e3:.0f} ms",
                     "50–100 ms link (no rate given)", f"success {pct(lat['success_rate'])}, task time {t}"))
    lines = ["| Item | Seed paper | This sim |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"
