"""The dataset format the recorder writes and policies and replay read (LeRobot v3.0 plus cdpr metadata).

Feature keys (ACTION, STATE, ENV_STATE, IMAGES + camera), the per-episode replay metadata
(`meta/cdpr_episodes.jsonl`: seed, success, initial state, ...), and opening a dataset with an explicit video
backend: torchcodec when its decoder loads on this machine, else pyav, probed once and quietly (lerobot's own
default prints torchcodec's loader tracebacks, about 100 lines, before it falls back).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from recorder.writer import RecorderError, read_episode_metadata

__all__ = [
    "ACTION", "ENV_STATE", "FEATURES_FILE", "IMAGES", "MASTER", "REPLAY_MODEL", "REPLAY_SEED", "REPLAY_STATE",
    "REPLAY_TASK", "STATE", "dataset_success", "episode_seeds", "open_dataset",
    "open_metadata", "read_episode_metadata", "video_backend",
]

ACTION, STATE, ENV_STATE = "action", "observation.state", "observation.environment_state"
IMAGES = "observation.images."  # + camera name
MASTER = "master."  # + channel: the master's raw side, outside `observation.` (lerobot takes those as inputs)
# per-frame replay columns (lerobot's delete/split/merge keep every data column), the same on every frame of an
# episode: the task's name (ASCII, zero-padded to 32 bytes), env reset seed, MuJoCo state after reset and sha256
# of the model's MJCF (32 bytes)
REPLAY_TASK, REPLAY_SEED, REPLAY_STATE, REPLAY_MODEL = ("replay.task", "replay.seed", "replay.initial_state",
                                                        "replay.model_hash")
FEATURES_FILE = "dataset_features.json"  # beside a training run's checkpoints: the features it was trained on
REPO_ID = "local/cdpr"  # lerobot wants a repo id; local datasets are found by root alone


@functools.cache
def video_backend() -> str:
    """'torchcodec' when its video decoder loads here, else 'pyav' (missing FFmpeg libraries, no wheel)."""
    try:
        from torchcodec.decoders import VideoDecoder  # noqa: F401
    except Exception:  # ImportError, or RuntimeError / OSError from its FFmpeg loader
        return "pyav"
    return "torchcodec"


def open_dataset(root: str | Path, episodes: list[int] | None = None):
    """The LeRobotDataset at `root` (only `episodes` if given), decoding video with `video_backend()`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(REPO_ID, root=Path(root), episodes=episodes, video_backend=video_backend())


def open_metadata(root: str | Path):
    """The LeRobotDatasetMetadata (info, features, tasks, episodes) of the dataset at `root`."""
    from lerobot.datasets import LeRobotDatasetMetadata

    if not (Path(root) / "meta/info.json").is_file():  # else lerobot asks the Hub for the local repo id
        raise RecorderError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    return LeRobotDatasetMetadata(REPO_ID, root=Path(root))


def episode_seeds(root: str | Path) -> list[int]:
    """Env reset seed of each episode of a dataset: the recorder's per-episode seed, else the episode index."""
    meta = read_episode_metadata(root)
    if meta:
        return [int(m["seed"]) for m in meta]
    return list(range(open_metadata(root).total_episodes))


def dataset_success(root: str | Path) -> list[bool]:
    """Per-episode success a dataset recorded: the recorder's per-episode metadata, else `next.success`."""
    meta = read_episode_metadata(root)
    if meta:
        return [bool(m["success"]) for m in meta]
    ds = open_dataset(root)
    if "next.success" not in ds.features:
        raise ValueError(f"root: {root} has neither recorder episode metadata nor a 'next.success' feature")
    cols = ds.hf_dataset.select_columns(["episode_index", "next.success"]).with_format("numpy")[:]
    ep, ok = np.asarray(cols["episode_index"]).reshape(-1), np.asarray(cols["next.success"]).reshape(-1)
    return [bool(ok[ep == e].any()) for e in range(ds.meta.total_episodes)]
