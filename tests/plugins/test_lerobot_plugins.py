"""The cdpr_master teleoperator and cdpr_follower_sim robot plugins: found by lerobot's discovery, driven headless
by the scripted operator through lerobot-record (a dataset lerobot opens) and lerobot-teleoperate, and in process
(named targets, scene resets, haptic feedback)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent
PAIR = ["--robot.type=cdpr_follower_sim", "--robot.task=pick_place", "--teleop.type=cdpr_master",
        "--teleop.device=sim", "--teleop.operator=scripted", "--display_data=false"]


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "HF_HUB_OFFLINE": "1",
           "HF_LEROBOT_HOME": str(cwd / "lerobot_home")}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    return proc


def test_lerobot_discovers_the_plugins():
    probe = ("from lerobot.utils.import_utils import register_third_party_plugins as r; r(); "
             "from lerobot.robots import RobotConfig; from lerobot.teleoperators import TeleoperatorConfig; "
             "from lerobot.envs.configs import EnvConfig; "
             "print(*(n in c.get_known_choices() for c, n in ((RobotConfig, 'cdpr_follower_sim'), "
             "(TeleoperatorConfig, 'cdpr_master'), (EnvConfig, 'cdpr'))))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "True", "True"]


def test_lerobot_record_and_teleoperate_run_the_scripted_sim_master_headless(tmp_path):
    from lerobot.datasets import LeRobotDataset

    from cdpr_gym.plugins import CdprFollowerSim, CdprFollowerSimConfig

    root = tmp_path / "x"
    _run([str(BIN / "lerobot-record"), *PAIR, "--dataset.repo_id=local/x", f"--dataset.root={root}",
          "--dataset.num_episodes=1", "--dataset.episode_time_s=3", "--dataset.reset_time_s=0", "--dataset.fps=50",
          "--dataset.single_task=Put each cube on its zone.", "--dataset.push_to_hub=false", "--play_sounds=false"],
         tmp_path)
    ds = LeRobotDataset("local/x", root=root, video_backend="pyav")
    robot = CdprFollowerSim(CdprFollowerSimConfig(calibration_dir=tmp_path / "cal"))
    assert ds.num_episodes == 1 and ds.num_frames > 5 and ds.meta.robot_type == "cdpr_follower_sim"
    assert ds.features["action"]["names"] == robot.env.action_names
    assert ds.features["observation.state"]["names"] == robot.env.state_names
    assert ds[0]["observation.images.head"].shape == (3, 240, 320)
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    assert np.abs(actions[-1] - actions[0]).max() > 0.01  # the scripted operator moved the hands
    _run([str(BIN / "lerobot-teleoperate"), *PAIR, "--fps=50", "--teleop_time_s=1"], tmp_path)


def test_the_pair_in_process_names_targets_resets_scenes_and_feeds_haptics_back(tmp_path):
    from cdpr_gym.plugins import CdprFollowerSim, CdprFollowerSimConfig, CdprMaster, CdprMasterConfig

    robot = CdprFollowerSim(CdprFollowerSimConfig(cameras={}, max_steps=6, calibration_dir=tmp_path))
    teleop = CdprMaster(CdprMasterConfig(calibration_dir=tmp_path))
    assert list(teleop.action_features) == list(robot.action_features)
    teleop.connect()
    robot.connect()
    try:
        for _ in range(8):
            robot.get_observation()
            action = teleop.get_action()
            robot.send_action(action)
        assert robot.scene == 1 and teleop._scene == 1  # the scene reset after 6 steps, the master re-homed
        teleop.get_action()
        assert np.array_equal(teleop.source.runner.halted, robot.last_info["follower_halted"])
        teleop.send_feedback({"left_halted": 1.0, "right_halted": 0.0, "left_contact_force": 0.0,
                              "right_contact_force": 0.0})
        assert teleop.source.runner.halted.tolist() == [True, False]
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_the_pair_at_lerobots_default_30_fps_keeps_master_and_follower_in_lockstep(tmp_path):
    import pytest

    from cdpr_gym.plugins import CdprFollowerSim, CdprFollowerSimConfig, CdprMaster, CdprMasterConfig

    with pytest.raises(ValueError, match="robot.fps"):
        CdprFollowerSimConfig(fps=0, cameras={}, calibration_dir=tmp_path)
    robot = CdprFollowerSim(CdprFollowerSimConfig(fps=30, cameras={}, calibration_dir=tmp_path))
    teleop = CdprMaster(CdprMasterConfig(calibration_dir=tmp_path))
    teleop.connect()
    robot.connect()
    try:
        leads = set()
        for k in range(1, 31):
            robot.get_observation()
            robot.send_action(teleop.get_action())
            master = teleop.source.runner.master
            assert robot.env.elapsed_physics_steps == round(k * 1000 / 30)
            leads.add(round(master.time / master.timestep) - robot.env.elapsed_physics_steps)
        assert robot.scene == 0 and len(leads) == 1  # one scene; the master a fixed time ahead of the follower
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_the_follower_sim_on_a_standard_follower_names_its_model_and_its_joints(tmp_path):
    import pytest

    from cdpr_gym.plugins import CdprFollowerSim, CdprFollowerSimConfig, CdprMaster, CdprMasterConfig
    from cdpr_gym.plugins.env import CdprEnv

    with pytest.raises(ValueError, match="robot.follower: unknown follower 'kuka'"):
        CdprFollowerSimConfig(follower="kuka", cameras={}, calibration_dir=tmp_path)
    robot = CdprFollowerSim(CdprFollowerSimConfig(follower="aloha", cameras={}, calibration_dir=tmp_path))
    assert robot.name == robot.robot_type == "cdpr_follower_sim_aloha"  # lerobot-record's dataset robot_type
    assert list(robot.observation_features)[:7] == ["left_waist", "left_shoulder", "left_elbow",
                                                    "left_forearm_roll", "left_wrist_angle", "left_wrist_rotate",
                                                    "left_gripper"]
    assert "left_unused" in robot.action_features
    env = CdprEnv(follower="aloha", obs_type="state")
    assert env.features["agent_pos"].shape == (len(robot.env.state_names),) == (28,)
    teleop = CdprMaster(CdprMasterConfig(calibration_dir=tmp_path))
    teleop.connect()
    robot.connect()
    try:
        for _ in range(5):
            robot.get_observation()
            robot.send_action(teleop.get_action())
        assert robot.last_info["reach_offset"].shape == (2, 3)
    finally:
        robot.disconnect()
        teleop.disconnect()
