"""Action sources for the recorder: the gym env it steps, whose `step(None)` produces each frame's follower action.

There is one teleop loop: the recorder steps the teleop env (cdpr_gym.master.Teleop: the sim or real master
through the shared make_runner machinery, any operator) and records `info["action"]`, the 16-D follower action the
master produced; `--master none` steps the follower with the scripted expert's targets (DirectExpert). A Source
adds what the recorder reads beside the env: the `master.*` channels of this frame (`features()`, `fields()`),
the episode-event buttons pressed (`events()`: keep, rerecord, discard, stop), `tick()` (the master one env step
without the follower), `start_gate(follower)` and `metadata()` (what replay needs to know).

The scripted expert reaches the recorder as a factory, `expert_factory(task, control_dt=...) -> expert`
(the command layer passes policies.experts.make_expert): the recorder does not import policies.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.errors import ValidationError
from cdpr_gym.inputs.keyboard import EVENT_KEYS
from cdpr_gym.master.device import GIMBAL_JOINTS, PEDAL_BUTTONS
from cdpr_gym.teleop.env import Teleop
from cdpr_gym.teleop.operators import RECORDING_OPERATORS as OPERATORS
from recorder.schema import MASTER

ExpertFactory = Callable[..., object]  # (task, control_dt=s) -> expert with reset(seed) and act(env) -> (16,)
EVENTS = tuple(b for b in PEDAL_BUTTONS if b != "clutch")  # episode events: keep, rerecord, discard, stop
FLAGS = ("clutch", "engaged", "inside", "halted")

__all__ = ["EVENTS", "DirectExpert", "Source", "check_operator", "make_source", "make_teleop_env"]


def _vec(names: list[str]) -> dict:
    return {"dtype": "float32", "shape": (len(names),), "names": names}


class DirectExpert(gym.Wrapper):
    """The follower stepped with the task's scripted expert's targets (no master): `step(None)`, the target
    in info["action"] (16,) float32."""

    def __init__(self, env: gym.Env, expert_factory: ExpertFactory) -> None:
        super().__init__(env)
        follower = env.unwrapped
        self.expert = expert_factory(follower.task_def.name, control_dt=follower.control_dt)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        out = self.env.reset(seed=seed, options=options)
        self.expert.reset(seed)
        return out

    def step(self, action=None):
        if action is not None:
            raise ValidationError("action: the scripted expert gives the actions; step(None)")
        a = np.asarray(self.expert.act(self.env.unwrapped), dtype=np.float32)
        obs, reward, terminated, truncated, info = self.env.step(a)
        return obs, reward, terminated, truncated, {**info, "action": a}


class Source:
    """The env the recorder steps (`env`: a Teleop, or DirectExpert for master 'none') and the master side it
    records. kind: none | sim | dynamixel; operator: who moves the master (scripted, keyboard, human)."""

    def __init__(self, env: gym.Env, kind: str, operator: str) -> None:
        self.env, self.kind, self.operator = env, kind, operator
        self.runner = env.runner if isinstance(env, Teleop) else None

    def _geometries(self) -> list:
        c = self.runner.controller
        return [c.left.geometry, c.right.geometry]

    def features(self) -> dict:
        """The `master.*` lerobot features this source fills (none without a master)."""
        if self.runner is None:
            return {}
        m = [g.m for g in self._geometries()]
        return {
            MASTER + "cable_lengths": _vec([f"{s}_cable{i}" for s, n in zip(SIDES, m, strict=True) for i in range(n)]),
            MASTER + "gimbal": _vec([f"{s}_{j}" for s in SIDES for j in GIMBAL_JOINTS]),
            MASTER + "pose": _vec([f"{s}_{c}" for s in SIDES for c in ("x", "y", "z", "rx", "ry", "rz")]),
            MASTER + "flags": _vec([f"{s}_{f}" for s in SIDES for f in FLAGS]),
            MASTER + "tensions": _vec([f"{s}_tension{i}" for s, n in zip(SIDES, m, strict=True) for i in range(n)]),
        }

    def metadata(self) -> dict:
        if self.runner is None:
            return {"master": "none", "operator": "scripted"}
        c = self.runner.controller
        return {
            "master": self.kind,
            "operator": self.operator,
            "geometry": {s: g.to_dict() for s, g in zip(SIDES, self._geometries(), strict=True)},
            "calibration_l0": {"left": c.left.l0.tolist(), "right": c.right.l0.tolist()},
            "control_every": self.runner.control_every,
        }

    def fields(self) -> dict:
        """This frame's raw master side (after the step's master loop): cable lengths l0 + Δl (m), gimbal joints
        (rad), FK pose (m, rad), clutch/engaged/inside-fixture/halted flags (0/1) and commanded tensions (N),
        left ‖ right."""
        if self.runner is None:
            return {}
        out, (rl, rr) = self.runner.output, self.runner.readings
        c = self.runner.controller
        hands = ((rl, out.left, c.left.l0), (rr, out.right, c.right.l0))
        f32 = np.float32
        return {
            MASTER + "cable_lengths": np.concatenate([l0 + r.delta_l for r, _, l0 in hands]).astype(f32),
            MASTER + "gimbal": np.concatenate([r.gimbal for r, _, _ in hands]).astype(f32),
            MASTER + "pose": np.concatenate([o.pose for _, o, _ in hands]).astype(f32),
            MASTER + "flags": np.array([v for r, o, _ in hands for v in (
                r.buttons.get("clutch", False), o.engaged, o.inside, o.halted)], dtype=f32),
            MASTER + "tensions": np.concatenate([o.tensions for _, o, _ in hands]).astype(f32),
        }

    def events(self) -> set[str]:
        """The episode-event buttons pressed in the last master readings (pedals or keys)."""
        readings = self.runner.readings if self.runner is not None else None
        if readings is None:
            return set()
        return {b for r in readings for b in EVENTS if r.buttons.get(b, False)}

    def tick(self) -> None:
        """The master alone for one env step (between episodes; the follower still)."""
        if self.runner is not None:
            self.runner.act()

    def start_gate(self, follower, tol: float = 0.1) -> bool:
        """Run the master (follower still) until the operator's orientation, gripper and rail commands
        (X_s[3:8] per hand) are within tol (rad / opening / m) of the follower's home target, then re-latch
        the clutch there so the follower neither jumps nor swings. False if stop is pressed meanwhile."""
        if self.runner is None:
            return True
        home = follower.home_target()
        while True:
            self.tick()
            if "stop" in self.events():
                return False
            err = self.runner.output.action - home
            if np.all(np.abs(np.concatenate([err[3:8], err[11:16]])) < tol):
                self.runner.reset(home)
                return True

    def close(self) -> None:
        self.env.close()


def check_operator(master: str, operator: str) -> None:
    """ValidationError unless `operator` records with `master` (OPERATORS), naming the ones that do."""
    if master not in OPERATORS:
        raise ValidationError(f"master: {master!r} is not one of {', '.join(OPERATORS)}")
    if operator not in OPERATORS[master]:
        raise ValidationError(f"operator: {operator!r} does not record with --master {master} (choose from "
                              f"{', '.join(OPERATORS[master])})")


def make_teleop_env(follower, master: str = "sim", operator: str = "scripted", dynamixel_config=None,
                    ports: tuple[str, ...] = (), expert_factory: ExpertFactory | None = None,
                    loop_mode: str | None = None) -> Teleop:
    """The teleop env around a follower env for a recorder's --master sim|dynamixel and --operator: scripted
    (the expert moves the sim master's hands), keyboard (a person: the sim master's right hand from the keys,
    or the real master's handles with keys beside its pedals) or human (the real master); the recorder's
    event keys (EVENT_KEYS) for a person. dynamixel_config: driver YAML or DynamixelConfig (default the shipped
    one; its loop_mode says where the master loop runs, `loop_mode` overrides it); ports: (left, right) serial
    ports overriding it."""
    if master not in ("sim", "dynamixel"):
        raise ValidationError(f"master: {master!r} is not one of sim, dynamixel")
    check_operator(master, operator)
    if master == "sim":
        return Teleop(follower, "sim", operator, expert_factory=expert_factory,
                      events=EVENT_KEYS if operator == "keyboard" else None)
    from cdpr_gym.master.dynamixel.config import DynamixelConfig

    config = DynamixelConfig.load(dynamixel_config)
    if loop_mode is not None:
        config = dataclasses.replace(config, loop_mode=loop_mode)
    config = config.with_ports(**dict(zip(SIDES, ports, strict=False)))
    return Teleop(follower, "dynamixel", "human", dynamixel_config=config, events=EVENT_KEYS)


def make_source(follower, master: str = "sim", operator: str = "scripted", dynamixel_config=None,
                ports: tuple[str, ...] = (), expert_factory: ExpertFactory | None = None,
                loop_mode: str | None = None) -> Source:
    """The recorder's source for `cdpr record --master none|sim|dynamixel --operator ...` on a follower env
    (see make_teleop_env); expert_factory makes the scripted operator's expert (needed for operator
    'scripted')."""
    check_operator(master, operator)
    if operator == "scripted" and expert_factory is None:
        raise ValidationError("expert_factory: the scripted operator needs one (e.g. policies.experts.make_expert)")
    if master == "none":
        return Source(DirectExpert(follower, expert_factory), "none", "scripted")
    env = make_teleop_env(follower, master, operator, dynamixel_config, ports, expert_factory, loop_mode)
    return Source(env, master, env.operator)
