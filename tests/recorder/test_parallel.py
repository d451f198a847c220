"""Parallel and sharded recording (recorder.parallel): `cdpr record --workers 2`, `--shard I/N` + `cdpr merge`
(lerobot's own aggregate), seeds through lerobot's edits, `--push-to-hub`. Real MuJoCo, real lerobot datasets,
state only and short episodes."""

from __future__ import annotations

import json

import pytest
from lerobot.datasets.dataset_tools import delete_episodes
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from cdpr_gym.cli import main
from policies.experts import make_expert
from recorder import RecorderError
from recorder.dataset import episode_seeds, open_dataset, read_episode_metadata
from recorder.parallel import shard_roots
from recorder.replay import dataset_success, replay_actions
from recorder.session import RecordConfig, record

STEPS = 8


def _args(root, episodes: int, *extra: str) -> list[str]:
    return ["record", "--task", "pick_place", "--episodes", str(episodes), "--root", str(root), "--cameras", "none",
            "--max-steps", str(STEPS), *extra]


def _cfg(root, episodes: int, master: str = "none", **kw) -> RecordConfig:
    return RecordConfig(task="pick_place", root=root, episodes=episodes, master=master, cameras=(),
                        max_steps=STEPS, expert_factory=make_expert, **kw)


def test_workers_2_record_one_dataset_with_disjoint_seeds(tmp_path):
    root = tmp_path / "ds"
    assert main(_args(root, 3, "--workers", "2", "--json", str(tmp_path / "s.json"))) == 0
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["workers"] == 2 and summary["episodes"] == 3 and summary["merge_s"] > 0
    ds = open_dataset(root)
    assert ds.num_episodes == 3 and len(ds) == 3 * STEPS and "master.cable_lengths" in ds.features
    seeds = episode_seeds(root)
    assert seeds == [0, 2, 1] and len(set(seeds)) == 3  # worker 0: seeds 0, 2; worker 1: seed 1
    assert [m["seed"] for m in read_episode_metadata(root)] == seeds
    assert [m["episode_index"] for m in read_episode_metadata(root)] == [0, 1, 2]
    assert not shard_roots(root, 2)[0].parent.exists()  # shards removed once merged
    report = replay_actions(root, 2)  # the second worker's episode, after the merge
    assert report["steps"] == STEPS and report["max_divergence"] == 0.0 and report["model_hash_match"]
    # the merged episode is the very episode a single process records for that seed
    record(_cfg(tmp_path / "one", 1, master="sim", seed=1))
    assert replay_actions(tmp_path / "one", 0)["recorded_success"] == report["recorded_success"]
    one = open_dataset(tmp_path / "one").hf_dataset.with_format("numpy")[:]
    merged = ds.hf_dataset.with_format("numpy")[:]
    assert (one["action"] == merged["action"][2 * STEPS:]).all()
    assert (one["master.tensions"] == merged["master.tensions"][2 * STEPS:]).all()


def test_workers_refuse_resume_and_leftover_shards(tmp_path, capsys):
    root = tmp_path / "ds"
    with pytest.raises(RecorderError, match="--resume with --workers"):
        from recorder.parallel import record_parallel

        record_parallel(_cfg(root, 2, resume=True), 2)
    shard_roots(root, 2)[0].mkdir(parents=True)
    assert main(_args(root, 2, "--workers", "2")) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert err.startswith("cdpr record: ") and "shards of an earlier run" in err and "cdpr merge" in err


def test_shards_merge_and_resume_keep_seeds_disjoint(tmp_path, capsys):
    a, b, out = tmp_path / "a", tmp_path / "b", tmp_path / "out"
    record(_cfg(a, 2, shard=(0, 2)))
    record(_cfg(b, 1, shard=(1, 2)))
    record(_cfg(a, 1, shard=(0, 2), resume=True))  # a resumed shard keeps its stride
    assert episode_seeds(a) == [0, 2, 4] and episode_seeds(b) == [1]
    assert main(["merge", str(out), str(a), str(b)]) == 0
    assert "merged 2 shards" in capsys.readouterr().out
    assert open_dataset(out).num_episodes == 4
    assert episode_seeds(out) == [0, 2, 4, 1]
    assert replay_actions(out, 3)["max_divergence"] == 0.0
    # the same shard twice, an existing output: refused in one line, nothing written
    assert main(["merge", str(tmp_path / "twice"), str(a), str(a)]) == 2
    assert "scene seed 0 is in both" in capsys.readouterr().err and not (tmp_path / "twice").exists()
    assert main(["merge", str(out), str(b)]) == 2
    assert "not empty" in capsys.readouterr().err
    # resuming the merged dataset continues past its largest seed, not its last episode's
    record(_cfg(out, 1, resume=True))
    assert episode_seeds(out)[-1] == 5


def test_seeds_and_success_survive_a_lerobot_edit(tmp_path):
    root = tmp_path / "ds"
    record(_cfg(root, 3, seed=7))
    success = dataset_success(root)
    delete_episodes(open_dataset(root), [1], output_dir=tmp_path / "d", repo_id="local/d")
    assert not (tmp_path / "d/meta/cdpr_episodes.jsonl").exists()
    assert episode_seeds(tmp_path / "d") == [7, 9]
    assert dataset_success(tmp_path / "d") == [success[0], success[2]]  # by bit-exact replay


def test_push_to_hub_is_called_and_fails_in_one_line_offline(tmp_path, capsys, monkeypatch):
    root = tmp_path / "ds"
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert main(_args(root, 1, "--master", "none", "--push-to-hub", "someone/cdpr-demo")) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert err.startswith("cdpr record: push to the Hub as someone/cdpr-demo failed") and "kept" in err
    assert open_dataset(root).num_episodes == 1  # the recording is kept
    calls = []
    monkeypatch.setattr(LeRobotDataset, "push_to_hub", lambda self, **kw: calls.append((self.repo_id, self.root)))
    from recorder.dataset import push_to_hub

    push_to_hub(root, "someone/cdpr-demo")
    assert calls == [("someone/cdpr-demo", root)]
