"""The scripted teleop: a scripted operator driving the simulated master's handles for a follower env.

The expert's desired follower targets become the operator's hand targets on the SimMaster handles, and the
env action comes out of cables → encoders → FK → clutch → mapping (the shared core loop), exactly as in
teleoperation. The expert is passed in (anything with `reset(seed)` and `act(env) -> (16,)`); this module
knows neither the experts nor the recorder, and the env only as an object with `home_target()`,
`control_dt` and (in `teleop_episode`) the gymnasium `reset` / `step`.

Operator model: invert the master→follower mapping of each hand (handle position
q = q_t0 + R_mfᵀ(X_s_pos − x_o)/s; gimbal roll/pitch/yaw from the target orientation; trigger from the
gripper; rotation joint from the rail), watch the follower command and correct the remaining error (as an
operator does by eye), and press the clutch to re-centre the hand when its target would leave the fixture
ellipsoid (the expert waits meanwhile).
"""

from __future__ import annotations

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.inputs.buttons import ManualButtons
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import VirtualHand, hand_target_at
from cdpr_gym.teleop.cycle import CONTROL_EVERY, make_controller
from cdpr_gym.teleop.runner import make_runner
from cdpr_gym.teleop.targets import RateLimitedTarget

__all__ = ["ScriptedTeleop", "ScriptedOperator", "teleop_episode"]


class ScriptedOperator:
    """Drives both hands of a SimMaster toward desired follower targets (16,) through the inverse mapping.

    margin: re-centre (clutch) when the hand target's fixture level Σ((q − c)/r)² exceeds it (1 = the wall).
    correct: per-step gain of the by-eye correction of the follower command error. speed m/s, ang_speed rad/s:
    hand speed limits.
    """

    def __init__(
        self,
        master: SimMaster,
        runner: make_runner,
        buttons: tuple[ManualButtons, ManualButtons],
        margin: float = 0.75,
        correct: float = 0.3,
        speed: float = 0.6,
        ang_speed: float = 4.0,
    ) -> None:
        self.master, self.runner, self.buttons = master, runner, buttons
        self.margin, self.correct = float(margin), float(correct)
        self.hands = [runner.controller.left, runner.controller.right]
        self.sources = [RateLimitedTarget(hand_target_at(master, s), speed, ang_speed) for s in SIDES]
        self.virtual_hands = [VirtualHand(master, s, src) for s, src in zip(SIDES, self.sources, strict=True)]
        self.offset = np.zeros((2, 8))  # by-eye correction in follower units
        self._prev: np.ndarray | None = None
        self.phase = ["follow", "follow"]
        self.clutches = 0

    @property
    def busy(self) -> bool:
        """True while a hand is re-centring (the follower holds; the expert should wait)."""
        return any(p != "follow" for p in self.phase)

    def hand_goal(self, k: int, desired: np.ndarray) -> np.ndarray:
        """Hand target (8,) on the master for one arm's follower target (8,), by the inverse mapping."""
        return self.hands[k].mapping.master_target(desired)

    def update(self, desired: np.ndarray, action: np.ndarray) -> None:
        """One env step: desired follower target (16,), action (16,) the follower got last."""
        if self._prev is None:
            self._prev = desired.copy()
        for k in range(2):
            hand, src, btn = self.hands[k], self.sources[k], self.buttons[k]
            want, got = desired[8 * k : 8 * k + 8], action[8 * k : 8 * k + 8]
            if self.phase[k] == "follow":
                if not hand.mapping.engaged:
                    continue
                out = self.runner.output
                halted = out is None or (out.left, out.right)[k].halted
                if not halted and np.abs(want - self._prev[8 * k : 8 * k + 8]).max() < 1e-4:  # settled target
                    err = want - got
                    err[3:6] = (err[3:6] + np.pi) % (2 * np.pi) - np.pi
                    self.offset[k] += self.correct * err
                    self.offset[k] = np.clip(self.offset[k], -0.02, 0.02)
                goal = self.hand_goal(k, want + self.offset[k])
                if hand.fixture.level(goal[:3]) > self.margin:
                    btn.set("clutch", True)  # hold the follower and bring the hand back to the centre
                    self.phase[k] = "recentre"
                    self.clutches += 1
                    centre = np.array(src.target)
                    centre[:3] = hand.fixture.centre
                    src.set_goal(centre)
                else:
                    src.set_goal(goal)
            elif self.phase[k] == "recentre":
                pos = self.master.handle_pose(SIDES[k])[0]
                if src.reached() and np.linalg.norm(pos - hand.fixture.centre) < 0.01:
                    btn.set("clutch", False)  # re-engage: q_t0 and x_o re-latch, no jump
                    self.phase[k] = "follow"
        self._prev = desired.copy()


class ScriptedTeleop:
    """SimMaster + scripted operator + core controller + runner for one follower env, reusable across episodes.
    scale: the mapping's translation scaling (follower m per master m). controller: make_controller options
    (orientation_hold, tension_mode, pretension). `monitors` (callables(master)) join the master's pre_step hooks
    at every reset: they run once per core cycle (e.g. a platform tilt log).

    Per episode: `start(env, expert, seed)` after the env's reset, then `act(env)` per env step gives the
    follower action (16,) and `runner.feedback(info)` takes the step's info.
    """

    def __init__(
        self,
        env,
        control_every: int = CONTROL_EVERY,
        delay: float = 0.0,
        jitter: float = 0.0,
        seed: int = 0,
        scale: float = 1.0,
        controller: dict | None = None,
        **master_kwargs,
    ) -> None:
        self.env = env
        self.monitors: list = []
        self.buttons = (ManualButtons(), ManualButtons())
        self.master = SimMaster(buttons=self.buttons, seed=seed, **master_kwargs)
        home = env.home_target()
        self.controller = make_controller(
            (self.master.geometry["left"], self.master.geometry["right"]), home, scale=scale, rail_gain=0.1,
            **(controller or {}),
        )
        self.runner = make_runner(
            self.master,
            self.controller,
            env_dt=env.control_dt,
            step_dt=lambda: env.next_step_dt,  # the follower's next step: master and follower in lockstep
            control_every=control_every,
            delay=delay,
            jitter=jitter,
            seed=seed,
        )
        self.operator: ScriptedOperator | None = None
        self._expert = None
        self._action = self._desired = None

    def reset(self) -> None:
        """Master at home, hands on the handles, clutches released, mappings aligned with the follower home."""
        self.master.pre_step.clear()
        self.master.reset()
        for b in self.buttons:
            b.set("clutch", False)
        self.runner.reset(self.env.home_target())
        self.operator = ScriptedOperator(self.master, self.runner, self.buttons)
        self.master.pre_step.extend(self.monitors)

    def start(self, env, expert, seed: int) -> None:
        """Begin an episode of `expert` (reset to `seed`) on the freshly reset env: scripted reset, a first master
        cycle that engages both hands at home, the expert's first target."""
        expert.reset(seed)
        self.reset()
        self._expert = expert
        self._action = self.runner.act()
        self._desired = expert.act(env)

    def act(self, env) -> np.ndarray:
        """One env step of the master: the expert's next target (it waits while a hand re-centres) to the
        operator, the master loop for env_dt s; the follower action (16,) float32."""
        if not self.operator.busy:
            self._desired = self._expert.act(env)
        self.operator.update(np.asarray(self._desired, dtype=float), np.asarray(self._action, dtype=float))
        self._action = self.runner.act()
        return self._action


def teleop_episode(env, expert, scripted: ScriptedTeleop, seed: int):
    """One scripted-teleop episode through the master: yields (obs, info) after every env step until the
    episode terminates or truncates. env: the gymnasium env (wrapped); expert: reset(seed), act(env)."""
    base = env.unwrapped
    env.reset(seed=seed)
    scripted.start(base, expert, seed)
    while True:
        obs, _, terminated, truncated, info = env.step(scripted.act(base))
        scripted.runner.feedback(info)
        yield obs, info
        if terminated or truncated:
            return
