"""`cdpr demo`: scripted bimanual teleop on the simulated default, headless.

A scripted operator moves both hands on the simulated dual CDPR master (MuJoCo cables, encoders, FK, clutch,
mapping, haptics — the real loop); the follower env executes the master's 16-D action. Writes an mp4 (the
follower's head camera beside the master) and a JSON summary.
"""

from __future__ import annotations

import json
from pathlib import Path

from cdpr_gym.commands import add_task_argument, image_size, positive_int, write_json


def add_arguments(parser) -> None:
    add_task_argument(parser, default="pick_place")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="folder for demo.mp4 and summary.json")
    parser.add_argument("--fps", type=positive_int, default=25, help="video frames per second (env runs at 50 Hz)")
    parser.add_argument("--size", type=image_size, default=(240, 320), help="video frame size per view, HxW")
    parser.add_argument("--no-video", action="store_true", help="summary only")
    parser.add_argument("--json", type=Path, default=None, help="also write the summary here")


def run(args) -> int:
    from policies.demo import run_demo

    summary, frames = run_demo(args.task, args.seed, args.fps, args.size, video=not args.no_video)
    args.out.mkdir(parents=True, exist_ok=True)
    if frames:
        from lerobot.utils.io_utils import write_video

        path = args.out / "demo.mp4"
        write_video(path, frames, fps=args.fps)
        summary["video"] = str(path)
    text = json.dumps(summary, indent=2)
    (args.out / "summary.json").write_text(text)
    write_json(args.json, summary)
    print(text)
    return 0 if summary["success"] else 1
