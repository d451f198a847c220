"""`cdpr demo`: scripted bimanual teleop on the simulated default, headless.

A scripted operator moves both hands on the simulated dual CDPR master (MuJoCo cables, encoders, FK, clutch,
mapping, haptics — the real loop); the follower env executes the master's 16-D action. Writes an mp4 (the
follower's head camera beside the master) and a JSON summary.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from cdpr_gym.commands import image_size, positive_int, write_json


def add_arguments(parser) -> None:
    parser.add_argument("--task", default="pick_place", help="pick_place | tube_sorting | handover (or an env id)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="folder for demo.mp4 and summary.json")
    parser.add_argument("--fps", type=positive_int, default=25, help="video frames per second (env runs at 50 Hz)")
    parser.add_argument("--size", type=image_size, default=(240, 320), help="video frame size per view, HxW")
    parser.add_argument("--no-video", action="store_true", help="summary only")
    parser.add_argument("--json", type=Path, default=None, help="also write the summary here")


def run(args) -> int:
    import gymnasium as gym
    import numpy as np
    from tqdm import tqdm

    from cdpr_gym.registration import resolve_task, task_name
    from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode
    from policies.experts import make_expert

    h, w = args.size
    env_id = resolve_task(args.task)
    video = not args.no_video
    env = gym.make(env_id, obs_type="pixels_agent_pos" if video else "state", cameras=("head",), image_size=(h, w))
    base = env.unwrapped
    every = max(1, round(1.0 / (args.fps * base.control_dt)))
    expert = make_expert(args.task, control_dt=base.control_dt)
    rig = ScriptedTeleop(base, seed=args.seed)
    frames, last, steps = [], {}, 0
    fx = {"left": 0, "right": 0}
    t0 = time.perf_counter()
    try:
        episode = teleop_episode(env, expert, rig, args.seed)
        bar = tqdm(episode, total=env.spec.max_episode_steps, desc=f"demo {task_name(args.task)}", unit="step")
        for steps, (obs, info) in enumerate(bar, start=1):
            last = info
            out = rig.runner.output
            fx["left"] += int(out is not None and not out.left.inside)
            fx["right"] += int(out is not None and not out.right.inside)
            if video and steps % every == 0:
                master_view = rig.master.render("overview", width=w, height=h)
                frames.append(np.concatenate([obs["pixels"]["head"], master_view], axis=1))
    finally:
        env.close()
    wall = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {
        "task": task_name(args.task),
        "seed": args.seed,
        "success": bool(last.get("is_success", False)),
        "steps": steps,
        "sim_seconds": round(steps * base.control_dt, 3),
        "wall_seconds": round(wall, 2),
        "clutches": rig.operator.clutches,
        "steps_outside_fixture": fx,
    }
    if video and frames:
        from lerobot.utils.io_utils import write_video

        path = args.out / "demo.mp4"
        write_video(path, frames, fps=args.fps)
        summary["video"] = str(path)
    text = json.dumps(summary, indent=2)
    (args.out / "summary.json").write_text(text)
    write_json(args.json, summary)
    print(text)
    return 0 if summary["success"] else 1
