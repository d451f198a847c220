"""Every touch of lerobot beyond the dataset API it documents (LeRobotDataset, LeRobotDatasetMetadata and their
public methods), in one place, for the lerobot versions in KNOWN (pyproject.toml pins the same range).

The crash-safe writer relies on lerobot's file layout and on one private attribute; the other entries are module
paths that moved between releases (0.4 → 0.6). `check_version()` refuses an unknown lerobot in one line before
anything is written: a release this file was not checked against might lay files out differently.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from recorder import RecorderError

__all__ = ["KNOWN", "aggregate", "aggregate_stats", "check_version", "embed_images", "episode_buffer",
           "episode_stats", "hf_features", "rgb_encoder", "same_features", "set_metadata_buffer_size",
           "stats_json", "write_video"]

KNOWN = ">=0.6.1,<0.7"  # lerobot releases this module was checked against (0.6.1)


@functools.cache
def check_version() -> str:
    """The installed lerobot's version; RecorderError unless it is in KNOWN."""
    import lerobot
    from packaging.specifiers import SpecifierSet

    version = lerobot.__version__
    if version not in SpecifierSet(KNOWN):
        raise RecorderError(f"lerobot {version}: the recorder knows lerobot{KNOWN} (recorder/lerobot_compat.py); "
                            f"install a version in that range")
    return version


def set_metadata_buffer_size(ds, size: int) -> None:
    """Episode-metadata rows lerobot buffers before writing them (private: `resume()` takes no size, and
    `create(metadata_buffer_size=)` only applies to a new dataset)."""
    if not hasattr(ds.meta, "_metadata_buffer_size"):
        raise RecorderError(f"lerobot {check_version()}: LeRobotDatasetMetadata has no metadata buffer size")
    ds.meta._metadata_buffer_size = size


def episode_buffer(ds) -> dict:
    """The current episode's buffer; `save_episode()` turns this very dict into the episode's rows in place
    (stacked columns, index, episode_index, task_index) before it starts a new one."""
    return ds.writer.episode_buffer


def rgb_encoder(vcodec: str, preset: str | None):
    """lerobot's RGB video encoder settings (lerobot.configs.video, 0.5+)."""
    from lerobot.configs.video import RGBEncoderConfig

    return RGBEncoderConfig(vcodec=vcodec, preset=preset)


def hf_features(features: dict):
    """The Hugging Face `datasets.Features` lerobot stores `features` as."""
    from lerobot.datasets.feature_utils import get_hf_features_from_features

    return get_hf_features_from_features(features)


def embed_images(dataset):
    """A datasets.Dataset with its image paths replaced by the PNG bytes lerobot embeds."""
    from lerobot.datasets.io_utils import embed_images as embed

    return embed(dataset)


def same_features(a: dict, b: dict) -> bool:
    """Whether lerobot's merge accepts two feature dicts as one (video encoder settings aside)."""
    from lerobot.datasets.feature_utils import features_equal_for_merge

    return features_equal_for_merge(a, b)


def aggregate(roots: list[Path], out: Path, repo_id: str) -> None:
    """lerobot's merge (the engine of `lerobot-edit-dataset --operation.type merge`) of the datasets at `roots`
    into a new dataset at `out`."""
    from lerobot.datasets.aggregate import aggregate_datasets

    aggregate_datasets(repo_ids=[repo_id] * len(roots), aggr_repo_id=repo_id, roots=list(roots), aggr_root=out)


def episode_stats(table) -> list[dict]:
    """Per-episode stats {feature: {stat: array}} from a meta/episodes table (its flattened `stats/F/S` columns)."""
    columns = [c for c in table.column_names if c.startswith("stats/")]
    out: list[dict] = [{} for _ in range(table.num_rows)]
    for column in columns:
        feature, stat = column[len("stats/"):].rsplit("/", 1)
        for stats, value in zip(out, table.column(column).to_pylist(), strict=True):
            stats.setdefault(feature, {})[stat] = np.asarray(value)
    return out


def aggregate_stats(stats: list[dict]) -> dict:
    """Dataset stats from per-episode stats, as lerobot aggregates them."""
    from lerobot.datasets.compute_stats import aggregate_stats as aggregate_all

    return aggregate_all(stats)


def stats_json(stats: dict) -> bytes:
    """meta/stats.json's bytes for `stats`, as lerobot writes them."""
    from lerobot.datasets.utils import serialize_dict

    return json.dumps(serialize_dict(stats), indent=4, ensure_ascii=False).encode()


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """An mp4 of uint8 HWC frames (lerobot's video writer)."""
    from lerobot.utils.io_utils import write_video as write

    write(path, frames, fps)
