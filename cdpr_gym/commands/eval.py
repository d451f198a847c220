"""`cdpr eval`: run an agent (lerobot checkpoint, dataset replay or `expert`) in a follower env; success rate
with a Wilson 95 % interval, optional videos and JSON."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from cdpr_gym.commands import add_task_argument, count, positive_int, reraise, write_json
from cdpr_gym.errors import DatasetError, ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy",
        required=True,
        help="checkpoint (pretrained_model, step dir or run dir), a dataset root to replay, or 'expert'",
    )
    add_task_argument(parser, required=True)
    parser.add_argument("--episodes", type=positive_int, default=50, help="number of episodes (seeds seed .. seed+N-1)")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed (replay: the dataset's seeds)")
    parser.add_argument("--videos", type=count, default=0,
                        help="write mp4s of the first K episodes (and of the first failure among those rendered)")
    parser.add_argument("--video-dir", type=Path, help="where videos go (default: next to --json, else ./eval_videos)")
    parser.add_argument("--device", help="torch device for a checkpoint (default cuda if available, else cpu)")
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    parser.add_argument("--envs", type=positive_int, default=8,
                        help="episodes run at once, one process each (vector env; 1 = one env in this process)")
    parser.add_argument("--json", type=Path,
                        help="write the summary (seeds, successes, success_rate, ci95, failures by phase) here")


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    from cdpr_gym.registration import resolve_task, task_name
    from policies.agents import ReplayAgent, make_agent
    from policies.evaluate import evaluate

    task = task_name(resolve_task(args.task))
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    with reraise(ValidationError, ValueError), reraise(DatasetError, FileNotFoundError):
        agent = make_agent(args.policy, task=task, device=args.device)
        seeds = None
        if isinstance(agent, ReplayAgent):
            seeds = agent.seeds[: args.episodes]
        video_dir = args.video_dir or (args.json.parent / "videos" if args.json else Path("eval_videos"))
        result = evaluate(agent, task, args.episodes, args.seed, seeds, args.videos, video_dir, envs=args.envs)
    summary = {"policy": str(args.policy), **result.to_dict()}
    lo, hi = result.ci95
    print(f"{task}: {sum(result.successes)}/{result.episodes} = {result.success_rate:.1%} (95% CI {lo:.1%}..{hi:.1%})")
    if result.failures:
        print("failed in: " + ", ".join(f"{phase} {n}" for phase, n in result.failures.items()))
    write_json(args.json, summary)
    return 0
