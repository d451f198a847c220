"""lerobot teleoperator `cdpr_master`: the dual CDPR master as a lerobot Teleoperator (lerobot-record,
lerobot-teleoperate), paired with the `cdpr_follower_sim` robot.

    --teleop.type=cdpr_master --teleop.device=sim|dynamixel --teleop.operator=scripted|keyboard
    [--teleop.dynamixel_config=FILE] [--teleop.port=LEFT,RIGHT]

`get_action()` runs the master for one follower step (cables → FK → clutch → mapping, the teleop env's master
side, `Teleop.act`) and returns the 16 named follower targets, the robot's action features. With `device=sim`,
`operator=scripted` the task's scripted expert moves the simulated operator's hands, headless; `keyboard` jogs
them from the keyboard; a Dynamixel master is moved by the person at its handles.

The master works on the connected follower sim (`cdpr_gym.plugins.follower.connected()`): its step period, home
target and scene (the scripted operator watches it; a new scene re-homes the master). Haptic events (halts,
pad contact forces) reach the master on that same link after every follower step, since lerobot-record calls
`send_feedback` for one robot only; `send_feedback` takes them too (`feedback_features`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from lerobot.teleoperators import Teleoperator, TeleoperatorConfig

from cdpr_gym.config import SIDES
from cdpr_gym.errors import DeviceError, ValidationError
from cdpr_gym.plugins.follower import connected
from cdpr_gym.teleop.operators import DEFAULT_OPERATOR, MASTERS, SELF_MOVING


@TeleoperatorConfig.register_subclass("cdpr_master")
@dataclass(kw_only=True)
class CdprMasterConfig(TeleoperatorConfig):
    """device: sim | dynamixel; operator (sim device): scripted | keyboard; dynamixel_config: driver YAML (default
    the shipped one); port: LEFT[,RIGHT] serial ports overriding it."""

    device: str = "sim"
    operator: str = "scripted"
    dynamixel_config: Path | None = None
    port: str | None = None

    def __post_init__(self) -> None:
        if self.device not in MASTERS:
            raise ValidationError(f"teleop.device: {self.device!r} is not one of {', '.join(MASTERS)}")
        if self.operator not in SELF_MOVING["sim"]:
            raise ValidationError(f"teleop.operator: {self.operator!r} is not one of {', '.join(SELF_MOVING['sim'])}")


class CdprMaster(Teleoperator):
    """The master behind lerobot's Teleoperator interface; `source` is the teleop env around the connected follower
    (the recorder's, built on the first action once the follower is connected; its master side alone)."""

    config_class = CdprMasterConfig
    name = "cdpr_master"

    def __init__(self, config: CdprMasterConfig) -> None:
        super().__init__(config)
        self.config = config
        self.source = None
        self._follower = None
        self._scene = self._fed = -1
        self._connected = False

    @cached_property
    def action_features(self) -> dict:
        from cdpr_gym.envs.follower_env import ACTION_FIELDS

        return {f"{s}_{f}": float for s in SIDES for f in ACTION_FIELDS}

    @cached_property
    def feedback_features(self) -> dict:
        return {f"{s}_{k}": float for s in SIDES for k in ("halted", "contact_force")}

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self, calibrate: bool = True) -> None:
        if self._connected:
            raise DeviceError(f"{self.name}: already connected")
        self._connected = True

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def _bind(self):
        """The connected follower; the action source on it, built the first time."""
        follower = connected()
        if follower is None:
            raise DeviceError(f"{self.name}: needs the cdpr_follower_sim robot connected in this process")
        if self.source is None or follower is not self._follower:
            from policies.experts import make_expert
            from recorder.sources import make_teleop_env

            if self.source is not None:
                self.source.close()
            ports = tuple(p for p in (self.config.port or "").split(",") if p)
            operator = DEFAULT_OPERATOR["dynamixel"] if self.config.device == "dynamixel" else self.config.operator
            self.source = make_teleop_env(follower.env, self.config.device, operator, self.config.dynamixel_config,
                                          ports, expert_factory=make_expert)
            self._follower, self._scene = follower, -1
        return follower

    def get_action(self) -> dict:
        """Feedback of the follower's last step, then one follower step of the master: {target name: value}."""
        if not self._connected:
            raise DeviceError(f"{self.name}: not connected")
        follower = self._bind()
        if follower.scene != self._scene:  # a new scene: master home, hands on the handles, expert reset
            self.source.reset_master(follower.seed)
            self._scene, self._fed = follower.scene, follower.steps
        elif follower.steps != self._fed:
            self.source.runner.feedback(follower.last_info)
            self._fed = follower.steps
        action = self.source.act()
        return {n: float(v) for n, v in zip(self.action_features, action, strict=True)}

    def send_feedback(self, feedback: dict) -> None:
        """Follower events by name (`left_halted`, `right_contact_force` in N, ...) to the master's haptics."""
        if self.source is None:
            return
        self.source.runner.feedback({
            "follower_halted": np.array([bool(feedback[f"{s}_halted"]) for s in SIDES]),
            "contact_force": np.array([float(feedback[f"{s}_contact_force"]) for s in SIDES]),
        })

    def disconnect(self) -> None:
        if self.source is not None:
            self.source.close()
            self.source = None
        self._connected = False
