"""`cdpr experts`: run a task's scripted expert for N episodes and report its success rate (JSON)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cdpr_gym.commands import positive_int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, help="pick_place | tube_sorting | handover, or a full env id")
    parser.add_argument("--episodes", type=positive_int, default=50, help="number of episodes (seeds seed .. seed+N-1)")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--direct", action="store_true", help="feed the expert's targets straight to the env")
    parser.add_argument("--json", type=Path, help="write {task, episodes, successes, success_rate} here")


def run(args: argparse.Namespace) -> int:
    from cdpr_gym.envs import resolve_task, task_name

    task = task_name(resolve_task(args.task))
    if not args.direct:
        try:
            from policies.master_experts import run_through_master
        except ImportError:
            print("cdpr experts: through-master experts need the simulated master; use --direct", file=sys.stderr)
            return 2
    from tqdm import tqdm

    mode = "direct" if args.direct else "through master"
    with tqdm(total=args.episodes, desc=f"{task} ({mode})", unit="ep") as bar:
        wins: list[bool] = []

        def progress(_ep: int, success: bool) -> None:
            wins.append(bool(success))
            bar.set_postfix(success=f"{sum(wins)}/{len(wins)}")
            bar.update(1)

        if args.direct:
            from policies.experts import run_direct

            results = run_direct(task, args.episodes, args.seed, progress)
        else:
            out = run_through_master(task, args.episodes, args.seed, progress=progress)
            results = out["per_episode"] if isinstance(out, dict) else out
    successes = int(sum(bool(r) for r in results))
    report = {
        "task": task,
        "episodes": len(results),
        "successes": successes,
        "success_rate": successes / len(results),
    }
    print(json.dumps(report))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0
