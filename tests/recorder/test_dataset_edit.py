"""Recordings through lerobot's own dataset tools (lerobot-edit-dataset's merge, delete and split, and
aggregate_datasets) and `cdpr merge`: the master channels stay out of the policy inputs, every episode of the
result still replays bit-exactly, and the recorded facts (success, seed, replay metadata) stay readable."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.dataset_tools import delete_episodes, merge_datasets, split_dataset
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.feature_utils import dataset_to_policy_features

from cdpr_gym.cli import main
from policies.experts import make_expert
from recorder.dataset import episode_seeds, recorded_success
from recorder.replay import replay_actions
from recorder.session import RecordConfig, record

STEPS = 8


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """State-only recordings: a and b of two episodes each (seeds 0-1, 10-11), c one through the sim master."""
    base = tmp_path_factory.mktemp("edit")
    for name, master, seed, n in (("a", "none", 0, 2), ("b", "none", 10, 2), ("c", "sim", 20, 1)):
        record(RecordConfig(task="pick_place", root=base / name, episodes=n, master=master, cameras=(),
                            max_steps=STEPS, seed=seed, expert_factory=make_expert))
    return base


def _exact(root: Path, episode: int, seed: int) -> None:
    report = replay_actions(root, episode)
    assert report["steps"] == STEPS and report["bit_exact"] and report["model_hash_match"]
    assert LeRobotDataset("local/t", root=root, episodes=[episode]).hf_dataset[0]["replay.seed"] == seed


def test_master_channels_are_not_policy_inputs(recordings):
    ds = LeRobotDataset("local/t", root=recordings / "c")
    assert {"master.cable_lengths", "master.flags"} <= set(ds.features)
    inputs = dataset_to_policy_features(ds.features)
    assert set(inputs) == {"action", "observation.state", "observation.environment_state"}


def test_replay_after_lerobot_merge_delete_and_split(recordings, tmp_path):
    a = LeRobotDataset("local/a", root=recordings / "a")
    b = LeRobotDataset("local/b", root=recordings / "b")
    merge_datasets([a, b], "local/m", output_dir=tmp_path / "m")
    merged = LeRobotDataset("local/m", root=tmp_path / "m")
    assert merged.num_episodes == 4 and not (tmp_path / "m/meta/cdpr_episodes.jsonl").exists()
    for episode, seed in enumerate((0, 1, 10, 11)):
        _exact(tmp_path / "m", episode, seed)
    delete_episodes(merged, [0, 2], output_dir=tmp_path / "d", repo_id="local/d")
    for episode, seed in enumerate((1, 11)):
        _exact(tmp_path / "d", episode, seed)
    parts = split_dataset(LeRobotDataset("local/b", root=recordings / "b"), {"x": [1], "y": [0]},
                          output_dir=tmp_path / "s")
    _exact(Path(parts["x"].root), 0, 11)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Recordings with known outcomes, at 10 fps (a full pick_place episode is ~70 frames): a holds a success
    (seed 0) and an attempt kept short of success (seed 1), b one success (seed 10)."""
    base = tmp_path_factory.mktemp("facts")
    for name, seed, n in (("a", 0, 2), ("b", 10, 1)):
        record(RecordConfig(task="pick_place", root=base / name, episodes=n, master="none", cameras=(), fps=10,
                            seed=seed, scripted_events={(1, 5): "keep"}, expert_factory=make_expert))
    return base


def _facts(root: Path) -> tuple[list[int], list[bool]]:
    """(seeds, recorded successes) as cdpr reads them: `cdpr replay --json` of every episode (which must replay
    bit-exactly on this model and MuJoCo) and the dataset's per-episode stats, which must agree."""
    success = []
    for e in range(LeRobotDataset("local/t", root=root).num_episodes):
        out = root.parent / f"{root.name}-replay-{e}.json"
        assert main(["replay", "--root", str(root), "--episode", str(e), "--json", str(out)]) == 0
        report = json.loads(out.read_text())
        assert report["bit_exact"] and report["model_hash_match"] and report["mujoco_version_match"]
        success.append(report["recorded_success"])
    assert recorded_success(root) == success
    return episode_seeds(root), success


def _edit(*args: str) -> None:
    """lerobot's own `lerobot-edit-dataset` CLI, offline."""
    tool = Path(sys.executable).with_name("lerobot-edit-dataset")
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    run = subprocess.run([str(tool), *args], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]


def test_recorded_facts_survive_lerobot_edit_dataset(outcomes, tmp_path):
    a, b = outcomes / "a", outcomes / "b"
    assert _facts(a) == ([0, 1], [True, False])
    _edit("--new_repo_id", "local/m", "--new_root", str(tmp_path / "m"), "--operation.type", "merge",
          "--operation.repo_ids", "['local/a', 'local/b']", "--operation.roots", f"['{a}', '{b}']")
    assert _facts(tmp_path / "m") == ([0, 1, 10], [True, False, True])
    _edit("--repo_id", "local/m", "--root", str(tmp_path / "m"), "--new_repo_id", "local/d", "--new_root",
          str(tmp_path / "d"), "--operation.type", "delete_episodes", "--operation.episode_indices", "[0]")
    assert _facts(tmp_path / "d") == ([1, 10], [False, True])
    _edit("--repo_id", "local/m", "--root", str(tmp_path / "m"), "--new_root", str(tmp_path / "s"),
          "--operation.type", "split", "--operation.splits", '{"x": [2], "y": [0, 1]}')
    assert _facts(tmp_path / "s/x") == ([10], [True])
    assert _facts(tmp_path / "s/y") == ([0, 1], [True, False])


def test_recorded_facts_survive_aggregate_datasets_and_cdpr_merge(outcomes, tmp_path):
    a, b = outcomes / "a", outcomes / "b"
    aggregate_datasets(repo_ids=["local/b", "local/a"], aggr_repo_id="local/g", roots=[b, a], aggr_root=tmp_path / "g")
    assert _facts(tmp_path / "g") == ([10, 0, 1], [True, True, False])
    assert main(["merge", str(tmp_path / "c"), str(a), str(b)]) == 0
    assert _facts(tmp_path / "c") == ([0, 1, 10], [True, False, True])


def test_resume_of_a_dataset_recorded_before_the_success_column(outcomes, tmp_path):
    """A recording without next.success and replay.mujoco_version (removed by lerobot's own remove_feature, as
    a dataset from before those columns lacks them) resumes with its own features and still replays."""
    old = tmp_path / "old"
    _edit("--repo_id", "local/a", "--root", str(outcomes / "a"), "--new_repo_id", "local/old", "--new_root",
          str(old), "--operation.type", "remove_feature", "--operation.feature_names",
          "['next.success', 'replay.mujoco_version']")
    features = set(LeRobotDataset("local/t", root=old).features)
    assert "next.success" not in features
    record(RecordConfig(task="pick_place", root=old, episodes=1, master="none", cameras=(), fps=10, resume=True,
                        expert_factory=make_expert))
    ds = LeRobotDataset("local/t", root=old)
    assert set(ds.features) == features and ds.num_episodes == 3
    assert episode_seeds(old) == [0, 1, 2]
    report = replay_actions(old, 2)
    assert report["bit_exact"] and report["mujoco_version_match"]
    # lerobot keeps the removed column's per-episode stats, and the session's notes hold the new episode's
    assert recorded_success(old) == [True, False, report["replayed_success"]]
