"""The dataset format the recorder writes and policies and replay read (LeRobot v3.0 plus cdpr metadata).

Feature keys (ACTION, STATE, ENV_STATE, IMAGES + camera), the per-episode replay metadata (per-frame
`replay.*` columns, kept by lerobot's dataset tools with their per-episode stats; the session notes
`meta/cdpr_episodes.jsonl`: success, versions, ...), and opening a dataset with an explicit video
backend: torchcodec when its decoder loads on this machine, else pyav, probed once and quietly (lerobot's own
default prints torchcodec's loader tracebacks, about 100 lines, before it falls back).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from recorder.writer import RecorderError, read_episode_metadata

__all__ = [
    "ACTION", "ENV_STATE", "FEATURES_FILE", "IMAGES", "MASTER", "REPLAY_MODEL", "REPLAY_SEED", "REPLAY_STATE",
    "REPLAY_TASK", "STATE", "dataset_success", "episode_seeds", "max_seed", "open_dataset",
    "open_metadata", "push_to_hub", "read_episode_metadata", "video_backend",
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
    """Env reset seed of each episode of a dataset: its `replay.seed` (read from the per-episode stats lerobot
    keeps in meta/episodes through delete/split/merge: one row per episode, no data file opened), else the
    recorder's notes, else the episode index."""
    import pyarrow.parquet as pq

    total = open_metadata(root).total_episodes
    column = f"stats/{REPLAY_SEED}/min"
    seeds: dict[int, int] = {}
    for path in sorted(Path(root).glob("meta/episodes/*/*.parquet")):  # lerobot's loader drops the stats columns
        if column not in pq.read_schema(path).names:
            break
        rows = pq.read_table(path, columns=["episode_index", column]).to_pydict()
        for e, v in zip(rows["episode_index"], rows[column], strict=True):
            seeds.setdefault(int(e), int(v[0]))
    if all(e in seeds for e in range(total)):
        return [seeds[e] for e in range(total)]
    notes = read_episode_metadata(root)
    if len(notes) == total:
        return [int(m["seed"]) for m in notes]
    return list(range(total))


def max_seed(root: str | Path) -> int | None:
    """The largest `replay.seed` of a dataset (from meta/stats.json: O(1)), or None without episodes."""
    path = Path(root) / "meta/stats.json"
    stats = json.loads(path.read_text()).get(REPLAY_SEED) if path.is_file() else None
    return int(stats["max"][0]) if stats else None


def dataset_success(root: str | Path) -> list[bool]:
    """Per-episode success of a dataset: the recorder's notes while they are this dataset's (one per episode,
    the same seeds: a lerobot edit drops or outdates them), else `next.success`, else a bit-exact replay of each
    episode's actions (recorder.replay)."""
    seeds = episode_seeds(root)
    notes = read_episode_metadata(root)
    if [int(m["seed"]) for m in notes] == seeds:
        return [bool(m["success"]) for m in notes]
    ds = open_dataset(root)
    if "next.success" in ds.features:
        cols = ds.hf_dataset.select_columns(["episode_index", "next.success"]).with_format("numpy")[:]
        ep, ok = np.asarray(cols["episode_index"]).reshape(-1), np.asarray(cols["next.success"]).reshape(-1)
        return [bool(ok[ep == e].any()) for e in range(ds.meta.total_episodes)]
    if REPLAY_SEED not in ds.features:
        raise ValueError(f"root: {root} has neither replay columns, recorder notes nor a 'next.success' feature")
    from recorder.replay import replay_actions  # replay imports this module

    return [bool(replay_actions(root, e)["replayed_success"]) for e in range(ds.meta.total_episodes)]


def push_to_hub(root: str | Path, repo_id: str, private: bool | None = None) -> None:
    """Upload the dataset at `root` to the Hugging Face Hub as `repo_id` (LeRobotDataset.push_to_hub: files,
    dataset card, version tag). A failure (offline, no token, a bad repo id) raises RecorderError in one line;
    the local dataset is left as it is."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    open_metadata(root)  # a clear error where there is no dataset (lerobot would ask the Hub for it)
    try:
        LeRobotDataset(repo_id, root=Path(root), video_backend=video_backend()).push_to_hub(private=private)
    except (OSError, ValueError) as exc:  # requests/huggingface_hub errors are OSErrors; bad ids ValueErrors
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RecorderError(f"push to the Hub as {repo_id} failed ({why}); the dataset at {root} is kept") from exc
