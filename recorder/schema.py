"""The dataset schema the recorder writes and replay, training and evaluation read: LeRobot v3.0 keys plus the
recorder's recorded-fact columns. The one home of every key.

Keys: ACTION, STATE, ENV_STATE and IMAGES + camera are lerobot's own (`lerobot.utils.constants`); MASTER + channel
holds the master's raw side, outside `observation.` (lerobot takes every `observation.*` key as a policy input).

Recorded facts are per-frame columns, because lerobot's dataset tools (merge / aggregate_datasets, delete, split)
carry every data column and its per-episode stats, and nothing else a recorder might write:
- the replay columns, the same on every frame of an episode: REPLAY_TASK (the task's short name, ASCII,
  zero-padded to 32 bytes), REPLAY_SEED (env reset seed, int64), REPLAY_STATE (MuJoCo state after reset, float64),
  REPLAY_MODEL (sha256 of the model's MJCF, 32 bytes), REPLAY_MUJOCO (MuJoCo version, ASCII, 16 bytes),
  REPLAY_FOLLOWER (the follower's arms, FollowerEnv's `follower`: seed, aloha, panda, ..., ASCII, 16 bytes);
- SUCCESS (lerobot's `next.success`, bool): the task's success after the frame's step. The record loop ends an
  episode at its first success, so an episode succeeded iff its last frame (= any frame) says so; lerobot's
  per-episode stats (`stats/next.success/max` in meta/episodes) give it without opening a data file.
"""

from __future__ import annotations

import numpy as np
from lerobot.utils.constants import ACTION, DEFAULT_FEATURES, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE, SUCCESS

__all__ = [
    "ACTION", "DEFAULT_KEYS", "ENV_STATE", "FACTS", "FEATURES_FILE", "IMAGES", "MASTER", "OPTIONAL_FACTS",
    "REPLAY_FOLLOWER", "REPLAY_MODEL", "REPLAY_MUJOCO", "REPLAY_SEED", "REPLAY_STATE", "REPLAY_TASK", "REPO_ID",
    "PLUGIN_ROBOT", "ROBOT_TYPE", "SEED_LIMIT", "STATE", "SUCCESS", "build_features", "decode_facts", "episode_facts",
    "follower_of", "robot_type", "task_of",
]

STATE, ENV_STATE = OBS_STATE, OBS_ENV_STATE
IMAGES = OBS_IMAGES + "."  # + camera name
MASTER = "master."  # + channel
REPLAY_TASK, REPLAY_SEED, REPLAY_STATE, REPLAY_MODEL, REPLAY_MUJOCO = (
    "replay.task", "replay.seed", "replay.initial_state", "replay.model_hash", "replay.mujoco_version")
REPLAY_FOLLOWER = "replay.follower"
FACTS = (REPLAY_TASK, REPLAY_SEED, REPLAY_STATE, REPLAY_MODEL, REPLAY_MUJOCO, REPLAY_FOLLOWER, SUCCESS)
#: fact columns a dataset recorded before they existed lacks; a resumed session records without them (a dataset
#: without REPLAY_FOLLOWER was recorded on the seed's arms)
OPTIONAL_FACTS = (REPLAY_MUJOCO, REPLAY_FOLLOWER, SUCCESS)
DEFAULT_KEYS = tuple(DEFAULT_FEATURES)  # lerobot's bookkeeping columns (timestamp, frame_index, ..., task_index)
SEED_LIMIT = 2**63  # seeds live in an int64 column: 0 <= seed < SEED_LIMIT
FEATURES_FILE = "dataset_features.json"  # beside a training run's checkpoints: the features it was trained on
REPO_ID = "local/cdpr"  # lerobot wants a repo id; local datasets are found by root alone
ROBOT_TYPE = "cdpr_bimanual_mujoco"  # a dataset's robot_type on the seed's arms; + "_<follower>" on a standard one
PLUGIN_ROBOT = "cdpr_follower_sim"  # the lerobot Robot plugin's name: lerobot-record's robot_type, same suffix


def robot_type(follower: str, base: str = ROBOT_TYPE) -> str:
    """The robot_type a dataset recorded on `follower`'s arms carries (it names the arms): `cdpr record`'s, or
    with base PLUGIN_ROBOT lerobot-record's through the cdpr_follower_sim plugin."""
    return base if follower == "seed" else f"{base}_{follower}"


def follower_of(robot: str | None) -> str:
    """The follower a dataset's robot_type (robot_type()) names; "seed" without a suffix or for any other robot."""
    for prefix in (ROBOT_TYPE, PLUGIN_ROBOT):
        if robot and robot.startswith(prefix):
            return robot.removeprefix(prefix).removeprefix("_") or "seed"
    return "seed"

_TASK_BYTES, _HASH_BYTES, _VERSION_BYTES = 32, 32, 16


def _bytes(names_prefix: str, n: int) -> dict:
    return {"dtype": "uint8", "shape": (n,), "names": [f"{names_prefix}{i}" for i in range(n)]}


def _vector(names: list[str]) -> dict:
    return {"dtype": "float32", "shape": (len(names),), "names": list(names)}


def build_features(env, cameras, image_size, master_features: dict) -> dict:
    """LeRobot features of a recording of the follower env `env`: action, observation.state,
    observation.environment_state, one video per camera (H, W from image_size), the source's master channels and
    the fact columns (every dimension named)."""
    h, w = image_size
    feats = {ACTION: _vector(env.action_names), STATE: _vector(env.state_names),
             ENV_STATE: _vector(env.environment_state_names)}
    for cam in cameras:
        feats[IMAGES + cam] = {"dtype": "video", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
    feats.update(master_features)
    n_state = len(env.get_sim_state())
    feats[REPLAY_TASK] = _bytes("c", _TASK_BYTES)
    feats[REPLAY_SEED] = {"dtype": "int64", "shape": (1,), "names": ["seed"]}
    feats[REPLAY_STATE] = {"dtype": "float64", "shape": (n_state,), "names": [f"s{i}" for i in range(n_state)]}
    feats[REPLAY_MODEL] = _bytes("b", _HASH_BYTES)
    feats[REPLAY_MUJOCO] = _bytes("v", _VERSION_BYTES)
    feats[REPLAY_FOLLOWER] = _bytes("f", _VERSION_BYTES)
    feats[SUCCESS] = {"dtype": "bool", "shape": (1,), "names": ["success"]}
    return feats


def _ascii(text: str, n: int) -> np.ndarray:
    raw = text.encode("ascii")
    if len(raw) > n:
        raise ValueError(f"{text!r}: longer than the {n} bytes its column holds")
    return np.frombuffer(raw.ljust(n, b"\0"), dtype=np.uint8).copy()


def _text(column) -> str:
    return bytes(np.asarray(column).astype(np.uint8)).rstrip(b"\0").decode("ascii")


def episode_facts(task: str, seed: int, state0: np.ndarray, model_hash: str, mujoco_version: str,
                  follower: str = "seed") -> dict:
    """An episode's replay columns (the same on each of its frames): task short name, env seed, MuJoCo state after
    reset, sha256 (hex) of the model, MuJoCo version, the follower's arms."""
    return {REPLAY_TASK: _ascii(task, _TASK_BYTES), REPLAY_SEED: np.array([seed], dtype=np.int64),
            REPLAY_STATE: np.asarray(state0, dtype=np.float64),
            REPLAY_MODEL: np.frombuffer(bytes.fromhex(model_hash), dtype=np.uint8).copy(),
            REPLAY_MUJOCO: _ascii(mujoco_version, _VERSION_BYTES), REPLAY_FOLLOWER: _ascii(follower, _VERSION_BYTES)}


def decode_facts(row: dict) -> dict:
    """{task, seed, initial_sim_state, model_hash, mujoco_version, follower} from one frame's fact columns (a
    column missing from an older recording: mujoco_version None, follower "seed")."""
    return {
        "task": _text(row[REPLAY_TASK]),
        "seed": int(np.asarray(row[REPLAY_SEED]).reshape(-1)[0]),
        "initial_sim_state": np.asarray(row[REPLAY_STATE], dtype=np.float64),
        "model_hash": bytes(np.asarray(row[REPLAY_MODEL]).astype(np.uint8)).hex(),
        "mujoco_version": _text(row[REPLAY_MUJOCO]) if REPLAY_MUJOCO in row else None,
        "follower": _text(row[REPLAY_FOLLOWER]) if REPLAY_FOLLOWER in row else "seed",
    }


def task_of(column) -> str:
    """The task short name a REPLAY_TASK value (or its per-episode min/max stat) spells."""
    return _text(np.rint(np.asarray(column, dtype=np.float64)).astype(np.uint8))
