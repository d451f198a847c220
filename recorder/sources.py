"""Action sources for the recorder: where each frame's 16-D follower action comes from.

A source has `reset(env, seed)`, `act(env) -> action (16,) float32`, `master_fields()` (this frame's
`master.*` arrays), `feedback(info)`, `events() -> set of pressed buttons` (keep, rerecord, stop),
`tick()` (run the master one env step without the follower), `start_gate(env) -> bool` (wait until the hands
line up; False if stop was pressed), `features()` (the `master.*` lerobot features it fills),
`metadata()` (what replay needs to know) and `close()`.

- DirectExpert: the scripted expert's targets straight to the env (no master).
- MasterSource: the dual master through the shared core loop (MasterAgent), a real device's human operator.
- ScriptedSimMaster / KeyboardSimMaster: the sim master, the operator's hands driven by the scripted expert
  (through cdpr_gym.master.teleop's rig) or by the keyboard.

The scripted expert reaches the recorder as a factory, `expert_factory(task, control_dt=...) -> expert`
(the command layer passes policies.experts.make_expert): the recorder does not import policies.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.agent import MasterAgent, make_controller
from cdpr_gym.master.device import GIMBAL_JOINTS, PEDAL_BUTTONS
from cdpr_gym.master.inputs import KeyboardButtons
from cdpr_gym.master.operator import KeyboardTarget, Operator, hand_target_at

ExpertFactory = Callable[..., object]  # (task, control_dt=s) -> expert with reset(seed) and act(env) -> (16,)
EVENTS = tuple(b for b in PEDAL_BUTTONS if b != "clutch")  # episode events: keep, rerecord, discard, stop
EVENT_KEYS = {"n": "keep", "r": "rerecord", "x": "discard", "q": "stop", "\x1b": "stop"}  # momentary keys
FLAGS = ("clutch", "engaged", "inside", "halted")

__all__ = ["EVENTS", "DirectExpert", "KeyboardSimMaster", "MasterSource", "ReadingTap", "ScriptedSimMaster",
           "make_source"]


def _vec(names: list[str]) -> dict:
    return {"dtype": "float32", "shape": (len(names),), "names": names}


class DirectExpert:
    """The task's scripted expert fed straight to the follower (no master; no master.*)."""

    def __init__(self, task: str, control_dt: float, expert_factory: ExpertFactory) -> None:
        self.expert = expert_factory(task, control_dt=control_dt)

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
    """The dual master through the shared core loop (MasterAgent) as the action source; `human` operator (a
    real device: the person at the handles). agent: a MasterAgent whose device is a ReadingTap.
    geometries: (left, right) CdprGeometry. keyboard: KeyboardButtons for keep/rerecord/stop (or None)."""

    operator_kind = "human"

    def __init__(self, agent: MasterAgent, geometries, kind: str, keyboard: KeyboardButtons | None = None) -> None:
        if not isinstance(agent.master, ReadingTap):
            raise TypeError("agent: its master must be a ReadingTap (the recorder reads the raw readings there)")
        self.agent, self.tap, self.controller = agent, agent.master, agent.controller
        self.geometries = tuple(geometries)
        self.kind = kind
        self.keyboard = keyboard

    def features(self) -> dict:
        m = [g.m for g in self.geometries]
        return {
            "master.cable_lengths": _vec([f"{s}_cable{i}" for s, n in zip(SIDES, m, strict=True)
                                                      for i in range(n)]),
            "master.gimbal": _vec([f"{s}_{j}" for s in SIDES for j in GIMBAL_JOINTS]),
            "master.pose": _vec([f"{s}_{c}" for s in SIDES for c in ("x", "y", "z", "rx", "ry", "rz")]),
            "master.flags": _vec([f"{s}_{f}" for s in SIDES for f in FLAGS]),
            "master.tensions": _vec([f"{s}_tension{i}" for s, n in zip(SIDES, m, strict=True)
                                                 for i in range(n)]),
        }

    def metadata(self) -> dict:
        c = self.controller
        return {
            "master": self.kind,
            "operator": self.operator_kind,
            "geometry": {s: g.to_dict() for s, g in zip(SIDES, self.geometries, strict=True)},
            "calibration_l0": {"left": c.left.l0.tolist(), "right": c.right.l0.tolist()},
            "control_every": self.agent.control_every,
        }

    def reset(self, env, seed: int) -> None:
        self.agent.reset(env.unwrapped.home_target())

    def act(self, env) -> np.ndarray:
        return self.agent.act()

    def master_fields(self) -> dict:
        """This frame's raw master side: cable lengths l0 + Δl (m), gimbal joints (rad), FK pose (m, rad),
        clutch/engaged/inside-fixture/halted flags (0/1) and commanded tensions (N), left ‖ right."""
        out, (rl, rr) = self.agent.output, self.tap.last
        c = self.controller
        hands = ((rl, out.left, c.left.l0), (rr, out.right, c.right.l0))
        f32 = np.float32
        return {
            "master.cable_lengths": np.concatenate([l0 + r.delta_l for r, _, l0 in hands]).astype(f32),
            "master.gimbal": np.concatenate([r.gimbal for r, _, _ in hands]).astype(f32),
            "master.pose": np.concatenate([o.pose for _, o, _ in hands]).astype(f32),
            "master.flags": np.array([v for r, o, _ in hands for v in (
                r.buttons.get("clutch", False), o.engaged, o.inside, o.halted)], dtype=f32),
            "master.tensions": np.concatenate([o.tensions for _, o, _ in hands]).astype(f32),
        }

    def feedback(self, info: dict) -> None:
        self.agent.feedback(info)

    def events(self) -> set[str]:
        if self.tap.last is None:
            return set()
        return {b for r in self.tap.last for b in EVENTS if r.buttons.get(b, False)}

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
        self.agent.close()  # a real master's loop thread stops before its device closes
        if self.keyboard is not None:
            self.keyboard.reader.close()


class ScriptedSimMaster(MasterSource):
    """The sim master with the teleop rig's scripted operator (cdpr_gym.master.teleop): the operator's hands
    follow the task expert's follower targets through the inverse mapping (with by-eye correction and clutch
    re-centring)."""

    operator_kind = "scripted"

    def __init__(self, env, task: str, expert_factory: ExpertFactory) -> None:
        from cdpr_gym.master.teleop import MasterRig

        self.rig = MasterRig(env)
        self.rig.agent.master = ReadingTap(self.rig.master)
        super().__init__(self.rig.agent, (self.rig.master.geometry["left"], self.rig.master.geometry["right"]), "sim")
        self.expert = expert_factory(task, control_dt=env.control_dt)

    def reset(self, env, seed: int) -> None:
        self.rig.start(env, self.expert, seed)

    def act(self, env) -> np.ndarray:
        return self.rig.act(env)


class KeyboardSimMaster(MasterSource):
    """The sim master with the operator's right hand jogged from the keyboard (w/s a/d e/c, u/j i/k o/l,
    t/g trigger, y/h rotation), left hand held; space = clutch, n = keep, r = re-record, q / Esc = stop."""

    operator_kind = "keyboard"

    def __init__(self, env) -> None:
        from cdpr_gym.master.sim import SimMaster

        keyboard = KeyboardButtons(momentary=EVENT_KEYS)
        self.sim = SimMaster(buttons=(keyboard, keyboard))
        geometries = (self.sim.geometry["left"], self.sim.geometry["right"])
        agent = MasterAgent(ReadingTap(self.sim), make_controller(geometries, env.home_target()),
                            env_dt=env.control_dt)
        super().__init__(agent, geometries, "sim", keyboard)

    def reset(self, env, seed: int) -> None:
        self.sim.pre_step.clear()
        self.sim.reset()
        Operator(self.sim, "left")
        Operator(self.sim, "right", KeyboardTarget(hand_target_at(self.sim, "right"),
                                                   keys=_UnmappedKeys(self.keyboard)))
        super().reset(env, seed)


def make_source(env, task: str, master: str = "sim", operator: str = "scripted", dynamixel_config=None,
                ports: tuple[str, ...] = (), expert_factory: ExpertFactory | None = None):
    """The action source for `cdpr record --master none|sim|dynamixel --operator scripted|keyboard`;
    dynamixel_config: driver YAML (default the shipped one); ports: (left, right) serial ports overriding it;
    expert_factory: makes the scripted operator's expert (needed for operator 'scripted')."""
    if operator == "scripted" and master != "dynamixel" and expert_factory is None:
        raise ValidationError("expert_factory: the scripted operator needs one (e.g. policies.experts.make_expert)")
    if master == "none":
        if operator != "scripted":
            raise ValueError("operator: --master none records the scripted expert only")
        return DirectExpert(task, env.control_dt, expert_factory)
    if master == "sim":
        if operator == "scripted":
            return ScriptedSimMaster(env, task, expert_factory)
        if operator == "keyboard":
            return KeyboardSimMaster(env)
        raise ValueError(f"operator: {operator!r} is not one of scripted, keyboard")
    if master == "dynamixel":
        if operator == "scripted":
            raise ValueError("operator: 'scripted' drives the simulated master's hands; use --master sim")
        from cdpr_gym.master.dynamixel import DynamixelConfig, DynamixelMaster

        config = DynamixelConfig.from_yaml(dynamixel_config) if dynamixel_config else DynamixelConfig.default()
        config = config.with_ports(**dict(zip(SIDES, ports, strict=False)))
        device = DynamixelMaster(config)
        geometries = tuple(config.hands[s].load_geometry() for s in SIDES)
        l0 = device.l0
        l0 = None if any(v is None for v in l0.values()) else (l0["left"], l0["right"])
        keyboard = KeyboardButtons(momentary=EVENT_KEYS)
        tap = ReadingTap(_WithButtons(device, keyboard))
        agent = MasterAgent(tap, make_controller(geometries, env.home_target(), l0=l0), env_dt=env.control_dt)
        return MasterSource(agent, geometries, "dynamixel", keyboard)
    raise ValueError(f"master: {master!r} is not one of none, sim, dynamixel")


class _WithButtons:
    """A real master whose pedal readings are OR-ed with keyboard buttons (keep/rerecord/stop from keys)."""

    def __init__(self, device, keyboard: KeyboardButtons) -> None:
        self.device = device
        self.keyboard = keyboard

    def read(self):
        readings = self.device.read()
        for r in readings:
            pressed = self.keyboard.poll(r.timestamp)
            r.buttons = {k: r.buttons.get(k, False) or v for k, v in pressed.items()}
        return readings

    def __getattr__(self, name):
        return getattr(self.device, name)
