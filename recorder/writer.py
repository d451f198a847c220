"""Crash-safe, non-blocking LeRobot v3.0 dataset writer.

Every episode is written by lerobot itself (`LeRobotDataset.create/resume → add_frame → save_episode →
finalize`) into a staging copy of the dataset's metadata (`<root>/.cdpr_staging`); once lerobot has closed
its parquet and mp4 files and the video frame counts equal the episode length, the new files are moved into
`<root>` and `meta/info.json` is replaced last (atomic rename). So `<root>` only ever holds closed files of
whole episodes: a SIGKILL at any time leaves a dataset lerobot opens with every episode published before it.
Each episode gets its own data / episode-metadata / mp4 files (what lerobot's `resume()` does).

All lerobot work runs on one background thread fed by a queue, so `add_frame` costs the caller a dict
hand-off and the next episode records while the previous one finishes encoding. Per-episode replay metadata
goes to `<root>/meta/cdpr_episodes.jsonl`, one JSON object per line, written before info.json.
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
import pandas as pd

from cdpr_gym.errors import DatasetError

STAGING = ".cdpr_staging"
EPISODES_JSONL = "meta/cdpr_episodes.jsonl"
_META_FILES = ("meta/tasks.parquet", "meta/stats.json", "meta/info.json")  # info.json last: it commits
_STOP = object()

__all__ = ["EpisodeWriter", "RecorderError", "read_episode_metadata", "recover", "video_frame_count"]


class RecorderError(DatasetError):
    """A dataset could not be written or opened as asked; the message says what and where."""


def video_frame_count(path: Path) -> int:
    """Number of frames in the first video stream of an mp4, decoded and counted."""
    with av.open(str(path)) as container:
        return sum(1 for _ in container.decode(video=0))


def read_episode_metadata(root: str | Path) -> list[dict]:
    """Per-episode replay metadata (one dict per saved episode, by episode_index) of a dataset."""
    path = Path(root) / EPISODES_JSONL
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _load_info(root: Path) -> dict:
    return json.loads((root / "meta/info.json").read_text())


def _episode_files(root: Path) -> list[Path]:
    """Episode metadata parquet files of a dataset (relative paths)."""
    return sorted(p.relative_to(root) for p in (root / "meta/episodes").glob("chunk-*/file-*.parquet"))


def recover(root: str | Path) -> int:
    """Bring a dataset left by a killed recorder back to its last published episode: drop the staging copy,
    files of a half-published episode and metadata lines past `total_episodes`. Returns total_episodes."""
    root = Path(root)
    if not (root / "meta/info.json").exists():
        raise RecorderError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    shutil.rmtree(root / STAGING, ignore_errors=True)
    info = _load_info(root)
    total = int(info["total_episodes"])
    keep_data, keep_videos, keep_meta = set(), set(), set()
    if total > 0:
        eps = pd.concat([pd.read_parquet(root / p) for p in _episode_files(root)], ignore_index=True)
        eps = eps[eps["episode_index"] < total]
        for _, row in eps.iterrows():
            keep_data.add(info["data_path"].format(chunk_index=row["data/chunk_index"],
                                                   file_index=row["data/file_index"]))
            keep_meta.add(f"meta/episodes/chunk-{row['meta/episodes/chunk_index']:03d}/"
                          f"file-{row['meta/episodes/file_index']:03d}.parquet")
            for key, ft in info["features"].items():
                if ft["dtype"] == "video":
                    keep_videos.add(info["video_path"].format(
                        video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                        file_index=row[f"videos/{key}/file_index"]))
    for p in [*root.glob("meta/*.tmp"), *root.glob("meta/episodes/*/*.tmp")]:
        p.unlink()
    for pattern, keep in (("data/*/*.parquet", keep_data), ("videos/*/*/*.mp4", keep_videos),
                          ("meta/episodes/*/*.parquet", keep_meta)):
        for p in root.glob(pattern):
            if str(p.relative_to(root)) not in keep:
                p.unlink()
    lines = read_episode_metadata(root)
    if len(lines) != total:
        kept = [m for m in lines if m["episode_index"] < total]
        _write_text_atomic(root / EPISODES_JSONL, "".join(json.dumps(m) + "\n" for m in kept))
    return total


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _copy_atomic(src: Path, dst: Path) -> None:
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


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
    to an existing dataset (recovered first) instead of creating a new one. vcodec: video codec (h264 costs
    about half the CPU of lerobot's default AV1 here). max_queue: frames buffered before add_frame blocks.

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
    ) -> None:
        from lerobot.configs.video import RGBEncoderConfig

        av.logging.set_libav_level(av.logging.ERROR)  # lerobot restores FFmpeg's stderr logger: x264 statistics

        self.root = Path(root)
        self.fps = int(fps)
        self.features = features
        self.robot_type = robot_type
        self.repo_id = repo_id
        # x264 "veryfast": the files of "medium" at ~20% less CPU, which the loop's rendering needs
        self.rgb_encoder = RGBEncoderConfig(vcodec=vcodec, preset="veryfast" if vcodec == "h264" else None)
        self.video_keys = [k for k, f in features.items() if f["dtype"] == "video"]
        self.staging = self.root / STAGING
        if resume:
            if not (self.root / "meta/info.json").exists():
                raise RecorderError(f"{self.root}: --resume given but there is no dataset here")
            self.start_episodes = recover(self.root)
            if self.start_episodes == 0:  # nothing was saved (killed before the first episode): start afresh
                shutil.rmtree(self.root / "meta")
                self._create()
            else:
                check_compatible(_load_info(self.root), self.fps, features, self.root)
                self._mirror_meta()
        else:
            if self.root.exists() and any(p.name != STAGING for p in self.root.iterdir()):
                raise RecorderError(f"{self.root}: exists and is not empty (pass --resume to append)")
            shutil.rmtree(self.staging, ignore_errors=True)  # a recorder killed while creating the dataset
            self.start_episodes = 0
            self._create()
        #: episodes published by this writer: list of (episode_index, length)
        self.saved: list[tuple[int, int]] = []
        self.save_seconds: list[float] = []  # background time per episode from its save request to publication
        self.error: BaseException | None = None
        self._requested = 0
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self._ds = None
        self._frames = 0
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="cdpr-episode-writer", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ caller side
    def add_frame(self, frame: dict) -> None:
        """Queue one frame (all features + "task"; arrays must not be reused by the caller afterwards)."""
        self._put(("frame", frame))

    def save_episode(self, metadata: dict | None = None) -> int:
        """Queue the current episode for saving with its replay metadata; returns its episode index."""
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
        """Wait for every queued episode to be published (a half-recorded episode is dropped) and clean up."""
        while self._thread.is_alive():
            try:
                self._queue.put((_STOP, None), timeout=0.5)
                break
            except queue.Full:
                pass
        self._thread.join()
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
            while True:
                kind, item = self._queue.get()
                if kind is _STOP:
                    break
                if kind == "frame":
                    if self._ds is None:
                        self._ds = self._open()
                    self._ds.add_frame(item)
                    self._frames += 1
                elif kind == "discard":
                    if self._ds is not None and self._frames:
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
            except BaseException as exc:
                self.error = self.error or exc
            self._ds = None

    def _open(self):
        import datasets
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        # streaming h264 with a queue that never fills (never drops a frame); pyav: this dataset is never decoded
        ds = LeRobotDataset.resume(self.repo_id, root=self.staging, rgb_encoder=self.rgb_encoder,
                                   streaming_encoding=bool(self.video_keys), encoder_queue_maxsize=100_000,
                                   encoder_threads=1, video_backend="pyav")
        datasets.disable_progress_bars()  # lerobot's loader re-enables them; "Map" bars would break the record bar
        return ds

    def _create(self) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        ds = LeRobotDataset.create(self.repo_id, self.fps, self.features, root=self.staging,
                                   robot_type=self.robot_type, use_videos=bool(self.video_keys),
                                   rgb_encoder=self.rgb_encoder, video_backend="pyav")
        ds.finalize()
        (self.root / "meta").mkdir(parents=True, exist_ok=True)
        _copy_atomic(self.staging / "meta/info.json", self.root / "meta/info.json")

    def _mirror_meta(self) -> None:
        """Staging copy of the published metadata: lerobot's resume() reads only meta/."""
        shutil.rmtree(self.staging, ignore_errors=True)
        (self.staging / "meta").mkdir(parents=True)
        for rel in _META_FILES:
            if (self.root / rel).exists():
                shutil.copyfile(self.root / rel, self.staging / rel)
        for rel in _episode_files(self.root):
            (self.staging / rel).parent.mkdir(parents=True, exist_ok=True)
            os.link(self.root / rel, self.staging / rel)

    def _save(self, meta: dict) -> None:
        t_request = meta.pop("_t")
        index = meta["episode_index"]
        ds, length = self._ds, self._frames
        if ds is None or length == 0:
            raise RecorderError(f"episode {index}: save requested with no frames")
        if ds.meta.total_episodes != index:
            raise RecorderError(f"episode {index}: the staging dataset is at episode {ds.meta.total_episodes}")
        ds.save_episode()
        ds.finalize()
        self._ds, self._frames = None, 0
        self._verify(index, length)
        self._publish(meta)
        with self._lock:
            self.saved.append((index, length))
            self.save_seconds.append(time.perf_counter() - t_request)

    def _verify(self, index: int, length: int) -> None:
        """Data rows, metadata window and decoded mp4 frames of the new episode all equal its length."""
        s = self.staging
        info = _load_info(s)
        new_meta = [p for p in _episode_files(s) if not (self.root / p).exists()]
        if len(new_meta) != 1:
            raise RecorderError(f"episode {index}: expected one new episode-metadata file, found {len(new_meta)}")
        row = pd.read_parquet(s / new_meta[0]).iloc[-1]
        if int(row["episode_index"]) != index or int(row["length"]) != length:
            raise RecorderError(f"episode {index}: metadata says episode {row['episode_index']} of {row['length']}")
        data = s / info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
        rows = len(pd.read_parquet(data, columns=["frame_index"]))
        if rows != length:
            raise RecorderError(f"episode {index}: {rows} data rows for {length} frames")
        for key in self.video_keys:
            mp4 = s / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                file_index=row[f"videos/{key}/file_index"])
            n = video_frame_count(mp4)
            span = round((row[f"videos/{key}/to_timestamp"] - row[f"videos/{key}/from_timestamp"]) * self.fps)
            if n != length or span != length:
                raise RecorderError(f"episode {index}: {key} has {n} video frames ({span} by timestamps) "
                                    f"for {length} data frames")

    def _publish(self, meta: dict) -> None:
        """Move the episode's closed files into the dataset; info.json (the commit) last."""
        s, r = self.staging, self.root
        for p in [*s.glob("data/*/*.parquet"), *s.glob("videos/*/*/*.mp4")]:
            dst = r / p.relative_to(s)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(p, dst)
        for rel in _episode_files(s):
            if not (r / rel).exists():
                (r / rel).parent.mkdir(parents=True, exist_ok=True)
                tmp = (r / rel).with_name(rel.name + ".tmp")
                shutil.copyfile(s / rel, tmp)
                os.replace(tmp, r / rel)
        with open(r / EPISODES_JSONL, "a") as f:
            f.write(json.dumps(meta) + "\n")
            f.flush()
            os.fsync(f.fileno())
        for rel in _META_FILES:
            _copy_atomic(s / rel, r / rel)
