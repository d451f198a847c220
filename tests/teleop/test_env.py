"""The teleop env (cdpr_gym.teleop.env): the sim or real master as the action source of a follower task,
through the shared master loop (real MuJoCo master and follower; the real dynamixel-sdk over a pty)."""

from __future__ import annotations

import copy
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env

import cdpr_gym  # noqa: F401  (registers the envs)
from cdpr_gym.envs.follower_env import FollowerEnv
from cdpr_gym.errors import ValidationError
from cdpr_gym.inputs.keyboard import KeyReader
from cdpr_gym.registration import TELEOP_IDS
from cdpr_gym.teleop.cycle import R_MASTER_TO_FOLLOWER
from cdpr_gym.teleop.env import Teleop


def _noisy_holds(env, n: int, seed: int = 0) -> list[np.ndarray]:
    """n steps of random hand targets: hold_action + N(0, 5 mm / 0.02 rad); the follower actions produced."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = env.unwrapped.hold_action() + rng.normal(0.0, [0.005] * 3 + [0.02] * 5 + [0.0], (2, 9)).ravel()
        out.append(env.step(a.astype(np.float32))[4]["action"])
    return out


@pytest.mark.filterwarnings("ignore::UserWarning")  # check_env's advice (normalised boxes, env is wrapped)
@pytest.mark.parametrize("env_id", list(TELEOP_IDS.values()))
def test_teleop_ids_pass_check_env_with_the_agent_operator(env_id):
    env = gym.make(env_id, master="sim", operator="agent", obs_type="state")
    try:
        assert env.action_space.shape == (18,) and env.action_space.dtype == np.float32
        check_env(env, skip_render_check=True)
        _, info = env.reset(seed=0)
        hold = env.unwrapped.hold_action()
        assert env.action_space.contains(hold) and hold[8] == 0.0 and hold[17] == 0.0
        _, _, _, _, info = env.step(hold)
        assert info["action"].shape == (16,) and info["action"].dtype == np.float32
        assert info["action_names"] == env.unwrapped.action_names
        for side in ("left", "right"):
            m = info["master"][side]
            assert m["pose"].shape == (6,) and m["tensions"].shape == (8,)
            assert m["inside"] and not m["clutch"] and not m["halted"]
        np.testing.assert_allclose(info["action"], env.unwrapped.home_target(), atol=3e-3)  # engaged, no jump
    finally:
        env.close()


def test_hand_targets_forward_move_the_gripper_forward_by_the_scaled_amount():
    scale = 0.5
    env = gym.make("cdpr_gym/PickPlaceTeleop-v0", operator="agent", scale=scale, obs_type="state")
    base = env.unwrapped
    try:
        env.reset(seed=0)
        for _ in range(3):
            env.step(base.hold_action())
        start = {s: base.gripper_pose(s)[:3] for s in ("left", "right")}
        target = base.hold_action()
        forward = np.array([0.0, 0.05, 0.0])  # master +y: away from the operator
        target[0:3] += forward
        target[9:12] += forward
        for _ in range(40):
            _, _, _, _, info = env.step(target)
        assert all(info["master"][s]["inside"] for s in ("left", "right"))  # within the fixture
        want = scale * R_MASTER_TO_FOLLOWER @ forward  # follower +x by 2.5 cm
        assert want[0] == pytest.approx(0.025)
        for k, side in enumerate(("left", "right")):
            np.testing.assert_allclose(info["action"][8 * k : 8 * k + 3] - base.home_target()[8 * k : 8 * k + 3],
                                       want, atol=3e-3)
            np.testing.assert_allclose(base.gripper_pose(side)[:3] - start[side], want, atol=5e-3)
        # clutch pressed: the hands move on, the follower holds
        held = info["action"].copy()
        target[[8, 17]] = 1.0
        target[[1, 10]] -= 0.05
        for _ in range(20):
            _, _, _, _, info = env.step(target)
        assert info["master"]["left"]["clutch"] and info["master"]["left"]["halted"]
        np.testing.assert_allclose(info["action"], held, atol=1e-6)
    finally:
        env.close()


def test_scripted_pick_place_episode_through_the_wrapper_succeeds():
    env = gym.make("cdpr_gym/PickPlaceTeleop-v0", operator="scripted", obs_type="state")  # default expert by name
    try:
        env.reset(seed=1)
        for _ in range(env.spec.max_episode_steps):
            _, _, terminated, truncated, info = env.step(None)
            if terminated or truncated:
                break
        assert info["is_success"] and terminated
        with pytest.raises(ValidationError, match="step\\(None\\)"):
            env.step(np.zeros(16))
    finally:
        env.close()


def test_same_seed_same_trajectory_and_reset_resets_the_master():
    def run(env, seed):
        obs, _ = env.reset(seed=seed)
        return obs["environment_state"], env.unwrapped.hold_action(), np.array(_noisy_holds(env, 15))

    kw = dict(operator="agent", obs_type="state", jitter=0.01)
    a, b = (gym.make("cdpr_gym/PickPlaceTeleop-v0", **kw) for _ in range(2))
    try:
        first = run(a, 3)
        again = run(b, 3)
        for x, y in zip(first, again, strict=True):
            np.testing.assert_array_equal(x, y)  # two envs, same seed: bit-identical
        assert np.abs(first[2][-1] - first[2][0]).max() > 1e-3  # the hands really moved the follower
        for x, y in zip(run(a, 3), first, strict=True):
            np.testing.assert_array_equal(x, y)  # reset(seed) on a used env: master back at home too
        other = run(a, 4)
        assert not np.array_equal(other[0], first[0])  # another seed: another scene
        np.testing.assert_array_equal(other[1], first[1])  # ... and the master still starts at home
    finally:
        a.close()
        b.close()


def test_keyboard_operator_jogs_the_right_hand():
    r, w = os.pipe()
    with os.fdopen(r, "rb", buffering=0) as stream:
        env = Teleop(FollowerEnv("pick_place", obs_type="state"), operator="keyboard", keys=KeyReader(stream))
        try:
            env.reset(seed=0)
            home = env.unwrapped.home_target()
            os.write(w, b"wwww")  # the right hand +4 cm along master x → the right gripper −4 cm in follower y
            for _ in range(25):
                _, _, _, _, info = env.step(None)
            assert info["action"][9] == pytest.approx(home[9] - 0.04, abs=4e-3)
            np.testing.assert_allclose(info["action"][:8], home[:8], atol=3e-3)
            with pytest.raises(ValidationError, match="hold_action"):
                env.unwrapped.hold_action()
        finally:
            env.close()
    os.close(w)


def test_bad_arguments_are_validation_errors():
    env = FollowerEnv("pick_place", obs_type="state")
    with pytest.raises(ValidationError, match="operator"):
        Teleop(env, master="sim", operator="human")
    with pytest.raises(ValidationError, match="master"):
        Teleop(env, master="ros")
    with pytest.raises(ValidationError, match="expert_factory"):
        Teleop(env, operator="scripted")
    t = Teleop(env, operator="agent")
    t.reset(seed=0)
    with pytest.raises(ValidationError, match="18"):
        t.step(np.zeros(16))
    bad = t.hold_action()
    bad[4] = np.nan
    with pytest.raises(ValidationError, match=r"action\[4\] \(left_pitch\)"):
        t.step(bad)
    t.close()


@pytest.mark.parametrize("loop", ["thread", "process"])
def test_human_operator_on_the_dynamixel_master_over_the_emulator(loop):
    from cdpr_gym.testbench.emulator import EmulatorProcess

    motors = [{"id": i, "model": 1190} for i in range(1, 9)] + [{"id": i, "model": 1230} for i in range(9, 14)]
    data = yaml.safe_load((Path(cdpr_gym.__file__).parent / "config/dynamixel.yaml").read_text())
    with EmulatorProcess({"motors": motors}) as left, EmulatorProcess({"motors": motors}) as right:
        data = copy.deepcopy(data)
        data.update(safe_state="zero", latency_timer_ms=10, cycle_budget_ms=200.0)  # an emulator's slack on a busy CPU
        data["hands"]["left"]["port"], data["hands"]["right"]["port"] = left.port, right.port
        from cdpr_gym.master.dynamixel.config import DynamixelConfig

        env = gym.make("cdpr_gym/PickPlaceTeleop-v0", master="dynamixel", operator="human",
                       dynamixel_config=DynamixelConfig.from_dict(data), obs_type="state", loop=loop)
        try:
            env.reset(seed=0)
            for _ in range(3):
                _, _, _, _, info = env.step(None)
            np.testing.assert_allclose(info["action"][[0, 1, 2, 8, 9, 10]],
                                       env.unwrapped.home_target()[[0, 1, 2, 8, 9, 10]], atol=5e-3)
            assert info["master"]["right"]["tensions"].shape == (8,)
            runner = env.get_wrapper_attr("runner")
            assert type(runner.loop).__name__ == {"thread": "MasterLoop", "process": "ProcessLoop"}[loop]
        finally:
            env.close()
