"""Parallel and sharded recording: recorder processes over disjoint scene seeds, merged by lerobot's own engine.

A shard is an ordinary crash-safe recording (`RecordConfig.shard = (I, N)`: seeds seed + I + N·k), so a shard
killed mid-run keeps every saved episode and `--resume` continues it. `merge(out, shards)` joins finished shards
into one dataset with lerobot's `aggregate_datasets` (the engine behind `lerobot-edit-dataset merge`): data,
videos, episode metadata and stats are copied once, O(total frames); the per-frame fact columns (replay.*,
next.success) travel with the data, and the recorder's session notes are concatenated after them. Each shard is
locked and recovered first, as `--resume` does (a killed shard's committed episodes are sealed into its packs,
its uncommitted one dropped; a damaged shard is refused untouched), shards of different tasks or features are
refused naming them, and the output is checked and opened with lerobot before it is reported. The merge writes
`OUT.merging` and renames it to OUT at the end, so a crash mid-merge leaves no half dataset at OUT (a rerun
starts it again).

`record_parallel(cfg, workers)`: K recorder processes on one machine (shard I·K + j of N·K for shard I/N), their
shards in `ROOT.shards/`, merged into ROOT and removed once merged. The workers fork from a single-threaded
forkserver that has the recorder, MuJoCo and lerobot imported: a plain fork of a process that runs threads (a
writer, torch, pytest) can deadlock the child on a lock that a thread held at the fork. Across machines: one
`cdpr record --shard I/N` per job (SLURM array, Ray task), then `cdpr merge OUT SHARD...`.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import os
import queue
import shutil
import signal
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from recorder import RecorderError
from recorder.dataset import dataset_tasks, episode_seeds, open_dataset
from recorder.files import EPISODES_JSONL, check_dataset, load_info, read_episode_metadata, recover
from recorder.lerobot_compat import aggregate, check_version, same_features
from recorder.lock import RootLock
from recorder.schema import REPO_ID
from recorder.session import RecordConfig, record

__all__ = ["merge", "parse_shard", "record_parallel", "shard_roots"]


def parse_shard(text: str) -> tuple[int, int]:
    """'I/N' (0 ≤ I < N) → (I, N)."""
    try:
        index, count = (int(v) for v in text.split("/"))
    except ValueError:
        raise ValueError(f"shard: {text!r} is not I/N (e.g. 0/4)") from None
    if not 0 <= index < count:
        raise ValueError(f"shard: {text!r} needs 0 <= I < N")
    return index, count


def shard_roots(root: Path, workers: int) -> list[Path]:
    """Where `record_parallel` puts its K shards: ROOT.shards/shard-J-of-K."""
    base = root.with_name(root.name + ".shards")
    return [base / f"shard-{j:03d}-of-{workers:03d}" for j in range(workers)]


def _check_one_kind(shards: list[Path]) -> None:
    """RecorderError naming two shards and their tasks unless every shard has the first one's fps, robot type and
    features (what lerobot's merge requires)."""
    first = load_info(shards[0])
    for s in shards[1:]:
        info = load_info(s)
        what = ("fps" if info["fps"] != first["fps"] else "robot type" if info.get("robot_type") !=
                first.get("robot_type") else None if same_features(first["features"], info["features"]) else
                "features")
        if what is not None:
            a, b = ", ".join(dataset_tasks(shards[0])) or "?", ", ".join(dataset_tasks(s)) or "?"
            kind = "tasks" if a != b else what
            raise RecorderError(f"merge: {shards[0]} ({a}) and {s} ({b}) record different {kind}; merge shards of "
                                f"one task and one recording setup; nothing was written")


def merge(out: str | Path, shards: list[str | Path]) -> dict:
    """Merge recorded datasets (shards) into a new dataset at `out` with lerobot's aggregate_datasets; returns
    {episodes, frames, shards, merge_s}, counted in the merged dataset (which lerobot opened). Each shard is
    locked and recovered first (as --resume does: a killed shard's committed episodes are kept, a damaged shard is
    refused untouched); shards with no episode are skipped; a scene seed in two shards (the same shard given
    twice) and shards of different tasks are refused, nothing written."""
    t0 = time.perf_counter()
    out, shards = Path(out), [Path(s) for s in shards]
    if not shards:
        raise RecorderError("merge: no shards given")
    if out.exists() and not out.is_dir():
        raise RecorderError(f"{out}: is a file, not a folder for the merged dataset")
    if out.exists() and any(out.iterdir()):
        raise RecorderError(f"{out}: exists and is not empty (merge writes a new dataset)")
    check_version()
    with ExitStack() as locks:
        for s in dict.fromkeys(shards):
            load_info(s)  # a file, a folder without a dataset, a damaged info.json: named before anything is locked
            locks.enter_context(RootLock(s, create=False))
        totals = {s: recover(s) for s in dict.fromkeys(shards)}
        shards = [s for s in shards if totals[s] > 0]
        if not shards:
            raise RecorderError("merge: no shard holds an episode")
        owner: dict[int, int] = {}
        for i, s in enumerate(shards):
            for seed in episode_seeds(s):
                if owner.setdefault(seed, i) != i:
                    raise RecorderError(f"merge: scene seed {seed} is in both {shards[owner[seed]]} and {s} (the "
                                        f"same shard twice, or shards of different --shard N); nothing was written")
        _check_one_kind(shards)
        tmp = out.with_name(out.name + ".merging")
        shutil.rmtree(tmp, ignore_errors=True)  # a merge killed before
        aggregate(shards, tmp, REPO_ID)
        notes = [read_episode_metadata(s) for s in shards]
        if all(len(n) == totals[s] for n, s in zip(notes, shards, strict=True)):  # renumbered in merge order
            lines = [json.dumps({**m, "episode_index": i}) for i, m in enumerate(m for n in notes for m in n)]
            (tmp / EPISODES_JSONL).write_text("".join(line + "\n" for line in lines))
    episodes, frames = _verify(tmp, sum(totals.values()))
    if out.exists():
        out.rmdir()
    os.replace(tmp, out)
    return {"episodes": episodes, "frames": frames, "shards": len(shards), "merge_s": time.perf_counter() - t0}


def _verify(root: Path, episodes: int) -> tuple[int, int]:
    """(episodes, frames) of a merged dataset, counted by lerobot opening it; RecorderError if they are not the
    shards' (the merged copy is left at `root` for a look, the shards are untouched)."""
    info = check_dataset(root)
    ds = open_dataset(root, check=False)
    if not (ds.num_episodes == info["total_episodes"] == episodes and len(ds) == info["total_frames"]):
        raise RecorderError(f"merge: {root} holds {ds.num_episodes} episodes and {len(ds)} frames, the shards "
                            f"{episodes} episodes; the shards are untouched")
    return ds.num_episodes, len(ds)


def _split(episodes: int, workers: int) -> list[int]:
    return [episodes // workers + (j < episodes % workers) for j in range(workers)]


def _worker(cfg: RecordConfig, j: int, events) -> None:
    """One recorder process: its shard's record(); progress (episode outcomes, every 25th frame) and the
    summary or the error go to the parent over `events`."""
    def progress(ev: dict) -> None:
        if ev["kind"] != "frame" or ev["step"] % 25 == 0:
            events.put(("progress", j, ev))

    try:
        events.put(("done", j, record(cfg, progress)))
    except BaseException as exc:  # the parent reports it and keeps the shards
        events.put(("error", j, f"{type(exc).__name__}: {exc}"))


def record_parallel(cfg: RecordConfig, workers: int, progress: Callable[[dict], None] | None = None) -> dict:
    """Record cfg.episodes kept episodes with `workers` processes over disjoint seeds into ROOT.shards/, merge them
    into cfg.root (a new dataset) and remove the shards; returns the session summary (the shards' totals, with
    workers, record_s, merge_s and episodes_per_s). SIGINT / SIGTERM stop every worker (each publishes its saved
    episodes); what was saved is merged (interrupted=True). A worker's error leaves the shards in place and
    raises RecorderError naming them and the `cdpr merge` that joins them."""
    root = Path(cfg.root)
    if cfg.resume:
        raise RecorderError(f"{root}: --resume with --workers: resume each shard in {root.name}.shards/ "
                            f"(cdpr record --shard I/N --resume), then cdpr merge")
    if root.exists() and any(root.iterdir()):
        raise RecorderError(f"{root}: exists and is not empty (--workers writes a new dataset)")
    roots = shard_roots(root, workers)
    if roots[0].parent.exists():
        raise RecorderError(f"{roots[0].parent}: shards of an earlier run are there; merge them with `cdpr merge "
                            f"{root} {roots[0].parent}/shard-*` or remove them")
    index, count = cfg.shard
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["recorder.session", "cdpr_gym.envs.follower_env", "lerobot.datasets.lerobot_dataset"])
    events = ctx.Queue()
    procs = []
    for j, n in enumerate(_split(cfg.episodes, workers)):
        if n == 0:
            continue
        shard = dataclasses.replace(cfg, root=roots[j], episodes=n, shard=(index + count * j, count * workers),
                                    max_attempts=None if cfg.max_attempts is None else -(-cfg.max_attempts // workers))
        procs.append(ctx.Process(target=_worker, args=(shard, j, events), name=f"cdpr-record-{j}", daemon=False))
    t0 = time.perf_counter()
    for p in procs:
        p.start()
    summaries, errors, stopped = {}, {}, []

    def stop(signum, frame):  # SIGTERM: once to every worker (Ctrl-C's SIGINT reaches them from the terminal)
        if not stopped:
            stopped.append(signum)
            for p in procs:
                if p.exitcode is None:
                    os.kill(p.pid, signal.SIGTERM)

    old_term = signal.signal(signal.SIGTERM, stop)
    try:
        while len(summaries) + len(errors) < len(procs):
            try:
                kind, j, item = events.get(timeout=1.0)
            except KeyboardInterrupt:  # Ctrl-C reached the workers too: wait for them to publish
                stopped.append(signal.SIGINT)
                continue
            except queue.Empty:  # a worker killed before it could report
                dead = [p for p in procs if p.exitcode not in (None, 0)]
                for p in dead:
                    errors.setdefault(int(p.name.rsplit("-", 1)[1]), f"exit code {p.exitcode}")
                continue
            if kind == "progress":
                if progress is not None:
                    progress({**item, "worker": j})
            elif kind == "done":
                summaries[j] = item
            else:
                errors[j] = item
    finally:
        signal.signal(signal.SIGTERM, old_term)
        for p in procs:
            p.join()
    record_s = time.perf_counter() - t0
    done = [roots[j] for j in sorted(summaries)]
    if errors:
        j, why = min(errors.items())
        raise RecorderError(f"worker {j} failed ({why}); the shards are kept: cdpr merge {root} "
                            f"{roots[0].parent}/shard-*")
    merged = merge(root, done)
    shutil.rmtree(roots[0].parent)
    s = list(summaries.values())
    kept = sum(x["episodes"] for x in s)
    successes = sum(x["successes"] for x in s)
    return {
        "root": str(root), "task": s[0]["task"], "workers": workers,
        "episodes": merged["episodes"], "total_episodes": merged["episodes"], "frames": merged["frames"],
        "successes": successes, "success_rate": successes / kept if kept else 0.0,
        "attempts": sum(x["attempts"] for x in s), "discarded": sum(x["discarded"] for x in s),
        "dropped_frames": sum(x["dropped_frames"] for x in s),
        "fps": float(cfg.fps), "fps_target": cfg.fps, "cameras": list(cfg.cameras), "master": cfg.master,
        "operator": cfg.operator, "interrupted": bool(stopped) or any(x["interrupted"] for x in s),
        "record_s": record_s, "merge_s": merged["merge_s"],
        "episodes_per_s": merged["episodes"] / (record_s + merged["merge_s"]),
        "overhead_ms_per_frame": float(np.mean([x["overhead_ms_per_frame"] for x in s])),
        "inter_episode_wait_s_max": max(x["inter_episode_wait_s_max"] for x in s),
        "background_save_s_max": max(x["background_save_s_max"] for x in s),
    }
