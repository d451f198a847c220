"""lerobot's own CLIs on the follower env: registration on `import cdpr_gym`, the `cdpr` env config, a tiny ACT
trained by lerobot-train on a default `cdpr record` dataset (evaluating in the cdpr env during training), then
lerobot-eval of that checkpoint in sync and async mode."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
TINY_ACT = [
    "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false",
    "--policy.pretrained_backbone_weights=null", "--policy.dim_model=16", "--policy.n_heads=2",
    "--policy.dim_feedforward=32", "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
    "--policy.use_vae=false", "--policy.chunk_size=4", "--policy.n_action_steps=4",
]


def _run(cmd: list[str], cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "HF_HUB_OFFLINE": "1",
           "HF_LEROBOT_HOME": str(cwd / "lerobot_home"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    return proc


def test_import_cdpr_gym_registers_the_envs_without_mujoco():
    probe = ("import sys, cdpr_gym; light = 'mujoco' not in sys.modules; import gymnasium as gym; "
             "env = gym.make('cdpr_gym/PickPlace-v0', obs_type='state'); env.reset(seed=0); "
             "print(light, env.unwrapped.task == env.unwrapped.task_description == env.unwrapped.task_def.instruction)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "True"]


def test_env_config_defaults_are_cdpr_records():
    from lerobot.envs.configs import EnvConfig

    import cdpr_gym.plugins  # noqa: F401
    from recorder.session import RecordConfig

    cfg = EnvConfig.get_choice_class("cdpr")()
    rec = RecordConfig(task="pick_place", root=Path("unused"))
    assert cfg.gym_id == "cdpr_gym/PickPlace-v0" and cfg.fps == rec.fps
    assert cfg.camera_names == rec.cameras and (cfg.observation_height, cfg.observation_width) == rec.image_size
    assert cfg.episode_length == 400 and cfg.gym_kwargs["control_dt"] == 1.0 / rec.fps
    assert cfg.features_map == {
        "action": "action", "agent_pos": "observation.state",
        "environment_state": "observation.environment_state", "pixels/head": "observation.images.head",
    }
    assert cfg.features["environment_state"].shape == (38,) and cfg.features["pixels/head"].shape == (240, 320, 3)
    assert EnvConfig.get_choice_class("cdpr")(task="handover").gym_id == "cdpr_gym/Handover-v0"


def test_env_config_takes_lerobots_default_30_fps():
    """30 fps (lerobot-record's default; 1 ms physics steps of 33 / 34 ms per step) is a valid rate; fps out of
    1..1000 is refused by name."""
    import gymnasium as gym
    from lerobot.envs.configs import EnvConfig

    import cdpr_gym.plugins  # noqa: F401

    cfg = EnvConfig.get_choice_class("cdpr")(fps=30, obs_type="state", cameras="")
    assert cfg.episode_length == 240 and cfg.gym_kwargs["control_dt"] == 1 / 30
    env = gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    env.reset(seed=0)
    assert env.unwrapped.metadata["render_fps"] == 30
    for fps in (0, 1001):
        with pytest.raises(ValueError, match="env.fps"):
            EnvConfig.get_choice_class("cdpr")(fps=fps)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A 2-step tiny ACT trained by lerobot-train on a default 12-frame `cdpr record` dataset, with a cdpr env
    eval at step 2; (run dir, lerobot-train's log)."""
    tmp = tmp_path_factory.mktemp("lerobot_env")
    root = tmp / "pick_place"
    _run([str(BIN / "cdpr"), "record", "--task", "pick_place", "--episodes", "1", "--root", str(root),
          "--master", "none", "--max-steps", "12"], tmp)
    out = tmp / "run"
    proc = _run([str(BIN / "lerobot-train"), "--dataset.repo_id=local/pick_place", f"--dataset.root={root}",
                 "--dataset.video_backend=pyav", *TINY_ACT, f"--output_dir={out}", "--steps=2", "--batch_size=2",
                 "--num_workers=0", "--save_freq=2", "--log_freq=1", "--wandb.enable=false",
                 "--env.type=cdpr", "--env.episode_length=3", "--env_eval_freq=2", "--eval.n_episodes=1",
                 "--eval.batch_size=1"], tmp)
    return out, proc.stdout + proc.stderr


def test_lerobot_train_evaluates_in_the_cdpr_env(checkpoint):
    out, log = checkpoint
    assert "Eval policy at step 2" in log and "'cdpr': {'avg_sum_reward'" in log
    assert (out / "eval" / "videos_step_000002" / "cdpr_0" / "eval_episode_0.mp4").is_file()
    assert (out / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
    inputs = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert set(inputs["input_features"]) == {
        "observation.state", "observation.environment_state", "observation.images.head"}


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_lerobot_eval_runs_the_checkpoint(checkpoint, mode, tmp_path):
    out, _ = checkpoint
    n = 1 if mode == "sync" else 2
    _run([str(BIN / "lerobot-eval"), f"--policy.path={out / 'checkpoints' / 'last' / 'pretrained_model'}",
          "--env.type=cdpr", "--env.task=PickPlace-v0", "--env.episode_length=3", f"--eval.n_episodes={n}",
          f"--eval.batch_size={n}", f"--eval.use_async_envs={mode == 'async'}", "--policy.device=cpu",
          f"--output_dir={tmp_path / 'eval'}"], tmp_path)
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == n
