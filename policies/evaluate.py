"""Closed-loop evaluation of an agent in a follower env: success rate with a Wilson 95 % interval, videos.

    result = evaluate(make_agent(ckpt), "pick_place", episodes=50, seed=0, videos=2, video_dir="out/videos")
    result.success_rate, result.ci95

Episode i runs from `env.reset(seed=seeds[i])` (default seed + i) until success (the env terminates) or the
task's step limit. Videos (mp4, H.264 via lerobot's writer) show the first `videos` episodes from the
env's head camera.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from cdpr_gym.envs import resolve_task

VIDEO_SIZE = (240, 320)  # (H, W) of videos for agents that do not see images


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval (low, high) of a binomial proportion; z = 1.96 for 95 %."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class EvalResult:
    """Per-episode seeds, successes and lengths (steps); success rate and its Wilson 95 % interval."""

    task: str
    seeds: list[int]
    successes: list[bool]
    lengths: list[int]
    videos: list[str] = field(default_factory=list)

    @property
    def episodes(self) -> int:
        return len(self.successes)

    @property
    def success_rate(self) -> float:
        return sum(self.successes) / max(1, self.episodes)

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson_interval(sum(self.successes), self.episodes)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        lo, hi = self.ci95
        return {
            **asdict(self),
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "ci95": [lo, hi],
        }


def evaluate(
    agent,
    task: str,
    episodes: int = 50,
    seed: int = 0,
    seeds: list[int] | None = None,
    videos: int = 0,
    video_dir: str | Path | None = None,
    progress: bool = True,
) -> EvalResult:
    """Run `episodes` episodes of `agent` on `task` (seeds seed .. seed+N-1 unless `seeds`)."""
    from lerobot.utils.io_utils import write_video
    from tqdm import tqdm

    seeds = list(seeds) if seeds is not None else [seed + i for i in range(episodes)]
    if videos and video_dir is None:
        raise ValueError("video_dir: needed when videos > 0")
    kwargs = agent.env_kwargs()
    if videos:
        kwargs.setdefault("image_size", VIDEO_SIZE)
        kwargs["render_mode"] = "rgb_array"
    env = gym.make(resolve_task(task), **kwargs)
    agent.check_env(env)
    fps = env.metadata["render_fps"]
    result = EvalResult(task, seeds, [], [])
    bar = tqdm(seeds, desc="Eval", unit="ep", disable=not progress)
    try:
        for i, s in enumerate(bar):
            obs, _ = env.reset(seed=s)
            agent.reset(s)
            frames = [env.render()] if i < videos else None
            steps, success = 0, False
            while True:
                obs, _, terminated, truncated, info = env.step(agent.act(obs))
                steps += 1
                if frames is not None:
                    frames.append(env.render())
                if terminated or truncated:
                    success = bool(info["is_success"])
                    break
            result.successes.append(success)
            result.lengths.append(steps)
            if frames is not None:
                path = Path(video_dir) / f"episode_{i:03d}_seed{s}_{'success' if success else 'fail'}.mp4"
                path.parent.mkdir(parents=True, exist_ok=True)
                write_video(str(path), np.stack(frames), fps)
                result.videos.append(str(path))
            bar.set_postfix(success=f"{sum(result.successes)}/{i + 1}")
    finally:
        env.close()
    return result
