"""Policy training and evaluation on tiny datasets written by the recorder: lerobot training -> checkpoint ->
`cdpr eval`."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from cdpr_gym.cli import main as cdpr
from cdpr_gym.registration import resolve_task
from policies.agents import PolicyAgent, ReplayAgent, check_env_features
from policies.evaluate import evaluate, wilson_interval
from policies.experts import make_expert
from policies.train import make_config, read_curve, train
from recorder.dataset import read_episode_metadata
from recorder.replay import dataset_success
from recorder.session import RecordConfig, record
from tests.policies.acting import assert_acts

TASK = "pick_place"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Two full state-only pick-and-place episodes of the direct scripted expert (seeds 0, 1), their success."""
    root = tmp_path_factory.mktemp("data") / "pick_place"
    record(RecordConfig(task=TASK, root=root, episodes=2, master="none", cameras=(), expert_factory=make_expert))
    return root, [m["success"] for m in read_episode_metadata(root)]


@pytest.fixture(scope="module")
def act_run(dataset, tmp_path_factory):
    """A 4-step state-based ACT run on the tiny dataset."""
    out = tmp_path_factory.mktemp("runs") / "act"
    return train(dataset[0], "act", "cpu", steps=4, out=out, batch_size=8, threads=1)


def test_training_writes_a_checkpoint_that_cdpr_eval_loads(act_run, tmp_path):
    assert act_run.checkpoint.is_dir()
    assert (act_run.checkpoint / "model.safetensors").is_file()
    assert (act_run.out / "checkpoints" / "000004" / "training_state").is_dir()
    saved = json.loads((act_run.checkpoint / "train_config.json").read_text())
    assert saved["scheduler"]["type"] == "cosine_annealing_with_warmup" and saved["optimizer"]["lr"] == 1e-3
    out = tmp_path / "eval.json"
    rc = cdpr(["eval", "--policy", str(act_run.out), "--task", TASK, "--episodes", "1", "--json", str(out)])
    assert rc == 0
    summary = json.loads(out.read_text())
    assert summary["episodes"] == 1 and summary["seeds"] == [0]
    assert 0.0 <= summary["ci95"][0] <= summary["success_rate"] <= summary["ci95"][1] <= 1.0


def test_eval_observation_mapping_equals_training_features(act_run, dataset):
    from lerobot.datasets import LeRobotDataset

    agent = PolicyAgent(act_run.checkpoint, device="cpu")
    train_cfg = json.loads((act_run.checkpoint / "train_config.json").read_text())
    trained_inputs = train_cfg["policy"]["input_features"]
    assert list(trained_inputs) == ["observation.state", "observation.environment_state"]
    env = gym.make(resolve_task(TASK), **agent.env_kwargs())
    agent.check_env(env)
    base = env.unwrapped
    assert agent.features["observation.state"]["names"] == base.state_names
    assert agent.features["observation.environment_state"]["names"] == base.environment_state_names
    assert agent.features["action"]["names"] == base.action_names
    obs, _ = env.reset(seed=0)
    batch = agent.observation(obs)
    env.close()
    assert set(batch) - {"task"} == set(trained_inputs)
    frame = LeRobotDataset("local/test", root=dataset[0], video_backend="pyav")[0]  # episode 0 = seed 0, frame 0
    for key, ft in trained_inputs.items():
        assert tuple(batch[key].shape) == (1, *ft["shape"])
        np.testing.assert_array_equal(batch[key][0].numpy(), frame[key].numpy())
    action = agent.act(obs)
    assert action.shape == (16,) and action.dtype == np.float32 and np.all(np.isfinite(action))


def test_replay_agent_reproduces_the_dataset_success(dataset):
    root, recorded = dataset
    agent = ReplayAgent(root)
    assert agent.seeds == [0, 1]
    result = evaluate(agent, TASK, seeds=agent.seeds, progress=False)
    assert result.successes == dataset_success(root) == recorded
    assert any(recorded)


def test_resume_continues_from_the_last_checkpoint(act_run, tmp_path):
    import shutil

    out = tmp_path / "act"
    shutil.copytree(act_run.out, out, symlinks=True)
    result = train(out=out, resume=True, steps=6, threads=1)
    assert result.steps == 6
    assert result.minutes > act_run.minutes  # training time accumulates across resumes
    assert (out / "checkpoints" / "000006" / "pretrained_model").is_dir()
    step = json.loads((out / "checkpoints" / "last" / "training_state" / "training_step.json").read_text())
    assert step["step"] == 6
    assert read_curve(out) == read_curve(act_run.out)  # log every 50 steps: no new points in 2 steps


def test_diffusion_trains_and_acts(dataset, tmp_path):
    result = train(dataset[0], "diffusion", "cpu", steps=2, out=tmp_path / "dp", batch_size=4, threads=1)
    agent = PolicyAgent(result.checkpoint, device="cpu")
    env = gym.make(resolve_task(TASK), **agent.env_kwargs())
    assert_acts(agent, env, seed=3)


def test_gpu_preset_trains_on_images_and_the_agent_renders_them(tmp_path):
    root = tmp_path / "img"
    record(
        RecordConfig(
            task=TASK, root=root, episodes=1, master="none", cameras=("head",), image_size=(48, 64), max_steps=5,
            expert_factory=make_expert,
        )
    )
    cfg = make_config(root, "act", "gpu", steps=1, out=tmp_path / "run")
    assert list(cfg.policy.input_features) == ["observation.state", "observation.images.head"]
    assert cfg.policy.pretrained_backbone_weights is None  # no torchvision download
    result = train(root, "act", "gpu", steps=1, out=tmp_path / "run", batch_size=2, threads=1, workers=0)
    agent = PolicyAgent(result.checkpoint, device="cpu")
    kwargs = agent.env_kwargs()
    assert kwargs == {"obs_type": "pixels_agent_pos", "cameras": ("head",), "image_size": (48, 64)}
    env = gym.make(resolve_task(TASK), **kwargs)
    agent.check_env(env)
    obs, _ = env.reset(seed=0)
    assert tuple(agent.observation(obs)["observation.images.head"].shape) == (1, 3, 48, 64)
    assert agent.act(obs).shape == (16,)
    env.close()


def test_cpu_preset_needs_the_environment_state(tmp_path):
    from lerobot.datasets import LeRobotDataset

    root = tmp_path / "noenv"
    feats = {
        "action": {"dtype": "float32", "shape": (16,), "names": None},
        "observation.state": {"dtype": "float32", "shape": (18,), "names": None},
    }
    ds = LeRobotDataset.create("local/noenv", 50, feats, root=root, use_videos=False)
    for _ in range(3):
        ds.add_frame({"action": np.zeros(16, np.float32), "observation.state": np.zeros(18, np.float32), "task": "t"})
    ds.save_episode()
    ds.finalize()
    with pytest.raises(ValueError, match="environment_state"):
        make_config(root, "act", "cpu")


def test_env_rate_mismatch_is_a_clear_error(act_run):
    agent = PolicyAgent(act_run.checkpoint, device="cpu")
    env = gym.make(resolve_task(TASK), obs_type="state", control_dt=0.04)
    with pytest.raises(ValueError, match="trained on 50 fps data, the env steps at 25 fps"):
        agent.check_env(env)
    env.close()


def test_env_feature_mismatch_is_a_clear_error():
    env = gym.make(resolve_task(TASK), obs_type="state")
    names = list(env.unwrapped.state_names)
    names[0] = "wrong"
    with pytest.raises(ValueError, match="observation.state: dataset names"):
        check_env_features(env, {"observation.state": {"shape": (len(names),), "names": names}}, ["observation.state"])
    env.close()


def test_wilson_interval():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(40, 50)
    assert (lo, hi) == (pytest.approx(0.6696, abs=1e-4), pytest.approx(0.8876, abs=1e-4))
    assert wilson_interval(50, 50)[1] == 1.0


def test_pipeline_records_trains_evaluates_and_reports(tmp_path):
    out, summary = tmp_path / "pipe", tmp_path / "pipe.json"
    argv = [
        "pipeline",
        "--task",
        TASK,
        "--demos",
        "1",
        "--preset",
        "cpu",
        "--steps",
        "2",
        "--eval-episodes",
        "1",
        "--videos",
        "0",
        "--master",
        "none",
        "--threads",
        "1",
        "--out",
        str(out),
        "--json",
        str(summary),
    ]
    assert cdpr(argv) == 0
    result = json.loads(summary.read_text())
    assert set(result) == {"task", "preset", "demos", "train_steps", "train_minutes", "eval_episodes",
                           "success_rate", "ci95", "failures"}
    assert (result["task"], result["preset"]) == (TASK, "cpu")
    assert (result["demos"], result["train_steps"], result["eval_episodes"]) == (1, 2, 1)
    assert sum(result["failures"].values()) == 1 - round(result["success_rate"])
    assert (out / "report.md").is_file() and (out / "report.png").stat().st_size > 0
    evaluation = json.loads((out / "eval.json").read_text())
    assert evaluation["seeds"] == [1000]
    assert sum(evaluation["failures"].values()) == 1 - sum(evaluation["successes"])  # each failure has its phase
    assert "failures by the phase they ended in" in (out / "report.md").read_text()


class _HoldLeftExpertRight:
    """Holds the left arm at home, the right arm runs the expert: left fails in reach, right finishes."""

    def __init__(self, task):
        from policies.agents import ExpertAgent

        self.expert = ExpertAgent(task)
        self.env_kwargs, self.check_env, self.reset = self.expert.env_kwargs, self.expert.check_env, self.expert.reset

    def act(self, obs):
        a = self.expert.act(obs)
        a[..., :8] = [0.0, 0.30, 0.22, 0.0, 0.0, 0.0, 1.0, 0.0]
        return a


def test_eval_classifies_failures_by_the_phase_they_end_in():
    from policies.agents import ExpertAgent

    ok = evaluate(ExpertAgent(TASK), TASK, seeds=[3], progress=False, envs=1)
    assert ok.successes == [True] and ok.best_stages == [[4, 4]] and ok.failures == {}
    half = evaluate(_HoldLeftExpertRight(TASK), TASK, seeds=[3, 4], progress=False, envs=2)
    assert half.successes == [False, False] and half.lengths == [400, 400]
    assert [b[1] for b in half.best_stages] == [4, 4] and [b[0] for b in half.best_stages] == [0, 0]
    assert half.failures == {"reach": 2} and half.to_dict()["failures"] == {"reach": 2}
