"""`cdpr replay`: replay a recorded episode against the follower (divergence + success, optional mp4)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--root", type=Path, required=True, help="dataset directory written by `cdpr record`")
    parser.add_argument("--episode", type=int, default=0, help="episode index")
    parser.add_argument("--mode", choices=("actions", "states"), default="actions",
                        help="actions: re-simulate from the recorded actions; states: render the recorded states")
    parser.add_argument("--video", type=Path, help="write an mp4 (recorded | replayed side by side)")
    parser.add_argument("--cameras", default="head", help="states mode: cameras to render (comma-separated)")
    parser.add_argument("--image-size", help="states mode: HxW to render at (default: as recorded)")
    parser.add_argument("--json", type=Path, help="write the report here")


def run(args: argparse.Namespace) -> int:
    from recorder.replay import replay_actions, replay_states
    from recorder.writer import RecorderError

    try:
        if args.mode == "actions":
            report = replay_actions(args.root, args.episode, args.video)
        else:
            size = tuple(int(v) for v in args.image_size.lower().split("x")) if args.image_size else None
            report = replay_states(args.root, args.episode, tuple(args.cameras.split(",")), size, args.video)
            report.pop("frames")
    except (RecorderError, ValueError, FileNotFoundError) as exc:
        print(f"cdpr replay: {exc}", file=sys.stderr)
        return 1
    if args.mode == "actions":
        over = int((np.array(report["divergence"]) > 1e-9).sum())
        print(f"episode {args.episode}: {report['steps']} steps, max divergence of observation.state "
              f"{report['max_divergence']:.3g} (bit-exact: {report['bit_exact']}, steps > 1e-9: {over}),"
              f" success recorded {report['recorded_success']} / replayed {report['replayed_success']}")
    else:
        print(f"episode {args.episode}: rendered {report['steps']} frames of {', '.join(report['cameras'])} "
              f"at {report['image_size'][0]}x{report['image_size'][1]}")
    if args.video:
        print(f"video: {args.video}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0
