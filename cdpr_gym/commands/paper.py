"""`cdpr paper`: rerun the seed paper's evaluation (Cheng & Hughes) on the simulated master with the real device's
error sources (cdpr_gym.core.errors_model.ErrorModel.paper()) and write its figures (PNG), a markdown table (the
paper's number beside ours) and a JSON summary. The protocol is cdpr_gym.studies.paper's; the link-latency runs
drive the scripted pick_place operator through the master with the controller defaults."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from cdpr_gym.commands import positive_int, write_json
from cdpr_gym.errors import ValidationError

#: the seed's wireless link delays and a direct link, s
LATENCIES = (0.0, 0.05, 0.1)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/paper"), help="folder for the PNG figures and table")
    parser.add_argument("--json", type=Path, default=None, help="write the summary here")
    parser.add_argument("--quick", action="store_true",
                        help="fewer poses (2000), a coarser workspace grid and 4 episodes per latency")
    parser.add_argument("--poses", type=positive_int, default=None,
                        help="displacement poses over both hands (default 9000, --quick 2000)")
    parser.add_argument("--episodes", type=positive_int, default=None,
                        help="pick_place episodes per link latency (default 20, --quick 4)")
    parser.add_argument("--spacing", type=float, default=None,
                        help="workspace grid spacing, m (default 0.02, --quick 0.03)")
    parser.add_argument("--geometry", default="default", metavar="NAME",
                        help="'default' for the default layout cdpr_<side>.yaml (alternating: nominal mode, "
                             "passive orientation; the README's table), or a shipped geometry variant "
                             "cdpr_<side>_NAME.yaml: crossed (the seed's), twisted_wide, twisted, twisted30 "
                             "(default: default)")
    parser.add_argument("--tension-mode", choices=["nominal", "measured"], default=None,
                        help="the core's tension mode for the haptic and latency runs (nominal: the seed's mode, no "
                             "orientation hold; default: the geometry's own, nominal but for crossed)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the device draw, poses and episodes")


def _latency(delays, episodes: int, seed: int, geometries, controller: dict | None) -> list[dict]:
    """Success rate and mean task time (s, successful episodes) of the scripted pick_place operator through the
    master for each master → follower link delay (s)."""
    import gymnasium as gym

    from cdpr_gym.registration import resolve_task
    from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode
    from policies.experts import make_expert

    env = gym.make(resolve_task("pick_place"), obs_type="state")
    base = env.unwrapped
    expert = make_expert("pick_place", control_dt=base.control_dt)
    out = []
    try:
        for delay in delays:
            rig = ScriptedTeleop(base, seed=seed, delay=delay, controller=controller,
                            **({"geometries": geometries} if geometries else {}))
            wins, times = 0, []
            for ep in range(episodes):
                n, success = 0, False
                for _, info in teleop_episode(env, expert, rig, seed + ep):
                    n, success = n + 1, bool(info["is_success"])
                if success:
                    wins += 1
                    times.append(n * base.control_dt)
            out.append({"delay_s": delay, "episodes": episodes, "success_rate": wins / episodes,
                        "task_time_s": round(sum(times) / len(times), 3) if times else None})
    finally:
        env.close()
    return out


def _table(s: dict) -> str:
    """Markdown: each item, the seed's number, ours."""
    from cdpr_gym.studies.paper import PAPER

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


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from cdpr_gym.config import SIDES
    from cdpr_gym.core.calibration import l0_from_home
    from cdpr_gym.core.errors_model import ErrorModel
    from cdpr_gym.core.geometry import CdprGeometry
    from cdpr_gym.master.device import GIMBAL_JOINTS
    from cdpr_gym.master.sim.device import SimMaster
    from cdpr_gym.studies import paper
    from cdpr_gym.studies.plots import (
        plot_displacement_cdf,
        plot_haptic_trace,
        plot_orientation_estimates,
        plot_stiffness,
    )

    started = time.perf_counter()
    load0 = _load()
    poses = args.poses or (2000 if args.quick else 9000)
    episodes = args.episodes or (4 if args.quick else 20)
    spacing = args.spacing or (0.03 if args.quick else 0.02)
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValidationError(f"--spacing must be a positive number of metres, got {spacing}")
    geometries = None
    if args.geometry != "default":
        from policies.master_experts import shipped_geometries

        geometries = shipped_geometries(args.geometry)
    g = geometries[0] if geometries else CdprGeometry.default("left")
    controller = {"tension_mode": args.tension_mode} if args.tension_mode else None
    own = {"tension_mode": g.tension_mode, "orientation_hold": g.orientation_hold}
    args.out.mkdir(parents=True, exist_ok=True)
    timings = {}
    summary: dict = {"geometry": g.name, "controller": controller or own,
                     "errors": dataclasses.asdict(ErrorModel.paper()), "dof": 3 + len(GIMBAL_JOINTS)}

    # Fig. 5a and Table I's workspace: the seed's mode on a grid and on ≥ 9000 points of the fixture ellipsoid
    t = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    summary["passive_rotation"], summary["workspace"], passive_grid = paper.passive_workspace(
        g, spacing, max(9000, poses), rng)
    plot_stiffness(passive_grid, g, spacing, str(args.out / "fig5a_passive_rotation.png"))
    summary["max_force_n"] = round(paper.max_force(g), 2)
    timings["passive_workspace_s"] = time.perf_counter() - t

    # Fig. 6 and Fig. 7 on the sim master with the paper's error sources
    t = time.perf_counter()
    master = SimMaster(geometries, errors=ErrorModel.paper(), seed=args.seed)
    disp = paper.displacement(master, poses // 2 + 1, seed=args.seed)
    d = {}
    for c in ("uncalibrated", "calibrated"):
        d[c] = paper.error_summary(disp[c]["true"])
        d[f"{c}_tracked"] = paper.error_summary(disp[c]["tracked"])
    d["tipped_poses"] = int(sum(int(disp["samples"][s].tipped.sum()) for s in SIDES))
    summary["displacement"] = d
    plot_displacement_cdf({"uncalibrated vs truth": disp["uncalibrated"]["true"],
                           "uncalibrated vs tracker": disp["uncalibrated"]["tracked"],
                           "self-calibrated vs truth": disp["calibrated"]["true"],
                           "self-calibrated vs tracker": disp["calibrated"]["tracked"]},
                          str(args.out / "fig6_displacement_cdf.png"),
                          f"{g.name}: FK displacement error, paper error model ({d['calibrated']['poses']} poses)")
    timings["displacement_s"] = time.perf_counter() - t
    t = time.perf_counter()
    orient = paper.orientation_from_coarse_guess(g, l0_from_home(g), disp["samples"]["left"],
                                                 n=300 if args.quick else 1000)
    summary["orientation"] = {
        "samples": len(orient["error_deg"]),
        "abs_error_deg_p95": [round(float(x), 2) for x in np.percentile(np.abs(orient["error_deg"]), 95, axis=0)],
        "abs_error_deg_max": [round(float(x), 2) for x in np.abs(orient["error_deg"]).max(axis=0)],
        "position_error_m_p95": round(float(np.percentile(orient["position_error_m"], 95)), 5)}
    plot_orientation_estimates(orient["error_deg"], str(args.out / "fig7_orientation_coarse_guess.png"),
                               f"{g.name}: FK platform orientation from the coarse guess (uncalibrated)")
    timings["orientation_s"] = time.perf_counter() - t

    # the haptic pulse trace at the wall
    t = time.perf_counter()
    trace = paper.haptic_trace(controller_options=controller,
                               master_options={"geometries": geometries} if geometries else None)
    felt = np.linalg.norm(trace["felt"], axis=1)
    cmd = np.linalg.norm(trace["commanded"], axis=1)
    outside = ~trace["inside"]
    high = cmd > 0.5 * (np.median(cmd[outside]) + cmd.max()) if outside.any() else np.zeros_like(cmd, bool)
    # a pulse: a burst of high commanded force, bursts < 20 ms apart merged
    edges = np.flatnonzero(high[1:] & ~high[:-1])
    gaps = np.diff(trace["t"][edges]) if edges.size else np.zeros(0)
    summary["haptic"] = {"peak_felt_n": round(float(felt.max()), 2), "peak_commanded_n": round(float(cmd.max()), 2),
                         "pulses": int(edges.size and 1 + np.sum(gaps > 0.02)),
                         "seconds_outside": round(float(outside.mean() * (trace["t"][-1] - trace["t"][0])), 2)}
    plot_haptic_trace(trace["t"], trace["felt"], trace["commanded"], trace["inside"],
                      str(args.out / "haptic_wall_trace.png"))
    timings["haptic_s"] = time.perf_counter() - t

    # link latency: the scripted operator through the master
    t = time.perf_counter()
    summary["latency"] = _latency(LATENCIES, episodes, args.seed, geometries, controller)
    timings["latency_s"] = time.perf_counter() - t

    summary["timing"] = {k: round(v, 1) for k, v in timings.items()}
    summary["timing"]["total_s"] = round(time.perf_counter() - started, 1)
    summary["load_average"] = {"start": load0, "end": _load()}
    table = _table(summary)
    (args.out / "table.md").write_text(table)
    print(table)
    write_json(args.json, summary)
    print(json.dumps({k: summary[k] for k in ("passive_rotation", "displacement", "workspace", "latency", "timing")}))
    return 0


def _load() -> list[float]:
    """1/5/15-min load averages."""
    import os

    return [round(x, 2) for x in os.getloadavg()]
