"""The standard followers in the follower env: gymnasium's check_env, the action names of the 8th value, the
agent state, an unreachable target (nearest reachable pose + halt, no jump), determinism."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cdpr_gym.errors import UnknownNameError
from cdpr_gym.follower.models import MODELS
from cdpr_gym.follower.standard import FOLLOWERS

SMALL = (96, 128)
STANDARD = list(MODELS)


def make(follower, **kwargs):
    kwargs.setdefault("image_size", SMALL)
    return gym.make("cdpr_gym/PickPlace-v0", follower=follower, **kwargs)


@pytest.mark.parametrize("follower", STANDARD)
def test_check_env_passes(follower):
    # the cameras on one follower (CPU rendering of the others' meshes costs ~30 s each): the scene and camera
    # code is shared, what differs per follower is the arms
    pixels = follower == "aloha"
    env = make(follower, obs_type="pixels_agent_pos" if pixels else "state", render_mode="rgb_array",
               cameras=("head", "left_wrist"))
    check_env(env.unwrapped, skip_render_check=not pixels)
    env.close()


@pytest.mark.parametrize("follower", STANDARD)
def test_state_names_the_models_joints_and_the_action_names_its_8th_value(follower):
    env = make(follower, obs_type="state")
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    arm = MODELS[follower]
    assert u.state_names[: len(arm.joints) + 1] == [f"left_{j}" for j in arm.joints] + ["left_gripper"]
    assert obs["agent_pos"].shape == (len(u.state_names),) == (2 * len(arm.joints) + 16,)
    assert u.action_names[7] == f"left_{arm.redundancy}" and u.action_names[15] == f"right_{arm.redundancy}"
    assert {"panda": "elbow"}.get(follower, "unused") == arm.redundancy
    # at home the gripper sites sit at the home target, the grippers open
    for side, k in (("left", 0), ("right", 8)):
        np.testing.assert_allclose(u.gripper_pose(side)[:3], u.home_target()[k : k + 3], atol=3e-3)
    grip = [u.state_names.index(f"{s}_gripper") for s in ("left", "right")]
    np.testing.assert_allclose(obs["agent_pos"][grip], 1.0, atol=0.05)
    assert not info["follower_halted"].any() and info["reach_offset"].shape == (2, 3)
    env.close()


def test_unknown_follower_is_one_line_naming_the_field():
    with pytest.raises(UnknownNameError, match=r"follower: unknown follower 'kuka'; choose from seed, aloha"):
        gym.make("cdpr_gym/PickPlace-v0", follower="kuka")
    assert FOLLOWERS == ("seed", "aloha", "panda", "ur5e", "so100")


@pytest.mark.parametrize("follower", STANDARD)
def test_an_unreachable_target_halts_at_the_nearest_reachable_pose_instead_of_jumping(follower):
    env = make(follower, obs_type="state")
    u = env.unwrapped
    env.reset(seed=0)
    far = u.home_target().copy()
    far[0:3] = (0.45, 0.65, 0.6)  # the left hand far beyond every arm's reach; the right one stays home
    before = u.gripper_pose("left")[:3]
    steps = []
    for _ in range(60):
        _, _, _, _, info = env.step(far)
        now = u.gripper_pose("left")[:3]
        steps.append(np.linalg.norm(now - before))
        before = now
    assert info["follower_halted"].tolist() == [True, False]
    reached = far[0:3] + info["reach_offset"][0]
    assert np.linalg.norm(info["reach_offset"][0]) > 0.05 and not info["reach_offset"][1].any()
    assert max(steps) < 0.05  # no jump: at most a few cm per 20 ms step
    assert np.linalg.norm(u.gripper_pose("left")[:3] - reached) < 0.03  # it got to the nearest reachable pose
    np.testing.assert_allclose(u.gripper_pose("right")[:3], u.home_target()[8:11], atol=5e-3)
    env.close()


@pytest.mark.parametrize("follower", ["panda"])
def test_the_same_seed_and_actions_give_the_same_states(follower):
    runs = []
    for _ in range(2):
        env = make(follower, obs_type="state")
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(0)
        a = env.unwrapped.home_target()
        for _ in range(10):
            a = a + rng.uniform(-0.005, 0.005, 16).astype(np.float32)
            obs, *_ = env.step(a)
        runs.append(env.unwrapped.get_sim_state())
        env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("follower", ["aloha", "panda", "ur5e", "so100"])
def test_a_scripted_pick_place_through_the_sim_master_succeeds(follower):
    from policies.master_experts import run_through_master

    result = run_through_master("pick_place", episodes=1, seed=0, follower=follower)
    assert result["per_episode"] == [True]
