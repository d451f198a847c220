"""The teleop system as a gymnasium env: the dual master (sim or real) as the action source of a follower env.

    env = gym.make("cdpr_gym/PickPlaceTeleop-v0", master="sim", operator="agent", obs_type="state")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.unwrapped.hold_action())

`Teleop` wraps a follower env (FollowerEnv) and before every follower step runs the master loop for one env step
(control_dt s) with the shared machinery: make_runner + the core DualController (FK → clutch/mapping → fixture →
tensions), for the sim master in exact 1 kHz lockstep physics substeps (deterministic), for the real master paced
by the wall clock. Who moves the master's hands (`operator`):

- "agent" (sim): the action is the operator's two hands, Box(18,) float32, left 9 ‖ right 9, per hand
  HAND_FIELDS: x, y, z the absolute handle target in the master's frame (m, within the workspace box
  pose_lower..pose_upper), roll, pitch, yaw the handle orientation (XYZ Euler, rad: the gimbal angles while the
  platform is level), trigger and rotation (rad) and clutch (≥ 0.5 pressed: the follower holds, the hand
  re-centres freely). The sim master's operator hand model (VirtualHand: spring-dampers to a target moving at most
  hand_speed m/s, hand_ang_speed rad/s) moves the handles there. `hold_action()` keeps both hands where they are.
- "scripted" (sim): the task's scripted expert moves the hands (cdpr_gym.teleop.scripted's ScriptedOperator, with
  clutch re-centring); `step(None)`.
- "keyboard" (sim): a person jogs both hands from the keyboard (KeyboardTarget keys; `hand_keys`: Tab / 1 / 2
  choose the hand they move, right at first; space = clutch) and, when one is present, a gamepad (EvdevGamepad:
  one stick per hand); `step(None)`.
- "human" (dynamixel): the person at the real master's handles (pedal clutch); `step(None)`.
  dynamixel_config: the driver YAML (path or DynamixelConfig; default the shipped one). loop: where the real
  master's loop runs, "thread" or "process" (its own process with shared memory; default: the config's
  loop_mode; see cdpr_gym.teleop.runner).

`events` {key: button} maps keys of a person's keyboard to the episode-event buttons (keep, rerecord, discard,
stop; a recorder's controls): the keyboard operator's keys, or with the real master a keyboard beside its pedals
(OR-ed with them; space toggles the clutch there too). `act(action)` runs the master side of a step alone (the
follower action, the follower not stepped) and `reset_master(seed)` the master side of a reset, for a caller that
steps the follower itself.

For the operators other than "agent" the action space is the follower's (the action they produce). `info` is
the follower's plus `action` (16,) float32 the follower action the master produced, `action_names` (16 names)
and `master`: per side {pose (6,) FK pose m/rad, clutch, inside (the virtual wall), halted, tensions (8,) N}.

Seeding: reset(seed=s) resets the follower, the master (sim: physics at home, hands on the handles, clutches
released), the core loop, the link jitter draws and the expert from s, so the same seed gives the same trajectory
in sim. The device's own randomness (SimMaster anchor_error, encoder_noise) is drawn from the `seed` kwarg.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cdpr_gym.config import SIDES
from cdpr_gym.envs.follower_env import check_action
from cdpr_gym.errors import ValidationError
from cdpr_gym.inputs.buttons import AnyButtons
from cdpr_gym.inputs.devices import find_gamepad
from cdpr_gym.inputs.keyboard import AnyKeys, HandKeys, KeyboardButtons, KeyReader
from cdpr_gym.master.sim.hand import VirtualHand, hand_target_at
from cdpr_gym.teleop.cycle import CONTROL_EVERY, make_controller
from cdpr_gym.teleop.operators import OPERATORS
from cdpr_gym.teleop.runner import LOOP_MODES, make_runner
from cdpr_gym.teleop.scripted import ScriptedTeleop
from cdpr_gym.teleop.targets import KeyboardTarget, RateLimitedTarget

__all__ = ["HAND_FIELDS", "Teleop", "make_teleop"]

HAND_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw", "trigger", "rotation", "clutch")
DEFAULT_EXPERT = "policies.experts:make_expert"

ExpertFactory = Callable[..., object]  # (task, control_dt=s) -> expert with reset(seed) and act(env) -> (16,)


class Teleop(gym.Wrapper):
    """A follower env driven through the dual master; see the module docstring for master / operator.

    expert_factory: makes the "scripted" operator's expert, `expert_factory(task, control_dt=s)`.
    scale: translation scaling (follower m per master m). control_every: physics substeps per core cycle
    (2 → 500 Hz). delay, jitter: master → follower link latency, s. seed: the sim device's randomness.
    keys: the keyboard operator's key reader (anything with keys(); default the terminal). sim_kwargs: SimMaster
    options (anchor_error, encoder_noise, ...).
    """

    def __init__(
        self,
        env: gym.Env,
        master: str = "sim",
        operator: str = "agent",
        expert_factory: ExpertFactory | None = None,
        dynamixel_config=None,
        scale: float = 1.0,
        control_every: int = CONTROL_EVERY,
        delay: float = 0.0,
        jitter: float = 0.0,
        hand_speed: float = 0.6,
        hand_ang_speed: float = 4.0,
        keys=None,
        seed: int = 0,
        events: dict[str, str] | None = None,
        loop: str | None = None,
        **sim_kwargs,
    ) -> None:
        super().__init__(env)
        _check_options(master, operator, expert_factory, loop, sim_kwargs)
        self.master_kind, self.operator = master, operator
        self.follower = follower = env.unwrapped
        self._reader = None
        link = {"control_every": control_every, "delay": delay, "jitter": jitter}
        if master == "sim":
            geometries = self._open_sim(keys, events, seed, scale, link, sim_kwargs)
            if operator == "scripted":
                self.expert = expert_factory(follower.task_def.name, control_dt=follower.control_dt)
            self._speeds = (float(hand_speed), float(hand_ang_speed))
        else:
            geometries = self._open_real(dynamixel_config, loop, keys, events, scale, link)
        self.action_names = list(follower.action_names)
        if operator == "agent":
            self.hand_names = [f"{s}_{f}" for s in SIDES for f in HAND_FIELDS]
            lo, hi = np.array(self.device.gimbal_spec.ranges, dtype=float).T
            low = np.concatenate([np.r_[g.pose_lower[:3], lo, 0.0] for g in geometries])
            high = np.concatenate([np.r_[g.pose_upper[:3], hi, 1.0] for g in geometries])
            self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
            self._low, self._high = low, high
        self.sources: list = []
        self._action = follower.home_target()
        follower.hold_action = self.hold_action  # env.unwrapped.hold_action() on the gym.make'd env

    def _keyboard(self, keys, events: dict[str, str]) -> KeyboardButtons:
        """Pedal buttons from keys: `keys`, or the terminal (restored on close)."""
        self._reader = KeyReader() if keys is None else None
        return KeyboardButtons(keys or self._reader, momentary=events)

    def _open_sim(self, keys, events, seed: int, scale: float, link: dict, sim_kwargs: dict) -> list:
        """The sim master in the scripted scripted (its runner in lockstep); the keyboard operator's keys and gamepad
        press its buttons. The (left, right) geometries."""
        self.scripted = ScriptedTeleop(self.follower, seed=seed, scale=scale, **link, **sim_kwargs)
        self.device, self.runner = self.scripted.master, self.scripted.runner
        if self.operator == "keyboard":
            self.keyboard = self._keyboard(keys, events or {})
            self.gamepad = find_gamepad()  # when one is present: both hands from its sticks, its buttons too
            self.device.buttons = dict.fromkeys(SIDES, AnyButtons(self.keyboard, self.gamepad)
                                                if self.gamepad else self.keyboard)
        return [self.device.geometry[s] for s in SIDES]

    def _open_real(self, dynamixel_config, loop: str | None, keys, events, scale: float, link: dict) -> list:
        """The real master and its runner: its loop on a thread (the device opened here) or in its own process
        (the device opened there); a keyboard beside the pedals when `events`. The (left, right) geometries."""
        from cdpr_gym.master.dynamixel.config import DynamixelConfig
        from cdpr_gym.master.dynamixel.master import DynamixelMaster, DynamixelOpener

        config = DynamixelConfig.load(dynamixel_config)
        loop = loop or config.loop_mode
        self.device = DynamixelOpener(config) if loop == "process" else DynamixelMaster(config)
        try:
            geometries = [config.hands[s].load_geometry() for s in SIDES]
            l0 = self.device.l0
            l0 = None if any(v is None for v in l0.values()) else (l0["left"], l0["right"])
            controller = make_controller(tuple(geometries), self.follower.home_target(), scale=scale, l0=l0)
            buttons = self._keyboard(keys, events) if events else None
            follower = self.follower
            self.runner = make_runner(self.device, controller, loop=loop, env_dt=follower.control_dt, buttons=buttons,
                                      step_dt=lambda: follower.next_step_dt, **link)  # paced as the follower steps
        except BaseException:
            if loop != "process":
                self.device.close()
            if self._reader is not None:
                self._reader.close()
            raise
        return geometries

    # ----------------------------------------------------------------- the operator's hands
    def _hands(self) -> None:
        """Put the operator's hands on the freshly reset sim master's handles (agent / keyboard)."""
        dev = self.device
        dev.pre_step.clear()
        if self.operator == "agent":
            self.sources = [RateLimitedTarget(hand_target_at(dev, s), *self._speeds) for s in SIDES]
        else:  # keyboard: the jog keys move one hand at a time (Tab / 1 / 2 switch), a gamepad's sticks both
            self.keyboard.unmapped.clear()
            self.hand_keys = HandKeys(self.keyboard)
            self.sources = [KeyboardTarget(hand_target_at(dev, s), keys=AnyKeys(self.hand_keys.side(s), *(
                (self.gamepad.side(s),) if self.gamepad else ()))) for s in SIDES]
        for side, src in zip(SIDES, self.sources, strict=True):
            VirtualHand(dev, side, src)

    def hold_action(self) -> np.ndarray:
        """The "agent" operator's action (18,) float32 that keeps both hands where they are, clutch released."""
        if self.operator != "agent":
            raise ValidationError(f"hold_action: the {self.operator!r} operator takes no hand actions")
        a = np.concatenate([np.r_[hand_target_at(self.device, s), 0.0] for s in SIDES])
        return np.clip(a, self._low, self._high).astype(np.float32)

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.reset_master(seed)
        return obs, {**info, **self._master_info()}

    def reset_master(self, seed: int | None = None) -> None:
        """The master side of reset(seed), for a follower already reset to `seed`."""
        home = self.follower.home_target()
        if seed is not None:
            self.runner.seed(seed)
        if self.master_kind == "sim":
            if self.operator == "scripted":
                self.scripted.start(self.follower, self.expert, seed)
            else:
                self.scripted.reset()
                self._hands()
        else:
            self.runner.reset(home)
        self._action = home

    def step(self, action=None):
        obs, reward, terminated, truncated, info = self.env.step(self.act(action))
        self.runner.feedback(info)
        return obs, reward, terminated, truncated, {**info, **self._master_info()}

    def act(self, action=None) -> np.ndarray:
        """The master side of step(action): the operator and the master loop for one env step (control_dt s);
        the follower action (16,) float32 it produced. The follower is not stepped."""
        if self.operator == "agent":
            a = check_action(action, self.hand_names, self._low, self._high)
            for k, (src, btn) in enumerate(zip(self.sources, self.scripted.buttons, strict=True)):
                src.set_goal(a[9 * k : 9 * k + 8])
                btn.set("clutch", a[9 * k + 8] >= 0.5)
        elif action is not None:
            raise ValidationError(f"action: the {self.operator!r} operator moves the master; step(None)")
        if self.operator == "scripted":
            self._action = self.scripted.act(self.follower)
        else:
            self._action = self.runner.act()
        return self._action

    def _master_info(self) -> dict:
        """info's action (16,) float32, action_names and (once the master loop ran) master: per side pose,
        clutch, inside, halted, tensions."""
        info = {"action": np.asarray(self._action, dtype=np.float32), "action_names": self.action_names}
        out = self.runner.output
        if out is not None:
            info["master"] = {
                side: {"pose": hand.pose.copy(), "clutch": not hand.engaged, "inside": bool(hand.inside),
                       "halted": bool(hand.halted), "tensions": hand.tensions.copy()}
                for side, hand in zip(SIDES, (out.left, out.right), strict=True)
            }
        return info

    def close(self) -> None:
        self.runner.close()  # a real master's loop thread stops before its device closes
        if self._reader is not None:
            self._reader.close()
        if getattr(self, "gamepad", None) is not None:
            self.gamepad.close()
        super().close()


def _check_options(master: str, operator: str, expert_factory, loop: str | None, sim_kwargs: dict) -> None:
    """ValidationError naming the first option that does not fit the master."""
    if master not in OPERATORS:
        raise ValidationError(f"master: {master!r} is not one of {', '.join(OPERATORS)}")
    if operator not in OPERATORS[master]:
        raise ValidationError(f"operator: {operator!r} does not drive the {master} master "
                              f"(choose from {', '.join(OPERATORS[master])})")
    if operator == "scripted" and expert_factory is None:
        raise ValidationError("expert_factory: the scripted operator needs one (e.g. policies.experts.make_expert)")
    if master != "sim" and sim_kwargs:
        raise ValidationError(f"{sorted(sim_kwargs)[0]}: a sim master option, not for master {master!r}")
    if loop is not None and (master == "sim" or loop not in LOOP_MODES):
        raise ValidationError(f"loop: {loop!r} is for the real master's loop ({', '.join(LOOP_MODES)}); the sim "
                              "master runs in lockstep" if master == "sim" else
                              f"loop: expected one of {', '.join(LOOP_MODES)}, got {loop!r}")


def _resolve(dotted: str) -> ExpertFactory:
    """A callable from 'module:name', imported when called."""
    import importlib

    module, _, name = dotted.partition(":")
    return getattr(importlib.import_module(module), name)


def make_teleop(
    task: str,
    master: str = "sim",
    operator: str = "agent",
    expert_factory: ExpertFactory | str | None = None,
    dynamixel_config=None,
    scale: float = 1.0,
    control_every: int = CONTROL_EVERY,
    delay: float = 0.0,
    jitter: float = 0.0,
    hand_speed: float = 0.6,
    hand_ang_speed: float = 4.0,
    keys=None,
    seed: int = 0,
    events: dict[str, str] | None = None,
    sim_kwargs: dict | None = None,
    loop: str | None = None,
    **follower_kwargs,
) -> Teleop:
    """Entry point of the registered teleop ids (cdpr_gym/PickPlaceTeleop-v0, ...): the task's FollowerEnv
    (follower_kwargs: obs_type, cameras, image_size, control_dt, render_mode, ...) wrapped in Teleop.

    expert_factory: a callable, or a 'module:name' string; for operator "scripted" it defaults to
    'policies.experts:make_expert', imported here by name when the env is made (cdpr_gym below the CLI layer
    never imports policies statically). sim_kwargs: SimMaster options."""
    from cdpr_gym.envs.follower_env import FollowerEnv

    if operator == "scripted" and expert_factory is None:
        expert_factory = DEFAULT_EXPERT
    if isinstance(expert_factory, str):
        expert_factory = _resolve(expert_factory)
    env = FollowerEnv(task, **follower_kwargs)
    return Teleop(env, master=master, operator=operator, expert_factory=expert_factory,
                  dynamixel_config=dynamixel_config, scale=scale, control_every=control_every, delay=delay,
                  jitter=jitter, hand_speed=hand_speed, hand_ang_speed=hand_ang_speed, keys=keys, seed=seed,
                  events=events, loop=loop, **(sim_kwargs or {}))
