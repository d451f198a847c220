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

Workers case: `cdpr record --workers 2` vs `--workers 1` (the anchor), episodes per second end to end (forked
workers, their shards and lerobot's merge included), `WORKER_EPISODES` full-length pick_place episodes through the
sim master, state only (goal >= 1.7x on 2 cores). --workers 1 runs before and after (a shared machine drifts);
the case carries the 1-minute load average before and after, since other processes share the cores.

`--scaling` (`run(scaling=True)`): the cost of saving into a dataset that already holds N = 10, 100, 1,000 and
10,000 episodes. Each base dataset is built synthetically (tiny episodes of `BASE_FRAMES` frames, the metadata
rows of a real lerobot-written episode, packed as lerobot packs them); on a copy of it each path resumes and
records `SCALING_EPISODES` state-only episodes of `SCALING_FRAMES` frames of the recorder's own features:
- ours: `EpisodeWriter(resume=True)` (checks, recovers, opens from a one-row metadata mirror), add_frame
  hand-offs, each episode published before the next starts;
- anchor: `LeRobotDataset.resume`, add_frame, `save_episode`, `finalize` (lerobot's own writer, which is not
  SIGKILL-safe: its open parquet files have no footer).
Cases per N: resume time, mean save time per episode, recording time per episode (frames + save); and the growth
of our save time from 10 to 10,000 episodes (goal <= 1.2x) beside lerobot's.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from policies.experts import make_expert
from recorder.env import make_env
from recorder.schema import ACTION, ENV_STATE, IMAGES, STATE, SUCCESS, build_features, episode_facts
from recorder.session import RecordConfig, record

CAMERAS = ("head", "left_wrist")
SIZE = (240, 320)
FPS = 50
STEPS = 100
EPISODES = 3
TASK = "pick_place"
WORKER_EPISODES = 16  # enough that the workers' start-up (forkserver imports) and the merge are amortised
SCALING_SIZES = (10, 100, 1000, 10000)
SCALING_EPISODES = 10
SCALING_FRAMES = 50
BASE_FRAMES = 2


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
        facts = episode_facts(TASK, ep, env.get_sim_state(), env.model_hash(), mujoco.__version__)
        waits.append(time.perf_counter() - t_wait)
        for _ in range(STEPS):
            action = expert.act(env)
            env_state = env.environment_state().astype(np.float32)
            obs_next, _, _, _, info = env.step(action)
            if dataset is not None:  # the frame the recorder writes: the same features, fact columns included
                t0 = time.perf_counter()
                frame = {ACTION: action, STATE: obs["agent_pos"].astype(np.float32), ENV_STATE: env_state,
                         SUCCESS: np.array([bool(info["is_success"])]), "task": "bench", **facts}
                for cam in CAMERAS:
                    frame[IMAGES + cam] = obs["pixels"][cam]
                dataset.add_frame(frame)
                add_s += time.perf_counter() - t0
            obs = obs_next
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


def run(scaling: bool = False) -> list[dict]:
    """The recording comparison's cases, or with scaling=True the per-episode cost at 10..10,000 episodes."""
    if scaling:
        return run_scaling()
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
        *run_workers(),
    ]


def run_workers(workers: int = 2, episodes: int = WORKER_EPISODES) -> list[dict]:
    """Episodes per second of `cdpr record --workers K` vs --workers 1 (state only, sim master, full episodes),
    and the time per episode of each."""
    from recorder.parallel import record_parallel

    tmp = Path(tempfile.mkdtemp(prefix="cdpr-bench-workers-"))
    load = [os.getloadavg()[0]]
    rates = {1: [], workers: []}
    try:
        for k, name in ((1, "w1a"), (workers, "wk"), (1, "w1b")):
            cfg = RecordConfig(task=TASK, root=tmp / name, episodes=episodes, cameras=(), fps=FPS,
                               expert_factory=make_expert)
            t0 = time.perf_counter()
            s = record_parallel(cfg, k) if k > 1 else record(cfg)
            rates[k].append(s["episodes"] / (time.perf_counter() - t0))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load.append(os.getloadavg()[0])
    one, many = float(np.mean(rates[1])), rates[workers][0]
    label = f"state only, {episodes} pick_place episodes through the sim master, load avg {load[0]:.1f}->{load[1]:.1f}"
    return [
        {"case": f"episodes/s, --workers {workers} vs --workers 1 ({label}; goal >= 1.7)", "ours": many,
         "anchor": one, "unit": "episodes/s", "ratio": many / one, "load_avg_1min": load},
        {"case": f"time per episode, --workers {workers} vs --workers 1 (wall s / episode)", "ours": 1 / many,
         "anchor": 1 / one, "unit": "s", "ratio": many / one},
    ]


def _frames(features: dict, episode: int, n: int) -> list[dict]:
    """n state-only frames of the recorder's features (deterministic values)."""
    rng = np.random.default_rng(episode)
    return [{**{k: rng.standard_normal(f["shape"]).astype(f["dtype"]) for k, f in features.items()}, "task": "bench"}
            for _ in range(n)]


def _template(root: Path, features: dict):
    """(data table, episode-metadata row, stats) of one BASE_FRAMES-frame episode written by lerobot itself."""
    import pandas as pd
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create("local/template", FPS, features, root=root, use_videos=False)
    for frame in _frames(features, 0, BASE_FRAMES):
        ds.add_frame(frame)
    ds.save_episode()
    ds.finalize()
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    row = pd.read_parquet(root / "meta/episodes/chunk-000/file-000.parquet")
    return data, row, root


def _synthetic(root: Path, n: int, template) -> None:
    """A dataset of n tiny episodes: the template episode repeated, one row group per episode (as lerobot writes)."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    data, row, src = template
    (root / "data/chunk-000").mkdir(parents=True)
    (root / "meta/episodes/chunk-000").mkdir(parents=True)
    ep = np.repeat(np.arange(n), BASE_FRAMES)
    table = pa.concat_tables([data] * n)
    for name, values in (("episode_index", ep), ("index", np.arange(n * BASE_FRAMES))):
        table = table.set_column(table.schema.get_field_index(name), name, pa.array(values, pa.int64()))
    pq.write_table(table, root / "data/chunk-000/file-000.parquet", row_group_size=BASE_FRAMES)
    rows = pd.concat([row] * n, ignore_index=True)
    rows["episode_index"] = np.arange(n)
    rows["dataset_from_index"] = np.arange(n) * BASE_FRAMES
    rows["dataset_to_index"] = rows["dataset_from_index"] + BASE_FRAMES
    pq.write_table(pa.Table.from_pandas(rows, preserve_index=False), root / "meta/episodes/chunk-000/file-000.parquet",
                   row_group_size=10)  # lerobot's default metadata buffer: 10 rows per flush
    for rel in ("meta/stats.json", "meta/tasks.parquet"):
        shutil.copyfile(src / rel, root / rel)
    info = json.loads((src / "meta/info.json").read_text())
    info.update(total_episodes=n, total_frames=n * BASE_FRAMES, splits={"train": f"0:{n}"})
    (root / "meta/info.json").write_text(json.dumps(info, indent=4))


def _ours(root: Path, features: dict) -> dict:
    from recorder.writer import EpisodeWriter

    t0 = time.perf_counter()
    w = EpisodeWriter(root, FPS, features, resume=True)
    resume_s = time.perf_counter() - t0
    record_s = []
    for e in range(SCALING_EPISODES):
        frames = _frames(features, e, SCALING_FRAMES)
        t0 = time.perf_counter()
        for frame in frames:
            w.add_frame(frame)
        w.save_episode()
        while w.published <= e:
            time.sleep(0.0005)
        record_s.append(time.perf_counter() - t0)
    w.close()
    return {"resume_s": resume_s, "save_s": float(np.mean(w.save_seconds)), "record_s": float(np.mean(record_s))}


def _lerobot(root: Path, features: dict) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    t0 = time.perf_counter()
    ds = LeRobotDataset.resume("local/bench", root=root)
    resume_s = time.perf_counter() - t0
    save_s, record_s = [], []
    for e in range(SCALING_EPISODES):
        frames = _frames(features, e, SCALING_FRAMES)
        t0 = time.perf_counter()
        for frame in frames:
            ds.add_frame(frame)
        t1 = time.perf_counter()
        ds.save_episode()
        t2 = time.perf_counter()
        save_s.append(t2 - t1)
        record_s.append(t2 - t0)
    t0 = time.perf_counter()
    ds.finalize()
    record_s[-1] += time.perf_counter() - t0
    return {"resume_s": resume_s, "save_s": float(np.mean(save_s)), "record_s": float(np.mean(record_s))}


def run_scaling() -> list[dict]:
    """Resume, save and recording time per episode at each dataset size, ours vs lerobot's own writer."""
    import datasets

    datasets.disable_progress_bars()
    env = make_env(TASK, (), SIZE, FPS)
    features = build_features(env, (), SIZE, {})
    env.close()
    tmp = Path(tempfile.mkdtemp(prefix="cdpr-bench-scaling-"))
    cases, results = [], {}
    try:
        template = _template(tmp / "template", features)
        for n in SCALING_SIZES:
            _synthetic(tmp / f"base{n}", n, template)
            for name, fn in (("ours", _ours), ("anchor", _lerobot)):
                shutil.copytree(tmp / f"base{n}", tmp / f"{name}{n}")
                results[(name, n)] = fn(tmp / f"{name}{n}", features)
                shutil.rmtree(tmp / f"{name}{n}")
            shutil.rmtree(tmp / f"base{n}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for n in SCALING_SIZES:
        ours, anchor = results[("ours", n)], results[("anchor", n)]
        for key, what in (("resume_s", "resume"), ("save_s", "save per episode"),
                          ("record_s", f"recording per episode ({SCALING_FRAMES} frames)")):
            cases.append({"case": f"{what} at {n} episodes (vs lerobot)", "ours": ours[key], "anchor": anchor[key],
                          "unit": "s", "ratio": anchor[key] / ours[key]})
    first, last = SCALING_SIZES[0], SCALING_SIZES[-1]
    for key, what in (("save_s", "save"), ("record_s", "recording")):
        growth = results[("ours", last)][key] / results[("ours", first)][key]
        anchor = results[("anchor", last)][key] / results[("anchor", first)][key]
        cases.append({"case": f"{what} cost growth {first} -> {last} episodes (goal <= 1.2)", "ours": growth,
                      "anchor": anchor, "unit": "x", "ratio": anchor / growth})
    return cases
