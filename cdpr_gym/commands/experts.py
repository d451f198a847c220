"""`cdpr experts`: run a task's scripted expert for N episodes and report its success rate and, through the
master, the platforms' tilt over every core cycle (JSON). The master's core loop rate, its reading → tension
latency, the tension mode and the orientation hold can be set to test the master at a real device's timing."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cdpr_gym.commands import add_follower_argument, add_task_argument, positive_int, seconds, write_json
from cdpr_gym.errors import ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_task_argument(parser, required=True)
    parser.add_argument("--episodes", type=positive_int, default=50, help="number of episodes (seeds seed .. seed+N-1)")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--direct", action="store_true", help="feed the expert's targets straight to the env")
    parser.add_argument("--loop-rate", type=float, default=None, metavar="HZ",
                        help="master core loop rate, Hz; must divide the 1 kHz physics rate (default 500)")
    parser.add_argument("--loop-latency", type=seconds, default=0.0, metavar="S",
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
    add_follower_argument(parser)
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
    from tqdm import tqdm

    from policies.master_experts import expert_report, master_setup

    if not args.direct:
        master_setup(args.loop_rate, args.loop_latency, args.orientation_hold, args.tension_mode, args.geometry)

    how = ("direct" if args.direct else "through master") + ("" if args.follower == "seed" else f", {args.follower}")
    with tqdm(total=args.episodes, desc=f"{task} ({how})", unit="ep") as bar:
        wins: list[bool] = []

        def progress(_ep: int, success: bool) -> None:
            wins.append(bool(success))
            bar.set_postfix(success=f"{sum(wins)}/{len(wins)}")
            bar.update(1)

        report = expert_report(task, args.episodes, args.seed, args.direct, args.loop_rate, args.loop_latency,
                               args.orientation_hold, args.tension_mode, args.geometry, progress, args.follower)
    print(json.dumps(report))
    write_json(args.json, report)
    return 0
