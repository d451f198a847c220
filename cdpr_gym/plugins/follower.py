"""lerobot robot `cdpr_follower_sim`: the bimanual MuJoCo follower as a lerobot Robot (lerobot-record,
lerobot-teleoperate, lerobot-replay).

    --robot.type=cdpr_follower_sim --robot.task=pick_place [--robot.fps=50] [--robot.seed=0] [--robot.follower=aloha]
    [--robot.cameras='{head: {type: cdpr_sim, width: 320, height: 240, fps: 50}}']

Action: the 16 named follower targets (`left_x` ... `right_rail`, FollowerEnv.action_names; the 8th is
`elbow` / `unused` on a standard follower). Observation: the named joint readings and gripper poses
(FollowerEnv.state_names: the follower model's own joints) and one H×W×3 image per camera. `follower` picks
the arms (seed, aloha, panda, ur5e, so100); on a standard one the robot's name, which lerobot-record writes as
the dataset's `robot_type`, names the model: `cdpr_follower_sim_<follower>`; its 8th action value takes the
cdpr_master's `<side>_rail` when its own name (`<side>_elbow`, `<side>_unused`) is not in the action. Each
`send_action` advances the simulation by 1/fps s (whole 1 ms physics steps: at 30 fps alternately 33 and 34 ms,
exact on average), so `--dataset.fps` must equal `--robot.fps` (1..1000; lerobot-record's default 30 works). The scene
resets itself (next seed) when the task succeeds or its step limit passes, as an operator resets a real table.
The connected follower is `connected()`: the cdpr_master teleoperator's scripted operator watches that scene
and takes its step events (halts, contact forces) as haptic feedback.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import gymnasium as gym
import numpy as np
from lerobot.cameras import CameraConfig
from lerobot.robots import Robot, RobotConfig

from cdpr_gym.errors import DeviceError
from cdpr_gym.registration import episode_steps, resolve_task, task_name
from cdpr_gym.timing import check_fps
from recorder.schema import PLUGIN_ROBOT, robot_type

_CONNECTED: list[CdprFollowerSim] = []


def connected() -> CdprFollowerSim | None:
    """The connected sim follower of this process, if any."""
    return _CONNECTED[-1] if _CONNECTED else None


@CameraConfig.register_subclass("cdpr_sim")
@dataclass
class CdprSimCameraConfig(CameraConfig):
    """A camera of the follower scene, rendered by MuJoCo (head, left_wrist, right_wrist, overview)."""

    width: int = 320
    height: int = 240
    fps: int = 50


@RobotConfig.register_subclass(PLUGIN_ROBOT)
@dataclass(kw_only=True)
class CdprFollowerSimConfig(RobotConfig):
    """task: pick_place | tube_sorting | handover (or an env id); fps: env steps per second (1..1000);
    seed: the first scene's seed (+1 per scene); cameras: name → size (all the same size; {} = state only);
    max_steps: steps per scene (0 = the task's limit scaled to fps)."""

    task: str = "pick_place"
    fps: int = 50
    seed: int = 0
    max_steps: int = 0
    follower: str = "seed"
    cameras: dict[str, CameraConfig] = field(default_factory=lambda: {"head": CdprSimCameraConfig()})

    def __post_init__(self) -> None:
        super().__post_init__()
        self.fps = check_fps(self.fps, "robot.fps")
        from cdpr_gym.follower.models import MODELS

        if self.follower != "seed" and self.follower not in MODELS:
            raise ValueError(f"robot.follower: unknown follower {self.follower!r}; choose from seed, "
                             f"{', '.join(MODELS)}")
        sizes = {(c.height, c.width) for c in self.cameras.values()}
        if len(sizes) > 1:
            raise ValueError(f"robot.cameras: all cameras render at one size, got {sorted(sizes)}")


class CdprFollowerSim(Robot):
    """The follower env behind lerobot's Robot interface; `env` is the FollowerEnv (unwrapped)."""

    config_class = CdprFollowerSimConfig
    name = PLUGIN_ROBOT

    def __init__(self, config: CdprFollowerSimConfig) -> None:
        self.name = robot_type(config.follower, PLUGIN_ROBOT)  # lerobot-record's robot_type: the model named
        super().__init__(config)
        self.config = config
        self.cameras = dict(config.cameras)
        self.task = task_name(resolve_task(config.task))
        (size,) = {(c.height, c.width) for c in self.cameras.values()} or {(240, 320)}
        obs = {"obs_type": "pixels_agent_pos", "cameras": tuple(self.cameras)} if self.cameras else {
            "obs_type": "state"}
        self.env = gym.make(resolve_task(self.task), image_size=size, control_dt=1.0 / config.fps,
                            disable_env_checker=True, max_episode_steps=None, follower=config.follower,
                            **obs).unwrapped
        self.max_steps = config.max_steps or episode_steps(self.task, config.fps)
        self.scene = -1  # scenes reset so far - 1; the scene's seed is config.seed + scene
        self.steps = 0
        self.last_info: dict | None = None  # the last step's info (is_success, contact_force, follower_halted)
        self._obs: dict | None = None
        # the master's `<side>_rail` (its rotation channel) is a standard follower's 8th value under its own name
        self._aliases = {n: n.rsplit("_", 1)[0] + "_rail" for n in self.env.action_names[7::8]}

    @property
    def seed(self) -> int:
        """Seed of the current scene."""
        return self.config.seed + self.scene

    @cached_property
    def observation_features(self) -> dict:
        feats: dict = {n: float for n in self.env.state_names}
        for cam, c in self.cameras.items():
            feats[cam] = (c.height, c.width, 3)
        return feats

    @cached_property
    def action_features(self) -> dict:
        return {n: float for n in self.env.action_names}

    @property
    def is_connected(self) -> bool:
        return self in _CONNECTED

    def connect(self, calibrate: bool = True) -> None:
        if self.is_connected:
            raise DeviceError(f"{self.name}: already connected")
        self._next_scene()
        _CONNECTED.append(self)

    def _next_scene(self) -> None:
        self.scene += 1
        self._obs, self.last_info = self.env.reset(seed=self.seed)
        self.steps = 0

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def get_observation(self) -> dict:
        if not self.is_connected:
            raise DeviceError(f"{self.name}: not connected")
        out = {n: float(v) for n, v in zip(self.env.state_names, self._obs["agent_pos"], strict=True)}
        for cam in self.cameras:
            out[cam] = self._obs["pixels"][cam]
        return out

    def send_action(self, action: dict) -> dict:
        """Step the follower by 1/fps s toward the named targets; a new scene after success or max_steps."""
        if not self.is_connected:
            raise DeviceError(f"{self.name}: not connected")
        a = np.array([action[n] if n in action else action[self._aliases[n]] for n in self.env.action_names],
                     dtype=np.float64)
        self._obs, _, terminated, _, self.last_info = self.env.step(a)
        self.steps += 1
        if terminated or self.steps >= self.max_steps:
            self._next_scene()
        return action

    def disconnect(self) -> None:
        if self.is_connected:
            _CONNECTED.remove(self)
        self.env.close()
