"""pen_uncap: the pen's parts in the environment state, its success and phase detection, the cap's friction, and the
coordinated expert (each arm on one part of the one pen at once) direct and through the sim master."""

from __future__ import annotations

import collections

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from cdpr_gym.config import SIDES
from cdpr_gym.envs.tasks import PenUncap
from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode
from policies.experts import PenUncapExpert, make_expert


def _env():
    return gym.make("cdpr_gym/PenUncap-v0", obs_type="state")


def _refresh(u) -> None:
    """Recompute kinematics and contacts after the state was written by hand."""
    u.set_sim_state(u.get_sim_state())


def _axis(u) -> np.ndarray:
    """The pen's axis in the world, toward the cap."""
    return u.data.xmat[u.model.body("pen_barrel").id].reshape(3, 3)[:, 0].copy()


def test_environment_state_names_both_parts_and_their_poses_seen_from_each_gripper():
    env = _env()
    u = env.unwrapped
    obs, _ = env.reset(seed=2)
    names = u.environment_state_names
    assert names[:7] == [f"pen_barrel_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    assert names[7:14] == [f"pen_cap_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    state = dict(zip(names, obs["environment_state"], strict=True))
    barrel = np.array([state[f"pen_barrel_{c}"] for c in "xyz"])
    cap = np.array([state[f"pen_cap_{c}"] for c in "xyz"])
    np.testing.assert_allclose(cap - barrel, PenUncap.cap_offset * _axis(u), atol=1e-6)  # cap on, along the axis
    assert barrel[2] == pytest.approx(PenUncap.radius, abs=1.5e-3)  # lying on the table
    for side in SIDES:
        grip = u.gripper_pose(side)[:3]
        for part, pos in (("pen_barrel", barrel), ("pen_cap", cap)):
            np.testing.assert_allclose([state[f"{part}_rel_{side}_{c}"] for c in "xyz"], pos - grip, atol=1e-9)
    env.close()


def test_layout_is_seeded_within_reach_and_the_cap_points_to_either_arm():
    env = _env()
    u = env.unwrapped
    ends, mids = [], []
    for seed in range(12):
        env.reset(seed=seed)
        a = _axis(u)
        assert abs(a[2]) < 0.02 and abs(a[1]) >= np.cos(PenUncap.spread) - 0.01  # flat, across the table
        mid = u.object_pos("pen_barrel") + PenUncap.centre_offset * a
        mids.append(mid[:2])
        ends.append(np.sign(a[1]))
    assert set(ends) == {-1.0, 1.0}
    assert np.all(np.abs(np.array(mids) - [0.06, 0.0]) <= [0.065, 0.045])
    first = env.reset(seed=3)[0]["environment_state"]
    np.testing.assert_array_equal(env.reset(seed=3)[0]["environment_state"], first)
    env.close()


def test_success_needs_the_cap_off_with_the_barrel_lifted():
    env = _env()
    u = env.unwrapped
    task = u.task_def
    env.reset(seed=0)

    def place(barrel_z: float, travel: float):
        pose = u.object_pose("pen_barrel")
        pose[2] = barrel_z
        u.set_object_pose("pen_barrel", pose)
        _refresh(u)
        cap = u.object_pose("pen_cap")
        cap[:3] += (travel - u.part_joint("pen_cap")) * _axis(u)
        u.set_object_pose("pen_cap", cap)  # a part placed by its pose: its slide takes the travel
        _refresh(u)
        assert u.part_joint("pen_cap") == pytest.approx(travel, abs=1e-9)
        return task.evaluate(u)

    assert place(PenUncap.radius, 0.0) == (0.0, False, [0])
    lifted = PenUncap.radius + PenUncap.lifted + 0.01
    assert place(PenUncap.radius, 0.04)[1:] == (False, [0])  # cap pulled, barrel still on the table
    assert place(lifted, 0.025)[1] is False  # lifted, cap not yet 3 cm off
    assert place(lifted, 0.031) == (1.0, True, [4])
    assert place(PenUncap.radius + PenUncap.lifted - 0.005, 0.05)[1] is False  # 2.5 cm up is not lifted
    env.close()


class _Short(PenUncapExpert):
    """The expert with a shorter pull (m per arm), or none."""

    def __init__(self, pull: float, **kwargs):
        super().__init__(**kwargs)
        self.pull = pull


def _run(env, expert, seed: int, extra: int = 25):
    """Steps of the expert until it is done (plus `extra`) or the episode ends: per step (stages, info)."""
    u = env.unwrapped
    expert.reset(seed)
    env.reset(seed=seed)
    out, after = [], 0
    while True:
        _, _, terminated, truncated, info = env.step(expert.act(u))
        grasps = {(s, p): u.grasping(s, p) for s in SIDES for p in u.task_def.objects}
        out.append((int(info["stages"][0]), grasps, info["is_success"]))
        after += expert.done
        if terminated or truncated or after > extra:
            return out


def test_phases_advance_in_order_and_name_where_an_episode_stopped():
    env = _env()
    task = env.unwrapped.task_def
    full = _run(env, make_expert("pen_uncap"), 0)
    stages = [s for s, _, _ in full]
    assert full[-1][2] and stages[-1] == 4
    assert stages == sorted(stages) and set(stages) >= {0, 2, 3, 4}  # reach (and touch) → grasp both → pull → off
    grasped = next(g for s, g, _ in full if s == 2)
    assert sum(grasped.values()) == 2 and not any(grasped[(s, "pen_barrel")] and grasped[(s, "pen_cap")] for s in SIDES)
    for pull, best, phase in ((0.0, 2, "pull"), (0.012, 3, "separate")):  # 2.4 cm apart: ~1.9 cm off
        run = _run(env, _Short(pull), 0)
        top = max(s for s, _, _ in run)
        assert top == best and not any(ok for *_, ok in run), pull
        assert task.failed_phase([top]) == phase
    assert task.failed_phase([0]) == "reach" and task.failed_phase([1]) == "grasp" and task.failed_phase([4]) is None
    env.close()


def test_the_cap_stays_on_under_gravity_and_light_pulls_and_comes_off_when_pulled():
    env = _env()
    u = env.unwrapped
    m, d = u.model, u.data
    cap, barrel = m.body("pen_cap").id, m.body("pen_barrel").id
    weight = m.body_subtreemass[barrel] * 9.81

    # hanging cap down, the barrel held up (a force equal to the pen's weight), for 2 s
    env.reset(seed=0)
    down = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # pen axis (local x) to world -z
    u.set_object_pose("pen_barrel", [0.05, 0.0, 0.3, *down])
    mujoco.mj_forward(m, d)
    assert u.object_pos("pen_cap")[2] < u.object_pos("pen_barrel")[2] - 0.05
    d.xfrc_applied[barrel, 2] = weight
    mujoco.mj_step(m, d, 2000)
    assert u.object_pos("pen_barrel")[2] == pytest.approx(0.3, abs=0.01)
    assert u.part_joint("pen_cap") < 1e-4

    # lying on the table: a light push on the cap alone, across it and along the axis outward (the pen slides)
    for across in (True, False):
        env.reset(seed=1)
        axis = _axis(u)
        d.xfrc_applied[cap, :3] = 0.5 * (np.cross([0.0, 0.0, 1.0], axis) if across else axis)
        mujoco.mj_step(m, d, 100)
        assert np.linalg.norm(u.object_vel("pen_barrel")) > 0.2  # pushed, and dragged along by the cap
        assert u.part_joint("pen_cap") < 1e-3, across
    # pulled apart along the axis, the barrel held against the cap: 2 N holds, 10 N draws the cap off
    for force, off in ((2.0, False), (10.0, True)):
        env.reset(seed=1)
        axis = _axis(u)
        d.xfrc_applied[cap, :3] = force * axis
        d.xfrc_applied[barrel, :3] = -force * axis
        mujoco.mj_step(m, d, 300)
        travel = u.part_joint("pen_cap")
        assert (travel >= PenUncap.off) if off else (travel < 1e-3), (force, travel)
    env.close()


def test_a_part_is_placed_from_its_pose_and_moves_with_its_parent():
    env = _env()
    u = env.unwrapped
    env.reset(seed=4)
    d = u.data
    d.qpos[u._obj_qadr["pen_cap"]] = 0.021
    _refresh(u)
    state = u.environment_state()
    env.reset(seed=5)
    for i, o in enumerate(u.task_def.objects):
        u.set_object_pose(o, state[7 * i : 7 * i + 7])
    _refresh(u)
    np.testing.assert_allclose(u.environment_state()[:14], state[:14], atol=1e-9)
    assert u.part_joint("pen_cap") == pytest.approx(0.021, abs=1e-9)
    with pytest.raises(ValueError, match="part_joint"):
        u.part_joint("pen_barrel")
    # a part's velocity: the barrel's at the cap's origin plus the cap's own slide along the axis
    v, w, slide = np.array([0.1, -0.2, 0.05]), np.array([0.3, -0.1, 2.0]), 0.4
    b = u._obj_dofadr["pen_barrel"]
    d.qvel[b : b + 3], d.qvel[b + 3 : b + 6] = v, w  # free joint: world linear, body-frame angular velocity
    d.qvel[u._obj_dofadr["pen_cap"]] = slide
    _refresh(u)
    rot = d.xmat[u.model.body("pen_barrel").id].reshape(3, 3)
    arm = u.object_pos("pen_cap") - u.object_pos("pen_barrel")
    np.testing.assert_allclose(u.object_vel("pen_cap"), v + np.cross(rot @ w, arm) + slide * _axis(u), atol=1e-9)
    env.close()


@pytest.mark.parametrize("seed", [0, 1])  # the cap toward the right arm (seed 0), toward the left (seed 1)
def test_expert_through_the_master_has_each_arm_on_its_nearer_end_at_once_and_succeeds(seed):
    env = _env()
    u = env.unwrapped
    expert = make_expert("pen_uncap", control_dt=u.control_dt)
    rig = ScriptedTeleop(u, seed=0)
    both = collections.Counter()
    infos = []
    for _, info in teleop_episode(env, expert, rig, seed):
        infos.append(info)
        for a, b in (SIDES, SIDES[::-1]):
            both[(a, b)] += u.grasping(a, "pen_barrel") and u.grasping(b, "pen_cap")
    assert infos[-1]["is_success"] and infos[-1]["stages"].tolist() == [4]
    env.reset(seed=seed)
    a = _axis(u)
    cap_side = "left" if a[1] > 0 else "right"  # the cap end is the one nearer that arm
    barrel_side = "right" if cap_side == "left" else "left"
    assert both[(barrel_side, cap_side)] >= 10 and both[(cap_side, barrel_side)] == 0  # both hold, at once
    env.close()
