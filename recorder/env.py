"""The follower env the recorder steps and replay re-simulates: one construction for both, so a replay runs the
very env the recording ran (1/fps s of sim time per step, pixels + agent_pos, or state only without cameras)."""

from __future__ import annotations

import gymnasium as gym

from cdpr_gym.registration import resolve_task
from cdpr_gym.timing import check_fps

__all__ = ["make_env"]


def make_env(task: str, cameras: tuple[str, ...], image_size: tuple[int, int], fps: int, follower: str = "seed"):
    """The unwrapped follower env of `task` at `fps` (1..1000) with `cameras` rendered at image_size (H, W), on
    the `follower`'s arms."""
    fps = check_fps(fps)
    kwargs = {"obs_type": "pixels_agent_pos", "cameras": tuple(cameras)} if cameras else {"obs_type": "state"}
    return gym.make(resolve_task(task), image_size=tuple(image_size), control_dt=1.0 / fps,
                    disable_env_checker=True, max_episode_steps=None, follower=follower, **kwargs).unwrapped
