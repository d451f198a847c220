"""Crash-safe, non-blocking LeRobot v3.0 dataset writer with a flat per-episode cost.

One `LeRobotDataset` stays open for the whole session in a staging directory (`<root>/.cdpr_staging`), so lerobot
itself validates frames, computes and aggregates stats (running, O(1) per episode), encodes video and packs
episodes into shared data / episode-metadata / video files by `data_files_size_in_mb` / `video_files_size_in_mb`
(its metadata buffer is 1: one row per episode). lerobot's open parquet files have no footer until it closes them,
so after each `save_episode` the writer publishes into `<root>` what lerobot opens at any moment:

- the episode's data rows and its episode-metadata row as small closed parquet files that sort right after their
  pack: `data/chunk-C/file-F.parquet` for a pack's first episode, `file-F.tNNNNNN.parquet` for the next ones (the
  same for `meta/episodes`); lerobot globs `*/*.parquet` in path order, so rows stay in episode order;
- when lerobot closes a pack (rotation, or `close()`), its closed file replaces `file-F.parquet` (one atomic rename)
  and the `.t` files, now trailing duplicates, are removed: the layout is then exactly lerobot's;
- video files (lerobot re-muxes the pack's mp4 per episode) are copied in through a rename;
- tasks, stats and `meta/info.json` last, each by an atomic rename: info.json is the commit. Rows and files past
  info.json's totals (a kill mid-publish) are ignored by lerobot and removed by `recover()`.

Every step touches the new episode only (a pack's rename happens once per pack), never the episodes already saved.
A SIGKILL therefore loses at most the episode being recorded, and `recover()` (run by `--resume`) seals the packs a
killed session left open from their per-episode files. `--resume` first checks that data files, episode
metadata and info agree (`check_dataset`) and refuses a damaged dataset with one line, touching nothing.

All lerobot work runs on one background thread fed by a queue, so `add_frame` costs the caller a dict hand-off.
Replay metadata needed for a bit-exact replay lives in per-frame `replay.*` columns (kept by lerobot's
delete/split/merge); the session's other per-episode notes go to `meta/cdpr_episodes.jsonl` (one line each).
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import threading
import time
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cdpr_gym.errors import DatasetError

STAGING = ".cdpr_staging"
EPISODES_JSONL = "meta/cdpr_episodes.jsonl"
DATA_DIR, META_DIR = "data", "meta/episodes"
_PACK = re.compile(r"chunk-(\d+)/file-(\d+)(?:\.t(\d+))?\.parquet$")
_STOP = object()

__all__ = ["EpisodeWriter", "RecorderError", "check_dataset", "read_episode_metadata",
           "recover", "video_frame_count"]


class RecorderError(DatasetError):
    """A dataset could not be written or opened as asked; the message says what and where."""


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


def _load_info(root: Path) -> dict:
    return json.loads((root / "meta/info.json").read_text())


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _copy_atomic(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def _pack_path(directory: str, chunk: int, file: int, episode: int | None = None) -> str:
    tail = "" if episode is None else f".t{episode:06d}"
    return f"{directory}/chunk-{chunk:03d}/file-{file:03d}{tail}.parquet"


def _packs(root: Path, directory: str) -> dict[tuple[int, int], list[tuple[int | None, Path]]]:
    """{(chunk, file): [(tail episode or None for the pack file, path), ...] sorted} of a data or meta dir."""
    out: dict[tuple[int, int], list] = {}
    for p in sorted((root / directory).glob("chunk-*/file-*.parquet")):
        m = _PACK.search(p.as_posix())
        if m:
            out.setdefault((int(m[1]), int(m[2])), []).append((None if m[3] is None else int(m[3]), p))
    return out


Footers = dict[Path, pq.ParquetFile]  # parsed parquet footers, each file's read once (10,000 row groups: 0.2 s)


def _parquet(path: Path, footers: Footers) -> pq.ParquetFile:
    if path not in footers:
        try:
            footers[path] = pq.ParquetFile(path)
        except (OSError, pa.ArrowException) as exc:
            raise RecorderError(f"{path}: unreadable parquet ({exc}); nothing was changed") from None
    return footers[path]


def _rows(path: Path, footers: Footers) -> int:
    return _parquet(path, footers).metadata.num_rows


def _episode_column(path: Path, footers: Footers, group: int) -> list[int]:
    """episode_index of one row group (-1: the last) of a data or metadata file."""
    f = _parquet(path, footers)
    return f.read_row_group(group % f.num_row_groups, columns=["episode_index"]).column(0).to_pylist()


def _episode_table(root: Path, footers: Footers) -> pa.Table:
    """The bookkeeping columns of every episode-metadata row (packs and per-episode files, in path order)."""
    cols = ["episode_index", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
            "dataset_to_index"]
    tables = [_parquet(p, footers).read(columns=cols) for files in _packs(root, META_DIR).values() for _, p in files]
    return pa.concat_tables(tables) if tables else pa.table({c: pa.array([], pa.int64()) for c in cols})


def check_dataset(root: str | Path, footers: Footers | None = None) -> dict:
    """Check that data files, episode metadata and info.json agree (reads footers and bookkeeping columns only);
    returns info. Raises RecorderError naming the first damage found: a missing or unreadable file, episodes
    missing from the metadata, or data files holding fewer rows than their episodes. footers: a cache to fill."""
    root = Path(root)
    footers = {} if footers is None else footers
    if not (root / "meta/info.json").exists():
        raise RecorderError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    info = _load_info(root)
    total, frames = int(info["total_episodes"]), int(info["total_frames"])
    if total == 0:
        return info
    meta_packs = _packs(root, META_DIR)
    for (c, f), files in meta_packs.items():
        for _, p in files:
            _parquet(p, footers)
        if f > 0 and (c, f - 1) not in meta_packs and min(meta_packs) < (c, f):
            raise RecorderError(f"{root}: {_pack_path(META_DIR, c, f - 1)} is missing (episode metadata of the "
                                f"episodes before those in {_pack_path(META_DIR, c, f)}); nothing was changed")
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
    data_packs = _packs(root, DATA_DIR)
    for (c, f), episodes in need.items():
        files = data_packs.get((c, f), [])
        span = f"episodes {episodes[0]}-{episodes[-1]}" if len(episodes) > 1 else f"episode {episodes[0]}"
        if not files:
            raise RecorderError(f"{root}: {_pack_path(DATA_DIR, c, f)} is missing ({span} of {total} are in it); "
                                f"nothing was changed")
        have = sum(_rows(p, footers) for _, p in files)
        want = sum(eps["length"][i] for i in episodes)
        if have < want:
            raise RecorderError(f"{root}: {_pack_path(DATA_DIR, c, f)} holds {have} rows, {span} need {want}; "
                                f"nothing was changed")
    for key, ft in info["features"].items():
        if ft["dtype"] == "video" and not any((root / "videos" / key).glob("chunk-*/file-*.mp4")):
            raise RecorderError(f"{root}: videos/{key} is missing; nothing was changed")
    return info


def _seal(root: Path, directory: str, chunk: int, file: int, files: list[tuple[int | None, Path]]) -> None:
    """Replace a pack's per-episode files by one closed pack file (one row group per episode, as lerobot writes)."""
    tables = [pq.read_table(p) for _, p in files]
    dst = root / _pack_path(directory, chunk, file)
    tmp = dst.with_name(dst.name + ".tmp")
    with pq.ParquetWriter(tmp, schema=tables[0].schema, compression="snappy", use_dictionary=True) as w:
        for t in tables:
            w.write_table(t.select(tables[0].schema.names))
    os.replace(tmp, dst)
    for episode, p in files:
        if episode is not None:
            p.unlink()


def recover(root: str | Path, footers: Footers | None = None) -> int:
    """Bring a dataset left by a killed recorder back to its last committed episode, deleting no row of any
    committed episode: check it (`check_dataset`; a damaged dataset is refused untouched), drop the staging copy,
    per-episode files and notes of the uncommitted episode, and seal packs a killed session left as per-episode
    files. Returns total_episodes. footers: a cache to fill (files rewritten here are left out of it)."""
    root = Path(root)
    footers = {} if footers is None else footers
    info = check_dataset(root, footers)
    total = int(info["total_episodes"])
    shutil.rmtree(root / STAGING, ignore_errors=True)
    for p in [*root.glob("meta/*.tmp"), *root.glob("*/chunk-*/*.tmp"), *root.glob("meta/episodes/*/*.tmp"),
              *root.glob("videos/*/*/*.tmp")]:
        p.unlink()
    for directory in (DATA_DIR, META_DIR):
        packs = _packs(root, directory)
        if not packs:
            continue
        (c, f), files = max(packs.items())  # only the last pack can hold uncommitted rows or per-episode files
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
            _seal(root, directory, c, f, keep)
            footers.pop(root / _pack_path(directory, c, f), None)
    with open(root / EPISODES_JSONL, "a+b") as fh:  # notes past the commit: trim (count lines, no parsing)
        fh.seek(0)
        lines = fh.read().splitlines(keepends=True)
    if len(lines) > total:
        _write_atomic(root / EPISODES_JSONL, b"".join(lines[:total]))
    return total


def check_compatible(info: dict, fps: int, features: dict, root: Path) -> None:
    """Raise RecorderError naming the field when an existing dataset's fps/features differ from a session's."""
    if int(info["fps"]) != int(fps):
        raise RecorderError(f"{root}: fps is {info['fps']} in the dataset, {fps} in this session")
    have = {k: v for k, v in info["features"].items() if k not in
            ("timestamp", "frame_index", "episode_index", "index", "task_index")}
    if set(have) != set(features):
        diff = sorted(set(have) ^ set(features))
        raise RecorderError(f"{root}: features differ from this session's: {', '.join(diff)}")
    for key, ft in features.items():
        old = have[key]
        if old["dtype"] != ft["dtype"] or list(old["shape"]) != list(ft["shape"]) or old["names"] != ft["names"]:
            raise RecorderError(f"{root}: feature {key!r} differs (dtype/shape/names) from this session's")


class EpisodeWriter:
    """Writes episodes into the LeRobot dataset at `root` on a background thread.

    fps: frames per second (int). features: lerobot feature dict (video features as `"video"`). resume: append
    to an existing dataset (checked and recovered first) instead of creating a new one. vcodec: video codec (h264
    costs about half the CPU of lerobot's default AV1 here). max_queue: frames buffered before add_frame blocks.
    data_files_size_in_mb / video_files_size_in_mb: lerobot's pack sizes for a new dataset (None: lerobot's).

        w = EpisodeWriter(root, fps, features); w.add_frame({..., "task": "..."}); w.save_episode(meta)
        w.discard_episode(); w.close()   # close() waits for every queued episode to be published
    """

    def __init__(
        self,
        root: str | Path,
        fps: int,
        features: dict,
        robot_type: str = "cdpr_bimanual_mujoco",
        resume: bool = False,
        repo_id: str = "local/cdpr",
        vcodec: str = "h264",
        max_queue: int = 600,
        data_files_size_in_mb: float | None = None,
        video_files_size_in_mb: float | None = None,
    ) -> None:
        from lerobot.configs.video import RGBEncoderConfig

        av.logging.set_libav_level(av.logging.ERROR)  # lerobot restores FFmpeg's stderr logger: x264 statistics

        self.root = Path(root)
        self.fps = int(fps)
        self.features = features
        self.repo_id = repo_id
        # x264 "veryfast": the files of "medium" at ~20% less CPU, which the loop's rendering needs
        self.rgb_encoder = RGBEncoderConfig(vcodec=vcodec, preset="veryfast" if vcodec == "h264" else None)
        self.video_keys = [k for k, f in features.items() if f["dtype"] == "video"]
        self.staging = self.root / STAGING
        self._create_args = {"robot_type": robot_type, "data_files_size_in_mb": data_files_size_in_mb,
                             "video_files_size_in_mb": video_files_size_in_mb}
        self.start_episodes = 0
        self._footers: Footers = {}
        if resume:
            if not (self.root / "meta/info.json").exists():
                raise RecorderError(f"{self.root}: --resume given but there is no dataset here")
            self.start_episodes = recover(self.root, self._footers)
            if self.start_episodes:
                check_compatible(_load_info(self.root), self.fps, features, self.root)
        elif self.root.exists() and any(p.name != STAGING for p in self.root.iterdir()):
            raise RecorderError(f"{self.root}: exists and is not empty (pass --resume to append)")
        shutil.rmtree(self.staging, ignore_errors=True)  # a recorder killed while creating the dataset
        #: episodes published by this writer: list of (episode_index, length)
        self.saved: list[tuple[int, int]] = []
        self.save_seconds: list[float] = []  # background time per episode from its save request to publication
        self.error: BaseException | None = None
        self._requested = 0
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self._ds = None
        self._frames = 0
        self._packs: dict[str, tuple[int, int] | None] = {DATA_DIR: None, META_DIR: None}
        self._n_tasks = 0
        self._lock = threading.Lock()
        self._opened = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cdpr-episode-writer", daemon=True)
        self._thread.start()
        self._opened.wait()
        self._check()

    # ------------------------------------------------------------------ caller side
    def add_frame(self, frame: dict) -> None:
        """Queue one frame (all features + "task"; arrays must not be reused by the caller afterwards)."""
        self._put(("frame", frame))

    def save_episode(self, metadata: dict | None = None) -> int:
        """Queue the current episode for saving with its session notes; returns its episode index."""
        index = self.start_episodes + self._requested
        self._put(("save", {**(metadata or {}), "episode_index": index, "_t": time.perf_counter()}))
        self._requested += 1
        return index

    def discard_episode(self) -> None:
        """Drop the current episode's frames (re-record)."""
        self._put(("discard", None))

    @property
    def published(self) -> int:
        """Episodes of this session on disk so far."""
        with self._lock:
            return len(self.saved)

    def close(self) -> None:
        """Wait for every queued episode to be published (a half-recorded episode is dropped), seal the open
        packs and clean up."""
        while self._thread.is_alive():
            try:
                self._queue.put((_STOP, None), timeout=0.5)
                break
            except queue.Full:
                pass
        self._thread.join()
        if self.error is None:
            shutil.rmtree(self.staging, ignore_errors=True)
        if self.error is not None:
            raise RecorderError(f"{self.root}: writing failed: {self.error}") from self.error

    def _put(self, item: tuple) -> None:
        while True:
            self._check()
            try:
                self._queue.put(item, timeout=0.5)
                return
            except queue.Full:
                pass

    def _check(self) -> None:
        if self.error is not None:
            raise RecorderError(f"{self.root}: writing failed: {self.error}") from self.error
        if not self._thread.is_alive():
            raise RecorderError(f"{self.root}: writer is closed")

    # ------------------------------------------------------------------ background side
    def _run(self) -> None:
        try:
            try:
                self._ds = self._open()
            finally:
                self._opened.set()
            while True:
                kind, item = self._queue.get()
                if kind is _STOP:
                    break
                if kind == "frame":
                    self._ds.add_frame(item)
                    self._frames += 1
                elif kind == "discard":
                    if self._frames:
                        self._ds.clear_episode_buffer()
                    self._frames = 0
                elif kind == "save":
                    self._save(item)
        except BaseException as exc:  # surfaced to the caller on its next call
            self.error = exc
        finally:
            try:
                if self._ds is not None:
                    if self._frames:
                        self._ds.clear_episode_buffer()
                    self._ds.finalize()
                    if self.error is None:
                        for directory, pack in self._packs.items():
                            if pack is not None:
                                self._seal(directory, pack)
            except BaseException as exc:
                self.error = self.error or exc
            self._ds = None

    def _open(self):
        """lerobot's dataset in the staging directory: created, or resumed from a mirror of the dataset's info,
        stats, tasks and last episode-metadata row (lerobot's resume reads only meta/, and starts new files)."""
        import datasets
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        # streaming h264 with a queue that never fills (never drops a frame); pyav: this dataset is never decoded
        video = {"rgb_encoder": self.rgb_encoder, "video_backend": "pyav"}
        stream = {"streaming_encoding": bool(self.video_keys), "encoder_queue_maxsize": 100_000, "encoder_threads": 1}
        if self.start_episodes == 0:
            sizes = {k: v for k, v in self._create_args.items() if k.endswith("_mb") and v is not None}
            ds = LeRobotDataset.create(self.repo_id, self.fps, self.features, root=self.staging,
                                       robot_type=self._create_args["robot_type"],
                                       use_videos=bool(self.video_keys), metadata_buffer_size=1,
                                       **sizes, **video, **stream)
            self._commit()
        else:
            self._mirror_meta()
            ds = LeRobotDataset.resume(self.repo_id, root=self.staging, **video, **stream)
            ds.meta._metadata_buffer_size = 1  # resume() takes no buffer size: one row per episode, flushed
            self._n_tasks = len(ds.meta.tasks)
        datasets.disable_progress_bars()  # lerobot's loader re-enables them; "Map" bars would break the record bar
        return ds

    def _mirror_meta(self) -> None:
        """Staging copy of info/stats/tasks and a one-row episodes file holding the dataset's last episode."""
        s, r = self.staging, self.root
        (s / "meta").mkdir(parents=True)
        for rel in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet"):
            if (r / rel).exists():
                shutil.copyfile(r / rel, s / rel)
        packs = _packs(r, META_DIR)
        (c, f), files = max(packs.items())
        last = _parquet(files[-1][1], self._footers)
        group = last.read_row_group(last.num_row_groups - 1)
        row = group.slice(group.num_rows - 1)
        dst = s / _pack_path(META_DIR, c, f)
        dst.parent.mkdir(parents=True)
        pq.write_table(row, dst)
        self._footers.clear()

    def _save(self, meta: dict) -> None:
        t_request = meta.pop("_t")
        index = meta["episode_index"]
        ds, length = self._ds, self._frames
        if length == 0:
            raise RecorderError(f"episode {index}: save requested with no frames")
        if ds.meta.total_episodes != index:
            raise RecorderError(f"episode {index}: the staging dataset is at episode {ds.meta.total_episodes}")
        ds.save_episode()
        self._frames = 0
        row = ds.meta.latest_episode
        if int(row["episode_index"][0]) != index or int(row["length"][0]) != length:
            raise RecorderError(f"episode {index}: metadata says episode {row['episode_index'][0]} of "
                                f"{row['length'][0]} frames, {length} were recorded")
        for key in self.video_keys:
            span = round((row[f"videos/{key}/to_timestamp"][0] - row[f"videos/{key}/from_timestamp"][0]) * self.fps)
            if span != length:
                raise RecorderError(f"episode {index}: {key} spans {span} video frames for {length} data frames")
        self._publish(index, meta)
        with self._lock:
            self.saved.append((index, length))
            self.save_seconds.append(time.perf_counter() - t_request)

    def _publish(self, index: int, meta: dict) -> None:
        """Put the saved episode into the dataset: its data and metadata rows, videos, tasks, stats, info last."""
        ds, r = self._ds, self.root
        latest = ds.writer._latest_episode  # the episode's rows as lerobot wrote them into its open pack
        row = ds.meta.latest_episode
        data_pack = (int(latest["data/chunk_index"]), int(latest["data/file_index"]))
        meta_pack = (int(row["meta/episodes/chunk_index"][0]), int(row["meta/episodes/file_index"][0]))
        self._write_tail(DATA_DIR, data_pack, index, self._data_table(latest))
        self._write_tail(META_DIR, meta_pack, index, self._meta_table(row))
        for key in self.video_keys:
            rel = ds.meta.video_path.format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"][0],
                                            file_index=row[f"videos/{key}/file_index"][0])
            _copy_atomic(self.staging / rel, r / rel)
        if len(ds.meta.tasks) != self._n_tasks:
            _copy_atomic(self.staging / "meta/tasks.parquet", r / "meta/tasks.parquet")
            self._n_tasks = len(ds.meta.tasks)
        with open(r / EPISODES_JSONL, "a") as f:
            f.write(json.dumps(meta) + "\n")
        _copy_atomic(self.staging / "meta/stats.json", r / "meta/stats.json")
        self._commit()

    def _commit(self) -> None:
        _copy_atomic(self.staging / "meta/info.json", self.root / "meta/info.json")

    def _write_tail(self, directory: str, pack: tuple[int, int], index: int, table: pa.Table) -> None:
        """The episode's rows as their own closed file after its pack; seal the previous pack when lerobot has
        moved on to a new one (so it has closed the previous one)."""
        previous = self._packs[directory]
        if previous is not None and previous != pack:
            self._seal(directory, previous)
        first = previous != pack
        self._packs[directory] = pack
        dst = self.root / _pack_path(directory, *pack, None if first else index)
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(dst.name + ".tmp")
        pq.write_table(table, tmp, compression="snappy", use_dictionary=True)
        os.replace(tmp, dst)

    def _seal(self, directory: str, pack: tuple[int, int]) -> None:
        """lerobot's closed pack file replaces the pack's first per-episode file; the others (trailing duplicates
        from then on) are removed."""
        rel = _pack_path(directory, *pack)
        os.replace(self.staging / rel, self.root / rel)
        for episode, p in _packs(self.root, directory).get(pack, []):
            if episode is not None:
                p.unlink()

    def _data_table(self, latest: dict) -> pa.Table:
        """The episode's data rows in lerobot's schema (images embedded by lerobot's own conversion)."""
        import datasets
        from lerobot.datasets.feature_utils import get_hf_features_from_features
        from lerobot.datasets.io_utils import embed_images

        hf_features = get_hf_features_from_features(self._ds.meta.features)
        if self._ds.meta.image_keys:
            ep = datasets.Dataset.from_dict({k: latest[k] for k in hf_features}, features=hf_features, split="train")
            return embed_images(ep).with_format("arrow")[:]
        schema = hf_features.arrow_schema
        cols = []
        for field in schema:
            v = np.asarray(latest[field.name])
            cols.append(pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), v.shape[1]) if v.ndim == 2
                        else pa.array(v))
        return pa.Table.from_arrays(cols, names=schema.names).cast(schema)

    def _meta_table(self, row: dict) -> pa.Table:
        """The episode's metadata row as lerobot's buffered writer builds it."""
        cols = {}
        for key, value in row.items():
            v = value[0] if isinstance(value, list) else value
            cols[key] = [v.tolist() if isinstance(v, np.ndarray) else v]
        table = pa.Table.from_pydict(cols)
        writer = self._ds.meta._pq_writer
        return table.select(writer.schema.names) if writer is not None else table
