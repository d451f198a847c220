"""`cdpr train`: train a lerobot policy (ACT or Diffusion) offline on a local LeRobot dataset."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from cdpr_gym.commands import positive_int, reraise, write_json
from cdpr_gym.errors import DatasetError, ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--root", type=Path, help="dataset root (LeRobot v3.0; not needed with --resume)")
    parser.add_argument("--policy", choices=("act", "diffusion"), default="act", help="lerobot policy type")
    parser.add_argument("--preset", choices=("cpu", "cpu_images", "gpu"), default="cpu",
                        help="cpu: state-based, small; cpu_images: cameras + state, CPU-sized; gpu: images, larger")
    parser.add_argument("--steps", type=positive_int, help="total optimizer steps (default: the preset's)")
    parser.add_argument("--batch-size", type=int, help="batch size (default: the preset's)")
    parser.add_argument("--out", type=Path, help="run directory (default outputs/train/<dataset>_<policy>_<preset>)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: the preset's; cpu: 1)")
    parser.add_argument("--workers", type=int, help="dataloader worker processes (default: the preset's)")
    parser.add_argument("--seed", type=int, default=1000, help="training seed (init, data order)")
    parser.add_argument("--json", type=Path, help="write {out, checkpoint, train_steps, train_minutes, final_loss}")
    parser.add_argument("overrides", nargs="*", metavar="--policy.FIELD=VALUE",
                        help="after `--`: lerobot-style overrides of the policy config, e.g. "
                             "`cdpr train --root R -- --policy.dim_model=256 --policy.chunk_size=50`")


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from policies.train import policy_overrides, train

    with reraise(ValidationError, ValueError, FileExistsError), reraise(DatasetError, FileNotFoundError):
        result = train(
            args.root,
            args.policy,
            args.preset,
            args.steps,
            args.out,
            args.resume,
            args.batch_size,
            args.threads,
            args.seed,
            workers=args.workers,
            overrides=policy_overrides(args.policy, args.overrides),
        )
    summary = {
        "out": str(result.out),
        "checkpoint": str(result.checkpoint),
        "train_steps": result.steps,
        "train_minutes": result.minutes,
        "final_loss": result.curve[-1][1] if result.curve else None,
    }
    print(json.dumps(summary, indent=2))
    write_json(args.json, summary)
    return 0
