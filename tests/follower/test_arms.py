"""Follower controller: IK tracking of a task-space target, joint limits, grasp-and-lift with real contacts."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from cdpr_gym.core.kinematics import euler_from_rotation, rotation_xyz
from cdpr_gym.follower.rotations import rotation_error, yaw_to_quat_wxyz
from cdpr_gym.registration import resolve_task


def make(task="pick_place"):
    return gym.make(resolve_task(task), obs_type="state")


def test_euler_round_trip_and_quaternion_order():
    rng = np.random.default_rng(0)
    for _ in range(20):
        e = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        np.testing.assert_allclose(euler_from_rotation(rotation_xyz(e)), e, atol=1e-9)
    # R = Rx·Ry·Rz: a pure yaw of 90 degrees maps x to y
    np.testing.assert_allclose(rotation_xyz([0, 0, np.pi / 2]) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, yaw_to_quat_wxyz(0.8))  # w, x, y, z: 0.8 rad about z
    np.testing.assert_allclose(rotation_xyz([0, 0, 0.8]), mat.reshape(3, 3), atol=1e-12)
    np.testing.assert_allclose(rotation_error(rotation_xyz([0, 0, 0.3]), np.eye(3)), [0, 0, 0.3], atol=1e-12)


@pytest.mark.parametrize(
    "target",
    [
        [0.12, 0.22, 0.08, 0.2, -0.3, 0.6, 0.5, 0.08],
        [-0.05, 0.45, 0.30, -0.4, 0.2, -1.0, 1.0, 0.15],
    ],
)
def test_ik_tracks_reachable_target(target):
    env = make()
    u = env.unwrapped
    env.reset(seed=0)
    action = u.home_target()
    action[:8] = target
    for _ in range(120):
        _, _, _, _, info = env.step(action)
    pose = u.gripper_pose("left")
    assert np.linalg.norm(pose[:3] - target[:3]) < 0.003
    err = rotation_error(rotation_xyz(target[3:6]), rotation_xyz(pose[3:6]))
    assert np.linalg.norm(err) < 0.01
    state = u.arms[0].joint_state(u.data)
    assert abs(state[0] - target[7]) < 1e-3  # the rail carriage is set directly from the 8th entry
    assert not info["follower_halted"].any()


def test_unreachable_target_halts_within_joint_limits():
    env = make()
    u = env.unwrapped
    env.reset(seed=0)
    action = u.home_target()
    action[8:11] = [0.45, 0.65, 0.6]  # right gripper to the far left corner, out of reach
    for _ in range(100):
        obs, _, _, _, info = env.step(action)
    arm = u.arms[1]
    ctrl = u.data.ctrl[arm.act_arm]
    assert np.all(ctrl >= arm.lower - 1e-9) and np.all(ctrl <= arm.upper + 1e-9)
    assert info["follower_halted"][1] and not info["follower_halted"][0]
    assert info["ik_error"][1] > 0.01


def test_gripper_grasps_and_lifts_cube():
    env = make()
    u = env.unwrapped
    env.reset(seed=2)
    cube = u.object_pos("cube_left")
    action = u.home_target()
    rail = float(np.clip(cube[1] - 0.30, -0.15, 0.15))
    yaw = float(np.arctan2(*u.object_quat("cube_left")[[3, 0]]) * 2)  # cube yaw from w, z
    yaw = (yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4

    def go(xyz, grip, steps):
        action[:8] = [*xyz, 0, 0, yaw, grip, rail]
        info = None
        for _ in range(steps):
            info = env.step(action)[4]
        return info

    go((cube[0], cube[1], 0.12), 1.0, 80)
    go((cube[0], cube[1], 0.028), 1.0, 50)
    info = go((cube[0], cube[1], 0.028), 0.0, 40)
    assert u.grasping("left", "cube_left")
    assert info["contact_force"][0] > 5.0 and info["contact_force"][1] == 0.0
    info = go((cube[0], cube[1], 0.15), 0.0, 60)
    assert u.object_pos("cube_left")[2] > 0.12  # lifted with the gripper, not left behind
    assert u.grasping("left", "cube_left")
    go((cube[0], cube[1], 0.15), 1.0, 60)  # let go: the cube falls back to the table
    assert u.object_pos("cube_left")[2] < 0.03
    assert not u.touched_by_any("cube_left")
