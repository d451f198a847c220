"""`cdpr replay`: replay a recorded episode against the follower (divergence + success, optional mp4), or
re-render a whole dataset with other cameras / resolution into a new one (`--out`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from cdpr_gym.commands import image_size, reraise, write_json
from cdpr_gym.errors import DatasetError, ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--root", type=Path, required=True, help="dataset directory written by `cdpr record`")
    parser.add_argument("--episode", type=int, default=0, help="episode index")
    parser.add_argument("--mode", choices=("actions", "states"), default="actions",
                        help="actions: re-simulate from the recorded actions; states: render the recorded states")
    parser.add_argument("--video", type=Path, help="write an mp4 (recorded | replayed side by side)")
    parser.add_argument("--cameras", default="head", help="states mode / --out: cameras to render (comma-separated)")
    parser.add_argument("--image-size", type=image_size,
                        help="states mode / --out: HxW to render at (default: as recorded)")
    parser.add_argument("--out", type=Path, help="re-render every episode into a new dataset here (with --cameras, "
                        "--image-size; --mode actions re-simulates bit-exactly, states renders the recorded states)")
    parser.add_argument("--json", type=Path, help="write the report here")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from recorder.replay import replay_actions, replay_states, rerender

    cameras = tuple(c for c in args.cameras.split(",") if c)
    size = args.image_size
    with reraise(DatasetError, FileNotFoundError, IndexError), reraise(ValidationError, ValueError):
        if args.out is not None:
            report = rerender(args.root, args.out, cameras, size, args.mode)
            size = report["image_size"]
        elif args.mode == "actions":
            report = replay_actions(args.root, args.episode, args.video)
        else:
            report = replay_states(args.root, args.episode, cameras, size, args.video)
            report.pop("frames")
    if args.out is not None:
        print(f"re-rendered {report['episodes']} episodes with {', '.join(cameras)} at {size[0]}x{size[1]} "
              f"({args.mode}) into {args.out}")
    elif args.mode == "actions":
        over = int((np.array(report["divergence"]) > 1e-9).sum())
        print(f"episode {args.episode}: {report['steps']} steps, max divergence of observation.state "
              f"{report['max_divergence']:.3g} (bit-exact: {report['bit_exact']}, steps > 1e-9: {over}),"
              f" success recorded {report['recorded_success']} / replayed {report['replayed_success']}")
    else:
        print(f"episode {args.episode}: rendered {report['steps']} frames of {', '.join(report['cameras'])} "
              f"at {report['image_size'][0]}x{report['image_size'][1]}")
    if args.video:
        print(f"video: {args.video}")
    write_json(args.json, report)
    return 0
