"""What each task declares about its scene's invariances names only what the task has."""

from __future__ import annotations

from cdpr_gym.envs.tasks import TASKS


def test_shift_declarations_name_the_tasks_own_objects_and_world_axes():
    for task in TASKS.values():
        assert set(task.shift_axes) <= {"x", "y"}, task.name
        for group in task.shift_together:
            assert len(group) >= 2 and set(group) <= set(task.objects), task.name
            assert task.shift_axes, task.name  # moving together means nothing without a shift
    assert TASKS["pen_uncap"].shift_together == (("pen_barrel", "pen_cap"),)  # the cap rides on the barrel
    assert TASKS["tube_sorting"].shift_axes == ("x", "y") and not TASKS["tube_sorting"].zones  # the rack is fixed


def test_tubes_are_reported_left_to_right_by_colour_and_keep_their_place_while_they_move():
    """tube_sorting's environment state names no tube: tube0..3 are the tubes in the order of their y at the
    episode start, each with its colour's flag, and a tube keeps its place in the state when it moves."""
    import gymnasium as gym
    import numpy as np

    from cdpr_gym.registration import resolve_task

    env = gym.make(resolve_task("tube_sorting"), obs_type="state")
    u = env.unwrapped
    names = u.environment_state_names
    assert names[:7] == ["tube0_x", "tube0_y", "tube0_z", "tube0_qw", "tube0_qx", "tube0_qy", "tube0_qz"]
    assert names[-8:] == [f"tube{k}_{c}" for k in range(4) for c in ("red", "blue")]
    assert not any("tube_red" in n or "tube_blue" in n for n in names)
    seen = set()
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        state = dict(zip(names, obs["environment_state"], strict=True))
        order = u.task_def.state_order(u)
        ys = [state[f"tube{k}_y"] for k in range(4)]
        assert ys == sorted(ys, reverse=True), seed  # left (+y) first
        for k, tube in enumerate(order):
            np.testing.assert_allclose([state[f"tube{k}_{c}"] for c in "xyz"], u.object_pos(tube))
            colour = tube.split("_")[1]
            assert (state[f"tube{k}_red"], state[f"tube{k}_blue"]) == ((1.0, 0.0) if colour == "red" else (0.0, 1.0))
        seen.add(tuple(o.split("_")[1] for o in order))
        # the rightmost tube carried to the far left keeps its place in the state, as a tracker's id would
        u.set_object(order[3], (0.0, 0.35, 0.06), 0.0)
        after = u.environment_state()
        np.testing.assert_allclose(after[3 * 7 : 3 * 7 + 3], u.object_pos(order[3]))
        assert u.task_def.state_order(u) == order
    assert len(seen) > 1  # the colours' order changes from episode to episode: the flags carry it


def test_read_state_names_each_tube_by_its_colour_and_refuses_flags_that_do_not_match():
    import gymnasium as gym
    import numpy as np
    import pytest

    from cdpr_gym.registration import resolve_task

    task = TASKS["tube_sorting"]
    env = gym.make(resolve_task("tube_sorting"), obs_type="state")
    u = env.unwrapped
    obs, _ = env.reset(seed=3)
    scene = task.read_state(obs["environment_state"])
    assert set(scene) == set(task.objects)
    for colour in ("red", "blue"):  # a colour's two tubes are interchangeable: its names take its two poses
        got = sorted(tuple(scene[o][:3].round(9)) for o in task.objects if task.label(o) == colour)
        want = sorted(tuple(u.object_pos(o).round(9)) for o in task.objects if task.label(o) == colour)
        np.testing.assert_allclose(got, want)
    bad = obs["environment_state"].copy()
    bad[-8:] = [1, 0] * 4  # four red tubes
    with pytest.raises(ValueError, match="label flags"):
        task.read_state(bad)


def test_the_tube_expert_plans_the_same_from_the_observation_as_from_the_env():
    """The expert behind `cdpr eval --policy expert` reads only the observation: from the tubes' places and
    colours it plans what it plans from the simulation itself."""
    import gymnasium as gym
    import numpy as np

    from cdpr_gym.registration import resolve_task
    from policies.experts import make_expert

    env = gym.make(resolve_task("tube_sorting"), obs_type="state")
    for seed in (0, 5):
        obs, _ = env.reset(seed=seed)
        from_obs, from_env = make_expert("tube_sorting"), make_expert("tube_sorting")
        from_obs.reset(seed)
        from_env.reset(seed)
        np.testing.assert_array_equal(from_obs.act(obs), from_env.act(env))
        for a, b in zip(from_obs._phases, from_env._phases, strict=True):
            np.testing.assert_array_equal(a.left, b.left)
            np.testing.assert_array_equal(a.right, b.right)
