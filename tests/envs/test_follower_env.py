"""Follower envs: Gymnasium API compliance, seeded determinism, exact state replay, bad input, experts."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cdpr_gym.cli import main
from cdpr_gym.envs.follower_env import PHYSICS_DT, SETTLE_STEPS
from cdpr_gym.errors import UnknownNameError, ValidationError
from cdpr_gym.registration import ENV_IDS, resolve_task
from policies.experts import make_expert

SMALL = (96, 128)


def make(task, **kwargs):
    kwargs.setdefault("image_size", SMALL)
    return gym.make(resolve_task(task), **kwargs)


@pytest.mark.parametrize("env_id", list(ENV_IDS.values()))
def test_check_env_passes(env_id):
    env = gym.make(env_id, obs_type="pixels_agent_pos", image_size=SMALL, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_check_env_state_obs():
    env = make("pick_place", obs_type="state")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    assert obs["agent_pos"].shape == (len(u.state_names),) == (30,)
    # the gripper sites' poses, named and framed as the action: at home they equal the home target's
    ee = [u.state_names.index(n) for n in u.action_names if n.split("_", 1)[1] not in ("gripper", "rail")]
    np.testing.assert_allclose(obs["agent_pos"][ee], u.home_target()[[0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13]],
                               atol=2e-3)
    assert obs["environment_state"].shape == (len(u.environment_state_names),)
    env_state = dict(zip(u.environment_state_names, obs["environment_state"], strict=True))
    for side, k in (("left", 0), ("right", 8)):  # the cube and zone seen from each gripper site
        cube = np.array([env_state[f"cube_right_{c}"] for c in "xyz"])
        np.testing.assert_allclose([env_state[f"cube_right_rel_{side}_{c}"] for c in "xyz"],
                                   cube - u.home_target()[k : k + 3], atol=2e-3)
        np.testing.assert_allclose([env_state[f"zone_left_rel_{side}_{c}"] for c in "xy"],
                                   u.zone_pos("zone_left") - u.home_target()[k : k + 2], atol=2e-3)
    assert u.state_names[:8] == ["left_rail", "left_j1", "left_j2", "left_j3", "left_j4", "left_j5", "left_j6",
                                 "left_gripper"]
    assert u.action_names[8] == "right_x" and env.action_space.shape == (16,)
    assert env.action_space.dtype == np.float32


def test_resolve_task_names():
    assert resolve_task("pick_place") == "cdpr_gym/PickPlace-v0"
    assert resolve_task("cdpr_gym/Handover-v0") == "cdpr_gym/Handover-v0"
    assert resolve_task("tube_sorting") == "cdpr_gym/TubeSorting-v0"
    with pytest.raises(ValueError, match="unknown task"):
        resolve_task("stack")


def _rollout(env, seed, steps=8):
    obs, _ = env.reset(seed=seed)
    frames = [obs]
    for k in range(steps):
        action = env.unwrapped.home_target()
        action[0] += 0.01 * k  # left gripper forward
        action[14] = 0.3  # right gripper closing
        frames.append(env.step(action)[0])
    return frames


def test_same_seed_same_observations_and_images():
    env_a = make("tube_sorting", cameras=("head", "left_wrist"))
    env_b = make("tube_sorting", cameras=("head", "left_wrist"))
    for fa, fb in zip(_rollout(env_a, 7), _rollout(env_b, 7), strict=True):
        np.testing.assert_array_equal(fa["agent_pos"], fb["agent_pos"])
        for cam in ("head", "left_wrist"):
            assert fa["pixels"][cam].shape == (*SMALL, 3)
            np.testing.assert_array_equal(fa["pixels"][cam], fb["pixels"][cam])
    other = _rollout(env_b, 8, steps=0)[0]
    assert not np.array_equal(other["pixels"]["head"], _rollout(env_a, 7, steps=0)[0]["pixels"]["head"])


def test_rendering_does_not_change_the_physics():
    with_images = [f["agent_pos"] for f in _rollout(make("handover", obs_type="pixels_agent_pos"), 4)]
    state_only = [f["agent_pos"] for f in _rollout(make("handover", obs_type="state"), 4)]
    np.testing.assert_array_equal(np.array(with_images), np.array(state_only))


def test_different_seeds_move_objects():
    env = make("pick_place", obs_type="state")
    s0 = env.reset(seed=0)[0]["environment_state"]
    s1 = env.reset(seed=1)[0]["environment_state"]
    assert np.abs(s0 - s1).max() > 0.01


def test_sim_state_round_trip_replays_exactly():
    env = make("handover", obs_type="state")
    u = env.unwrapped
    env.reset(seed=3)
    state = u.get_sim_state()
    actions = [u.home_target() + np.float32(0.002 * k) for k in range(6)]
    first = [env.step(a)[0]["agent_pos"] for a in actions]
    u.set_sim_state(state)
    second = [env.step(a)[0]["agent_pos"] for a in actions]
    np.testing.assert_array_equal(np.array(first), np.array(second))
    with pytest.raises(ValueError, match="state"):
        u.set_sim_state(state[:-1])


def test_model_hash_identifies_scene():
    a, b = make("pick_place", obs_type="state").unwrapped, make("pick_place", obs_type="state").unwrapped
    c = make("handover", obs_type="state").unwrapped
    assert a.model_hash() == b.model_hash() != c.model_hash()
    assert len(a.model_hash()) == 64 and "left_finger_a" in a.model_xml()


def test_bad_actions_raise_naming_the_field():
    env = make("pick_place", obs_type="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(16,\)"):
        env.step(np.zeros(15))
    bad = env.unwrapped.home_target()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="left_roll"):
        env.step(bad)
    bad = env.unwrapped.home_target()
    bad[15] = np.inf
    with pytest.raises(ValueError, match="right_rail"):
        env.step(bad)
    with pytest.raises(ValueError, match="action"):
        env.step(["a"] * 16)


def test_bad_constructor_arguments_raise():
    with pytest.raises(ValueError, match="cameras"):
        make("pick_place", cameras=("nose",))
    with pytest.raises(ValueError, match="obs_type"):
        make("pick_place", obs_type="rgb")
    for dt in (0.0005, 0.0, -0.02, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="control_dt"):
            make("pick_place", control_dt=dt)


def test_control_dt_off_the_1ms_grid_alternates_and_stays_exact():
    """30 fps on the 1 ms physics: steps of 33, 34, 33 ms, k steps land on round(k · 1000 / 30) ms, 30 steps on
    exactly 1 s past the settled start; the schedule follows the sim time, so a state restored mid-episode
    steps on as the original did."""
    env = make("pick_place", obs_type="state", control_dt=1 / 30)
    u = env.unwrapped
    assert u.control_dt == 1 / 30 and u.metadata["render_fps"] == 30
    env.reset(seed=0)
    t0 = u.data.time
    assert t0 == pytest.approx(SETTLE_STEPS * PHYSICS_DT, abs=1e-12)
    action = u.home_target()
    durations, states, obs_after = [], {}, {}
    for k in range(1, 31):
        t, n = u.data.time, u.n_substeps
        if k == 12:
            states[k] = u.get_sim_state()
        obs, *_ = env.step(action)
        durations.append(round((u.data.time - t) / PHYSICS_DT))
        assert durations[-1] == n and u.elapsed_physics_steps == round(k * 1000 / 30)
        obs_after[k] = obs["agent_pos"].copy()
    assert durations[:6] == [33, 34, 33, 33, 34, 33] and sum(durations) == 1000
    assert u.data.time - t0 == pytest.approx(1.0, abs=1e-9)
    other = make("pick_place", obs_type="state", control_dt=1 / 30).unwrapped
    other.reset(seed=0)
    other.set_sim_state(states[12])
    for k in range(12, 31):
        assert other.n_substeps == durations[k - 1]
        obs, *_ = other.step(action)
        np.testing.assert_array_equal(obs["agent_pos"], obs_after[k])
    assert other.data.time == u.data.time
    env.close()
    other.close()


def test_head_tracks_and_can_be_commanded():
    env = make("pick_place", obs_type="state")
    u = env.unwrapped
    env.reset(seed=0)
    target = u.home_target()
    target[1] = target[9] = -0.3  # both grippers to the right
    for _ in range(40):
        obs = env.step(target)[0]
    assert obs["agent_pos"][16] < -0.2  # pan turned toward -y
    u.command_head(0.3, 0.5)
    for _ in range(40):
        obs = env.step(target)[0]
    np.testing.assert_allclose(obs["agent_pos"][16:18], [0.3, 0.5], atol=0.02)


@pytest.mark.parametrize(
    ("task", "seeds"),
    [("pick_place", (0, 11)), ("tube_sorting", (5, 22)), ("handover", (1, 30)), ("pen_uncap", (1, 7))],
)
def test_expert_direct_succeeds(task, seeds):
    env = make(task, obs_type="state")
    expert = make_expert(task)
    for seed in seeds:
        expert.reset(seed)
        obs, info = env.reset(seed=seed)
        assert not info["is_success"]
        prev = expert.act(obs)
        max_speed = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(prev)
            target = expert.act(obs)
            max_speed = max(max_speed, np.linalg.norm(target[:3] - prev[:3]) / 0.02,
                            np.linalg.norm(target[8:11] - prev[8:11]) / 0.02)
            prev = target
            if terminated or truncated:
                break
        assert info["is_success"] and terminated and reward == 1.0, (task, seed)
        task_def = env.unwrapped.task_def
        assert info["stages"].tolist() == [len(task_def.phases)] * len(task_def.units)
        assert task_def.failed_phase(info["stages"]) is None
        assert max_speed <= expert.max_speed * 1.05  # bounded speed (a human-like hand can follow it)


def test_cli_experts_direct_writes_json(tmp_path):
    out = tmp_path / "r.json"
    assert main(["experts", "--task", "pick_place", "--episodes", "1", "--direct", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report == {"task": "pick_place", "follower": "seed", "episodes": 1, "successes": 1, "success_rate": 1.0}
    with pytest.raises(UnknownNameError, match="nope"):  # the CLI prints it as one line, exit 2
        main(["experts", "--task", "nope", "--episodes", "1", "--direct", "--debug"])


def test_cli_experts_through_master_reports_success_and_platform_tilt(tmp_path):
    out = tmp_path / "m.json"
    assert main(["experts", "--task", "pick_place", "--episodes", "1", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["successes"] == 1 and report["episodes"] == 1
    assert report["tension_mode"] == "nominal" and report["orientation_hold"] == "off"  # the default layout's
    assert 0.0 <= report["platform_tilt_deg"]["p50"] <= report["platform_tilt_deg"]["p98"] < 15.0
    assert report["tilt_below_15_fraction"] >= 0.985


@pytest.mark.parametrize("bad", [np.zeros(16, dtype=complex) + 1j, np.array(["0.1"] * 16), [None] * 16])
def test_an_action_that_is_not_real_numbers_is_refused(bad):
    env = gym.make("cdpr_gym/PickPlace-v0", obs_type="state")
    env.reset(seed=0)
    with pytest.raises(ValidationError, match=r"^action: not a real numeric array"):
        env.step(bad)
    env.close()
