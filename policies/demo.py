"""The scripted bimanual demo (`cdpr demo`): a task's scripted operator moves both hands of the simulated dual CDPR
master (MuJoCo cables, encoders, FK, clutch, mapping, haptics — the real loop) and the follower env executes the
master's 16-D action; frames of the follower's head camera beside the master and a summary."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from cdpr_gym.registration import resolve_task, task_name
from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode
from policies.experts import make_expert

__all__ = ["run_demo"]


def run_demo(task: str, seed: int = 0, fps: float = 25.0, size: tuple[int, int] = (240, 320),
             video: bool = True) -> tuple[dict, list[np.ndarray]]:
    """One episode of `task` from `seed`: (summary, frames). summary: task, seed, success, steps, sim_seconds,
    wall_seconds, clutches (the operator's re-centrings), steps_outside_fixture per hand. frames (video only):
    (h, 2w, 3) uint8 images at `fps`, the head camera beside the master's overview, each `size` = (h, w)."""
    h, w = size
    env = gym.make(resolve_task(task), obs_type="pixels_agent_pos" if video else "state", cameras=("head",),
                   image_size=(h, w))
    base = env.unwrapped
    every = max(1, round(1.0 / (fps * base.control_dt)))
    expert = make_expert(task, control_dt=base.control_dt)
    scripted = ScriptedTeleop(base, seed=seed)
    frames, last, steps = [], {}, 0
    outside = {"left": 0, "right": 0}
    t0 = time.perf_counter()
    try:
        episode = teleop_episode(env, expert, scripted, seed)
        bar = tqdm(episode, total=env.spec.max_episode_steps, desc=f"demo {task_name(task)}", unit="step")
        for steps, (obs, info) in enumerate(bar, start=1):
            last = info
            out = scripted.runner.output
            outside["left"] += int(out is not None and not out.left.inside)
            outside["right"] += int(out is not None and not out.right.inside)
            if video and steps % every == 0:
                master_view = scripted.master.render("overview", width=w, height=h)
                frames.append(np.concatenate([obs["pixels"]["head"], master_view], axis=1))
    finally:
        env.close()
    summary = {"task": task_name(task), "seed": seed, "success": bool(last.get("is_success", False)),
               "steps": steps, "sim_seconds": round(steps * base.control_dt, 3),
               "wall_seconds": round(time.perf_counter() - t0, 2), "clutches": scripted.operator.clutches,
               "steps_outside_fixture": outside}
    return summary, frames
