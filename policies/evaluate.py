"""Closed-loop evaluation of an agent in a follower env: success rate with a Wilson 95 % interval, videos.

    result = evaluate(make_agent(ckpt), "pick_place", episodes=50, seed=0, videos=2, video_dir="out/videos")
    result.success_rate, result.ci95

Episode i runs from `env.reset(seed=seeds[i])` (default seed + i) until success (the env terminates) or the
task's step limit. Episodes run `envs` at a time in a vector env (`gym.make_vec`, async: one process per env)
whose observations the agent answers as one batch (one policy forward for all of them). Videos (mp4, H.264 via
lerobot's writer) show the first `videos` episodes and the first failure among the rendered ones, from the
env's head camera; `EvalResult.strips` keeps a few frames of the first rendered success and failure.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from cdpr_gym.registration import resolve_task

VIDEO_SIZE = (240, 320)  # (H, W) of videos for agents that do not see images
ENVS = 8  # episodes run at once (vector env size)
STRIP_EVERY = 10  # env steps between the frames kept for strips
STRIP_FRAMES = 6  # frames in a strip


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
    """Per-episode seeds, successes, lengths (steps) and each task unit's highest stage (`Task.units`: an arm, an
    object); the phase each failure ended in; success rate and its Wilson 95 % interval."""

    task: str
    seeds: list[int]
    successes: list[bool]
    lengths: list[int]
    best_stages: list[list[int]] = field(default_factory=list)
    failed_phases: list[str | None] = field(default_factory=list)
    videos: list[str] = field(default_factory=list)
    strips: dict[str, list[np.ndarray]] = field(default_factory=dict, repr=False)  # "success"/"fail" → frames

    @property
    def episodes(self) -> int:
        return len(self.successes)

    @property
    def success_rate(self) -> float:
        return sum(self.successes) / max(1, self.episodes)

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson_interval(sum(self.successes), self.episodes)

    @property
    def failures(self) -> dict[str, int]:
        """Failed episodes counted by the phase they ended in (reach, grasp, lift, place, ...)."""
        return dict(Counter(p for p, ok in zip(self.failed_phases, self.successes, strict=False) if not ok and p))

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        lo, hi = self.ci95
        return {
            **{k: v for k, v in asdict(self).items() if k != "strips"},
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "ci95": [lo, hi],
            "failures": self.failures,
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
    envs: int = ENVS,
) -> EvalResult:
    """Run `episodes` episodes of `agent` on `task` (seeds seed .. seed+N-1 unless `seeds`), `envs` at a time."""
    from lerobot.utils.io_utils import write_video
    from tqdm import tqdm

    seeds = list(seeds) if seeds is not None else [seed + i for i in range(episodes)]
    if videos and video_dir is None:
        raise ValueError("video_dir: needed when videos > 0")
    if envs < 1:
        raise ValueError(f"envs: must be at least 1, got {envs}")
    kwargs = agent.env_kwargs()
    if videos:
        kwargs.setdefault("image_size", VIDEO_SIZE)
        kwargs["render_mode"] = "rgb_array"
    env_id = resolve_task(task)
    if "control_dt" in kwargs:  # the task's step limit is in 50 fps steps: the same seconds at the agent's rate
        kwargs.setdefault("max_episode_steps", round(gym.spec(env_id).max_episode_steps * 0.02 / kwargs["control_dt"]))
    probe = gym.make(env_id, **kwargs)
    try:
        agent.check_env(probe)
        fps = probe.metadata["render_fps"]
        task_def = probe.unwrapped.task_def
    finally:
        probe.close()
    n = min(envs, len(seeds))
    # async workers fork from a clean forkserver: a fork of this (threaded) process can deadlock on a held lock
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="async" if n > 1 else "sync",
                       vector_kwargs={"context": "forkserver"} if n > 1 else None,
                       wrappers=[FrameTap] if videos else None, **kwargs)
    result = EvalResult(task, seeds, [False] * len(seeds), [0] * len(seeds),
                        [[0] * len(task_def.units) for _ in seeds], [None] * len(seeds))
    bar = tqdm(total=len(seeds), desc="Eval", unit="ep", disable=not progress)
    try:
        for start in range(0, len(seeds), n):
            batch = seeds[start : start + n]
            rows = len(batch)
            padded = batch + [batch[-1]] * (n - rows)  # spare envs repeat the last seed; their results are unused
            # render the first `videos` episodes every step; the others sparsely (strips) until a success and a
            # failure have been seen
            render = videos > 0 and (start < videos or len(result.strips) < 2)
            if videos:
                every = [(1 if start + i < videos else STRIP_EVERY) if render and i < rows else 0 for i in range(n)]
                vec.set_attr("every", every)
            obs, _ = vec.reset(seed=padded)
            agent.reset(padded)
            active = np.arange(n) < rows
            while active.any():
                obs, _, terminated, truncated, info = vec.step(agent.act(obs))
                done = active & (terminated | truncated)
                for i in np.flatnonzero(active):
                    result.lengths[start + i] += 1
                    best = result.best_stages[start + i]
                    best[:] = np.maximum(best, info["stages"][i]).tolist()
                for i in np.flatnonzero(done):
                    result.successes[start + i] = bool(info["is_success"][i])
                    result.failed_phases[start + i] = task_def.failed_phase(result.best_stages[start + i])
                    bar.update()
                    bar.set_postfix(success=f"{sum(result.successes)}/{bar.n}")
                active &= ~done
            if render:
                frames = list(vec.call("take"))[:rows]
                _keep_frames(result, start, frames, videos, Path(video_dir), fps, write_video)
    finally:
        bar.close()
        vec.close()
    return result


class FrameTap(gym.Wrapper):
    """Keeps a render every `every` env steps (0 = none) of the current episode, from its reset to its end, in
    the env's own process; `take()` hands them over and clears them."""

    def __init__(self, env):
        super().__init__(env)
        self.every, self.frames, self._t = 0, [], 0

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self._t = 0
        self._grab()
        return out

    def step(self, action):
        out = self.env.step(action)
        self._t += 1
        self._grab()
        if out[2] or out[3]:
            self.every = 0  # the episode ended: a vector env's autoreset must not add to it
        return out

    def _grab(self) -> None:
        if self.every and self._t % self.every == 0:
            self.frames.append(self.env.render())

    def take(self) -> list[np.ndarray]:
        frames, self.frames = self.frames, []
        return frames


def _keep_frames(result: EvalResult, start: int, frames: list[list[np.ndarray]], videos: int, video_dir: Path,
                 fps: int, write_video) -> None:
    """mp4s of a round's episodes below `videos` (every frame) and of its first failure if none is kept yet (a
    time-lapse of the strip frames); strips of its first success and failure (if none yet)."""
    for i, rendered in enumerate(frames):
        k = start + i
        if not rendered:
            continue
        ok = result.successes[k]
        kind = "success" if ok else "fail"
        full = k < videos
        if full or (not ok and "fail" not in result.strips):
            path = video_dir / f"episode_{k:03d}_seed{result.seeds[k]}_{kind}.mp4"
            path.parent.mkdir(parents=True, exist_ok=True)
            write_video(str(path), np.stack(rendered), fps if full else max(1, fps // STRIP_EVERY))
            result.videos.append(str(path))
        if kind not in result.strips:
            sparse = rendered[::STRIP_EVERY] if full else rendered
            pick = np.linspace(0, len(sparse) - 1, min(STRIP_FRAMES, len(sparse))).round().astype(int)
            result.strips[kind] = [sparse[j] for j in pick]
