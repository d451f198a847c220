"""Crash-safe, non-blocking LeRobot v3.0 dataset writer with a flat per-episode cost.

One `LeRobotDataset` stays open for the whole session in a staging directory (`<root>/.cdpr_staging`), so lerobot
itself validates frames, computes and aggregates stats (running, O(1) per episode), encodes video and packs
episodes into shared data / episode-metadata / video files by `data_files_size_in_mb` / `video_files_size_in_mb`
(its metadata buffer is 1: one row per episode). lerobot's open parquet files have no footer until it closes them,
so after each `save_episode` the writer publishes into `<root>` what lerobot opens at any moment (recorder.files):

- the episode's data rows and its episode-metadata row as small closed parquet files that sort right after their
  pack (`file-F.parquet` for a pack's first episode, `file-F.tNNNNNN.parquet` for the next ones);
- when lerobot closes a pack (rotation, or `close()`), its closed file replaces `file-F.parquet` (one atomic rename)
  and the `.t` files, now trailing duplicates, are removed: the layout is then exactly lerobot's;
- video files (lerobot re-muxes the pack's mp4 per episode) are copied in through a rename;
- tasks, stats and `meta/info.json` last, each by an atomic rename: info.json is the commit.

Every step touches the new episode only (a pack's rename happens once per pack), never the episodes already saved.
A SIGKILL therefore loses at most the episode being recorded, and `recover()` (run by `resume=True`) seals the
packs a killed session left open. The writer holds the root's lock (recorder.lock) from start to close, so a second
writer on the same root is refused before it touches anything.

All lerobot work runs on one background thread fed by a queue, so `add_frame` costs the caller a dict hand-off.
The session's per-episode notes go to `meta/cdpr_episodes.jsonl` (one line each); the facts that must survive
lerobot's tools are per-frame columns (recorder.schema).
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import threading
import time
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from recorder import RecorderError
from recorder.files import (
    DATA_DIR,
    EPISODES_JSONL,
    META_DIR,
    STAGING,
    Footers,
    blank,
    check_compatible,
    copy_atomic,
    load_info,
    pack_path,
    packs,
    parquet,
    recover,
)
from recorder.lerobot_compat import (
    check_version,
    episode_buffer,
    hf_features,
    rgb_encoder,
    set_metadata_buffer_size,
)
from recorder.lock import RootLock
from recorder.schema import OPTIONAL_FACTS, REPO_ID, ROBOT_TYPE

__all__ = ["EpisodeWriter"]

_STOP = object()


def _session_features(root: Path, features: dict, resume: bool) -> dict:
    """The features a session writes: its own, less the optional fact columns an existing dataset lacks."""
    if not resume or not (root / "meta/info.json").exists():
        return features
    have = load_info(root)["features"]
    return {k: v for k, v in features.items() if k in have or k not in OPTIONAL_FACTS}


class EpisodeWriter:
    """Writes episodes into the LeRobot dataset at `root` on a background thread.

    fps: frames per second (int). features: lerobot feature dict (video features as `"video"`; `features` after
    construction: the ones written, see OPTIONAL_FACTS). resume: append to an existing dataset (checked and
    recovered first) instead of creating a new one. lock: the root's RootLock when the caller took it already
    (else the writer takes one); released by close(). exists_hint: the end of the refusal of a non-empty root.
    vcodec: video codec (h264 costs about half the CPU of lerobot's default AV1 here). max_queue: frames buffered
    before add_frame blocks. data_files_size_in_mb / video_files_size_in_mb: lerobot's pack sizes for a new
    dataset (None: lerobot's).

        w = EpisodeWriter(root, fps, features); w.add_frame({..., "task": "..."}); w.save_episode(meta)
        w.discard_episode(); w.close()   # close() waits for every queued episode to be published
    """

    def __init__(
        self,
        root: str | Path,
        fps: int,
        features: dict,
        robot_type: str = ROBOT_TYPE,
        resume: bool = False,
        repo_id: str = REPO_ID,
        vcodec: str = "h264",
        max_queue: int = 600,
        data_files_size_in_mb: float | None = None,
        video_files_size_in_mb: float | None = None,
        lock: RootLock | None = None,
        exists_hint: str = "pass --resume to append",
    ) -> None:
        check_version()
        av.logging.set_libav_level(av.logging.ERROR)  # lerobot restores FFmpeg's stderr logger: x264 statistics
        self.root = Path(root)
        self.fps = int(fps)
        self.repo_id = repo_id
        for key, ft in features.items():
            if ft["dtype"] == "image":  # lerobot deletes the staged PNGs before the writer could publish them
                raise RecorderError(f"{key}: the recorder writes cameras as video, not dtype 'image'")
        # x264 "veryfast": the files of "medium" at ~20% less CPU, which the loop's rendering needs
        self.rgb_encoder = rgb_encoder(vcodec, "veryfast" if vcodec == "h264" else None)
        self.staging = self.root / STAGING
        self._create_args = {"robot_type": robot_type, "data_files_size_in_mb": data_files_size_in_mb,
                             "video_files_size_in_mb": video_files_size_in_mb}
        self.start_episodes = 0
        self._footers: Footers = {}
        self._own_lock = lock is None
        self._lock_root = RootLock(self.root) if lock is None else lock
        try:
            self.features = _session_features(self.root, features, resume)
            if resume:
                if not (self.root / "meta/info.json").exists():
                    raise RecorderError(f"{self.root}: --resume given but there is no dataset here")
                self.start_episodes = recover(self.root, self._footers)
                if self.start_episodes:
                    check_compatible(load_info(self.root), self.fps, self.features, self.root)
            elif not blank(self.root):
                raise RecorderError(f"{self.root}: exists and is not empty ({exists_hint})")
            shutil.rmtree(self.staging, ignore_errors=True)  # a recorder killed while creating the dataset
        except BaseException:
            self._release(failed=True)
            raise
        self.video_keys = [k for k, f in self.features.items() if f["dtype"] == "video"]
        #: episodes published by this writer: list of (episode_index, length)
        self.saved: list[tuple[int, int]] = []
        self.save_seconds: list[float] = []  # background time per episode from its save request to publication
        self.error: BaseException | None = None
        self._requested = 0
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self._ds = None
        self._frames = 0
        self._packs: dict[str, tuple[int, int] | None] = {DATA_DIR: None, META_DIR: None}
        self._meta_schema: pa.Schema | None = None  # the first published metadata row's: later rows follow it
        self._n_tasks = 0
        self._lock = threading.Lock()
        self._opened = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cdpr-episode-writer", daemon=True)
        self._thread.start()
        self._opened.wait()
        try:
            self._check()
        except BaseException:
            self._thread.join()
            self._release(failed=True)
            raise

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
        packs, clean up and give the root's lock back."""
        while self._thread.is_alive():
            try:
                self._queue.put((_STOP, None), timeout=0.5)
                break
            except queue.Full:
                pass
        self._thread.join()
        self._release(failed=False)
        if self.error is not None:
            raise RecorderError(f"{self.root}: writing failed: {self.error}") from self.error

    def _release(self, failed: bool) -> None:
        """Remove the staging copy (never needed again: what it held is published, or recover() rebuilds it from
        the root) and release a lock this writer took."""
        shutil.rmtree(self.staging, ignore_errors=True)
        if self._own_lock:
            self._lock_root.release(remove_if_empty=failed)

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
            set_metadata_buffer_size(ds, 1)  # one row per episode, flushed
            self._n_tasks = len(ds.meta.tasks)
        datasets.disable_progress_bars()  # lerobot's loader re-enables them; "Map" bars would break the record bar
        return ds

    def _mirror_meta(self) -> None:
        """Staging copy of info/stats/tasks and a one-row episodes file holding the dataset's last episode."""
        s, r = self.staging, self.root
        (s / "meta").mkdir(parents=True)
        for rel in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet"):
            shutil.copyfile(r / rel, s / rel)  # recover() checked them (and rebuilt a missing stats.json)
        (c, f), files = max(packs(r, META_DIR).items())
        last = parquet(files[-1][1], self._footers)
        group = last.read_row_group(last.num_row_groups - 1)
        row = group.slice(group.num_rows - 1)
        dst = s / pack_path(META_DIR, c, f)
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
        rows = episode_buffer(ds)  # save_episode() turns this dict into the episode's rows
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
        self._publish(index, rows, row, meta)
        with self._lock:
            self.saved.append((index, length))
            self.save_seconds.append(time.perf_counter() - t_request)

    def _publish(self, index: int, rows: dict, row: dict, meta: dict) -> None:
        """Put the saved episode into the dataset: its data and metadata rows, videos, tasks, stats, info last."""
        ds, r = self._ds, self.root
        data_pack = (int(row["data/chunk_index"][0]), int(row["data/file_index"][0]))
        meta_pack = (int(row["meta/episodes/chunk_index"][0]), int(row["meta/episodes/file_index"][0]))
        self._write_tail(DATA_DIR, data_pack, index, self._data_table(rows))
        self._write_tail(META_DIR, meta_pack, index, self._meta_table(row))
        for key in self.video_keys:
            rel = ds.meta.video_path.format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"][0],
                                            file_index=row[f"videos/{key}/file_index"][0])
            copy_atomic(self.staging / rel, r / rel)
        if len(ds.meta.tasks) != self._n_tasks:
            copy_atomic(self.staging / "meta/tasks.parquet", r / "meta/tasks.parquet")
            self._n_tasks = len(ds.meta.tasks)
        with open(r / EPISODES_JSONL, "a") as f:
            f.write(json.dumps(meta) + "\n")
        copy_atomic(self.staging / "meta/stats.json", r / "meta/stats.json")
        self._commit()

    def _commit(self) -> None:
        copy_atomic(self.staging / "meta/info.json", self.root / "meta/info.json")

    def _write_tail(self, directory: str, pack: tuple[int, int], index: int, table: pa.Table) -> None:
        """The episode's rows as their own closed file after its pack; seal the previous pack when lerobot has
        moved on to a new one (so it has closed the previous one)."""
        previous = self._packs[directory]
        if previous is not None and previous != pack:
            self._seal(directory, previous)
        first = previous != pack
        self._packs[directory] = pack
        dst = self.root / pack_path(directory, *pack, None if first else index)
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(dst.name + ".tmp")
        pq.write_table(table, tmp, compression="snappy", use_dictionary=True)
        os.replace(tmp, dst)

    def _seal(self, directory: str, pack: tuple[int, int]) -> None:
        """lerobot's closed pack file replaces the pack's first per-episode file; the others (trailing duplicates
        from then on) are removed."""
        rel = pack_path(directory, *pack)
        os.replace(self.staging / rel, self.root / rel)
        for episode, p in packs(self.root, directory).get(pack, []):
            if episode is not None:
                p.unlink()

    def _data_table(self, rows: dict) -> pa.Table:
        """The episode's data rows in lerobot's schema."""
        schema = hf_features(self._ds.meta.features).arrow_schema
        cols = []
        for field in schema:
            v = np.asarray(rows[field.name])
            cols.append(pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), v.shape[1]) if v.ndim == 2
                        else pa.array(v))
        return pa.Table.from_arrays(cols, names=schema.names).cast(schema)

    def _meta_table(self, row: dict) -> pa.Table:
        """The episode's metadata row as lerobot's buffered writer builds it (its columns in the order of the
        session's first row, as lerobot's metadata ParquetWriter keeps them)."""
        cols = {}
        for key, value in row.items():
            v = value[0] if isinstance(value, list) else value
            cols[key] = [v.tolist() if isinstance(v, np.ndarray) else v]
        table = pa.Table.from_pydict(cols)
        if self._meta_schema is None:
            self._meta_schema = table.schema
        return table.select(self._meta_schema.names)
