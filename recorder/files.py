"""The dataset on disk as the recorder publishes it: pack files, atomic replacement, the check that data, episode
metadata and info agree, and the recovery of a dataset a killed recorder left.

A pack is lerobot's `data/chunk-C/file-F.parquet` (or `meta/episodes/...`): the writer publishes a pack's first
episode as that file and each later one as `file-F.tNNNNNN.parquet` (a small closed parquet file that sorts right
after its pack), until the pack is sealed into one file; meta/info.json, replaced last, is the commit. lerobot
globs `*/*.parquet` in path order and ignores rows past info.json's totals, so it opens the dataset at any moment.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import av
import pyarrow as pa
import pyarrow.parquet as pq

from recorder import RecorderError
from recorder.lerobot_compat import aggregate_stats, episode_stats, stats_json
from recorder.schema import DEFAULT_KEYS

__all__ = ["DATA_DIR", "EPISODES_JSONL", "LOCK_FILE", "META_DIR", "STAGING", "Footers", "RecorderError", "blank",
           "check_compatible", "check_dataset", "copy_atomic", "load_info", "pack_path", "packs", "parquet",
           "read_episode_metadata", "recover", "seal", "video_frame_count", "write_atomic"]

STAGING = ".cdpr_staging"  # the writer's lerobot dataset, inside the root it publishes into
LOCK_FILE = ".cdpr_lock"  # the recorder's lock on a root (recorder.lock); holds the holder's pid
EPISODES_JSONL = "meta/cdpr_episodes.jsonl"  # the session's notes per episode (one JSON line each)
DATA_DIR, META_DIR = "data", "meta/episodes"
_PACK = re.compile(r"chunk-(\d+)/file-(\d+)(?:\.t(\d+))?\.parquet$")

Footers = dict[Path, pq.ParquetFile]  # parsed parquet footers, each file's read once (10,000 row groups: 0.2 s)


def video_frame_count(path: Path) -> int:
    """Number of frames in the first video stream of an mp4, decoded and counted."""
    with av.open(str(path)) as container:
        return sum(1 for _ in container.decode(video=0))


def read_episode_metadata(root: str | Path) -> list[dict]:
    """Per-episode session notes (one dict per saved episode, by episode_index) of a dataset this recorder wrote."""
    path = Path(root) / EPISODES_JSONL
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _json(path: Path, root: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except ValueError as exc:
        raise RecorderError(f"{path}: not valid JSON ({exc}); nothing was changed") from None
    if not isinstance(data, dict):
        raise RecorderError(f"{path}: not a JSON object; nothing was changed")
    return data


def load_info(root: Path) -> dict:
    """meta/info.json of the dataset at root; RecorderError naming the file when it is missing or damaged."""
    if root.exists() and not root.is_dir():
        raise RecorderError(f"{root}: is a file, not a dataset folder")
    path = root / "meta/info.json"
    if not path.is_file():
        raise RecorderError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    info = _json(path, root)
    for key in ("total_episodes", "total_frames", "fps", "features"):
        if key not in info:
            raise RecorderError(f"{path}: has no {key!r}; nothing was changed")
    return info


def blank(root: Path) -> bool:
    """Whether root holds nothing of value: nothing but the recorder's own staging and lock, or a dataset
    skeleton without episodes (a session that stopped before its first episode)."""
    names = {p.name for p in root.iterdir()} - {STAGING, LOCK_FILE}
    if not names:
        return True
    if names != {"meta"} or {p.name for p in (root / "meta").iterdir()} - {"info.json"}:
        return False
    try:
        return int(json.loads((root / "meta/info.json").read_text())["total_episodes"]) == 0
    except (OSError, ValueError, KeyError, TypeError):
        return False


def write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def copy_atomic(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def pack_path(directory: str, chunk: int, file: int, episode: int | None = None) -> str:
    tail = "" if episode is None else f".t{episode:06d}"
    return f"{directory}/chunk-{chunk:03d}/file-{file:03d}{tail}.parquet"


def packs(root: Path, directory: str) -> dict[tuple[int, int], list[tuple[int | None, Path]]]:
    """{(chunk, file): [(tail episode or None for the pack file, path), ...] sorted} of a data or meta dir."""
    out: dict[tuple[int, int], list] = {}
    for p in sorted((root / directory).glob("chunk-*/file-*.parquet")):
        m = _PACK.search(p.as_posix())
        if m:
            out.setdefault((int(m[1]), int(m[2])), []).append((None if m[3] is None else int(m[3]), p))
    return out


def parquet(path: Path, footers: Footers) -> pq.ParquetFile:
    if path not in footers:
        try:
            footers[path] = pq.ParquetFile(path)
        except (OSError, pa.ArrowException) as exc:
            raise RecorderError(f"{path}: unreadable parquet ({exc}); nothing was changed") from None
    return footers[path]


def _rows(path: Path, footers: Footers) -> int:
    return parquet(path, footers).metadata.num_rows


def _episode_column(path: Path, footers: Footers, group: int) -> list[int]:
    """episode_index of one row group (-1: the last) of a data or metadata file."""
    f = parquet(path, footers)
    return f.read_row_group(group % f.num_row_groups, columns=["episode_index"]).column(0).to_pylist()


def _episode_table(root: Path, footers: Footers) -> pa.Table:
    """The bookkeeping columns of every episode-metadata row (packs and per-episode files, in path order)."""
    cols = ["episode_index", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
            "dataset_to_index"]
    tables = [parquet(p, footers).read(columns=cols) for files in packs(root, META_DIR).values() for _, p in files]
    return pa.concat_tables(tables) if tables else pa.table({c: pa.array([], pa.int64()) for c in cols})


def check_dataset(root: str | Path, footers: Footers | None = None) -> dict:
    """Check that data files, episode metadata, tasks and info.json agree (reads footers and bookkeeping columns
    only); returns info. Raises RecorderError naming the first damage found: a missing or unreadable file,
    episodes missing from the metadata, or data files holding fewer rows than their episodes. footers: a cache
    to fill."""
    root = Path(root)
    footers = {} if footers is None else footers
    info = load_info(root)
    total, frames = int(info["total_episodes"]), int(info["total_frames"])
    if (root / "meta/stats.json").exists():
        _json(root / "meta/stats.json", root)
    if total == 0:
        return info
    if not (root / "meta/tasks.parquet").is_file():
        raise RecorderError(f"{root}: meta/tasks.parquet is missing (the task of every episode); nothing was changed")
    parquet(root / "meta/tasks.parquet", footers)
    meta_packs = packs(root, META_DIR)
    for (c, f), files in meta_packs.items():
        for _, p in files:
            parquet(p, footers)
        if f > 0 and (c, f - 1) not in meta_packs and min(meta_packs) < (c, f):
            raise RecorderError(f"{root}: {pack_path(META_DIR, c, f - 1)} is missing (episode metadata of the "
                                f"episodes before those in {pack_path(META_DIR, c, f)}); nothing was changed")
    eps = _episode_table(root, footers).to_pydict()
    seen = list(dict.fromkeys(eps["episode_index"]))[:total]
    if seen != list(range(total)):
        first = next((i for i, e in enumerate(seen) if e != i), len(seen))
        raise RecorderError(f"{root}: meta/episodes holds {len(seen)} of the {total} episodes info.json counts "
                            f"(episode {first} is missing); nothing was changed")
    if eps["dataset_to_index"][total - 1] != frames:
        raise RecorderError(f"{root}: meta/episodes ends at frame {eps['dataset_to_index'][total - 1]}, info.json "
                            f"counts {frames} frames; nothing was changed")
    need: dict[tuple[int, int], list[int]] = {}
    for i in range(total):
        need.setdefault((eps["data/chunk_index"][i], eps["data/file_index"][i]), []).append(i)
    data_packs = packs(root, DATA_DIR)
    for (c, f), episodes in need.items():
        files = data_packs.get((c, f), [])
        span = f"episodes {episodes[0]}-{episodes[-1]}" if len(episodes) > 1 else f"episode {episodes[0]}"
        if not files:
            raise RecorderError(f"{root}: {pack_path(DATA_DIR, c, f)} is missing ({span} of {total} are in it); "
                                f"nothing was changed")
        have = sum(_rows(p, footers) for _, p in files)
        want = sum(eps["length"][i] for i in episodes)
        if have < want:
            raise RecorderError(f"{root}: {pack_path(DATA_DIR, c, f)} holds {have} rows, {span} need {want}; "
                                f"nothing was changed")
    for key, ft in info["features"].items():
        if ft["dtype"] == "video" and not any((root / "videos" / key).glob("chunk-*/file-*.mp4")):
            raise RecorderError(f"{root}: videos/{key} is missing; nothing was changed")
    return info


def seal(root: Path, directory: str, chunk: int, file: int, files: list[tuple[int | None, Path]]) -> None:
    """Replace a pack's per-episode files by one closed pack file (one row group per episode, as lerobot writes)."""
    tables = [pq.read_table(p) for _, p in files]
    dst = root / pack_path(directory, chunk, file)
    tmp = dst.with_name(dst.name + ".tmp")
    with pq.ParquetWriter(tmp, schema=tables[0].schema, compression="snappy", use_dictionary=True) as w:
        for t in tables:
            w.write_table(t.select(tables[0].schema.names))
    os.replace(tmp, dst)
    for episode, p in files:
        if episode is not None:
            p.unlink()


def _rebuild_stats(root: Path, total: int) -> None:
    """meta/stats.json from the per-episode stats lerobot keeps in meta/episodes (aggregated as lerobot does)."""
    per_episode: dict[int, dict] = {}
    for files in packs(root, META_DIR).values():
        for _, p in files:
            table = pq.read_table(p)
            for e, stats in zip(table.column("episode_index").to_pylist(), episode_stats(table), strict=True):
                if e < total:
                    per_episode.setdefault(int(e), stats)
    write_atomic(root / "meta/stats.json", stats_json(aggregate_stats([per_episode[e] for e in range(total)])))


def recover(root: str | Path, footers: Footers | None = None) -> int:
    """Bring a dataset left by a killed recorder back to its last committed episode, deleting no row of any
    committed episode: check it (`check_dataset`; a damaged dataset is refused untouched), drop the staging copy,
    per-episode files and notes of the uncommitted episode, seal packs a killed session left as per-episode
    files, and rebuild a missing meta/stats.json from the episodes' own stats. Returns total_episodes. The caller
    holds the root's lock (recorder.lock). footers: a cache to fill (files rewritten here are left out of it)."""
    root = Path(root)
    footers = {} if footers is None else footers
    info = check_dataset(root, footers)
    total = int(info["total_episodes"])
    shutil.rmtree(root / STAGING, ignore_errors=True)
    for p in [*root.glob("meta/*.tmp"), *root.glob("*/chunk-*/*.tmp"), *root.glob("meta/episodes/*/*.tmp"),
              *root.glob("videos/*/*/*.tmp")]:
        p.unlink()
    for directory in (DATA_DIR, META_DIR):
        found = packs(root, directory)
        if not found:
            continue
        (c, f), files = max(found.items())  # only the last pack can hold uncommitted rows or per-episode files
        keep, stored = [], -1  # stored: the last episode in the pack's first file
        for episode, p in files:
            if episode is None:  # episodes are ascending in a file: its first and last row groups bound them
                if _episode_column(p, footers, 0)[0] >= total:
                    p.unlink()  # the pack's first file, holding only the uncommitted episode
                    continue
                stored = _episode_column(p, footers, -1)[-1]
            elif episode >= total or episode <= stored:
                p.unlink()  # the uncommitted episode's own file, or a duplicate left by a kill while sealing
                continue
            keep.append((episode, p))
        if any(e is not None for e, _ in keep):
            seal(root, directory, c, f, keep)
            footers.pop(root / pack_path(directory, c, f), None)
    notes = root / EPISODES_JSONL
    if notes.exists():  # notes past the commit: trim (count lines, no parsing)
        lines = notes.read_bytes().splitlines(keepends=True)
        if len(lines) > total:
            write_atomic(notes, b"".join(lines[:total]))
    if total and not (root / "meta/stats.json").exists():
        _rebuild_stats(root, total)
    return total


def check_compatible(info: dict, fps: int, features: dict, root: Path) -> None:
    """Raise RecorderError naming the field when an existing dataset's fps/features differ from a session's."""
    if int(info["fps"]) != int(fps):
        raise RecorderError(f"{root}: fps is {info['fps']} in the dataset, {fps} in this session")
    have = {k: v for k, v in info["features"].items() if k not in DEFAULT_KEYS}
    if set(have) != set(features):
        diff = sorted(set(have) ^ set(features))
        raise RecorderError(f"{root}: features differ from this session's: {', '.join(diff)}")
    for key, ft in features.items():
        old = have[key]
        if old["dtype"] != ft["dtype"] or list(old["shape"]) != list(ft["shape"]) or old["names"] != ft["names"]:
            raise RecorderError(f"{root}: feature {key!r} differs (dtype/shape/names) from this session's")
