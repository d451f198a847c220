"""`cdpr teleop`: teleoperate the follower through the master (no recording) with a live view, in real time."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from cdpr_gym.commands import add_task_argument, positive_seconds, reraise, write_json
from cdpr_gym.errors import CdprError, ValidationError
from cdpr_gym.teleop.operators import DEFAULT_OPERATOR, MASTERS, SELF_MOVING
from cdpr_gym.timing import check_fps


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """--view, --screenshot, --rerun-save (shared with `cdpr record`)."""
    parser.add_argument("--view", choices=("mujoco", "rerun", "none"),
                        help="the operator's live view (default: mujoco when a display is present, else none)")
    parser.add_argument("--screenshot", type=Path, help="write a PNG of the operator's view at the end (--view mujoco)")
    parser.add_argument("--rerun-save", type=Path, help="--view rerun: write an .rrd file instead of spawning a viewer")


def view_kind(args: argparse.Namespace) -> str:
    """The view asked for or the default; prints the one line that says which."""
    from cdpr_gym.view.base import default_view, describe

    kind = args.view or default_view()
    if args.screenshot is not None and kind != "mujoco":
        raise ValidationError(f"--screenshot: needs --view mujoco (the view is {kind})")
    print(describe(kind, args.view is not None), file=sys.stderr)
    return kind


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_task_argument(parser, default="pick_place")
    parser.add_argument("--master", default="sim", choices=MASTERS, help="the simulated or real master")
    parser.add_argument("--operator", choices=sorted({o for ops in SELF_MOVING.values() for o in ops}),
                        help="who moves the master: keyboard (sim, default), scripted (sim: the task's expert), "
                             "human (dynamixel, default: the person at the handles)")
    parser.add_argument("--fps", type=int, default=50, help="env steps per second (real time), 1..1000")
    parser.add_argument("--seconds", type=positive_seconds,
                        help="stop after this many wall seconds (default: until q / Esc)")
    parser.add_argument("--seed", type=int, default=0, help="the first scene's seed, +1 per new scene")
    parser.add_argument("--dynamixel-config", type=Path, help="driver YAML for --master dynamixel")
    add_view_arguments(parser)
    parser.add_argument("--json", type=Path, help="write the end summary here (fps, steps, the last overlay)")


def run(args: argparse.Namespace) -> int:
    from cdpr_gym.inputs.keyboard import KEY_MAP, STOP_KEYS, TELEOP_KEYS
    from cdpr_gym.registration import resolve_task, task_name
    from cdpr_gym.teleop.env import make_teleop
    from cdpr_gym.timing import RealTime
    from cdpr_gym.view import make_view

    operator = args.operator or DEFAULT_OPERATOR[args.master]
    if operator not in SELF_MOVING[args.master]:
        other = next(m for m, ops in SELF_MOVING.items() if operator in ops)
        raise ValidationError(f"--operator {operator}: moves the {other} master, not the {args.master} one (with "
                              f"--master {args.master} choose {' or '.join(SELF_MOVING[args.master])}; or --master "
                              f"{other})")
    with reraise(ValidationError, ValueError):
        check_fps(args.fps, "--fps")
    kind = view_kind(args)
    with reraise(ValidationError, ValueError):
        env = make_teleop(task_name(resolve_task(args.task)), master=args.master, operator=operator,
                          dynamixel_config=args.dynamixel_config, seed=args.seed, events=STOP_KEYS,
                          obs_type="state", control_dt=1.0 / args.fps)
    keys = (KEY_MAP if operator == "keyboard" else ()) + TELEOP_KEYS
    try:
        with reraise(CdprError, OSError):
            view = make_view(kind, env, keys=keys, rerun_save=args.rerun_save, screenshot=args.screenshot)
    except BaseException:
        env.close()
        raise
    if operator == "keyboard":
        print("keys: " + "; ".join(f"{k} = {v}" for k, v in keys), file=sys.stderr)
    try:
        summary = _teleop(env, view, RealTime(1.0 / args.fps), args)
    finally:
        view.close()
        env.close()
    summary.update(view_summary(view, summary["wall_s"], args.screenshot))
    print(f"teleop {summary['steps']} steps, {summary['scenes']} scenes, {summary['fps']:.1f} fps "
          f"(target {args.fps}), view {kind}")
    write_json(args.json, summary)
    return 0


def _teleop(env, view, clock, args) -> dict:
    """Step the teleop env in real time until stop / --seconds / Ctrl-C, a new scene after each episode."""
    seed, scenes, steps = args.seed, 1, 0
    obs, info = env.reset(seed=seed)
    t0 = time.perf_counter()
    interrupted = False
    try:
        while args.seconds is None or time.perf_counter() - t0 < args.seconds:
            clock.wait()
            obs, _, terminated, truncated, info = env.step(None)
            steps += 1
            view.update(env, info, {"episode": scenes - 1, "state": "teleop"}, obs)
            readings = env.runner.readings or ()
            if any(r.buttons.get("stop", False) for r in readings):
                break
            if terminated or truncated:
                seed, scenes = seed + 1, scenes + 1
                obs, info = env.reset(seed=seed)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - t0
    return {"task": env.unwrapped.task_def.name, "master": env.master_kind, "operator": env.operator,
            "steps": steps, "scenes": scenes, "wall_s": wall,
            "fps": steps / wall if wall > 0 else 0.0, "fps_target": args.fps,
            "interrupted": interrupted}


def view_summary(view, wall: float, screenshot) -> dict:
    """The view's part of a summary: its kind, frames drawn, their rate (per wall s), mean draw time (ms), the
    last overlay text, the screenshot path and the load average."""
    n = int(getattr(view, "frames_drawn", 0))
    return {"view": view.kind, "view_frames": n, "view_fps": n / wall if wall > 0 else 0.0,
            "view_draw_ms": getattr(view, "draw_s", 0.0) / n * 1e3 if n else 0.0,
            "view_draw_cpu_ms": getattr(view, "draw_cpu_s", 0.0) / n * 1e3 if n else 0.0,
            "view_first_frame_s": getattr(view, "first_frame_s", None),
            "view_max_gap_s": getattr(view, "max_gap_s", None),
            "overlay": [f"{a}: {b}" for a, b in view.last_overlay],
            "screenshot": None if screenshot is None else str(screenshot), "load_average": list(os.getloadavg())}
