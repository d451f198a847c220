"""Recordings through lerobot's own dataset tools (lerobot-edit-dataset's merge, delete and split): the master
channels stay out of the policy inputs and every episode of the result still replays bit-exactly."""

from __future__ import annotations

from pathlib import Path

import pytest
from lerobot.datasets.dataset_tools import delete_episodes, merge_datasets, split_dataset
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.feature_utils import dataset_to_policy_features

from policies.experts import make_expert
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
