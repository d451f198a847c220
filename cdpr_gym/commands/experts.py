"""`cdpr experts`: run a task's scripted expert for N episodes and report its success rate and, through the
master, the platforms' tilt over every core cycle (JSON). The master's core loop rate, its reading → tension
latency, the tension mode and the orientation hold can be set to test the master at a real device's timing."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cdpr_gym.commands import positive_int, write_json
from cdpr_gym.errors import ValidationError


def _seconds(text: str) -> float:
    """argparse type: a finite number of seconds ≥ 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (value >= 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= 0, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, help="pick_place | tube_sorting | handover, or a full env id")
    parser.add_argument("--episodes", type=positive_int, default=50, help="number of episodes (seeds seed .. seed+N-1)")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--direct", action="store_true", help="feed the expert's targets straight to the env")
    parser.add_argument("--loop-rate", type=float, default=None, metavar="HZ",
                        help="master core loop rate, Hz; must divide the 1 kHz physics rate (default 500)")
    parser.add_argument("--loop-latency", type=_seconds, default=0.0, metavar="S",
                        help="master delay from encoder reading to applied tension, s (default 0)")
    parser.add_argument("--orientation-hold", choices=["on", "off"], default=None,
                        help="the core's active platform orientation hold (tension mode measured; it needs a fast "
                             "loop); off: the cables' passive stiffness holds the platform (default: the geometry's, "
                             "on for --geometry crossed, else off)")
    parser.add_argument("--tension-mode", choices=["nominal", "measured"], default=None,
                        help="nominal: translational force at the nominal orientation (the seed's mode, the default "
                             "layout's); measured: the full wrench at the measured pose (default: the geometry's, "
                             "measured for --geometry crossed; measured with --orientation-hold on)")
    parser.add_argument("--geometry", default=None, metavar="NAME",
                        help="a shipped geometry variant cdpr_<side>_NAME.yaml instead of the default (e.g. "
                             "crossed, the seed's layout that needs the orientation hold; twisted_wide)")
    parser.add_argument("--json", type=Path, help="write {task, episodes, successes, success_rate, ...} here")


def run(args: argparse.Namespace) -> int:
    from cdpr_gym.registration import resolve_task, task_name

    task = task_name(resolve_task(args.task))
    if args.orientation_hold == "on" and args.tension_mode == "nominal":
        raise ValidationError("--orientation-hold on needs --tension-mode measured")
    master_options = (args.loop_rate, args.orientation_hold, args.tension_mode, args.geometry)
    if args.direct and (args.loop_latency or any(o is not None for o in master_options)):
        raise ValidationError("--loop-rate, --loop-latency, --orientation-hold, --tension-mode and --geometry are "
                              "master options: drop --direct")
    if not args.direct:
        from cdpr_gym.core import CdprGeometry
        from cdpr_gym.core.controller import FROM_GEOMETRY, control_mode
        from policies.master_experts import loop_options, run_through_master, shipped_geometries

        rig = loop_options(args.loop_rate, args.loop_latency)
        if args.geometry:
            rig["geometries"] = shipped_geometries(args.geometry)
        geometry = rig["geometries"][0] if args.geometry else CdprGeometry.default("left")
        # a hold asks for the measured mode, no hold for the nominal one; else the geometry's mode and hold
        asked_mode = args.tension_mode or {"on": "measured", "off": "nominal"}.get(args.orientation_hold)
        mode, hold = control_mode(geometry, asked_mode, {"on": "on", "off": None}.get(args.orientation_hold,
                                                                                       FROM_GEOMETRY))
    from tqdm import tqdm

    how = "direct" if args.direct else "through master"
    with tqdm(total=args.episodes, desc=f"{task} ({how})", unit="ep") as bar:
        wins: list[bool] = []

        def progress(_ep: int, success: bool) -> None:
            wins.append(bool(success))
            bar.set_postfix(success=f"{sum(wins)}/{len(wins)}")
            bar.update(1)

        if args.direct:
            from policies.experts import run_direct

            results = run_direct(task, args.episodes, args.seed, progress)
            master = {}
        else:
            controller = {"tension_mode": mode, "orientation_hold": hold}
            out = run_through_master(task, args.episodes, args.seed, progress=progress, controller=controller, **rig)
            results = out["per_episode"]
            master = {
                "geometry": args.geometry or "default",
                "loop_rate_hz": args.loop_rate or 500.0,
                "loop_latency_s": args.loop_latency,
                "tension_mode": mode,
                "orientation_hold": "on" if hold else "off",
                "platform_tilt_deg": out["platform_tilt_deg"],
                "tilt_below_15_fraction": out["tilt_below_15_fraction"],
            }
    successes = int(sum(bool(r) for r in results))
    report = {
        "task": task,
        "episodes": len(results),
        "successes": successes,
        "success_rate": successes / len(results),
        **master,
    }
    print(json.dumps(report))
    write_json(args.json, report)
    return 0
