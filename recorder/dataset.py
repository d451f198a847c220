"""Reading the datasets the recorder writes (LeRobot v3.0 plus the fact columns of recorder.schema): opening them
with an explicit video backend, and each episode's recorded facts without opening a data file.

Per-episode facts (seed, task, success) come from the per-episode stats lerobot keeps in meta/episodes through
its merge, delete and split (`stats/<column>/{min,max}` of the fact columns: one row per episode), else from the
session's notes (`meta/cdpr_episodes.jsonl`) where they are this dataset's. The video backend is torchcodec when
its decoder loads on this machine, else pyav, probed once and quietly (lerobot's own default prints torchcodec's
loader tracebacks, about 100 lines, before it falls back).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import pyarrow.parquet as pq

from recorder import RecorderError
from recorder.files import META_DIR, check_dataset, load_info, packs, read_episode_metadata
from recorder.schema import (
    ACTION,
    ENV_STATE,
    FEATURES_FILE,
    IMAGES,
    MASTER,
    REPLAY_SEED,
    REPLAY_TASK,
    REPO_ID,
    STATE,
    SUCCESS,
    task_of,
)

__all__ = [
    # the keys, re-exported for the readers (policies): defined in recorder.schema
    "ACTION", "ENV_STATE", "FEATURES_FILE", "IMAGES", "MASTER", "STATE",
    "dataset_tasks", "episode_notes", "episode_seeds", "max_seed", "open_dataset", "open_metadata", "push_to_hub",
    "read_episode_metadata", "recorded_success", "video_backend",
]


@functools.cache
def video_backend() -> str:
    """'torchcodec' when its video decoder loads here, else 'pyav' (missing FFmpeg libraries, no wheel)."""
    try:
        from torchcodec.decoders import VideoDecoder  # noqa: F401
    except Exception:  # ImportError, or RuntimeError / OSError from its FFmpeg loader
        return "pyav"
    return "torchcodec"


def open_dataset(root: str | Path, episodes: list[int] | None = None, check: bool = True):
    """The LeRobotDataset at `root` (only `episodes` if given), decoding video with `video_backend()`; check:
    refuse a damaged or inconsistent dataset in one line first (recorder.files.check_dataset: footers only)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if check:
        check_dataset(root)
    return LeRobotDataset(REPO_ID, root=Path(root), episodes=episodes, video_backend=video_backend())


def open_metadata(root: str | Path):
    """The LeRobotDatasetMetadata (info, features, tasks, episodes) of the dataset at `root`."""
    from lerobot.datasets import LeRobotDatasetMetadata

    load_info(Path(root))  # a clear error where there is no dataset (lerobot would ask the Hub for it)
    return LeRobotDatasetMetadata(REPO_ID, root=Path(root))


def _episode_stat(root: Path, column: str, stat: str) -> dict[int, list]:
    """{episode: value} of one per-episode stat in meta/episodes (lerobot's loader drops the stats columns), for
    every episode whose metadata holds it (a row past the commit or a duplicate tail is skipped by its index)."""
    total = int(load_info(root)["total_episodes"])
    name = f"stats/{column}/{stat}"
    out: dict[int, list] = {}
    for files in packs(root, META_DIR).values():
        for _, path in files:
            if name not in pq.read_schema(path).names:
                return out
            rows = pq.read_table(path, columns=["episode_index", name]).to_pydict()
            for e, v in zip(rows["episode_index"], rows[name], strict=True):
                if e < total:
                    out.setdefault(int(e), v)
    return out


def episode_notes(root: str | Path) -> dict[int, dict]:
    """The session's notes by episode index, kept only where they are this dataset's (their seed is the episode's
    `replay.seed`; a lerobot edit renumbers episodes and does not carry the notes)."""
    root = Path(root)
    seeds = _episode_stat(root, REPLAY_SEED, "min")
    out = {}
    for note in read_episode_metadata(root):
        e = note.get("episode_index")
        if e is not None and (e not in seeds or int(seeds[e][0]) == note.get("seed")):
            out[int(e)] = note
    return out


def episode_seeds(root: str | Path) -> list[int]:
    """Env reset seed of each episode: its `replay.seed`, else the recorder's notes, else the episode index."""
    root = Path(root)
    total = int(load_info(root)["total_episodes"])
    seeds = {e: int(v[0]) for e, v in _episode_stat(root, REPLAY_SEED, "min").items()}
    if len(seeds) < total:
        notes = episode_notes(root)
        seeds = {e: seeds.get(e, int(notes[e]["seed"]) if e in notes else e) for e in range(total)}
    return [seeds[e] for e in range(total)]


def dataset_tasks(root: str | Path) -> list[str]:
    """The tasks a dataset holds, in first-episode order: short names (its episodes' `replay.task`), else the task
    texts of meta/tasks.parquet."""
    root = Path(root)
    total = int(load_info(root)["total_episodes"])
    names = _episode_stat(root, REPLAY_TASK, "min")
    if len(names) == total:
        return list(dict.fromkeys(task_of(names[e]) for e in range(total)))
    if not (root / "meta/tasks.parquet").is_file():
        return []
    return [str(t) for t in pq.read_table(root / "meta/tasks.parquet").to_pandas().index]


def recorded_success(root: str | Path) -> list[bool | None]:
    """Each episode's success as recorded: its `next.success` column (any frame), else the recorder's notes,
    else None (unknown)."""
    root = Path(root)
    total = int(load_info(root)["total_episodes"])
    stat = _episode_stat(root, SUCCESS, "max")
    notes = episode_notes(root) if len(stat) < total else {}
    out: list[bool | None] = []
    for e in range(total):
        if e in stat:
            out.append(bool(stat[e][0] > 0.5))
        else:
            out.append(bool(notes[e]["success"]) if "success" in notes.get(e, {}) else None)
    return out


def max_seed(root: str | Path) -> int | None:
    """The largest `replay.seed` of a dataset (meta/stats.json: O(1); else from the episodes), or None without
    episodes."""
    path = Path(root) / "meta/stats.json"
    stats = json.loads(path.read_text()).get(REPLAY_SEED) if path.is_file() else None
    if stats:
        return int(stats["max"][0])
    seeds = episode_seeds(root)
    return max(seeds) if seeds else None


def push_to_hub(root: str | Path, repo_id: str, private: bool | None = None) -> None:
    """Upload the dataset at `root` to the Hugging Face Hub as `repo_id` (LeRobotDataset.push_to_hub: files,
    dataset card, version tag). A failure (offline, no token, a bad repo id) raises RecorderError in one line;
    the local dataset is left as it is."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    check_dataset(root)  # a clear error where there is no dataset (lerobot would ask the Hub for it)
    try:
        LeRobotDataset(repo_id, root=Path(root), video_backend=video_backend()).push_to_hub(private=private)
    except (OSError, ValueError) as exc:  # requests/huggingface_hub errors are OSErrors; bad ids ValueErrors
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RecorderError(f"push to the Hub as {repo_id} failed ({why}); the dataset at {root} is kept") from exc
