"""Tiny LeRobot v3.0 datasets for the policy tests, from real env rollouts of the direct scripted expert.

Same feature keys as the recorder: `action` (16, named), `observation.state` (the env's agent_pos, named),
`observation.environment_state` (named), optional `observation.images.<cam>` and `next.success`. Episode k is
recorded from `env.reset(seed=seed + k)`.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from cdpr_gym.envs import resolve_task
from policies.experts import make_expert


def write_expert_dataset(
    root: Path,
    task: str = "pick_place",
    episodes: int = 2,
    seed: int = 0,
    max_steps: int | None = None,
    cameras: tuple[str, ...] = (),
    image_size: tuple[int, int] = (48, 64),
) -> list[bool]:
    """Record `episodes` direct-expert episodes into a new dataset at `root`; per-episode success.

    max_steps cuts episodes short (frames per episode); cameras add `image` features of `image_size` (H, W).
    """
    from lerobot.datasets import LeRobotDataset

    obs_type = "pixels_agent_pos" if cameras else "state"
    kwargs = {"cameras": cameras, "image_size": image_size} if cameras else {}
    env = gym.make(resolve_task(task), obs_type=obs_type, **kwargs)
    base = env.unwrapped
    fps = round(1.0 / base.control_dt)
    features = {
        "action": {"dtype": "float32", "shape": (16,), "names": list(base.action_names)},
        "observation.state": {"dtype": "float32", "shape": (len(base.state_names),), "names": list(base.state_names)},
        "observation.environment_state": {
            "dtype": "float32",
            "shape": (len(base.environment_state_names),),
            "names": list(base.environment_state_names),
        },
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }
    for cam in cameras:
        features[f"observation.images.{cam}"] = {
            "dtype": "image",
            "shape": (*image_size, 3),
            "names": ["height", "width", "channels"],
        }
    ds = LeRobotDataset.create("local/test", fps, features, root=root, robot_type="cdpr_bimanual", use_videos=False)
    expert = make_expert(task, control_dt=base.control_dt)
    results = []
    try:
        for ep in range(episodes):
            expert.reset(seed + ep)
            obs, _ = env.reset(seed=seed + ep)
            step, success = 0, False
            while True:
                action = expert.act(env)
                frame = {
                    "action": action.astype(np.float32),
                    "observation.state": obs["agent_pos"].astype(np.float32),
                    "observation.environment_state": base._environment_state().astype(np.float32),
                    "task": base.task.instruction,
                }
                for cam in cameras:
                    frame[f"observation.images.{cam}"] = obs["pixels"][cam].copy()
                obs, _, terminated, truncated, info = env.step(action)
                success = bool(info["is_success"])
                frame["next.success"] = np.array([success])
                ds.add_frame(frame)
                step += 1
                if terminated or truncated or (max_steps is not None and step >= max_steps):
                    break
            ds.save_episode()
            results.append(success)
    finally:
        ds.finalize()
        env.close()
    return results
