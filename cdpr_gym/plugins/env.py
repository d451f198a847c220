"""lerobot env config `cdpr` (`lerobot-eval --env.type=cdpr --env.task=PickPlace-v0`, `lerobot-train --env.type=cdpr`).

Its defaults are `cdpr record`'s: task pick_place, 50 fps, the head camera at 240×320, the task's episode limit
scaled to fps. Observations carry everything a default recording holds, under the same dataset keys:
`agent_pos` → `observation.state`, `environment_state` → `observation.environment_state` (object poses and zone
centres, as the recorder writes them) and `pixels/<cam>` → `observation.images.<cam>`; so a policy trained on a
default recording, state- or image-based, evaluates unchanged.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from cdpr_gym.registration import ENV_IDS, TASKS, episode_steps, resolve_task, task_name
from cdpr_gym.timing import check_fps

STATE_DIM = 30  # per arm rail, j1..j6, gripper; head pan, tilt; per arm gripper x..yaw (FollowerEnv.state_names)


def state_dim(follower: str = "seed") -> int:
    """Length of FollowerEnv.state_names for a follower: per arm its joints and gripper, the head's pan and tilt,
    per arm the gripper site's pose (6); 30 on the seed (rail + 6 joints per arm)."""
    if follower == "seed":
        return STATE_DIM
    from cdpr_gym.follower.models import MODELS

    if follower not in MODELS:
        raise ValueError(f"env.follower: unknown follower {follower!r}; choose from seed, {', '.join(MODELS)}")
    return 2 * (len(MODELS[follower].joints) + 1) + 2 + 12


ACTION_DIM = 16  # left 8 ‖ right 8


class WithEnvironmentState(gym.ObservationWrapper):
    """Adds `environment_state` (the follower env's object poses and zone centres) to a pixels / agent_pos
    observation, as the recorder stores it next to the images."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        n = len(env.unwrapped.environment_state_names)
        env_state = spaces.Box(-np.inf, np.inf, (n,), dtype=np.float64)
        self.observation_space = spaces.Dict({**env.observation_space.spaces, "environment_state": env_state})

    def observation(self, observation: dict) -> dict:
        return {**observation, "environment_state": self.env.unwrapped.environment_state()}


def make_eval_env(gym_id: str, disable_env_checker: bool, kwargs: dict) -> gym.Env:
    """One follower env for lerobot's eval: gym.make(gym_id, **kwargs), with the environment state added to
    image observations."""
    env = gym.make(gym_id, disable_env_checker=disable_env_checker, **kwargs)
    return env if kwargs["obs_type"] == "state" else WithEnvironmentState(env)


@EnvConfig.register_subclass("cdpr")
@dataclass
class CdprEnv(EnvConfig):
    """The bimanual follower env. task: `PickPlace-v0`, `TubeSorting-v0`, `Handover-v0` or a short name
    (`pick_place`, ...); cameras: comma-separated names (empty with obs_type `state`); episode_length: steps
    (0 = the task's limit scaled to fps); follower: the arms (seed, aloha, panda, ur5e, so100)."""

    task: str | None = "PickPlace-v0"
    fps: int = 50
    episode_length: int = 0
    obs_type: str = "pixels_agent_pos"
    cameras: str = "head"
    observation_height: int = 240
    observation_width: int = 320
    render_mode: str = "rgb_array"
    follower: str = "seed"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.fps = check_fps(self.fps, "env.fps")
        if self.obs_type not in ("state", "pixels_agent_pos"):
            raise ValueError(f"env.obs_type: {self.obs_type!r} is not one of state, pixels_agent_pos")
        spec = TASKS[task_name(self.gym_id)]
        if self.episode_length <= 0:
            self.episode_length = episode_steps(self.gym_id, self.fps)
        n_env = len(spec.environment_state_names())
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(state_dim(self.follower),)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(n_env,)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE, "environment_state": OBS_ENV_STATE}
        for cam in self.camera_names:
            shape = (self.observation_height, self.observation_width, 3)
            self.features[f"pixels/{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=shape)
            self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"

    @property
    def camera_names(self) -> tuple[str, ...]:
        """The cameras rendered (none with obs_type `state`)."""
        if self.obs_type == "state":
            return ()
        return tuple(c.strip() for c in self.cameras.split(",") if c.strip())

    @property
    def package_name(self) -> str:
        return "cdpr_gym"

    @property
    def gym_id(self) -> str:
        task = self.task or ""
        return resolve_task(task if task in ENV_IDS or "/" in task else f"{self.package_name}/{task}")

    @property
    def gym_kwargs(self) -> dict:
        kwargs = {
            "obs_type": self.obs_type,
            "control_dt": 1.0 / self.fps,
            "image_size": (self.observation_height, self.observation_width),
            "render_mode": self.render_mode,
            "max_episode_steps": self.episode_length,
            "follower": self.follower,
        }
        cams = self.camera_names
        if cams:
            kwargs |= {"cameras": cams, "render_camera": cams[0]}
        return kwargs

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """{"cdpr": {0: VectorEnv of n_envs follower envs}} (AsyncVectorEnv in forkserver workers if asked and
        n_envs > 1)."""
        make = functools.partial(make_eval_env, self.gym_id, self.disable_env_checker, self.gym_kwargs)
        if use_async_envs and n_envs > 1:
            vec = gym.vector.AsyncVectorEnv([make] * n_envs, context="forkserver",
                                            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
        else:
            vec = gym.vector.SyncVectorEnv([make] * n_envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
        return {self.type: {0: vec}}
