"""Action sources for the recorder: where each frame's 16-D follower action comes from.

A source has `reset(env, seed)`, `act(env) -> action (16,) float32`, `master_fields()` (this frame's
`observation.master.*` arrays), `feedback(info)`, `events() -> set of pressed buttons` (keep, rerecord, stop),
`tick()` (run the master one env step without the follower), `start_gate(env) -> bool` (wait until the hands
line up; False if stop was pressed), `features()` (the `observation.master.*` lerobot features it fills),
`metadata()` (what replay needs to know) and `close()`.

- DirectExpert: the scripted expert's targets straight to the env (no master).
- MasterSource: the dual master (SimMaster or DynamixelMaster) through the shared core loop (MasterAgent);
  on the sim master the operator's hands follow the scripted expert (`scripted`) or the keyboard (`keyboard`).
"""

from __future__ import annotations

import numpy as np

from cdpr_gym.core.kinematics import euler_from_rotation, rotation_xyz
from cdpr_gym.master.agent import MasterAgent, make_controller
from cdpr_gym.master.device import GIMBAL_JOINTS
from cdpr_gym.master.inputs import AnyButtons, KeyboardButtons
from cdpr_gym.master.operator import KeyboardTarget, Operator, RateLimitedTarget, hand_target_at
from policies.experts import make_expert

SIDES = ("left", "right")
EVENT_BUTTONS = ("keep", "rerecord", "stop")
FLAGS = ("clutch", "engaged", "inside", "halted")

__all__ = ["DirectExpert", "MasterSource", "ReadingTap", "make_source"]


def _vec(names: list[str]) -> dict:
    return {"dtype": "float32", "shape": (len(names),), "names": names}


class DirectExpert:
    """The task's scripted expert fed straight to the follower (no master; no observation.master.*)."""

    kind = "direct"

    def __init__(self, task: str, control_dt: float) -> None:
        self.expert = make_expert(task, control_dt=control_dt)

    def features(self) -> dict:
        return {}

    def metadata(self) -> dict:
        return {"master": "none", "operator": "scripted"}

    def reset(self, env, seed: int) -> None:
        self.expert.reset(seed)

    def act(self, env) -> np.ndarray:
        return self.expert.act(env)

    def master_fields(self) -> dict:
        return {}

    def feedback(self, info: dict) -> None:
        pass

    def events(self) -> set[str]:
        return set()

    def tick(self) -> None:
        pass

    def start_gate(self, env) -> bool:
        return True

    def close(self) -> None:
        pass


class ReadingTap:
    """A MasterDevice wrapper that keeps the last readings it passed on (`last`); all else is the device's."""

    def __init__(self, device) -> None:
        self.device = device
        self.last = None

    def read(self):
        self.last = self.device.read()
        return self.last

    def __getattr__(self, name):
        return getattr(self.device, name)


class _UnmappedKeys:
    """The keys a KeyboardButtons did not map, handed on to a KeyboardTarget."""

    def __init__(self, buttons: KeyboardButtons) -> None:
        self.buttons = buttons

    def keys(self) -> list[str]:
        out, self.buttons.unmapped[:] = list(self.buttons.unmapped), []
        return out


class MasterSource:
    """The dual master as the action source.

    device: 'sim' (SimMaster, MuJoCo) or a MasterDevice instance (e.g. DynamixelMaster). operator: 'scripted'
    (sim only: each hand follows the expert's follower targets through the inverse of the mapping), 'keyboard'
    (sim: jog the right hand, space = clutch, n/r/q = keep/rerecord/stop) or 'human' (a real device's
    operator). geometries: (left, right) CdprGeometry of the device. control_dt: s per env step.
    """

    def __init__(self, task: str, control_dt: float, home: np.ndarray, device="sim", operator: str = "scripted",
                 geometries=None, l0=None, keyboard: KeyboardButtons | None = None) -> None:
        from cdpr_gym.master.sim import SimMaster

        if device != "sim" and operator == "scripted":
            raise ValueError("operator: 'scripted' drives the simulated master's hands; use --master sim")
        self.kind = "sim" if device == "sim" else getattr(device, "kind", type(device).__name__)
        self.operator_kind = operator
        self.keyboard = keyboard if keyboard is not None else (KeyboardButtons() if operator != "scripted" else None)
        if device == "sim":
            buttons = (self.keyboard, self.keyboard) if self.keyboard is not None else None
            device = SimMaster(buttons=buttons)
            geometries = (device.geometry["left"], device.geometry["right"])
        self.device = device
        self.sim = device if self.kind == "sim" else None
        self.geometries = tuple(geometries)
        self.tap = ReadingTap(device)
        self.home = np.asarray(home, dtype=float)
        self.controller = make_controller(self.geometries, self.home, l0=l0)
        self.agent = MasterAgent(self.tap, self.controller, env_dt=control_dt)
        self.expert = make_expert(task, control_dt=control_dt) if operator == "scripted" else None
        self._operators: list[Operator] = []
        self._goals: list[RateLimitedTarget] = []

    # ------------------------------------------------------------------ description
    def features(self) -> dict:
        m = [g.m for g in self.geometries]
        return {
            "observation.master.cable_lengths": _vec([f"{s}_cable{i}" for s, n in zip(SIDES, m, strict=True)
                                                      for i in range(n)]),
            "observation.master.gimbal": _vec([f"{s}_{j}" for s in SIDES for j in GIMBAL_JOINTS]),
            "observation.master.pose": _vec([f"{s}_{c}" for s in SIDES for c in ("x", "y", "z", "rx", "ry", "rz")]),
            "observation.master.flags": _vec([f"{s}_{f}" for s in SIDES for f in FLAGS]),
            "observation.master.tensions": _vec([f"{s}_tension{i}" for s, n in zip(SIDES, m, strict=True)
                                                 for i in range(n)]),
        }

    def metadata(self) -> dict:
        c = self.controller
        meta = {
            "master": self.kind,
            "operator": self.operator_kind,
            "geometry": {s: g.to_dict() for s, g in zip(SIDES, self.geometries, strict=True)},
            "calibration_l0": {"left": c.left.l0.tolist(), "right": c.right.l0.tolist()},
        }
        if self.sim is not None:
            meta["sim_master"] = {"anchor_error": self.sim.anchor_error, "encoder_noise": self.sim.encoder_noise,
                                  "timestep": self.sim.timestep}
        return meta

    # ------------------------------------------------------------------ episode
    def reset(self, env, seed: int) -> None:
        for op in self._operators:
            op.detach()
        self._operators, self._goals = [], []
        if self.sim is not None:
            self.sim.reset()
            for side in SIDES:
                start = hand_target_at(self.sim, side)
                if self.operator_kind == "keyboard" and side == "right":
                    source = KeyboardTarget(start, keys=_UnmappedKeys(self.keyboard))
                else:
                    source = RateLimitedTarget(start, max_speed=0.4, max_ang_speed=3.0)
                    self._goals.append(source)
                self._operators.append(Operator(self.sim, side, source))
        if self.expert is not None:
            self.expert.reset(seed)
        self.agent.reset(env.unwrapped.home_target())

    def _hand_goal(self, k: int, target: np.ndarray) -> np.ndarray:
        """Hand target (8,) that makes hand k's mapping give the follower target (8,): the mapping inverted."""
        side = SIDES[k]
        mp = self.controller.left.mapping if k == 0 else self.controller.right.mapping
        if mp.engaged:
            q_t0, x_o = mp.q_t0, mp.x_o
        else:  # engages at the next cycle, where the handle is now
            q_t0, x_o = self.sim.handle_pose(side)[0], mp.X_s[:3]
        R = mp.rotation
        pos = q_t0 + R.T @ (target[:3] - x_o) / mp.scale
        Rg = R.T @ rotation_xyz(target[3:6]) @ mp.orientation_offset.T @ R
        trigger = mp.trigger_closed + target[6] * (mp.trigger_open - mp.trigger_closed)
        rotation = (target[7] - mp.redundant_offset) / mp.redundant_gain
        return np.concatenate([pos, euler_from_rotation(Rg), [trigger, rotation]])

    def act(self, env) -> np.ndarray:
        if self.expert is not None:
            target = np.asarray(self.expert.act(env), dtype=float)
            for k, goal in enumerate(self._goals):
                goal.set_goal(self._hand_goal(k, target[8 * k : 8 * k + 8]))
        return self.agent.act()

    def master_fields(self) -> dict:
        out, (rl, rr) = self.agent.output, self.tap.last
        c = self.controller
        hands = ((rl, out.left, c.left.l0), (rr, out.right, c.right.l0))
        f32 = np.float32
        return {
            "observation.master.cable_lengths": np.concatenate([l0 + r.delta_l for r, _, l0 in hands]).astype(f32),
            "observation.master.gimbal": np.concatenate([r.gimbal for r, _, _ in hands]).astype(f32),
            "observation.master.pose": np.concatenate([o.pose for _, o, _ in hands]).astype(f32),
            "observation.master.flags": np.array([v for r, o, _ in hands for v in (
                r.buttons.get("clutch", False), o.engaged, o.inside, o.halted)], dtype=f32),
            "observation.master.tensions": np.concatenate([o.tensions for _, o, _ in hands]).astype(f32),
        }

    def feedback(self, info: dict) -> None:
        self.agent.feedback(info)

    def events(self) -> set[str]:
        if self.tap.last is None:
            return set()
        return {b for r in self.tap.last for b in EVENT_BUTTONS if r.buttons.get(b, False)}

    def tick(self) -> None:
        self.agent.act()

    def start_gate(self, env, tol: float = 0.1) -> bool:
        """Run the master (follower still) until the operator's orientation, gripper and rail commands
        (X_s[3:8] per hand) are within tol (rad / opening / m) of the follower's home target, then re-latch
        the clutch there so the follower neither jumps nor swings. False if stop is pressed meanwhile."""
        home = env.unwrapped.home_target()
        while True:
            self.tick()
            if "stop" in self.events():
                return False
            err = self.agent.output.action - home
            if np.all(np.abs(np.concatenate([err[3:8], err[11:16]])) < tol):
                self.agent.reset(home)
                return True

    def close(self) -> None:
        self.device.close()
        if self.keyboard is not None:
            self.keyboard.reader.close()


def make_source(task: str, control_dt: float, home: np.ndarray, master: str = "sim", operator: str = "scripted",
                dynamixel_config=None):
    """The action source for `cdpr record --master none|sim|dynamixel --operator scripted|keyboard`."""
    if master == "none":
        if operator != "scripted":
            raise ValueError("operator: --master none records the scripted expert only")
        return DirectExpert(task, control_dt)
    if master == "sim":
        return MasterSource(task, control_dt, home, "sim", operator)
    if master == "dynamixel":
        from cdpr_gym.master.dynamixel import DynamixelConfig, DynamixelMaster

        config = DynamixelConfig.from_yaml(dynamixel_config) if dynamixel_config else DynamixelConfig.default()
        device = DynamixelMaster(config)
        geometries = tuple(config.hands[s].load_geometry() for s in SIDES)
        l0 = device.l0
        l0 = None if any(v is None for v in l0.values()) else (l0["left"], l0["right"])
        keyboard = KeyboardButtons()
        return MasterSource(task, control_dt, home, _WithButtons(device, keyboard), "human", geometries, l0, keyboard)
    raise ValueError(f"master: {master!r} is not one of none, sim, dynamixel")


class _WithButtons:
    """A real master whose pedal readings are OR-ed with keyboard buttons (keep/rerecord/stop from keys)."""

    kind = "dynamixel"

    def __init__(self, device, keyboard: KeyboardButtons) -> None:
        self.device = device
        self.buttons = AnyButtons(keyboard)

    def read(self):
        readings = self.device.read()
        for r in readings:
            pressed = self.buttons.poll(r.timestamp)
            r.buttons = {k: r.buttons.get(k, False) or v for k, v in pressed.items()}
        return readings

    def __getattr__(self, name):
        return getattr(self.device, name)
