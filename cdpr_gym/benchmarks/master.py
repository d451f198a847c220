"""`cdpr bench master`: the full teleop loop with the simulated master, as a real-time factor (sim s per wall s).

Loop per env step (20 ms): the operator model moves both hands along a scripted path; 20 master physics steps
at 1 kHz with the shared core loop (FK → mapping → fixture → tensions) every substep (1 kHz) or every second
(500 Hz, the scripted experts' and DESIGN's rate); then one follower env step (state obs, 20 physics steps at
1 kHz). No rendering. Anchor: real time (1.0); target ≥ 5×. Best of five runs: the shared 2-core machine
swings about 2× with load. Also the parts on their own (master physics with the operators, one core dual
cycle), without anchors, and the teleop env (`cdpr_gym/PickPlaceTeleop-v0`, runner operator holding its hands,
core 500 Hz) against the follower env alone (`cdpr_gym/PickPlace-v0`), in env steps/s.
Cases: {"case", "ours", "anchor", "unit", "ratio", "note"}.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.envs.follower_env import FollowerEnv
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import VirtualHand, hand_target_at
from cdpr_gym.teleop.cycle import make_controller
from cdpr_gym.teleop.runner import make_runner
from cdpr_gym.teleop.targets import WaypointTrajectory

TARGET = 5.0  # × real time


def _setup(control_every: int):
    env = FollowerEnv("pick_place", obs_type="state")
    env.reset(seed=0)
    sm = SimMaster()
    for k, s in enumerate(SIDES):
        x0 = hand_target_at(sm, s)
        sign = 1.0 if k == 0 else -1.0
        out = x0 + [0.06 * sign, 0.05, 0.04, 0.1, 0, 0.2, 0.3, 0.5]
        path = np.array([x0, out, x0, x0 + [0, -0.05, -0.04, 0, 0, 0, 0, 0]])
        VirtualHand(sm, s, WaypointTrajectory(np.vstack([path] * 10), max_speed=0.2))
    ctl = make_controller((sm.geometry["left"], sm.geometry["right"]), env.home_target())
    runner = make_runner(sm, ctl, env_dt=env.control_dt, control_every=control_every)
    runner.reset(env.home_target())
    return env, sm, runner


def full_loop_rtf(control_every: int, env_steps: int = 100, repeats: int = 5) -> float:
    """Real-time factor of master + core + follower for `env_steps` env steps (best of `repeats`)."""
    best = 0.0
    for _ in range(repeats):
        env, sm, runner = _setup(control_every)
        t = time.perf_counter()
        for _ in range(env_steps):
            _, _, _, _, info = env.step(runner.act())
            runner.feedback(info)
        best = max(best, env_steps * env.control_dt / (time.perf_counter() - t))
    return best


def parts(env_steps: int = 50) -> tuple[float, float]:
    """(master physics steps/s with both operators, core dual cycles/s), both timed inside the running loop."""
    env, sm, runner = _setup(1)
    spent = {"core": 0.0, "physics": 0.0}
    cycle, step = runner.controller.cycle, sm.step

    def timed(key, fn):
        def wrapper(*a, **kw):
            t = time.perf_counter()
            out = fn(*a, **kw)
            spent[key] += time.perf_counter() - t
            return out
        return wrapper

    runner.controller.cycle = timed("core", cycle)
    sm.step = timed("physics", step)
    for _ in range(env_steps):
        env.step(runner.act())
    n = env_steps * runner.substeps
    return n / spent["physics"], n / spent["core"]


def teleop_env_rate(env_steps: int = 100, repeats: int = 3) -> tuple[float, float]:
    """(teleop env steps/s, follower env steps/s alone), both gym.make'd with state obs, best of `repeats`."""
    best = [0.0, 0.0]
    for k, env_id in enumerate(("cdpr_gym/PickPlaceTeleop-v0", "cdpr_gym/PickPlace-v0")):
        env = gym.make(env_id, obs_type="state")
        for _ in range(repeats):
            env.reset(seed=0)
            base = env.unwrapped
            hold = base.hold_action if k == 0 else base.home_target
            t = time.perf_counter()
            for _ in range(env_steps):
                env.step(hold())
            best[k] = max(best[k], env_steps / (time.perf_counter() - t))
        env.close()
    return best[0], best[1]


def run() -> list[dict]:
    cases = []
    for every, rate in ((1, "1 kHz"), (2, "500 Hz")):
        rtf = full_loop_rtf(every)
        cases.append({
            "case": f"teleop loop, sim master + follower, core {rate}",
            "ours": rtf, "anchor": 1.0, "unit": "x RT", "ratio": rtf,
            "note": f"target >= {TARGET}x real time; 1 kHz physics for both, no rendering",
        })
    phys, core = parts()
    cases.append({"case": "sim master physics (2 hands + operators)", "ours": phys, "anchor": None,
                  "unit": "steps/s", "ratio": None, "note": "1 ms steps"})
    cases.append({"case": "core dual cycle (FK+mapping+tensions, 2 hands)", "ours": core, "anchor": None,
                  "unit": "cycles/s", "ratio": None,
                  "note": "DualController.cycle, one FK + tension solve per hand"})
    teleop, follower = teleop_env_rate()
    cases.append({"case": "teleop env step (PickPlaceTeleop-v0, runner) vs the follower env alone", "ours": teleop,
                  "anchor": follower, "unit": "steps/s", "ratio": teleop / follower,
                  "note": "the cost of the master loop inside the env; state obs, no rendering"})
    return cases

