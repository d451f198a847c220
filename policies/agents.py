"""Agents for the follower envs: a lerobot policy checkpoint, a dataset replay and the scripted expert.

Every agent has `env_kwargs()` (what `gym.make` needs so the env produces the agent's observations),
`reset(seed)` before each episode (seed = the env reset seed) and `act(obs) -> (16,) float32` follower target.
Batched, for a vector env: `reset([seed, ...])` and `act(obs)` with (B, ...) observations → (B, 16).

    agent = make_agent("runs/act/checkpoints/last/pretrained_model")   # or a dataset root, or "expert"
    env = gym.make(resolve_task("pick_place"), **agent.env_kwargs())
    obs, _ = env.reset(seed=0); agent.reset(0); action = agent.act(obs)

Dataset keys, metadata and opening come from recorder.dataset (the one place the format is written down).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from recorder.dataset import episode_seeds, open_dataset, open_metadata
from recorder.schema import ACTION, ENV_STATE, FEATURES_FILE, IMAGES, STATE, follower_of

ENV_NAMES = {STATE: "state_names", ENV_STATE: "environment_state_names", ACTION: "action_names"}


def batch_size(obs: dict) -> int | None:
    """Rows of a vector env's observation, None for a single env's."""
    first = obs.get("agent_pos", obs.get("environment_state"))
    return None if first is None or np.ndim(first) == 1 else len(first)


def row(obs: dict, i: int) -> dict:
    """Row i of a batched (vector env) observation dict."""
    return {k: row(v, i) if isinstance(v, dict) else v[i] for k, v in obs.items()}


def resolve_checkpoint(path: str | Path) -> Path:
    """The `pretrained_model` dir of a checkpoint, given it, a checkpoint step dir or a training run dir."""
    path = Path(path)
    for candidate in (path, path / "pretrained_model", path / "checkpoints" / "last" / "pretrained_model"):
        if (candidate / "config.json").is_file() and (candidate / "model.safetensors").is_file():
            return candidate
    raise FileNotFoundError(f"policy: no lerobot checkpoint (config.json + model.safetensors) at {path}")


def checkpoint_features(checkpoint: Path) -> dict:
    """Dataset features (dtype, shape, names) and tasks a checkpoint was trained on: the run's
    dataset_features.json, else the training dataset's metadata (from train_config.json)."""
    for parent in checkpoint.parents[:3]:
        if (parent / FEATURES_FILE).is_file():
            return json.loads((parent / FEATURES_FILE).read_text())
    cfg = json.loads((checkpoint / "train_config.json").read_text())
    meta = open_metadata(cfg["dataset"]["root"])
    return {"features": meta.features, "tasks": list(meta.tasks.index), "fps": meta.fps}


def check_env_features(env, features: dict[str, dict], keys) -> None:
    """Raise ValueError unless the env's named dims and camera sizes equal the dataset's for `keys`."""
    base = env.unwrapped
    for key in keys:
        ft = features[key]
        if key in ENV_NAMES:
            names = list(getattr(base, ENV_NAMES[key]))
            ours = list(ft.get("names") or [])
            if ft.get("names") is not None and ours != names:
                i = next((j for j, (a, b) in enumerate(zip(ours, names)) if a != b), min(len(ours), len(names)))
                a, b = (repr(v[i]) if i < len(v) else "(none)" for v in (ours, names))
                raise ValueError(f"{key}: dataset names differ from the env's ({len(ours)} vs {len(names)}; first at "
                                 f"[{i}]: {a} vs {b}): the policy was trained on other observations than this env "
                                 f"gives")
            if tuple(ft["shape"]) != (len(names),):
                raise ValueError(f"{key}: dataset shape {tuple(ft['shape'])} differs from the env's ({len(names)},)")
        elif key.startswith(IMAGES):
            shape = (base.height, base.width, 3)
            if tuple(ft["shape"]) != shape:
                raise ValueError(f"{key}: dataset image shape {tuple(ft['shape'])} differs from the env's {shape}")


class PolicyAgent:
    """A lerobot policy checkpoint as an env agent. Observations go through lerobot's own env mapping
    (`agent_pos` → observation.state, `environment_state` → observation.environment_state, `pixels[cam]` →
    observation.images.<cam>), restricted to the policy's input features, then the checkpoint's saved
    preprocessor (normalisation), `select_action` (the policy's own action chunking / temporal ensembling) and
    the saved postprocessor (unnormalisation)."""

    def __init__(self, path: str | Path, device: str | None = None):
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        self.path = resolve_checkpoint(path)
        self.config = PreTrainedConfig.from_pretrained(self.path)
        self.config.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.policy = get_policy_class(self.config.type).from_pretrained(self.path, config=self.config)
        self.policy.eval()
        self.preprocessor, self.postprocessor = make_pre_post_processors(
            self.config,
            pretrained_path=str(self.path),
            preprocessor_overrides={"device_processor": {"device": self.config.device}},
        )
        info = checkpoint_features(self.path)
        self.features: dict[str, dict] = info["features"]
        self.instruction = (info.get("tasks") or [""])[0]
        self.fps = info.get("fps")
        self.follower = follower_of(info.get("robot_type"))  # the arms its demonstrations were recorded on
        self.input_keys = list(self.config.input_features)
        missing = [k for k in (*self.input_keys, ACTION) if k not in self.features]
        if missing:
            raise ValueError(f"policy {self.path}: features {missing} missing from its dataset description")

    @property
    def cameras(self) -> list[str]:
        """Camera names the policy sees."""
        return [k.removeprefix(IMAGES) for k in self.input_keys if k.startswith(IMAGES)]

    def env_kwargs(self) -> dict:
        """`gym.make` kwargs giving the policy's observations: obs_type, cameras, image size (H, W), the
        control_dt of its dataset's fps where that is not the env's default 50 fps, and the follower its dataset
        was recorded on where that is not the seed's."""
        extra = {"control_dt": 1.0 / int(self.fps)} if self.fps is not None and int(self.fps) != 50 else {}
        if self.follower != "seed":
            extra["follower"] = self.follower
        if not self.cameras:
            return {"obs_type": "state", **extra}
        if ENV_STATE in self.input_keys:
            raise ValueError(f"policy {self.path}: the env cannot give pixels and {ENV_STATE} together")
        h, w, _ = self.features[IMAGES + self.cameras[0]]["shape"]
        return {"obs_type": "pixels_agent_pos", "cameras": tuple(self.cameras), "image_size": (int(h), int(w)),
                **extra}

    def check_env(self, env) -> None:
        """Raise ValueError unless the env's rate, named dims and image sizes equal the training dataset's."""
        env_fps = round(1.0 / env.unwrapped.control_dt)
        if self.fps is not None and int(self.fps) != env_fps:
            raise ValueError(f"policy {self.path}: trained on {self.fps} fps data, the env steps at {env_fps} fps")
        check_env_features(env, self.features, [*self.input_keys, ACTION])

    def observation(self, obs: dict) -> dict:
        """The policy's input batch (batch size 1, before normalisation) for an env observation."""
        from lerobot.envs.utils import preprocess_observation

        mapped = preprocess_observation(obs)
        missing = [k for k in self.input_keys if k not in mapped]
        if missing:
            raise ValueError(f"observation: the env gave {sorted(mapped)}, the policy needs {missing}")
        batch = {k: mapped[k] for k in self.input_keys}
        batch["task"] = [self.instruction] * len(batch[self.input_keys[0]])
        return batch

    def reset(self, seed: int | list[int] | None = None) -> None:
        """Clear the policy's action queue / ensembler before an episode (or a batch of them)."""
        self.policy.reset()

    def act(self, obs: dict) -> np.ndarray:
        """16-D follower target (float32) for this step; (B, 16) for a batched observation."""
        import torch

        with torch.inference_mode():
            batch = self.preprocessor(self.observation(obs))
            action = self.postprocessor(self.policy.select_action(batch))
        action = action.cpu().numpy().astype(np.float32)
        return action.reshape(-1) if batch_size(obs) is None else action.reshape(len(action), -1)


class ReplayAgent:
    """Replays a dataset's recorded actions: `reset(seed)` picks the episode recorded with that env seed
    (`seeds`); after its last frame the last action is held."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        ds = open_dataset(self.root)
        self.features = ds.meta.features
        cols = ds.hf_dataset.select_columns(["episode_index", ACTION]).with_format("numpy")[:]
        ep, actions = np.asarray(cols["episode_index"]).reshape(-1), np.stack(cols[ACTION]).astype(np.float32)
        self.seeds = episode_seeds(self.root)
        self._actions = {s: actions[ep == e] for e, s in enumerate(self.seeds)}
        self._current: np.ndarray | None = None
        self._t = 0

    def env_kwargs(self) -> dict:
        """Replay needs no observations beyond the cheapest: state."""
        return {"obs_type": "state"}

    def check_env(self, env) -> None:
        """Raise ValueError unless the env's action names equal the dataset's."""
        check_env_features(env, self.features, [ACTION])

    def reset(self, seed: int | list[int] | None = None) -> None:
        """Start the episode recorded with env seed `seed` (or one per row for a list of seeds)."""
        self._batched = isinstance(seed, list)
        for s in seed if self._batched else [seed]:
            if s not in self._actions:
                raise ValueError(f"seed: no episode of {self.root} was recorded with seed {s}; seeds: {self.seeds}")
        self._current, self._t = [self._actions[s] for s in (seed if self._batched else [seed])], 0

    def act(self, obs: dict) -> np.ndarray:
        """The recorded action of this step (the last one once the episode's frames run out); (B, 16) batched."""
        actions = np.stack([a[min(self._t, len(a) - 1)] for a in self._current])
        self._t += 1
        return actions if self._batched else actions[0]


class ExpertAgent:
    """The scripted expert (direct: its targets go straight to the follower) reading the environment state."""

    def __init__(self, task: str, control_dt: float = 0.02):
        from policies.experts import make_expert

        self.task, self.control_dt = task, control_dt
        self.experts = [make_expert(task, control_dt=control_dt)]

    def env_kwargs(self) -> dict:
        """The expert plans from `environment_state`: obs_type state."""
        return {"obs_type": "state"}

    def check_env(self, env) -> None:
        """Nothing to check: the expert reads the env's own layout."""

    def reset(self, seed: int | list[int] | None = None) -> None:
        """Forget the plan; the expert's own variations are drawn from `seed` (one expert per row of a list)."""
        from policies.experts import make_expert

        seeds = seed if isinstance(seed, list) else [seed]
        while len(self.experts) < len(seeds):
            self.experts.append(make_expert(self.task, control_dt=self.control_dt))
        for expert, s in zip(self.experts, seeds, strict=False):
            expert.reset(s)

    def act(self, obs: dict) -> np.ndarray:
        """The expert's 16-D target for this step; (B, 16) for a batched observation."""
        n = batch_size(obs)
        if n is None:
            return self.experts[0].act(obs)
        return np.stack([self.experts[i].act(row(obs, i)) for i in range(n)])


def make_agent(spec: str | Path, task: str | None = None, device: str | None = None):
    """Agent from a spec: `expert` (needs task), a dataset root (replay) or a lerobot checkpoint/run dir."""
    if str(spec) == "expert":
        if task is None:
            raise ValueError("task: the expert agent needs a task")
        return ExpertAgent(task)
    if (Path(spec) / "meta" / "info.json").is_file():
        return ReplayAgent(spec)
    return PolicyAgent(spec, device=device)
