"""make_runner: the simulated master (operator → cables → encoders → core loop) as the follower env's action source."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_gym.envs.follower_env import FollowerEnv
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import VirtualHand, hand_target_at
from cdpr_gym.teleop.cycle import make_controller
from cdpr_gym.teleop.runner import make_runner
from cdpr_gym.teleop.targets import RateLimitedTarget


def _setup(delay: float = 0.0, control_every: int = 2):
    env = FollowerEnv("pick_place", obs_type="state")
    env.reset(seed=0)
    sm = SimMaster()
    home = env.home_target()
    ctl = make_controller((sm.geometry["left"], sm.geometry["right"]), home)
    src = RateLimitedTarget(hand_target_at(sm, "left"), max_speed=0.3)
    VirtualHand(sm, "left", src)
    VirtualHand(sm, "right")
    runner = make_runner(sm, ctl, env_dt=env.control_dt, control_every=control_every, delay=delay)
    runner.reset(home)
    return env, sm, runner, src


def test_agent_drives_follower_through_the_master():
    env, sm, runner, src = _setup()
    home = env.home_target()
    for _ in range(3):
        a = runner.act()
        assert env.action_space.contains(a)
        _, _, _, _, info = env.step(a)
        runner.feedback(info)
    np.testing.assert_allclose(a, home, atol=2e-3)  # engaged without a jump
    assert sm.time == pytest.approx(3 * env.control_dt)
    src.set_goal(src.target + [0.05, 0, 0.04, 0, 0, 0, 0, 0])  # hand: master +x, +z
    for _ in range(30):
        a = runner.act()
        _, _, _, _, info = env.step(a)
        runner.feedback(info)
    # master +x → follower −y; z → z (scale 1)
    assert a[1] == pytest.approx(home[1] - 0.05, abs=5e-3)
    assert a[2] == pytest.approx(home[2] + 0.04, abs=5e-3)
    np.testing.assert_allclose(a[8:], home[8:], atol=3e-3)  # the right hand did not move
    grip = env.gripper_pose("left")
    assert grip[1] == pytest.approx(a[1], abs=0.02)  # the follower arm really followed


def test_link_delay_postpones_actions():
    delay = 0.1
    results = {}
    for d in (0.0, delay):
        env, sm, runner, src = _setup(delay=d)
        runner.act()
        src.set_goal(src.target + [0.05, 0, 0, 0, 0, 0, 0, 0])
        ys = [runner.act()[1] for _ in range(12)]
        results[d] = np.array(ys)
    moved = {d: int(np.argmax(np.abs(ys - ys[0]) > 1e-3)) for d, ys in results.items()}
    assert moved[delay] - moved[0.0] == pytest.approx(delay / 0.02, abs=1)
    with pytest.raises(ValueError, match="delay"):
        make_runner(SimMaster(), make_controller((sm.geometry["left"], sm.geometry["right"]), np.zeros(16)),
                    delay=-1.0)


@pytest.mark.parametrize("task", ["pick_place", "handover"])
def test_scripted_expert_through_master_succeeds_on_a_fixed_seed(task):
    from policies.master_experts import run_through_master

    result = run_through_master(task, episodes=1, seed=1)
    assert result["task"] == task
    assert result["successes"] == 1 and result["success_rate"] == 1.0
    assert result["per_episode"] == [True]


def test_sim_master_keeps_exact_time_at_30_fps():
    """env_dt 1/30 s on the 1 ms master physics: acts of 33, 34, 33 steps, k acts on round(k · 1000 / 30) steps
    past the reset (its own schedule); with step_dt the master runs the follower's next step instead."""
    sm = SimMaster()
    runner = make_runner(sm, make_controller((sm.geometry["left"], sm.geometry["right"]), np.zeros(16)),
                        env_dt=1 / 30, control_every=2)
    steps = []
    for k in range(1, 31):
        runner.act()
        steps.append(runner.substeps)
        assert round(sm.time / sm.timestep) == round(k * 1000 / 30)
    assert steps[:3] == [33, 34, 33] and sum(steps) == 1000
    runner.reset()  # its schedule counts from the reset
    runner.act()
    assert runner.substeps == 33
    runner = make_runner(sm, runner.controller, env_dt=1 / 30, step_dt=lambda: 0.034)
    runner.act()
    assert runner.substeps == 34


def test_master_rig_runs_in_lockstep_with_a_30_fps_follower():
    """The scripted rig's master runs each follower step's own 33 or 34 ms: it stays exactly the one step it
    starts ahead (its first cycle engages at home) of the follower's sim time."""
    from cdpr_gym.teleop.scripted import ScriptedTeleop
    from policies.experts import make_expert

    env = FollowerEnv("pick_place", obs_type="state", control_dt=1 / 30)
    env.reset(seed=0)
    scripted = ScriptedTeleop(env)
    scripted.start(env, make_expert("pick_place", control_dt=env.control_dt), seed=0)
    lead = round(scripted.master.time * 1000) - env.elapsed_physics_steps
    assert lead == 33
    for k in range(1, 31):
        _, _, _, _, info = env.step(scripted.act(env))
        scripted.runner.feedback(info)
        assert env.elapsed_physics_steps == round(k * 1000 / 30)
        assert round(scripted.master.time * 1000) - env.elapsed_physics_steps == lead
