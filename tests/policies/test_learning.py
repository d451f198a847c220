"""What a learned policy sees is what was recorded: observation–action alignment of recorded datasets in the
evaluation env, the training view's normalisation and in-memory frames, the experts' independent arms and the
vector-env evaluation."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from cdpr_gym.registration import resolve_task
from policies.agents import ExpertAgent, PolicyAgent
from policies.evaluate import evaluate
from policies.experts import make_expert
from policies.frame_cache import FrameCache, shift_mode
from policies.train import PRESETS, floor_std, make_config
from recorder.dataset import ACTION, ENV_STATE, STATE, open_dataset
from recorder.replay import load_episode
from recorder.session import RecordConfig, record

TASK = "pick_place"


@pytest.fixture(scope="module", params=["none", "sim"])
def recorded(request, tmp_path_factory):
    """A 2-episode, 60-frame state-only recording of the scripted operator, direct and through the sim master."""
    root = tmp_path_factory.mktemp(f"align_{request.param}") / "pp"
    record(RecordConfig(task=TASK, root=root, episodes=2, master=request.param, cameras=(), max_steps=60,
                        expert_factory=make_expert))
    return root


def _eval_env(root):
    """The env `cdpr eval` builds for a state-based policy trained on `root` (no recorder helpers)."""
    env = gym.make(resolve_task(TASK), obs_type="state")
    assert round(1.0 / env.unwrapped.control_dt) == open_dataset(root).meta.fps  # same control rate
    return env


def _replay(env, meta, data, shift: int = 0) -> tuple[float, float]:
    """Max |recorded − observed| of observation.state and environment_state when the eval env, reset to the
    recorded seed, is stepped with the recorded actions (shifted by `shift` frames)."""
    obs, _ = env.reset(seed=meta["seed"])
    actions = np.roll(data[ACTION], -shift, axis=0)
    d_state = d_env = 0.0
    for t in range(len(actions) - 1):
        d_state = max(d_state, float(np.abs(obs["agent_pos"].astype(np.float32) - data[STATE][t]).max()))
        d_env = max(d_env, float(np.abs(obs["environment_state"].astype(np.float32) - data[ENV_STATE][t]).max()))
        obs, *_ = env.step(actions[t])
    return d_state, d_env


def test_frame_t_action_follows_frame_t_observation_in_the_eval_env(recorded):
    env = _eval_env(recorded)
    try:
        for episode in range(2):
            _, meta, data = load_episode(recorded, episode)
            # the eval env's reset(seed) is the recording's initial state, and frame t's observation is what the
            # env showed before frame t's action was sent: bit-exact, every frame
            assert _replay(env, meta, data) == (0.0, 0.0)
            # the check can see a one-frame misalignment
            assert _replay(env, meta, data, shift=1)[0] > 1e-4
    finally:
        env.close()


def test_training_view_floors_small_std_and_serves_lerobot_items(recorded, tmp_path):
    from lerobot.datasets.factory import make_dataset

    stats = json.loads((recorded / "meta" / "stats.json").read_text())
    path = tmp_path / "stats.json"
    path.write_text(json.dumps(stats))
    floor_std(path, [STATE, ACTION], fraction=0.1)
    floored = json.loads(path.read_text())
    for key in (STATE, ACTION):
        std, new = np.asarray(stats[key]["std"]), np.asarray(floored[key]["std"])
        np.testing.assert_allclose(new, np.maximum(std, 0.1 * std.max()))
    assert floored[ENV_STATE] == stats[ENV_STATE]  # keys not asked for stay
    cfg = make_config(recorded, "act", "cpu", out=tmp_path / "run")
    ds = make_dataset(cfg)
    cache = FrameCache(ds)
    assert len(cache) == len(ds) and cache.meta is ds.meta
    for i in (0, 59, 60, len(ds) - 1):  # episode starts and ends: padded action chunks
        a, b = cache[i], ds[i]
        assert set(a) == set(b)
        for k, v in b.items():
            same = v == a[k] if isinstance(v, str) else (v.dtype, v.shape) == (a[k].dtype, a[k].shape) and bool(
                (v == a[k]).all())
            assert same, k


def test_scene_shift_moves_each_arms_part_of_the_scene_together_and_nothing_else(recorded, tmp_path):
    import torch
    from lerobot.datasets.factory import make_dataset

    ds = make_dataset(make_config(recorded, "act", "cpu", out=tmp_path / "run"))
    plain, shifted = FrameCache(ds), FrameCache(ds, shift=0.04)
    assert shifted.offsets == [("left", "x"), ("left", "y"), ("right", "x"), ("right", "y")]
    names = {k: ds.meta.features[k]["names"] for k in (STATE, ENV_STATE, ACTION)}
    col = {k: {n: i for i, n in enumerate(v)} for k, v in names.items()}
    torch.manual_seed(0)
    seen = []
    for i in (0, 30, 70):
        a, b = plain[i], shifted[i]
        d = {k: (b[k] - a[k]).numpy() for k in names}
        off = {(s, ax): float(d[STATE][col[STATE][f"{s}_{ax}"]]) for s in ("left", "right") for ax in ("x", "y")}
        seen.append(tuple(off.values()))
        assert all(0 < abs(v) <= 0.04 for v in off.values())
        expected = {k: np.zeros(len(v)) for k, v in names.items()}
        for s, other in (("left", "right"), ("right", "left")):
            for ax in ("x", "y"):
                for key, name in [(STATE, f"{s}_{ax}"), (ACTION, f"{s}_{ax}"), (ENV_STATE, f"cube_{s}_{ax}"),
                                  (ENV_STATE, f"zone_{s}_{ax}")]:
                    expected[key][col[key][name]] = off[s, ax]  # an arm's gripper, cube, zone, targets together
                for obj in (f"cube_{s}", f"zone_{s}"):  # seen from the other arm: the difference of the two moves
                    expected[ENV_STATE][col[ENV_STATE][f"{obj}_rel_{other}_{ax}"]] = off[s, ax] - off[other, ax]
            for key in (STATE, ACTION):  # the carriage rides along y with its arm
                expected[key][col[key][f"{s}_rail"]] = off[s, "y"]
        for k in names:  # the frame and its whole action chunk; joints, z, angles, own relative vectors untouched
            np.testing.assert_allclose(d[k], np.broadcast_to(expected[k], d[k].shape), atol=1e-6, err_msg=k)
    assert len(set(seen)) == 3  # fresh offsets per item
    assert bool((plain[0][STATE] == ds[0][STATE]).all())  # the cache itself is never shifted


def test_a_batch_is_its_items_and_the_object_shift_moves_resting_objects_not_the_robot(recorded, tmp_path):
    import torch
    from lerobot.datasets.factory import make_dataset

    ds = make_dataset(make_config(recorded, "act", "cpu", out=tmp_path / "run"))
    plain = FrameCache(ds)
    rows = [0, 59, 60, 70]
    for a, b in zip(plain.__getitems__(rows), [plain[i] for i in rows], strict=True):
        assert set(a) == set(b) and all(a[k] == b[k] if k == "task" else bool((a[k] == b[k]).all()) for k in a)
    shifted = FrameCache(ds, shift=0.04, mode="objects")
    assert shifted.offsets == [] and shifted.object_shift is not None  # no arm shift: the objects move
    col = {n: i for i, n in enumerate(ds.meta.features[ENV_STATE]["names"])}
    torch.manual_seed(0)
    a, b = plain[0], shifted[0]  # frame 0: both cubes rest where the episode put them
    assert bool((a[STATE] == b[STATE]).all())  # the robot's own state never moves
    d = (b[ENV_STATE] - a[ENV_STATE]).numpy()
    for cube in ("cube_left", "cube_right"):
        for ax in ("x", "y"):
            off = d[col[f"{cube}_{ax}"]]
            assert 0 < abs(off) <= 0.04
            for side in ("left", "right"):  # what each gripper sees of the cube moves with it
                assert d[col[f"{cube}_rel_{side}_{ax}"]] == pytest.approx(off, abs=1e-6)
        assert d[col[f"{cube}_z"]] == 0.0
    assert d[col["cube_left_x"]] != d[col["cube_right_x"]]  # each object its own offset


def test_the_cpu_presets_shift_is_what_each_task_declares(recorded, tmp_path):
    """shift_mode "task": pick_place (Task.shift_per_side) moves each arm's part of the scene, a task with a fixed
    fixture (tube_sorting's rack) its resting objects, a task with no shift_axes (handover) nothing."""
    import pandas as pd
    from lerobot.datasets.factory import make_dataset

    from cdpr_gym.envs.tasks import TASKS

    assert PRESETS["cpu"]["shift_mode"] == "task"
    ds = make_dataset(make_config(recorded, "act", "cpu", out=tmp_path / "run"))
    cache = FrameCache(ds, shift=0.04, mode="task")  # the recorded fixture is pick_place
    assert cache.offsets and cache.object_shift is None
    for task, want in (("tube_sorting", "objects"), ("handover", "objects"), ("pick_place", "arms")):
        meta = type("Meta", (), {"tasks": pd.DataFrame(index=[TASKS[task].instruction])})()
        assert shift_mode(meta, "task") == want, task
        assert shift_mode(meta, "objects") == "objects"
    assert not TASKS["handover"].shift_axes  # objects mode there: ObjectShift is None, nothing moves


def test_pick_place_arms_move_independently():
    expert = make_expert(TASK)
    env = gym.make(resolve_task(TASK), obs_type="state")
    try:
        env.reset(seed=3)
        expert.reset(3)
        assert expert.arm_speed[0] != expert.arm_speed[1]
        actions = np.stack([expert.act(env.unwrapped) for _ in range(400)])
    finally:
        env.close()
    # each arm closes its gripper on its own schedule (the coupled expert closed both on the same step)
    closed = [int(np.argmax(actions[:, 8 * k + 6] < 0.5)) for k in range(2)]
    assert closed[0] != closed[1] and min(closed) > 0
    handover = make_expert("handover")
    handover.reset(3)
    assert handover.arm_speed[0] == handover.arm_speed[1]  # a handover keeps both arms in step


def test_vector_eval_equals_one_env_and_keeps_strips(tmp_path):
    agent = ExpertAgent(TASK)
    one = evaluate(agent, TASK, 3, seed=1000, envs=1, progress=False)
    vec = evaluate(agent, TASK, 3, seed=1000, envs=2, progress=False, videos=1, video_dir=tmp_path)
    assert vec.successes == one.successes and vec.lengths == one.lengths
    assert [p.split("/")[-1] for p in vec.videos] == ["episode_000_seed1000_success.mp4"]
    assert len(vec.strips["success"]) == 6 and vec.strips["success"][0].shape == (240, 320, 3)


def test_policy_agent_acts_on_a_batch(recorded, tmp_path):
    from policies.train import train

    run = train(recorded, "act", "cpu", steps=2, out=tmp_path / "act", batch_size=4, threads=1)
    agent = PolicyAgent(run.checkpoint, device="cpu")
    env = gym.make_vec(resolve_task(TASK), num_envs=2, vectorization_mode="sync", obs_type="state")
    try:
        obs, _ = env.reset(seed=[0, 1])
        agent.reset([0, 1])
        action = agent.act(obs)
    finally:
        env.close()
    assert action.shape == (2, 16) and action.dtype == np.float32 and np.all(np.isfinite(action))


def test_pipeline_refuses_evaluation_seeds_among_the_demonstrations(tmp_path):
    from policies.pipeline import run_pipeline

    with pytest.raises(ValueError, match="overlaps the demonstrations' seeds 0..9"):
        run_pipeline(TASK, demos=10, out=tmp_path / "p", eval_seed=5)
    assert not (tmp_path / "p" / "data").exists()


def test_report_has_the_comparison_table_and_frame_strips(tmp_path):
    from policies.evaluate import EvalResult
    from policies.report import comparison_markdown, comparison_row, write_report

    rows = [comparison_row("direct", 40, 50, 12.5, 3.2), comparison_row("sim master", 0, 20, 6.6, 4.4)]
    table = comparison_markdown(rows)
    assert table[2] == "| direct | 40/50 (80%) | 67%..89% | 12.5 | 3.2 |"
    assert table[3] == "| sim master | 0/20 (0%) | 0%..16% | 6.6 | 4.4 |"
    frame = np.zeros((24, 32, 3), dtype=np.uint8)
    result = EvalResult(TASK, [1000, 1001], [True, False], [250, 400],
                        strips={"success": [frame] * 3, "fail": [frame] * 3})
    summary = {"task": TASK, "policy": "act", "preset": "cpu", "demos": 2, "demo_source": "scripted operator",
               "demo_success": 1.0, "train_steps": 10, "train_minutes": 0.1, "success_curve": [(5, 0.0), (10, 0.5)]}
    md = write_report(tmp_path, summary, [(5, 0.3), (10, 0.2)], result, rows).read_text()
    assert "\n".join(table) in md and "step 5: 0%, step 10: 50%" in md
    assert (tmp_path / "report.png").stat().st_size > 0
