"""Offline training of a lerobot policy (ACT or Diffusion) on a local LeRobot v3.0 dataset.

Builds a lerobot `TrainPipelineConfig` from a preset and runs lerobot's own training loop
(`lerobot.scripts.lerobot_train.train`: its dataloader, optimizer preset, tqdm progress bar, checkpoints under
`OUT/checkpoints/<step>/{pretrained_model,training_state}` with a `last` link, resume). Offline only: local root,
no pretrained backbone download, no Hub push.

    result = train("data/pick_place", policy="act", preset="cpu", out="runs/act")
    result.checkpoint   # OUT/checkpoints/last/pretrained_model, loadable by policies.agents.PolicyAgent

Presets: `cpu` is state-based (`observation.state` + `observation.environment_state`), small and CPU-friendly;
`gpu` is image-based (`observation.state` + every `observation.images.*`), lerobot's full-size models.
Training reads a copy of the dataset holding only the policy's features, `OUT.dataset` (lerobot's
`remove_feature` drops the recorder's `master.*` and `replay.*`, cameras for a state-based run: lerobot's
loader reads and decodes every feature of every sample, which here costs more than the optimizer step), with
its normalisation std floored (`STD_FLOOR`), served from memory (`policies.frame_cache.FrameCache`).
Next to the checkpoints the run keeps `dataset_features.json` (the dataset's features, with names, that the
policy was trained on) and `learning_curve.csv` (step, mean training loss over
the log window).
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from policies.frame_cache import cached_training_data
from recorder.dataset import ACTION, ENV_STATE, FEATURES_FILE, IMAGES, STATE, open_dataset, open_metadata, video_backend

CURVE_FILE = "learning_curve.csv"
MINUTES_FILE = "train_minutes.txt"
# Normalisation floor: a dimension's std used for mean/std normalisation is at least this fraction of the largest
# std of its feature. Dims that barely move (a wrist joint held at 0, a resting cube's tilt quaternion parts, the
# operator's roll/pitch tremor through the master) would otherwise be blown up to unit variance: noise the
# policy fits (an episode fingerprint in the inputs, a third of the action loss spent on tremor).
STD_FLOOR = 0.1

# Per preset: which inputs, training-loop settings and per-policy config overrides (lerobot field names).
PRESETS: dict[str, dict] = {
    "cpu": {
        "inputs": "state",
        "device": "cpu",
        # one torch thread: on a shared 2-core box two threads spin on each other (50x slower under any other
        # load) while one thread is about as fast when the box is quiet
        "threads": 1,
        # the step cost, measured (300-step runs on 3 tube_sorting demos, in one process, load 11.6-13; step/s:
        # the earlier preset, batch 32 with dropout, 3.05; dropout 0: 3.46; dropout 0 + batch 16: 5.30; dropout 0 +
        # dim_model 64: 4.41): 8000 steps of batch 16 without dropout take 0.23x the wall time of the earlier 20k
        "steps": 8000,
        "batch_size": 16,
        "num_workers": 0,
        "save_freq": 2000,
        "log_freq": 50,
        # the policy's own AdamW, its lr annealed (cosine) to 0 over the run after this many warmup steps
        "cosine_warmup": 300,
        # m, training-time translation of what the arms act on, along the task's `shift_axes` (tasks that allow it):
        # "objects" moves each resting object and zone by its own offset and the arm targets near them with it, never
        # the robot or a fixed fixture (policies.scene_shift); "arms" moves each arm's part of the scene with its
        # gripper and carriage (`shift_matrix`, issue 13's pick_place recipe); "task": what the task declares
        # (policies.frame_cache.shift_mode: arms where Task.shift_per_side, else objects). On pick_place, 8000
        # steps, 50 unseen seeds: arms 47/50, objects 38/50 (20k steps: 31/50)
        "shift": 0.04,
        "shift_mode": "task",
        "act": {
            "chunk_size": 20,
            "n_action_steps": 1,
            "temporal_ensemble_coeff": 0.01,
            "dim_model": 128,  # on a shared 2-core CPU, steps matter more than width for a 36-D state input
            "n_heads": 8,
            "dim_feedforward": 512,
            "n_encoder_layers": 2,
            "n_decoder_layers": 1,
            "use_vae": False,  # scripted demos are unimodal; the VAE encoder would double the step cost
            "dropout": 0.0,  # 12 % of a step; 50 demos of a scripted expert, shifted per item, are the regulariser
            # a small state-based transformer: 1e-3 reaches in 2000 steps the loss 1e-4 reaches in ~5000
            "optimizer_lr": 1e-3,
            "optimizer_lr_backbone": 1e-3,
        },
        "diffusion": {
            "n_obs_steps": 2,
            "horizon": 16,
            "n_action_steps": 8,
            "drop_n_last_frames": 7,
            "down_dims": (64, 128, 256),
            "diffusion_step_embed_dim": 64,
            "noise_scheduler_type": "DDIM",
            "num_inference_steps": 10,
            "scheduler_warmup_steps": 100,
        },
    },
    # cameras + state (what a real follower has), the image policy `act_cnn` (ACT with a small encoder trained from
    # scratch), sized for this 2-core CPU: three 72x96 cameras (the head camera finds the cubes and zones, the
    # wrist cameras see the grasp), ACT as small as the cpu preset's, random-shift augmentation (act_cnn). Demos
    # at 25 fps: a software-rendered camera costs ~20 ms of CPU per frame (shadow pass), the dominant cost of
    # recording and evaluating, and half the frames halve it
    "cpu_images": {
        "inputs": "images",
        "cameras": ("head", "left_wrist", "right_wrist"),
        "image_size": (72, 96),
        "fps": 25,
        "device": "cpu",
        "threads": 1,
        "steps": 12_000,
        "batch_size": 16,
        "num_workers": 0,
        "save_freq": 1000,
        "log_freq": 50,
        "cosine_warmup": 500,
        "act": {
            "type": "act_cnn",
            # 16 channels at the first (full-size) stage: 32 there cost ~40 % more per step for three cameras
            "cnn_channels": (16, 32, 64, 128),
            "shift_pixels": 4,
            "chunk_size": 20,
            "n_action_steps": 1,
            "temporal_ensemble_coeff": 0.01,
            "dim_model": 128,
            "n_heads": 8,
            "dim_feedforward": 512,
            "n_encoder_layers": 2,
            "n_decoder_layers": 1,
            "use_vae": False,
            # from scratch with GroupNorm: AdamW at 5e-4 (ACT's 1e-5 is for a pretrained ResNet)
            "optimizer_lr": 5e-4,
            "optimizer_lr_backbone": 5e-4,
        },
        "diffusion": {"pretrained_backbone_weights": None},
    },
    # the same image policy at a GPU's scale: larger images and encoder, ACT's width, more steps
    "gpu": {
        "inputs": "images",
        "cameras": ("head", "left_wrist", "right_wrist"),
        "image_size": (120, 160),
        "device": "cuda",
        "steps": 60_000,
        "batch_size": 32,
        "num_workers": 0,
        "save_freq": 10_000,
        "log_freq": 200,
        "cosine_warmup": 1000,
        "act": {
            "type": "act_cnn",
            "cnn_channels": (32, 64, 128, 256),
            "cnn_extra_convs": 1,
            "shift_pixels": 6,
            "chunk_size": 20,
            "n_action_steps": 1,
            "temporal_ensemble_coeff": 0.01,
            "dim_model": 256,
            "use_vae": False,
            "optimizer_lr": 3e-4,
            "optimizer_lr_backbone": 3e-4,
        },
        "diffusion": {"pretrained_backbone_weights": None, "batch_size": 64},
    },
}
POLICIES = ("act", "diffusion")


@dataclass
class TrainResult:
    """Outcome of a run: output dir, total optimizer steps reached, wall time of all its training calls (min,
    kept in OUT/train_minutes.txt across resumes), loss curve."""

    out: Path
    steps: int
    minutes: float
    curve: list[tuple[int, float]]

    @property
    def checkpoint(self) -> Path:
        """The latest checkpoint's `pretrained_model` dir."""
        return self.out / "checkpoints" / "last" / "pretrained_model"


def policy_type(policy: str, preset: dict) -> str:
    """The lerobot policy type a preset trains for `policy` (the image presets' ACT is `act_cnn`)."""
    if preset[policy].get("type") == "act_cnn":
        import policies.act_cnn  # noqa: F401  (registers the type with lerobot)
    return preset[policy].get("type", policy)


def _policy_config(policy: str, preset: dict, meta, overrides: dict | None = None):
    """lerobot policy config for a dataset: the preset's inputs and policy fields (+ `overrides`), action output,
    normalisation incl. ENV."""
    from lerobot.configs.types import FeatureType, NormalizationMode
    from lerobot.policies.factory import make_policy_config
    from lerobot.utils.feature_utils import dataset_to_policy_features

    features = dataset_to_policy_features(meta.features)
    if ACTION not in features:
        raise ValueError(f"dataset {meta.root}: no 'action' feature")
    if STATE not in features:
        raise ValueError(f"dataset {meta.root}: no '{STATE}' feature")
    if preset["inputs"] == "state":
        if ENV_STATE not in features:
            raise ValueError(f"dataset {meta.root}: preset 'cpu' needs '{ENV_STATE}' (state-based training)")
        keys = [STATE, ENV_STATE]
    else:
        keys = [STATE, *sorted(k for k in features if k.startswith(IMAGES))]
        if len(keys) == 1:
            raise ValueError(f"dataset {meta.root}: an image preset needs camera features '{IMAGES}<cam>'")
    fields = {k: v for k, v in preset[policy].items() if k not in ("batch_size", "type")} | (overrides or {})
    cfg = make_policy_config(policy_type(policy, preset), device=preset["device"], push_to_hub=False, **fields)
    cfg.input_features = {k: features[k] for k in keys}
    cfg.output_features = {ACTION: features[ACTION]}
    norm = dict(cfg.normalization_mapping)
    norm[FeatureType.ENV.value] = norm[FeatureType.STATE.value]
    norm.setdefault(FeatureType.VISUAL.value, NormalizationMode.MEAN_STD)
    cfg.normalization_mapping = norm
    return cfg


def make_config(
    root: str | Path,
    policy: str = "act",
    preset: str = "cpu",
    steps: int | None = None,
    out: str | Path | None = None,
    batch_size: int | None = None,
    seed: int = 1000,
    overrides: dict | None = None,
    workers: int | None = None,
):
    """lerobot `TrainPipelineConfig` for training `policy` on the dataset at `root` with a preset; `overrides`
    replace fields of the policy config (e.g. {"dim_model": 128}); workers: dataloader processes (default: preset)."""
    from lerobot.configs.default import DatasetConfig
    from lerobot.configs.train import TrainPipelineConfig

    if policy not in POLICIES:
        raise ValueError(f"policy: {policy!r} is not one of {', '.join(POLICIES)}")
    if preset not in PRESETS:
        raise ValueError(f"preset: {preset!r} is not one of {', '.join(PRESETS)}")
    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise FileNotFoundError(f"root: {root} is not a LeRobot dataset (no meta/info.json)")
    p = PRESETS[preset]
    repo_id = f"local/{root.name}"
    meta = open_metadata(root)
    out = Path(out) if out is not None else Path("outputs/train") / f"{root.name}_{policy}_{preset}"
    policy_cfg = _policy_config(policy, p, meta, overrides)
    schedule = {}
    if p.get("cosine_warmup") is not None:
        from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig

        schedule = {
            "use_policy_training_preset": False,
            "optimizer": policy_cfg.get_optimizer_preset(),
            "scheduler": CosineAnnealingWithWarmupSchedulerConfig(num_warmup_steps=p["cosine_warmup"]),
        }
    return TrainPipelineConfig(
        dataset=DatasetConfig(repo_id=repo_id, root=str(root), video_backend=video_backend()),
        policy=policy_cfg,
        **schedule,
        output_dir=out,
        job_name=f"{policy}_{preset}",
        seed=seed,
        steps=int(steps if steps is not None else p["steps"]),
        batch_size=int(batch_size or p[policy].get("batch_size", p["batch_size"])),
        num_workers=p["num_workers"] if workers is None else int(workers),
        save_freq=p["save_freq"],
        log_freq=p["log_freq"],
        env_eval_freq=0,
    )


class _LossCurve(logging.Filter):
    """Root-logger filter that keeps (step, mean loss) from lerobot's periodic MetricsTracker log lines."""

    def __init__(self):
        super().__init__()
        self.points: list[tuple[int, float]] = []

    def filter(self, record: logging.LogRecord) -> bool:
        from lerobot.utils.logging_utils import MetricsTracker

        if isinstance(record.msg, MetricsTracker):
            self.points.append((int(record.msg.steps), float(record.msg.loss.avg)))
        return True


def read_curve(out: str | Path) -> list[tuple[int, float]]:
    """(step, loss) points of a run's learning_curve.csv (empty if none)."""
    path = Path(out) / CURVE_FILE
    if not path.is_file():
        return []
    with path.open() as f:
        return [(int(r["step"]), float(r["loss"])) for r in csv.DictReader(f)]


def _use_training_view(cfg, out: Path) -> None:
    """Point cfg.dataset at `OUT.dataset`, a copy of the dataset with only the policy's features, if it has others."""
    from lerobot.datasets.dataset_tools import remove_feature
    from lerobot.utils.constants import DEFAULT_FEATURES

    meta = open_metadata(cfg.dataset.root)
    used = {*cfg.policy.input_features, *cfg.policy.output_features, *DEFAULT_FEATURES}
    extra = [k for k in meta.features if k not in used]
    view = out.parent / f"{out.name}.dataset"
    if not (view / "meta" / "info.json").is_file():
        if extra:
            remove_feature(open_dataset(cfg.dataset.root), extra, output_dir=view, repo_id=cfg.dataset.repo_id)
        else:
            shutil.copytree(cfg.dataset.root, view)
        floor_std(view / "meta" / "stats.json", [k for k in (STATE, ENV_STATE, ACTION) if k in used])
    cfg.dataset.root = str(view)


def floor_std(stats_path: Path, keys: list[str], fraction: float = STD_FLOOR) -> None:
    """Raise each dim's std in a dataset's stats.json to at least `fraction` × the largest std of its feature."""
    stats = json.loads(stats_path.read_text())
    for key in keys:
        std = np.asarray(stats[key]["std"], dtype=float)
        stats[key]["std"] = np.maximum(std, fraction * std.max()).tolist()
    stats_path.write_text(json.dumps(stats, indent=4))


def _write_features(cfg, out: Path) -> None:
    """OUT/dataset_features.json: the training dataset's root, fps, tasks and the features the policy uses."""
    meta = open_metadata(cfg.dataset.root)
    keys = [*cfg.policy.input_features, *cfg.policy.output_features]
    info = {
        "root": str(cfg.dataset.root),
        "fps": meta.fps,
        "robot_type": meta.robot_type,
        "tasks": list(meta.tasks.index),
        "features": {k: {f: meta.features[k][f] for f in ("dtype", "shape", "names")} for k in keys},
    }
    (out / FEATURES_FILE).write_text(json.dumps(info, indent=2))


def train(
    root: str | Path | None = None,
    policy: str = "act",
    preset: str = "cpu",
    steps: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    batch_size: int | None = None,
    threads: int | None = None,
    seed: int = 1000,
    overrides: dict | None = None,
    workers: int | None = None,
) -> TrainResult:
    """Train (or with `resume`, continue the run in `out` up to `steps` total) and return the result.

    threads: torch CPU threads (None = the preset's, else torch's default); workers: dataloader processes (None =
    the preset's).
    """
    import torch
    from accelerate import PartialState
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.scripts.lerobot_train import train as lerobot_train

    threads = threads if threads is not None else PRESETS.get(preset, {}).get("threads")
    if threads is not None:
        torch.set_num_threads(int(threads))
    argv = [sys.argv[0]]
    if resume:
        if out is None:
            raise ValueError("out: --resume needs the run directory (--out)")
        last = Path(out) / "checkpoints" / "last" / "pretrained_model"
        if not last.is_dir():
            raise FileNotFoundError(f"out: no checkpoint to resume at {last}")
        if overrides:
            raise ValueError("overrides: a resumed run keeps its policy config; start a new run to change it")
        cli = [f"--steps={int(steps)}"] if steps is not None else []
        cfg = TrainPipelineConfig.from_pretrained(last, cli_args=cli)
        cfg.resume = True
        cfg.output_dir = Path(out)  # the saved config names the dir it was trained in; the run may have moved
        if workers is not None:
            cfg.num_workers = int(workers)
        argv.append(f"--config_path={last / 'train_config.json'}")
    else:
        if root is None:
            raise ValueError("root: a dataset root is needed to start a run")
        cfg = make_config(root, policy, preset, steps, out, batch_size, seed, overrides, workers)
        if Path(cfg.output_dir).exists():
            raise FileExistsError(f"out: {cfg.output_dir} exists; pass --resume to continue it or choose another")
    # under torchrun / accelerate launch every process runs this (joining the process group waits for all, so
    # each checked `out` above before any wrote): the main process prepares the dataset view, the others use it
    state = PartialState(cpu=cfg.trainable_config.device == "cpu")
    if not resume:
        with state.main_process_first():
            _use_training_view(cfg, Path(cfg.output_dir))
    out = Path(cfg.output_dir)
    curve = _LossCurve()
    root_logger = logging.getLogger()
    root_logger.addFilter(curve)
    saved_argv, sys.argv = sys.argv, argv  # lerobot's validate() reads --config_path from sys.argv on resume
    t0 = time.perf_counter()
    try:
        p = PRESETS.get(preset, {})
        with cached_training_data(p.get("shift", 0.0), p.get("shift_mode", "arms")):
            lerobot_train(cfg)
    finally:
        sys.argv = saved_argv
        root_logger.removeFilter(curve)
        if out.is_dir() and state.is_main_process:  # lerobot creates it with the first checkpoint
            _write_features(cfg, out)
            _append_curve(out, curve.points)
            (out / MINUTES_FILE).write_text(f"{train_minutes(out) + (time.perf_counter() - t0) / 60.0}\n")
    return TrainResult(out, int(cfg.steps), train_minutes(out), read_curve(out))


def policy_overrides(policy: str, items: list[str]) -> dict:
    """lerobot-style overrides of the `policy` config (`--policy.dim_model=256`; values in YAML: 1e-4, true, null,
    [64, 128]) → {field: value} for `train(overrides=...)`."""
    import dataclasses

    import yaml
    from lerobot.policies.factory import make_policy_config

    fields = {f.name for f in dataclasses.fields(make_policy_config(policy))}
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        field = key.removeprefix("--policy.")
        if not sep or field == key:
            raise ValueError(f"overrides: {item!r} is not --policy.FIELD=VALUE")
        if field not in fields:
            raise ValueError(f"overrides: {policy} has no field {field!r}")
        out[field] = yaml.safe_load(value)
    return out


def train_minutes(out: str | Path) -> float:
    """Wall time (min) a run has spent in training calls so far (0 if none recorded)."""
    path = Path(out) / MINUTES_FILE
    return float(path.read_text()) if path.is_file() else 0.0


def _append_curve(out: Path, points: list[tuple[int, float]]) -> None:
    path = out / CURVE_FILE
    new = not path.is_file()
    with path.open("a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(["step", "loss"])
        w.writerows(points)
