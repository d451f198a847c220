"""`cdpr bench record`: the recorder vs lerobot's own recording path, measured in the same run.

The workload: the pick_place scripted expert (direct, so the master's physics does not blur the comparison)
with two 240×320 cameras (head, left_wrist) at 50 fps, `EPISODES` episodes of `STEPS` frames.
- ours: `recorder.session.record` (EpisodeWriter: hand-off to a background thread, streaming h264, per-episode
  publication).
- anchor: the same loop calling lerobot as `lerobot-record` configures it (`LeRobotDataset.create` with 4 image
  writer threads per camera, PNG staging, default AV1 encoder, `add_frame` per frame and a blocking
  `save_episode` between episodes, `finalize` at the end).
- bare: the same loop without any recording (what physics + rendering alone allow).

Cases (ratio > 1 = ours better): recorder overhead per frame in the loop (ms), wait between episodes (s),
sustained fps including every save until the last episode is on disk, and the share of the bare loop's fps
each path keeps (bare runs bracket each recording run, since a shared machine's speed drifts).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from policies.experts import make_expert
from recorder.session import RecordConfig, build_features, environment_state, make_env, record

CAMERAS = ("head", "left_wrist")
SIZE = (240, 320)
FPS = 50
STEPS = 100
EPISODES = 3
TASK = "pick_place"


def _loop(dataset=None) -> dict:
    """The record loop with lerobot's own writer (or none); wall times in s."""
    env = make_env(TASK, CAMERAS, SIZE, FPS)
    expert = make_expert(TASK, control_dt=env.control_dt)
    add_s, waits, frames = 0.0, [], 0
    t_start = time.perf_counter()
    t_wait = t_start
    for ep in range(EPISODES):
        obs, _ = env.reset(seed=ep)
        expert.reset(ep)
        waits.append(time.perf_counter() - t_wait)
        for _ in range(STEPS):
            action = expert.act(env)
            if dataset is not None:
                t0 = time.perf_counter()
                frame = {"action": action, "observation.state": obs["agent_pos"].astype(np.float32),
                         "observation.environment_state": environment_state(env).astype(np.float32),
                         "task": "bench"}
                for cam in CAMERAS:
                    frame[f"observation.images.{cam}"] = obs["pixels"][cam]
                dataset.add_frame(frame)
                add_s += time.perf_counter() - t0
            obs, *_ = env.step(action)
            frames += 1
        t_wait = time.perf_counter()
        if dataset is not None:
            dataset.save_episode()
    if dataset is not None:
        dataset.finalize()
    total = time.perf_counter() - t_start
    env.close()
    return {"fps": frames / total, "overhead_ms": add_s / frames * 1e3, "wait_s": max(waits[1:])}


def _lerobot_dataset(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    env = make_env(TASK, CAMERAS, SIZE, FPS)
    features = build_features(env, CAMERAS, SIZE, {})
    env.close()
    return LeRobotDataset.create("local/bench", FPS, features, root=root, use_videos=True,
                                 image_writer_threads=4 * len(CAMERAS))


def run() -> list[dict]:
    import datasets

    datasets.disable_progress_bars()
    tmp = Path(tempfile.mkdtemp(prefix="cdpr-bench-record-"))
    try:  # bare runs bracket each recorder run: this shared machine's speed drifts by 2x within minutes
        bare = [_loop()["fps"]]
        anchor = _loop(_lerobot_dataset(tmp / "lerobot"))
        bare.append(_loop()["fps"])
        t0 = time.perf_counter()
        ours = record(RecordConfig(task=TASK, root=tmp / "ours", episodes=EPISODES, master="none",
                                   cameras=CAMERAS, image_size=SIZE, fps=FPS, max_steps=STEPS,
                                   expert_factory=make_expert))
        ours_total = time.perf_counter() - t0
        bare.append(_loop()["fps"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ours_fps = ours["frames"] / ours_total
    ours_rel = ours_fps / np.mean(bare[1:])  # share of the bare loop's speed kept while recording
    anchor_rel = anchor["fps"] / np.mean(bare[:2])
    label = f"{len(CAMERAS)}x{SIZE[0]}x{SIZE[1]}, {EPISODES}x{STEPS} frames"
    return [
        {"case": f"recorder overhead per frame ({label})", "ours": ours["overhead_ms_per_frame"],
         "anchor": anchor["overhead_ms"], "unit": "ms", "ratio": anchor["overhead_ms"] / ours["overhead_ms_per_frame"]},
        {"case": "wait between episodes (vs lerobot save_episode)", "ours": ours["inter_episode_wait_s_max"],
         "anchor": anchor["wait_s"], "unit": "s", "ratio": anchor["wait_s"] / ours["inter_episode_wait_s_max"]},
        {"case": "sustained fps until all saved (vs lerobot path)", "ours": ours_fps, "anchor": anchor["fps"],
         "unit": "fps", "ratio": ours_fps / anchor["fps"]},
        {"case": "share of bare-loop fps kept (vs lerobot path)", "ours": ours_rel, "anchor": anchor_rel,
         "unit": "x", "ratio": ours_rel / anchor_rel},
        {"case": "background save per episode (off the loop)", "ours": ours["background_save_s_max"],
         "anchor": None, "unit": "s", "ratio": None},
        {"case": "dropped frames", "ours": ours["dropped_frames"], "anchor": None, "unit": "frames", "ratio": None},
    ]
