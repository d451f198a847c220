"""The episode writer on datasets of a few hundred tiny state-only episodes: lerobot's packing, resume, a SIGKILL
mid-session (then opened by lerobot and resumed), and `--resume` refusing both damages of issue 12 untouched."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from recorder import RecorderError
from recorder.files import STAGING, check_dataset, read_episode_metadata
from recorder.writer import EpisodeWriter

FPS, T = 50, 3
FEATURES = {"action": {"dtype": "float32", "shape": (4,), "names": ["a0", "a1", "a2", "a3"]},
            "observation.state": {"dtype": "float32", "shape": (4,), "names": ["s0", "s1", "s2", "s3"]}}
PACK_MB = 0.004  # a few dozen tiny episodes per data file


def _record(writer: EpisodeWriter, first: int, n: int) -> None:
    for e in range(first, first + n):
        for t in range(T):
            v = np.full(4, e + t / 10, dtype=np.float32)
            writer.add_frame({"action": v, "observation.state": v.copy(), "task": "tiny"})
        writer.save_episode({"seed": e})


def _check_frames(root: Path, n: int) -> None:
    ds = LeRobotDataset("local/test", root=root)
    assert ds.num_episodes == n and len(ds) == n * T
    rows = ds.hf_dataset.with_format("arrow")[:]
    assert rows["episode_index"].to_pylist()[: n * T] == [e for e in range(n) for _ in range(T)]  # in order
    assert rows["index"].to_pylist()[: n * T] == list(range(n * T))
    for i in (0, len(ds) // 2, len(ds) - 1):
        item = ds[i]
        e, t = divmod(i, T)
        assert item["episode_index"].item() == e and item["frame_index"].item() == t
        assert item["action"][0].item() == pytest.approx(e + t / 10)


def _tails(root: Path) -> list[Path]:
    return sorted(root.glob("*/chunk-*/*.t[0-9]*.parquet")) + sorted(root.glob("meta/*/chunk-*/*.t[0-9]*.parquet"))


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def packed(tmp_path_factory):
    root = tmp_path_factory.mktemp("w") / "ds"
    w = EpisodeWriter(root, FPS, FEATURES, data_files_size_in_mb=PACK_MB)
    _record(w, 0, 200)
    w.close()
    return root


def test_episodes_are_packed_as_lerobot_packs_them(packed):
    _check_frames(packed, 200)
    data = sorted((packed / "data").glob("*/*.parquet"))
    meta = LeRobotDataset("local/test", root=packed).meta.episodes
    assert 3 < len(data) < 100 and not _tails(packed) and not (packed / STAGING).exists()
    files = [int(f) for f in meta["data/file_index"]]
    assert files == sorted(files) and len(set(files)) == len(data)  # contiguous episodes per shared file
    assert [m["seed"] for m in read_episode_metadata(packed)] == list(range(200))
    check_dataset(packed)


def test_resume_appends_into_new_files(packed, tmp_path):
    root = tmp_path / "ds"
    subprocess.run(["cp", "-a", str(packed), str(root)], check=True)
    before = _snapshot(root)
    w = EpisodeWriter(root, FPS, FEATURES, resume=True)
    assert w.start_episodes == 200
    _record(w, 200, 20)
    w.close()
    _check_frames(root, 220)
    after = _snapshot(root)
    assert all(after[k] == v for k, v in before.items() if k.startswith("data/"))  # saved packs untouched
    with pytest.raises(RecorderError, match="features differ"):
        EpisodeWriter(root, FPS, {"action": FEATURES["action"]}, resume=True)


_KILLED = """
import sys, numpy as np
from recorder.writer import EpisodeWriter
from tests.recorder.test_writer import FEATURES, FPS, PACK_MB, _record
w = EpisodeWriter(sys.argv[1], FPS, FEATURES, data_files_size_in_mb=PACK_MB)
_record(w, 0, 100000)
"""


def test_sigkill_mid_session_then_lerobot_opens_it_and_resume_seals(tmp_path):
    root = tmp_path / "ds"
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    proc = subprocess.Popen([sys.executable, "-c", _KILLED, str(root)], env=env, cwd=Path(__file__).parents[2],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.time() + 120
    while time.time() < end and proc.poll() is None:
        info = root / "meta/info.json"
        if info.exists() and json.loads(info.read_text())["total_episodes"] >= 150:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n = json.loads((root / "meta/info.json").read_text())["total_episodes"]
    assert n >= 150
    _check_frames(root, n)  # lerobot opens what the kill left: every committed episode, in order
    w = EpisodeWriter(root, FPS, FEATURES, resume=True)
    assert w.start_episodes == n
    _record(w, n, 5)
    w.close()
    _check_frames(root, n + 5)
    assert not _tails(root) and len(read_episode_metadata(root)) == n + 5
    check_dataset(root)


@pytest.mark.parametrize("damaged", ["meta/episodes/chunk-000/file-001.parquet", "data/chunk-000/file-001.parquet"])
def test_resume_refuses_a_damaged_dataset_untouched(packed, tmp_path, damaged):
    root = tmp_path / "ds"
    subprocess.run(["cp", "-a", str(packed), str(root)], check=True)
    (root / damaged).unlink()
    before = _snapshot(root)
    with pytest.raises(RecorderError, match=damaged.replace(".", r"\.")) as err:
        EpisodeWriter(root, FPS, FEATURES, resume=True)
    assert "nothing was changed" in str(err.value) and "\n" not in str(err.value)
    assert _snapshot(root) == before
