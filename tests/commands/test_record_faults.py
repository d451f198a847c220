"""The recorder through faults and bad input, as a careful user meets them on the `cdpr` CLI (issue 24's defects
1-12): a killed shard merged, a second recorder on one root, damaged or inconsistent datasets, bad values. Every
bad input is one line (`cdpr <cmd>: <message>`, exit 2) before anything is created, and nothing committed is lost.
Real MuJoCo, real lerobot datasets (state only, short episodes), real processes killed with real signals."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from cdpr_gym.cli import main
from recorder.dataset import episode_seeds
from recorder.files import LOCK_FILE, STAGING
from tests.commands.one_line import one_line_error

STEPS = 8


def _record_args(root: Path, episodes: int = 2, *extra: str) -> list[str]:
    return ["record", "--task", "pick_place", "--episodes", str(episodes), "--root", str(root), "--master", "none",
            "--cameras", "none", "--max-steps", str(STEPS), *extra]


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _recorder_process(root: Path, *extra: str) -> subprocess.Popen:
    """`cdpr record` in its own process, recording (practically) forever until signalled."""
    cmd = [sys.executable, "-m", "cdpr_gym.cli", *_record_args(root, 100000, *extra)]
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    return subprocess.Popen(cmd, env=env, cwd=Path(__file__).parents[2], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_episodes(root: Path, n: int, proc: subprocess.Popen, timeout: float = 180.0) -> int:
    end = time.time() + timeout
    while time.time() < end and proc.poll() is None:
        try:
            total = json.loads((root / "meta/info.json").read_text())["total_episodes"]
        except (OSError, ValueError):
            total = 0
        if total >= n:
            return total
        time.sleep(0.05)
    raise AssertionError(f"the recorder did not publish {n} episodes (rc {proc.poll()})")


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A finished recording of 3 state-only episodes, seeds 0, 1, 2."""
    root = tmp_path_factory.mktemp("faults") / "ds"
    assert main(_record_args(root, 3)) == 0
    return root


@pytest.fixture
def copy(base, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    return root


# 1 -------------------------------------------------------------------------------------------------------------
def test_merge_includes_the_committed_episodes_of_a_killed_shard(tmp_path, capsys):
    """The path the --workers failure message prints: a shard killed mid-session (never resumed) is merged with
    every episode it committed, the counts printed are the ones written, and lerobot opens the result."""
    killed, other, out = tmp_path / "shk", tmp_path / "sh1", tmp_path / "out"
    assert main(_record_args(other, 2, "--shard", "1/2")) == 0
    proc = _recorder_process(killed, "--shard", "0/2")
    _wait_for_episodes(killed, 3, proc)
    proc.kill()
    proc.wait()
    n = json.loads((killed / "meta/info.json").read_text())["total_episodes"]
    capsys.readouterr()
    assert main(["merge", str(out), str(killed), str(other), "--json", str(tmp_path / "m.json")]) == 0
    summary = json.loads((tmp_path / "m.json").read_text())
    assert summary["episodes"] == n + 2 and summary["frames"] == (n + 2) * STEPS
    assert f"{n + 2} episodes, {(n + 2) * STEPS} frames" in capsys.readouterr().out
    ds = LeRobotDataset("local/t", root=out)
    assert ds.num_episodes == n + 2 and len(ds) == (n + 2) * STEPS
    assert ds.hf_dataset.with_format("numpy")[:]["episode_index"].tolist() == [
        e for e in range(n + 2) for _ in range(STEPS)]
    assert episode_seeds(out) == [2 * k for k in range(n)] + [1, 3]
    report = tmp_path / "r.json"
    assert main(["replay", "--root", str(out), "--episode", str(n - 1), "--json", str(report)]) == 0
    assert json.loads(report.read_text())["bit_exact"]


# 2 -------------------------------------------------------------------------------------------------------------
def test_resume_without_stats_rebuilds_them_and_continues_the_seeds(base, tmp_path):
    intact, lost = tmp_path / "intact", tmp_path / "lost"
    shutil.copytree(base, intact)
    shutil.copytree(base, lost)
    (lost / "meta/stats.json").unlink()
    assert main(_record_args(intact, 1, "--resume")) == 0
    assert main(_record_args(lost, 1, "--resume")) == 0
    assert episode_seeds(lost) == [0, 1, 2, 3]  # not a repeat of episode 0's scene
    want = json.loads((intact / "meta/stats.json").read_text())
    got = json.loads((lost / "meta/stats.json").read_text())
    assert got["action"]["count"] == [4 * STEPS]
    for key in ("action", "observation.state", "replay.seed"):
        for stat in ("min", "max", "mean", "std", "count"):
            assert np.allclose(got[key][stat], want[key][stat]), (key, stat)


# 3 -------------------------------------------------------------------------------------------------------------
def test_a_second_recorder_on_one_root_refuses_naming_the_holder(tmp_path, capsys):
    root = tmp_path / "ds"
    first = _recorder_process(root)
    try:
        _wait_for_episodes(root, 1, first)
        line = one_line_error(capsys, _record_args(root, 1, "--resume"))
        assert str(root) in line and f"pid {first.pid}" in line
        assert (root / STAGING).exists()  # the first recorder's staging is untouched
        n = _wait_for_episodes(root, 3, first)  # and it goes on recording
    finally:
        first.send_signal(signal.SIGINT)
        rc = first.wait(timeout=120)
    assert rc == 130, first.stderr.read()
    ds = LeRobotDataset("local/t", root=root)
    assert ds.num_episodes >= n and len(ds) == ds.num_episodes * STEPS
    assert episode_seeds(root) == list(range(ds.num_episodes))


def test_the_lock_of_a_killed_recorder_is_taken_over(tmp_path):
    root = tmp_path / "ds"
    proc = _recorder_process(root)
    _wait_for_episodes(root, 1, proc)
    proc.kill()
    proc.wait()
    n = json.loads((root / "meta/info.json").read_text())["total_episodes"]
    assert main(_record_args(root, 1, "--resume")) == 0
    assert LeRobotDataset("local/t", root=root).num_episodes == n + 1


# 4 -------------------------------------------------------------------------------------------------------------
def _truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


@pytest.mark.parametrize("damage,name", [
    (lambda r: _truncate(r / "data/chunk-000/file-000.parquet"), "data/chunk-000/file-000.parquet"),
    (lambda r: (r / "data/chunk-000/file-000.parquet").write_bytes(b""), "data/chunk-000/file-000.parquet"),
    (lambda r: (r / "data/chunk-000/file-000.parquet").unlink(), "data/chunk-000/file-000.parquet"),
    (lambda r: shutil.rmtree(r / "meta/episodes"), "meta/episodes"),
    (lambda r: (r / "meta/tasks.parquet").unlink(), "meta/tasks.parquet"),
], ids=["truncated-data", "empty-data", "deleted-data", "deleted-episodes-metadata", "deleted-tasks"])
def test_replay_of_a_damaged_dataset_is_one_line(copy, capsys, damage, name):
    damage(copy)
    before = _snapshot(copy)
    line = one_line_error(capsys, ["replay", "--root", str(copy), "--episode", "0"])
    assert name in line
    assert _snapshot(copy) == before


# 5 -------------------------------------------------------------------------------------------------------------
def test_resume_without_tasks_parquet_is_one_line_and_leaves_nothing_behind(copy, capsys):
    (copy / "meta/tasks.parquet").unlink()
    before = _snapshot(copy)
    line = one_line_error(capsys, _record_args(copy, 1, "--resume"))
    assert "meta/tasks.parquet" in line and "Hub" not in line
    assert _snapshot(copy) == before and not (copy / STAGING).exists()


# 6 -------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [-1, 2**63])
def test_a_seed_out_of_range_is_refused_before_anything_is_created(tmp_path, capsys, seed):
    root = tmp_path / "ds"
    line = one_line_error(capsys, _record_args(root, 1, "--seed", str(seed)))
    assert "seed" in line and str(seed) in line
    assert not root.exists()
    assert main(_record_args(root, 1, "--seed", "5")) == 0  # the rerun records
    assert episode_seeds(root) == [5]


# 7 -------------------------------------------------------------------------------------------------------------
def test_merge_with_a_file_for_a_dataset_is_one_line(base, tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("not a dataset")
    assert str(f) in one_line_error(capsys, ["merge", str(f), str(base)])
    assert str(f) in one_line_error(capsys, ["merge", str(tmp_path / "out"), str(base), str(f)])
    assert f.read_text() == "not a dataset" and not (tmp_path / "out").exists()


# 8 -------------------------------------------------------------------------------------------------------------
def test_a_corrupt_info_json_is_named(copy, tmp_path, capsys):
    (copy / "meta/info.json").write_text('{"codebase_version": "v3.0", "total_ep')
    for argv in (["replay", "--root", str(copy), "--episode", "0"], _record_args(copy, 1, "--resume"),
                 ["merge", str(tmp_path / "out"), str(copy)]):
        line = one_line_error(capsys, argv)
        assert "meta/info.json" in line and str(copy) in line


def test_a_root_that_is_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    for argv in (_record_args(f, 1), ["replay", "--root", str(f), "--episode", "0"]):
        assert str(f) in one_line_error(capsys, argv)
    assert f.read_text() == "x"


def test_merging_shards_of_different_tasks_names_the_shards_and_their_tasks(base, tmp_path, capsys):
    other = tmp_path / "handover"
    assert main(["record", "--task", "handover", "--episodes", "1", "--root", str(other), "--master", "none",
                 "--cameras", "none", "--max-steps", "4", "--seed", "100"]) == 0
    capsys.readouterr()
    line = one_line_error(capsys, ["merge", str(tmp_path / "out"), str(base), str(other)])
    assert str(base) in line and str(other) in line and "pick_place" in line and "handover" in line
    assert len(line) < 400 and not (tmp_path / "out").exists()


# 9 -------------------------------------------------------------------------------------------------------------
def test_record_hint_names_operators_that_record_accepts(tmp_path, capsys):
    root = tmp_path / "ds"
    line = one_line_error(capsys, ["record", "--task", "pick_place", "--root", str(root), "--master", "dynamixel"])
    named = line.split("choose from ")[1].rstrip(")").split(", ")
    assert named
    for operator in named:  # each one gets past the parser, to the missing port
        line = one_line_error(capsys, ["record", "--task", "pick_place", "--root", str(root), "--master",
                                        "dynamixel", "--operator", operator, "--port", "/dev/nope-l,/dev/nope-r"])
        assert "/dev/nope-l" in line, line
    assert not root.exists()


def test_replay_out_existing_names_no_missing_option(base, copy, capsys):
    line = one_line_error(capsys, ["replay", "--root", str(base), "--out", str(copy), "--cameras", "head"])
    assert str(copy) in line and "--resume" not in line


# 10 ------------------------------------------------------------------------------------------------------------
def _read_only_root(tmp_path: Path) -> Path:
    """A folder the recorder cannot create (root may write anywhere on a normal filesystem: sysfs refuses it)."""
    if os.geteuid() == 0:
        return Path("/sys/cdpr-test-dataset")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    return ro / "ds"


def test_errors_of_the_start_up_are_one_line_before_any_view_or_progress(tmp_path, capsys):
    line = one_line_error(capsys, _record_args(tmp_path / "ds", 1, "--fps", "0"))
    assert "fps" in line and not (tmp_path / "ds").exists()
    root = _read_only_root(tmp_path)
    assert str(root) in one_line_error(capsys, _record_args(root, 1))


def test_a_yaml_syntax_error_is_one_line_naming_the_file_and_line(tmp_path, capsys):
    bad = tmp_path / "dxl.yaml"
    bad.write_text("baudrate: 4000000\nhands:\n  left: {port: /dev/x\n  right: [\n")
    line = one_line_error(capsys, ["record", "--task", "pick_place", "--root", str(tmp_path / "ds"), "--master",
                                    "dynamixel", "--operator", "keyboard", "--dynamixel-config", str(bad)])
    assert str(bad) in line and "line " in line
    assert not (tmp_path / "ds").exists()


# 11 ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("option", ["--reset-time", "--tail"])
@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_reset_time_and_tail_must_be_finite_and_not_negative(tmp_path, capsys, option, value):
    line = one_line_error(capsys, _record_args(tmp_path / "ds", 1, option, value))
    assert option[2:] in line or option[2:].replace("-", "_") in line
    assert not (tmp_path / "ds").exists()


# 12 ------------------------------------------------------------------------------------------------------------
def test_replay_of_an_inconsistent_dataset_refuses(copy, capsys):
    info = json.loads((copy / "meta/info.json").read_text())
    info["total_episodes"] = 5
    (copy / "meta/info.json").write_text(json.dumps(info))
    line = one_line_error(capsys, ["replay", "--root", str(copy), "--episode", "0"])
    assert "3 of the 5 episodes" in line


# the fault table: a full disk, a merge killed midway ------------------------------------------------------------
_FULL_DISK = """
set -e
mount -t tmpfs -o size=2560k tmpfs "$1"
head -c 1048576 /dev/zero > "$1/filler"
set +e
"$2" -m cdpr_gym.cli record --task pick_place --episodes 100000 --root "$1/ds" --master none --cameras none \\
    --max-steps 8 2> "$1/err1" > /dev/null
echo "rc1 $?"
"$2" -c 'import json, sys; from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("local/t", root=sys.argv[1]); print("opened", ds.num_episodes, len(ds))' "$1/ds" 2> /dev/null
tail -n 1 "$1/err1" | sed 's/^/err1 /'
rm "$1/filler"
"$2" -m cdpr_gym.cli record --task pick_place --episodes 1 --root "$1/ds" --master none --cameras none \\
    --max-steps 8 --resume > /dev/null 2> "$1/err2"
echo "rc2 $?"
"$2" -c 'import json, sys; from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("local/t", root=sys.argv[1]); print("opened", ds.num_episodes, len(ds))' "$1/ds" 2> /dev/null
"""


def test_a_full_disk_stops_the_recorder_in_one_line_and_keeps_every_committed_episode(tmp_path):
    """A 2.5 MB filesystem (tmpfs in a private mount namespace: unshare) fills up mid-session: the recorder stops
    with one line, lerobot opens every committed episode, and once space is freed --resume appends."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    unshare = shutil.which("unshare")
    if unshare is None or subprocess.run([unshare, "-rm", "true"], capture_output=True).returncode != 0:
        pytest.skip("no unprivileged mount namespace here (unshare -rm) for a small filesystem")
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1", "PYTHONPATH": str(Path(__file__).parents[2])}
    run = subprocess.run([unshare, "-rm", "sh", "-c", _FULL_DISK, "sh", str(mnt), sys.executable], env=env,
                         cwd=Path(__file__).parents[2], capture_output=True, text=True, timeout=900)
    out = dict(line.split(" ", 1) for line in run.stdout.splitlines() if " " in line)
    assert out.get("rc1") == "2", run.stdout + run.stderr
    assert out["err1"].startswith("cdpr record: ") and "No space left on device" in out["err1"], out
    opened = [line.split()[1:] for line in run.stdout.splitlines() if line.startswith("opened")]
    (n, frames), (n2, frames2) = [tuple(map(int, o)) for o in opened]
    assert n >= 1 and frames == n * STEPS
    assert out["rc2"] == "0" and (n2, frames2) == (n + 1, (n + 1) * STEPS)


_KILLED_MERGE = """
import os, signal, sys
import lerobot.datasets.aggregate as aggregate
from recorder.parallel import merge
copy_metadata = aggregate.aggregate_metadata
def copy_then_die(*args, **kwargs):  # the merge dies after copying its first shard's data and metadata
    copy_metadata(*args, **kwargs)
    os.kill(os.getpid(), signal.SIGKILL)
aggregate.aggregate_metadata = copy_then_die
merge(sys.argv[1], sys.argv[2:])
"""


def test_a_merge_killed_midway_leaves_no_dataset_and_the_rerun_merges(copy, tmp_path, capsys):
    other, out = tmp_path / "other", tmp_path / "out"
    assert main(_record_args(other, 1, "--seed", "100")) == 0
    before = {s: _snapshot(s) for s in (copy, other)}
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    run = subprocess.run([sys.executable, "-c", _KILLED_MERGE, str(out), str(copy), str(other)], env=env,
                         cwd=Path(__file__).parents[2], capture_output=True, text=True)
    assert run.returncode == -signal.SIGKILL, run.stderr[-2000:]
    assert not out.exists() and (tmp_path / "out.merging").exists()
    for s, files in before.items():  # the shards are as they were (a dead merge's lock file aside)
        assert {k: v for k, v in _snapshot(s).items() if k != LOCK_FILE} == files
    capsys.readouterr()
    assert main(["merge", str(out), str(copy), str(other)]) == 0
    assert "4 episodes, 32 frames" in capsys.readouterr().out
    assert LeRobotDataset("local/t", root=out).num_episodes == 4 and not (tmp_path / "out.merging").exists()
    assert episode_seeds(out) == [0, 1, 2, 100]


def test_the_root_lock_names_its_holder_and_is_free_once_released(tmp_path):
    from recorder import RecorderError
    from recorder.lock import RootLock

    root = tmp_path / "ds"
    with RootLock(root) as held:
        with pytest.raises(RecorderError, match=rf"{root}: in use by .* \(pid {os.getpid()}\)"):
            RootLock(root)
        assert (root / LOCK_FILE).read_text().strip() == str(os.getpid())
    assert not held.path.exists()
    RootLock(root).release()
    (tmp_path / "f").write_text("")
    with pytest.raises(RecorderError, match="is a file"):
        RootLock(tmp_path / "f")
    with pytest.raises(RecorderError, match="no such dataset folder"):
        RootLock(tmp_path / "missing", create=False)
