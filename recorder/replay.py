"""Replay of recorded episodes against the follower env.

- actions mode: restore the episode's seed and initial MuJoCo state, step the recorded actions and compare the
  replayed `observation.state` with the recorded one per step (bit-exact on the same MuJoCo build).
- states mode: set the recorded joint and object positions per frame and render (kinematic: no physics is
  stepped; works across MuJoCo versions).
- rerender: write a copy of a dataset (e.g. a state-only recording) with new camera videos, re-simulated
  (bit-exact) or from the recorded states.

Either can write an mp4: the recorded video (when the episode has one) side by side with the replay's render.
Datasets are opened through recorder.dataset (checked first: a damaged dataset is refused in one line), episodes'
facts read from the columns of recorder.schema. `dataset_success` gives each episode's success: as recorded, or
by replaying it.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa

from recorder import RecorderError
from recorder.dataset import episode_notes, open_dataset, recorded_success
from recorder.env import make_env
from recorder.files import check_dataset
from recorder.lerobot_compat import write_video
from recorder.schema import (
    ACTION,
    DEFAULT_KEYS,
    ENV_STATE,
    IMAGES,
    REPLAY_SEED,
    ROBOT_TYPE,
    STATE,
    SUCCESS,
    decode_facts,
)
from recorder.writer import EpisodeWriter

__all__ = ["dataset_success", "load_episode", "replay_actions", "replay_states", "rerender"]


def load_episode(root: str | Path, episode: int):
    """(lerobot dataset of that episode, its replay metadata dict, {feature: (T, ...) numpy array}) of episode k.
    Task, seed, initial state, model hash, MuJoCo version and success come from the episode's fact columns (kept
    by lerobot's dataset tools), task text and fps from lerobot's metadata; the session notes (attempt, geometry,
    ...) are added where they are this dataset's. A damaged or inconsistent dataset is refused in one line."""
    root = Path(root)
    total = int(check_dataset(root)["total_episodes"])
    if not 0 <= episode < total:
        raise RecorderError(f"{root}: no episode {episode} (episodes: 0..{total - 1})")
    ds = open_dataset(root, episodes=[episode], check=False)
    if REPLAY_SEED not in ds.features:
        raise RecorderError(f"{root}: no {REPLAY_SEED} column (not recorded by cdpr record)")
    cols = [k for k, f in ds.features.items() if f["dtype"] not in ("video", "image", "string")]
    rows = ds.hf_dataset.with_format("arrow")[:].select(cols)
    data = {c: _column(rows[c]) for c in cols}  # exact dtypes (float64 initial state)
    mask = data["episode_index"] == episode
    data = {c: v[mask] for c, v in data.items()}
    meta = {"success": None, "mujoco_version": None, **episode_notes(root).get(episode, {})}
    facts = decode_facts({k: v[0] for k, v in data.items()})
    if facts["mujoco_version"] is None:
        facts["mujoco_version"] = meta["mujoco_version"]
    text = ds.meta.tasks.index[int(data["task_index"][0])]
    videos = [k for k in ds.meta.video_keys if k.startswith(IMAGES)]
    meta.update(facts)
    meta.update({
        "episode_index": episode, "length": len(data[ACTION]), "fps": ds.fps, "task_text": text,
        "success": bool(data[SUCCESS].any()) if SUCCESS in data else meta["success"],
        "cameras": [k[len(IMAGES):] for k in videos],
        "image_size": list(ds.features[videos[0]]["shape"][:2]) if videos else meta.get("image_size", [240, 320]),
    })
    return ds, meta, data


def _column(col: pa.ChunkedArray) -> np.ndarray:
    """A data column as a (T,) or (T, n) numpy array of its stored dtype."""
    arr = col.combine_chunks()
    if pa.types.is_fixed_size_list(arr.type):
        return arr.flatten().to_numpy(zero_copy_only=False).reshape(len(arr), arr.type.list_size)
    return arr.to_numpy(zero_copy_only=False)


def _recorded_frames(ds, camera: str | None, length: int) -> list[np.ndarray] | None:
    """Decoded recorded video frames (uint8 HWC) of the loaded episode's camera, or None."""
    key = IMAGES + str(camera)
    if camera is None or key not in ds.meta.video_keys:
        return None
    return [(ds[i][key].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8) for i in range(length)]


def _write_video(path: Path, fps: int, left: list[np.ndarray] | None, right: list[np.ndarray]) -> None:
    """mp4 of the recorded frames (if any) beside the replayed ones, h264 (lerobot's video writer)."""
    frames = right if left is None else [np.concatenate([a, b], axis=1) for a, b in zip(left, right, strict=True)]
    path.parent.mkdir(parents=True, exist_ok=True)
    write_video(path, frames, fps)


def _simulate(meta: dict, data: dict, cameras: tuple[str, ...], size) -> dict:
    """Step the recorded actions from the recorded seed and initial state: per-step divergence of
    observation.state, final success, and the renders {camera: frames} of each step's observation."""
    env = make_env(meta["task"], cameras, size, meta["fps"], meta["follower"])
    try:
        obs, _ = env.reset(seed=meta["seed"])
        env.set_sim_state(np.asarray(meta["initial_sim_state"], dtype=np.float64))
        divergence, frames, success = [], {c: [] for c in cameras}, False
        for k, action in enumerate(data[ACTION]):
            divergence.append(float(np.abs(obs["agent_pos"].astype(np.float32) - data[STATE][k]).max()))
            for c in cameras:
                frames[c].append(obs["pixels"][c])
            obs, _, _, _, info = env.step(action)
            success = bool(info["is_success"])
        return {"divergence": divergence, "success": success, "frames": frames, "model_hash": env.model_hash()}
    finally:
        env.close()


def replay_actions(root: str | Path, episode: int, video: str | Path | None = None) -> dict:
    """Replay the recorded actions from the recorded seed and initial state; per-step divergence (max |Δ| of
    observation.state, in its units) and success of the replay vs the recording."""
    ds, meta, data = load_episode(root, episode)
    camera = meta["cameras"][0] if meta["cameras"] else "head"
    sim = _simulate(meta, data, (camera,) if video else (), meta["image_size"])
    divergence = sim["divergence"]
    if video:
        renders = sim["frames"][camera]
        _write_video(Path(video), meta["fps"], _recorded_frames(ds, camera if meta["cameras"] else None,
                                                                len(renders)), renders)
    return {
        "root": str(root),
        "episode": episode,
        "mode": "actions",
        "steps": len(divergence),
        "max_divergence": max(divergence),
        "divergence": divergence,
        "bit_exact": max(divergence) == 0.0,
        "recorded_success": meta["success"],
        "replayed_success": sim["success"],
        "mujoco_version_match": meta["mujoco_version"] in (None, mujoco.__version__),
        "model_hash_match": meta["model_hash"] == sim["model_hash"],
        "video": str(video) if video else None,
    }


def _render_states(meta: dict, data: dict, cameras: tuple[str, ...], size) -> dict[str, list[np.ndarray]]:
    """Renders {camera: frames} with the arms, head, objects and zones placed at each recorded frame's state
    (both fingers at the recorded mean opening)."""
    if meta["follower"] != "seed":
        raise RecorderError(f"replay --mode states: places the seed follower's arms only, this episode ran on "
                            f"{meta['follower']!r} (--mode actions replays it)")
    env = make_env(meta["task"], (), size, meta["fps"])
    renderer = mujoco.Renderer(env.model, *size)
    frames: dict[str, list[np.ndarray]] = {c: [] for c in cameras}
    try:
        env.reset(seed=meta["seed"])
        for state, env_state in zip(data[STATE], data[ENV_STATE], strict=True):
            for k, arm in enumerate(env.arms):
                s = state[8 * k : 8 * k + 8].astype(np.float64)
                arm.set_joints(env.data, s[0], s[1:7], s[7])
            env.head.set_angles(env.data, float(state[16]), float(state[17]))
            scene = env.task_def.read_state(env_state)
            for o in env.task_def.objects:  # free objects whole, parts (a pen's cap) on their joint
                env.set_object_pose(o, scene[o])
            for z in env.task_def.zones:
                env.set_zone(z, scene[z])
            mujoco.mj_forward(env.model, env.data)
            for cam in cameras:
                renderer.update_scene(env.data, camera=cam)
                frames[cam].append(renderer.render())
    finally:
        renderer.close()
        env.close()
    return frames


def replay_states(root: str | Path, episode: int, cameras: tuple[str, ...] = ("head",),
                  image_size: tuple[int, int] | None = None, video: str | Path | None = None) -> dict:
    """Render the episode at the recorded states with any cameras / size (H, W); returns
    {"frames": {camera: list of uint8 (H, W, 3)}, ...}; video: mp4 of the first camera (beside the recording's
    own video of that camera when it has one)."""
    ds, meta, data = load_episode(root, episode)
    size = tuple(image_size or meta["image_size"])
    frames = _render_states(meta, data, tuple(cameras), size)
    if video:
        cam = cameras[0]
        recorded = _recorded_frames(ds, cam, len(frames[cam])) if tuple(meta["image_size"]) == size else None
        _write_video(Path(video), meta["fps"], recorded, frames[cam])
    return {"root": str(root), "episode": episode, "mode": "states", "steps": len(data[ACTION]),
            "cameras": list(cameras), "image_size": list(size), "frames": frames,
            "video": str(video) if video else None}


def _json_ready(meta: dict) -> dict:
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in meta.items()}


def rerender(root: str | Path, out: str | Path, cameras: tuple[str, ...], image_size: tuple[int, int] | None = None,
             mode: str = "actions") -> dict:
    """A copy of the dataset at `root` written to `out` (a new dataset) with new camera videos (any cameras, H×W;
    None: the recording's size), e.g. from a state-only recording. mode 'actions' re-simulates each episode
    (bit-exact: the images a live recording would have had; the replay must not diverge), 'states' renders the
    recorded states kinematically. Every other feature and the fact columns are carried over."""
    if mode not in ("actions", "states"):
        raise ValueError(f"mode: {mode!r} is not one of actions, states")
    total = int(check_dataset(root)["total_episodes"])
    if total == 0:
        raise RecorderError(f"{root}: no recorded episodes")
    writer, size = None, image_size
    try:
        for episode in range(total):
            ds, meta, data = load_episode(root, episode)
            if writer is None:
                size = tuple(size or meta["image_size"])
                features = {k: f for k, f in ds.features.items() if f["dtype"] != "video" and k not in DEFAULT_KEYS}
                features.update({IMAGES + c: {"dtype": "video", "shape": (*size, 3),
                                              "names": ["height", "width", "channels"]} for c in cameras})
                writer = EpisodeWriter(out, meta["fps"], features,
                                       robot_type=ds.meta.robot_type or ROBOT_TYPE,
                                       exists_hint="--out writes a new dataset: give a new folder")
            if mode == "actions":
                sim = _simulate(meta, data, tuple(cameras), size)
                if max(sim["divergence"]) > 1e-9:
                    raise RecorderError(f"{root}: episode {episode} diverges on replay by "
                                        f"{max(sim['divergence']):.3g}; use mode='states'")
                frames = sim["frames"]
            else:
                frames = _render_states(meta, data, tuple(cameras), size)
            keys = [k for k in features if not k.startswith(IMAGES)]
            for t in range(meta["length"]):
                frame = {k: np.asarray(data[k][t]).reshape(features[k]["shape"]) for k in keys}
                frame.update({IMAGES + c: frames[c][t] for c in cameras})
                writer.add_frame({**frame, "task": meta["task_text"]})
            notes = {k: v for k, v in meta.items() if k != "episode_index"}
            writer.save_episode(_json_ready({**notes, "cameras": list(cameras), "image_size": list(size),
                                             "rendered_from": str(root), "render_mode": mode}))
    finally:
        if writer is not None:
            writer.close()
    return {"root": str(root), "out": str(out), "episodes": total, "cameras": list(cameras),
            "image_size": list(size), "mode": mode}


def dataset_success(root: str | Path) -> list[bool]:
    """Per-episode success of a dataset: as recorded (its `next.success` column, else the recorder's notes), else
    by a bit-exact replay of the episode's actions."""
    recorded = recorded_success(root)
    return [bool(replay_actions(root, e)["replayed_success"]) if ok is None else ok for e, ok in enumerate(recorded)]
