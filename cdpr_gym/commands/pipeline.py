"""`cdpr pipeline`: record N scripted-master demos → train → eval → report (markdown + PNG), JSON summary."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from cdpr_gym.commands import add_follower_argument, add_task_argument, count, positive_int, reraise, write_json
from cdpr_gym.errors import DatasetError, ValidationError

KEYS = ("task", "preset", "demos", "train_steps", "train_minutes", "eval_episodes", "success_rate", "ci95", "failures")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_task_argument(parser, default="pick_place")
    add_follower_argument(parser)
    parser.add_argument("--demos", type=positive_int, default=50,
                        help="scripted demonstrations to record (seeds 0..N-1)")
    parser.add_argument("--preset", choices=("cpu", "cpu_images", "gpu"), default="cpu",
                        help="training preset (see cdpr train)")
    parser.add_argument("--policy", choices=("act", "diffusion"), default="act", help="lerobot policy type")
    parser.add_argument("--steps", type=positive_int, help="training steps (default: the preset's)")
    parser.add_argument("--eval-episodes", type=positive_int, default=50, help="evaluation episodes")
    parser.add_argument("--eval-seed", type=int, default=1000, help="first evaluation seed (away from demo seeds)")
    parser.add_argument("--videos", type=count, default=2, help="evaluation episodes written as mp4")
    parser.add_argument(
        "--master",
        choices=("sim", "none"),
        default="sim",
        help="demos through the simulated master (sim) or the expert straight to the follower (none)",
    )
    parser.add_argument("--envs", type=positive_int, help="evaluation episodes run at once (vector env; default 8)")
    parser.add_argument("--curve-episodes", type=count, default=10,
                        help="episodes run on each intermediate checkpoint for the learning curve (0 = none)")
    parser.add_argument("--comparisons", type=Path,
                        help="JSON list of {setting, successes, episodes, train_minutes, load_avg} rows for the "
                             "report's comparison table (read when the report is written)")
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: the preset's; cpu: 1)")
    parser.add_argument("--workers", type=int, help="dataloader worker processes (default: the preset's)")
    parser.add_argument("--out", type=Path, required=True, help="output dir (data, train, videos, report)")
    parser.add_argument(
        "--json", type=Path,
        help="write {task, preset, demos, train_steps, train_minutes, eval_episodes, success_rate, ci95, failures}",
    )


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    from cdpr_gym.registration import resolve_task, task_name
    from policies.pipeline import run_pipeline

    task = task_name(resolve_task(args.task))
    if args.comparisons is not None and not args.comparisons.is_file():
        raise ValidationError(f"comparisons: no file {args.comparisons}")
    with reraise(ValidationError, ValueError, FileExistsError), reraise(DatasetError, FileNotFoundError):
        if args.threads is not None:
            import torch

            torch.set_num_threads(args.threads)
        summary = run_pipeline(
            task,
            args.demos,
            args.preset,
            args.out,
            args.policy,
            args.steps,
            args.eval_episodes,
            args.eval_seed,
            args.videos,
            args.master,
            args.threads,
            args.workers,
            args.envs,
            args.curve_episodes,
            (lambda: _comparisons(args.comparisons)) if args.comparisons else (),
            args.follower,
        )
    lo, hi = summary["ci95"]
    print(
        f"{task}: {summary['success_rate']:.1%} (95% CI {lo:.1%}..{hi:.1%}) over {summary['eval_episodes']} "
        f"episodes after {summary['train_steps']} steps ({summary['train_minutes']:.1f} min); "
        f"report {args.out / 'report.md'}"
    )
    write_json(args.json, {k: summary[k] for k in KEYS})
    return 0


def _comparisons(path: Path) -> list[dict]:
    """Comparison rows from a JSON file (a list of rows, or an object with a "rows" list)."""
    from policies.report import COMPARISON_KEYS

    data = json.loads(path.read_text())
    rows = data.get("rows", []) if isinstance(data, dict) else data
    for r in rows:
        missing = [k for k in COMPARISON_KEYS if k not in r]
        if missing:
            raise ValidationError(f"comparisons: {path}: a row lacks {', '.join(missing)}")
    return rows
