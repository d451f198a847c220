"""A LeRobotDataset served from memory for lerobot's training loop (`FrameCache`), with the scene shift
augmentation it applies to each item (per arm, `shift_matrix`; per object, `policies.scene_shift.ObjectShift`)."""

from __future__ import annotations

import contextlib

import numpy as np

from policies.video_cache import decode_frames
from recorder.dataset import ACTION, ENV_STATE, STATE

__all__ = ["FrameCache", "cached_training_data", "dataset_task", "shift_matrix", "shift_mode", "RAIL_AXIS"]


RAIL_AXIS = "y"  # the arms' rail carriages travel along world y: a `<side>_rail` is a y coordinate (m)


def dataset_task(meta):
    """The Task (cdpr_gym.envs.tasks) whose instruction a dataset's metadata holds, or None (not one of ours)."""
    from cdpr_gym.envs.tasks import TASKS

    return next((t for t in TASKS.values() if t.instruction in set(meta.tasks.index)), None)


def shift_mode(meta, mode: str) -> str:
    """The scene shift a FrameCache applies: `mode` ("arms", "objects"), or for "task" what the dataset's task
    declares: "arms" where each arm's part of the scene moves on its own (Task.shift_per_side: pick_place),
    "objects" elsewhere (the resting objects and zones, never a fixed fixture: tube_sorting's rack)."""
    if mode != "task":
        return mode
    task = dataset_task(meta)
    return "arms" if task is not None and task.shift_per_side else "objects"


def shift_matrix(meta) -> tuple[list[tuple[str, str]], dict[str, np.ndarray]]:
    """The scene translations of the dataset's task (`Task.shift_axes`, per arm with `Task.shift_per_side`): the
    offsets, as (part, axis) with part a side or "scene", and per feature key a (dims × offsets) matrix M so that
    moving the parts by offsets d moves the feature by M @ d. An absolute coordinate (an arm's gripper site or
    carriage, an object, a zone, the action's targets) moves with its part's offset; a relative one
    (`<obj>_rel_<side>_<axis>`, object minus gripper) by the object's part's offset minus the gripper's, so by
    nothing when the whole scene moves. Empty for a task that is not translation invariant or not ours."""
    from cdpr_gym.config import SIDES

    task = dataset_task(meta)
    if task is None or not task.shift_axes:
        return [], {}
    parts = SIDES if task.shift_per_side else ("scene",)
    offsets = [(p, a) for p in parts for a in task.shift_axes]

    def part(name: str) -> str | None:
        return next((s for s in SIDES if s in name.split("_")), None) if task.shift_per_side else "scene"

    out = {}
    for key in (STATE, ENV_STATE, ACTION):
        names = (meta.features.get(key) or {}).get("names") or []
        m = np.zeros((len(names), len(offsets)), dtype=np.float32)
        for i, name in enumerate(names):
            head, _, axis = name.rpartition("_")
            axis = RAIL_AXIS if axis == "rail" else axis
            if axis not in task.shift_axes:
                continue
            obj, rel, seen_from = head.partition("_rel_")
            for p, sign in [(part(obj), 1.0), *([(part(seen_from), -1.0)] if rel else [])]:
                if p is not None:
                    m[i, offsets.index((p, axis))] += sign
        if m.any():
            out[key] = m
    return offsets, out


class FrameCache:
    """A LeRobotDataset served from memory: its columns are read once into arrays (its videos decoded once,
    `decode_frames`; an image is served as the current frame only), and an item is
    what lerobot's own `dataset[i]` returns (the frame's values, each `delta_indices` window clamped to the
    episode with its `<key>_is_pad` mask, the task text), cut from them. lerobot reads an item through the
    Hugging Face dataset, which costs more CPU than the optimizer step of a small state-based policy. A batch
    (`__getitems__`, what torch's DataLoader asks for) is cut from the arrays at once.

    shift (m): scene translation augmentation. Each item (its frame and its whole action chunk) moves by offsets
    drawn uniformly in ±shift (torch's RNG, seeded by the training run). mode "objects": each resting object and
    zone of the task by its own offset, the arm targets near them with it (`policies.scene_shift.ObjectShift`);
    mode "arms": one offset per arm and axis on pick_place (`shift_matrix`), an arm's gripper, carriage, cube,
    zone and targets together. With 50 demonstrations a
    state policy otherwise keys its targets on an episode's absolute coordinates: on pick_place it set cubes
    down within 5 mm on training layouts and 2-8 cm short of the zone, toward where it picked the cube up, on
    unseen ones."""

    def __init__(self, dataset, shift: float = 0.0, mode: str = "arms"):
        from lerobot.datasets.feature_utils import get_delta_indices

        self.dataset = dataset
        self.shift = float(shift)
        mode = shift_mode(dataset.meta, mode)
        self.offsets, self.shift_matrices = shift_matrix(dataset.meta) if shift > 0 and mode == "arms" else ([], {})
        self.object_shift = None
        table = dataset.hf_dataset.with_format(None).data.table
        keys = [k for k, f in dataset.meta.features.items() if f["dtype"] not in ("video", "image", "string")]
        self.columns = {}
        for key in keys:
            col = table.column(key).combine_chunks()
            if hasattr(col.type, "list_size"):
                arr = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
            else:
                arr = col.to_numpy(zero_copy_only=False)
            # as lerobot's torch transform (torch.tensor of Python values): floats → float32, integers → int64
            dtype = {"f": np.float32, "i": np.int64, "u": np.int64}.get(arr.dtype.kind)
            self.columns[key] = np.array(arr, dtype=dtype)
        episodes = dataset.meta.episodes
        ep = self.columns["episode_index"]
        self.ep_start = np.asarray(episodes["dataset_from_index"])[ep]
        self.ep_end = np.asarray(episodes["dataset_to_index"])[ep]
        deltas = get_delta_indices(dataset.delta_timestamps, dataset.fps) if dataset.delta_timestamps else {}
        self.deltas = {k: np.asarray(d) for k, d in deltas.items()}
        self.tasks = list(dataset.meta.tasks.index)
        a2r = dataset.absolute_to_relative_idx  # absolute frame index → row, when the dataset is a subset
        self.row_of = None
        if a2r is not None:
            self.row_of = np.full(max(a2r) + 1, -1, dtype=np.int64)
            self.row_of[list(a2r)] = list(a2r.values())
        if shift > 0 and mode == "objects":
            self.object_shift = _object_shift(dataset.meta, self.columns, shift, len(self.deltas.get(ACTION, [1])))
        self.images = decode_frames(dataset) if dataset.meta.video_keys else {}

    def __len__(self) -> int:
        return len(self.columns["index"])

    def __getitem__(self, idx: int) -> dict:
        return self.__getitems__([idx])[0]

    def __getitems__(self, indices) -> list[dict]:
        """Items for a batch of rows, cut from the columns at once (torch's DataLoader fetches a batch so)."""
        import torch

        idx = np.asarray(indices, dtype=np.int64)
        batch = {k: v[idx] for k, v in self.columns.items()}
        a = batch["index"]
        start, end = self.ep_start[idx][:, None], self.ep_end[idx][:, None]
        rows = {}
        for key, delta in self.deltas.items():
            want = a[:, None] + delta[None, :]
            q = np.clip(want, start, end - 1)
            rows[key] = q if self.row_of is None else self.row_of[q]
            batch[key] = self.columns[key][rows[key]]
            batch[f"{key}_is_pad"] = (want < start) | (want >= end)
        if self.object_shift is not None:
            n = (len(idx), len(self.object_shift.entities), len(self.object_shift.axes))
            offsets = ((torch.rand(n) * 2.0 - 1.0) * self.shift).numpy()
            self.object_shift.apply(idx, rows[ACTION], batch[ENV_STATE], batch[ACTION], offsets)
        if self.offsets:
            offsets = ((torch.rand(len(idx), len(self.offsets)) * 2.0 - 1.0) * self.shift).numpy()
            for key, m in self.shift_matrices.items():
                move = offsets @ m.T  # (B, dims): the frame and its whole action chunk alike
                batch[key] = batch[key] + (move[:, None, :] if batch[key].ndim == 3 else move)
        tensors = {k: torch.from_numpy(v) for k, v in batch.items()}
        for key, frames in self.images.items():  # (B, ...) or with an observation history (B, T, ...)
            tensors[key] = frames[torch.from_numpy(rows.get(key, idx))].float() / 255.0
        return [{**{k: v[i] for k, v in tensors.items()}, "task": self.tasks[int(batch["task_index"][i])]}
                for i in range(len(idx))]

    def __getattr__(self, name):
        return getattr(self.dataset, name)


def _object_shift(meta, columns, shift: float, chunk: int):
    """The ObjectShift of a dataset of one of our tasks that declares `shift_axes` (None otherwise)."""
    from cdpr_gym.config import SIDES
    from policies.scene_shift import ObjectShift

    task = dataset_task(meta)
    if task is None or not task.shift_axes or ENV_STATE not in columns:
        return None
    names = {k: meta.features[k]["names"] for k in (STATE, ENV_STATE, ACTION)}
    return ObjectShift(names, columns, task.state_objects(), task.zones, SIDES, task.shift_axes, shift, chunk,
                       task.shift_together)


@contextlib.contextmanager
def cached_training_data(shift: float = 0.0, mode: str = "arms"):
    """While active, lerobot's training loop reads datasets through a FrameCache (with `shift`), unless a policy
    reads a window of camera frames (diffusion's n_obs_steps)."""
    import lerobot.scripts.lerobot_train as lt

    make = lt.make_train_eval_datasets

    def cached(cfg):
        train_ds, eval_ds = make(cfg)
        windows = set(train_ds.delta_timestamps or {}) & set(train_ds.meta.video_keys)
        if not train_ds.meta.image_keys and not windows:  # frame windows of a camera: lerobot decodes them
            train_ds = FrameCache(train_ds, shift, mode)
        return train_ds, eval_ds

    lt.make_train_eval_datasets = cached
    try:
        yield
    finally:
        lt.make_train_eval_datasets = make
