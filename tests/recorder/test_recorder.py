"""The LeRobot recorder: a real scripted session through the sim master, read back by lerobot itself; re-record,
resume, SIGKILL / SIGINT safety (subprocesses), replay."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from cdpr_gym.registration import resolve_task
from policies.experts import make_expert
from recorder import RecorderError
from recorder.env import make_env
from recorder.files import STAGING, read_episode_metadata, recover, video_frame_count
from recorder.replay import replay_actions, replay_states, rerender
from recorder.schema import follower_of
from recorder.session import RecordConfig, record

SIZE = (48, 64)
STEPS = 10
CAMS = ("head", "left_wrist")


def _mp4s(root: Path, cam: str) -> list[Path]:
    return sorted((root / "videos" / f"observation.images.{cam}").glob("chunk-*/file-*.mp4"))


def _video_lengths(root: Path, cam: str) -> list[int]:
    """Video frames of each episode (its window in the shared mp4), checked against the mp4s' decoded total."""
    eps = LeRobotDataset("local/test", root=root).meta.episodes
    key = f"videos/observation.images.{cam}"
    spans = [round((b - a) * 50) for a, b in zip(eps[f"{key}/from_timestamp"], eps[f"{key}/to_timestamp"], strict=True)]
    assert sum(video_frame_count(p) for p in _mp4s(root, cam)) >= sum(spans)
    return spans


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """Three kept episodes of pick_place through the sim master with two cameras; attempt 1 is re-recorded
    (same scene again), attempt 2 discarded (next scene)."""
    root = tmp_path_factory.mktemp("rec") / "ds"
    cfg = RecordConfig(expert_factory=make_expert,
                       task="pick_place", root=root, episodes=3, master="sim", cameras=CAMS, image_size=SIZE,
                       max_steps=STEPS, scripted_events={(1, 4): "rerecord", (2, 6): "discard"})
    summary = record(cfg)
    return root, summary


def test_session_summary(session):
    root, s = session
    assert s["episodes"] == 3 and s["attempts"] == 5 and s["discarded"] == 2
    assert s["frames"] == 3 * STEPS and s["dropped_frames"] == 0
    assert not (root / STAGING).exists()


def test_dataset_loads_with_declared_features_and_named_dims(session):
    root, _ = session
    ds = LeRobotDataset("local/test", root=root)
    env = make_env("pick_place", (), SIZE, 50)
    assert ds.num_episodes == 3 and len(ds) == 3 * STEPS and ds.fps == 50
    f = ds.features
    assert f["action"]["names"] == env.action_names and f["action"]["shape"] == (16,)
    assert f["observation.state"]["names"] == env.state_names
    assert f["observation.environment_state"]["names"] == env.environment_state_names
    for cam in CAMS:
        assert f[f"observation.images.{cam}"]["dtype"] == "video"
        assert tuple(f[f"observation.images.{cam}"]["shape"]) == (*SIZE, 3)
    master = {k: v for k, v in f.items() if k.startswith("master.")}
    assert set(master) == {f"master.{k}" for k in
                           ("cable_lengths", "gimbal", "pose", "flags", "tensions")}
    assert master["master.cable_lengths"]["names"][:2] == ["left_cable0", "left_cable1"]
    assert master["master.flags"]["names"][:4] == ["left_clutch", "left_engaged", "left_inside",
                                                                 "left_halted"]
    for k, v in f.items():
        if k.startswith(("action", "observation.")) and v["dtype"] == "float32":
            assert v["names"] and len(v["names"]) == v["shape"][0]
    item = ds[STEPS + 3]
    assert item["episode_index"].item() == 1 and item["frame_index"].item() == 3
    assert item["observation.images.head"].shape == (3, *SIZE)
    assert item["task"].startswith("Pick up")
    # the master side is live: the hands are engaged inside the fixture and cables are in tension
    flags = item["master.flags"].numpy()
    assert flags[1] == 1 and flags[2] == 1 and item["master.tensions"].min() > 0
    meta = read_episode_metadata(root)
    assert [m["episode_index"] for m in meta] == [0, 1, 2]
    assert {"seed", "initial_sim_state", "mujoco_version", "model_hash", "geometry", "calibration_l0"} <= set(meta[0])
    assert meta[0]["control_dt"] == 1 / 50  # each frame is exactly 1/fps of sim time


def test_video_frames_equal_episode_lengths(session):
    root, _ = session
    ds = LeRobotDataset("local/test", root=root)
    lengths = [int(n) for n in ds.meta.episodes["length"]]
    assert lengths == [STEPS] * 3
    for cam in CAMS:
        assert _video_lengths(root, cam) == lengths


def test_rerecord_leaves_no_stale_frames(session):
    """Attempts 1 (re-recorded after 4 frames) and 2 (its re-take, discarded after 6) leave nothing behind:
    episode 1 is attempt 3 alone, in data and in video."""
    root, _ = session
    meta = read_episode_metadata(root)
    assert [m["attempt"] for m in meta] == [0, 3, 4] and [m["seed"] for m in meta] == [0, 2, 3]
    assert _video_lengths(root, "head") == [STEPS] * 3
    # the video's first frame is the kept attempt's scene, not the discarded one's
    ds = LeRobotDataset("local/test", root=root)
    first = (ds[STEPS]["observation.images.head"].permute(1, 2, 0).numpy() * 255).astype(float)
    kept = replay_states(root, 1, ("head",))["frames"]["head"][0].astype(float)
    env = make_env("pick_place", ("head",), SIZE, 50)
    discarded = env.reset(seed=1)[0]["pixels"]["head"].astype(float)
    assert np.abs(first - kept).mean() < np.abs(first - discarded).mean()


def test_delta_timestamps_queries(session):
    root, _ = session
    dt = 1 / 50
    ds = LeRobotDataset("local/test", root=root, delta_timestamps={
        "action": [0.0, dt, 2 * dt], "observation.images.head": [-dt, 0.0]})
    item = ds[STEPS]  # first frame of episode 1: the past image is padding
    assert item["action"].shape == (3, 16) and item["observation.images.head"].shape == (2, 3, *SIZE)
    assert item["observation.images.head_is_pad"].tolist() == [True, False]
    last = ds[2 * STEPS - 1]
    assert last["action_is_pad"].tolist() == [False, True, True]


def test_replay_reproduces_the_recorded_trajectory(session, tmp_path):
    root, _ = session
    report = replay_actions(root, 2, video=tmp_path / "side.mp4")
    assert report["steps"] == STEPS and report["max_divergence"] < 1e-9
    assert report["model_hash_match"] and report["replayed_success"] == report["recorded_success"]
    assert video_frame_count(tmp_path / "side.mp4") == STEPS


def test_state_replay_rerenders_other_cameras_and_sizes(session):
    root, _ = session
    out = replay_states(root, 0, ("overview", "right_wrist"), (32, 40))
    assert out["steps"] == STEPS
    assert all(len(v) == STEPS and v[0].shape == (32, 40, 3) for v in out["frames"].values())


def test_an_episode_goes_on_tail_seconds_after_success_so_the_last_release_is_demonstrated(tmp_path):
    """pick_place succeeds when the second cube is let go; the default half second after it holds the gripper's
    opening to the end (without it the recording stopped mid-opening, and a policy stalled holding its last
    object). `tail` 0 stops at the first successful frame."""
    frames = {}
    for tail in (0.5, 0.0):
        root = tmp_path / f"ds{tail}"
        s = record(RecordConfig(expert_factory=make_expert, task="pick_place", root=root, episodes=1, master="none",
                                cameras=(), seed=2, tail=tail))
        assert s["successes"] == 1
        ds = LeRobotDataset("local/test", root=root)
        success = np.array([bool(ds.hf_dataset[i]["next.success"]) for i in range(len(ds))])
        frames[tail] = (len(ds), int(np.argmax(success)), success)
    n, first, success = frames[0.5]
    assert n - (first + 1) == 25 and success[first:].all()  # 0.5 s at 50 fps after it, still a success
    n0, first0, _ = frames[0.0]
    assert n0 == first0 + 1 and first0 == first  # the same episode, stopped at its first success


def test_state_replay_puts_each_tube_back_where_it_was_recorded(tmp_path):
    """tube_sorting's environment state reports its tubes by place and colour, not by name: replaying the states
    puts a tube of the right colour at each recorded place (the scene renders as it was recorded)."""
    root = tmp_path / "ds"
    record(RecordConfig(expert_factory=make_expert, task="tube_sorting", root=root, episodes=1, master="none",
                        cameras=(), max_steps=3, seed=4))
    replayed = replay_states(root, 0, ("overview",), SIZE)["frames"]["overview"][0].astype(float)
    env = make_env("tube_sorting", (), SIZE, 50)
    env.reset(seed=4)
    u = env.unwrapped
    renderer = mujoco.Renderer(u.model, *SIZE)

    def render() -> np.ndarray:
        mujoco.mj_forward(u.model, u.data)
        renderer.update_scene(u.data, camera="overview")
        return renderer.render().astype(float)

    recorded = render()
    red, blue = "tube_red_0", "tube_blue_0"  # the same scene with a red and a blue tube trading places
    p_red, p_blue = u.object_pose(red), u.object_pose(blue)
    u.set_object_pose(red, p_blue)
    u.set_object_pose(blue, p_red)
    swapped = render()
    renderer.close()
    assert np.abs(replayed - recorded).mean() < 0.5 * np.abs(replayed - swapped).mean()


def test_resume_appends(session, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(session[0], root)
    cfg = RecordConfig(expert_factory=make_expert,
                       task="pick_place", root=root, episodes=1, master="sim", cameras=CAMS, image_size=SIZE,
                       max_steps=STEPS, resume=True)
    s = record(cfg)
    assert s["episodes"] == 1 and s["total_episodes"] == 4
    ds = LeRobotDataset("local/test", root=root)
    assert ds.num_episodes == 4 and len(ds) == 4 * STEPS
    assert ds[3 * STEPS]["episode_index"].item() == 3
    assert read_episode_metadata(root)[-1]["seed"] == 4  # continues after the last recorded seed
    with pytest.raises(RecorderError, match="not empty"):
        record(RecordConfig(expert_factory=make_expert,
                            task="pick_place", root=root, episodes=1, master="none", cameras=CAMS,
                            image_size=SIZE, max_steps=STEPS))
    with pytest.raises(RecorderError, match="observation.images.left_wrist"):
        record(RecordConfig(expert_factory=make_expert,
                            task="pick_place", root=root, episodes=1, master="sim", cameras=("head",),
                            image_size=SIZE, max_steps=STEPS, resume=True))
    with pytest.raises(RecorderError, match="master.cable_lengths"):
        record(RecordConfig(expert_factory=make_expert,
                            task="pick_place", root=root, episodes=1, master="none", cameras=CAMS,
                            image_size=SIZE, max_steps=STEPS, resume=True))


def test_a_kill_while_publishing_leaves_the_previous_episodes(session, tmp_path):
    """Killed after episode 3's data and metadata files were written but before info.json (the commit) was
    replaced: lerobot sees episodes 0-2; recover() removes episode 3's files and notes line before a resume."""
    root = tmp_path / "ds"
    shutil.copytree(session[0], root)
    for rel in ("data/chunk-000/file-000", "meta/episodes/chunk-000/file-000"):
        shutil.copyfile(root / f"{rel}.parquet", root / f"{rel}.t000003.parquet")  # stands in for episode 3's
    with open(root / "meta/cdpr_episodes.jsonl", "a") as f:
        f.write(json.dumps({"episode_index": 3, "seed": 9}) + "\n")
    ds = LeRobotDataset("local/test", root=root)
    assert ds.num_episodes == 3 and len(ds) == 3 * STEPS
    assert recover(root) == 3
    assert len(_mp4s(root, "head")) == 1 and len(list((root / "data").glob("*/*.parquet"))) == 1
    assert len(read_episode_metadata(root)) == 3
    assert LeRobotDataset("local/test", root=root).num_episodes == 3


def test_bad_fps_is_rejected():
    for fps in (0, -30, 1001, 29.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="fps: must be a whole number"):
            make_env("pick_place", (), SIZE, fps)


def test_30_fps_recording_through_the_sim_master_replays_exactly(tmp_path):
    """lerobot-record's default 30 fps: frames of 33 / 34 ms of sim time (k frames: round(k · 1000 / 30) ms), and
    the recorded actions replay bit-exactly from the recorded initial states."""
    root = tmp_path / "ds30"
    cfg = RecordConfig(expert_factory=make_expert, task="pick_place", root=root, episodes=2, master="sim",
                       cameras=(), fps=30, max_steps=12)
    s = record(cfg)
    assert s["episodes"] == 2 and s["frames"] == 24 and s["dropped_frames"] == 0
    ds = LeRobotDataset("local/test", root=root)
    assert ds.fps == 30 and len(ds) == 24
    meta = read_episode_metadata(root)
    assert meta[0]["fps"] == 30 and meta[0]["control_dt"] == 1 / 30
    for ep in (0, 1):
        report = replay_actions(root, ep)
        assert report["steps"] == 12 and report["bit_exact"] and report["model_hash_match"]


def _record_process(root: Path, episodes: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "cdpr_gym.cli", "record", "--task", "pick_place", "--episodes", str(episodes),
           "--root", str(root), "--master", "none", "--cameras", "head", "--image-size", "32x40",
           "--max-steps", "8"]
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_for_episodes(root: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> int:
    end = time.time() + timeout
    while time.time() < end and proc.poll() is None:
        info = root / "meta/info.json"
        if info.exists():
            total = json.loads(info.read_text())["total_episodes"]
            if total >= n:
                return total
        time.sleep(0.05)
    raise AssertionError(f"recorder did not publish {n} episodes (rc {proc.poll()})")


def test_sigkill_mid_session_keeps_every_saved_episode(tmp_path):
    root = tmp_path / "ds"
    proc = _record_process(root, 200)
    _wait_for_episodes(root, 3, proc)
    time.sleep(0.3)  # well into a later episode
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    ds = LeRobotDataset("local/test", root=root)
    n = ds.num_episodes
    assert n >= 3 and len(ds) == 8 * n
    assert _video_lengths(root, "head")[:n] == [8] * n
    assert ds[len(ds) - 1]["episode_index"].item() == n - 1
    # resume cleans up after the kill and appends
    s = record(RecordConfig(expert_factory=make_expert,
                            task="pick_place", root=root, episodes=1, master="none", cameras=("head",),
                            image_size=(32, 40), max_steps=8, resume=True))
    assert s["total_episodes"] == n + 1
    assert LeRobotDataset("local/test", root=root).num_episodes == n + 1
    assert len(read_episode_metadata(root)) == n + 1


def test_sigint_finalises_cleanly(tmp_path):
    root = tmp_path / "ds"
    proc = _record_process(root, 200)
    _wait_for_episodes(root, 1, proc)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    ds = LeRobotDataset("local/test", root=root)
    assert ds.num_episodes >= 1 and len(ds) == 8 * ds.num_episodes
    assert not (root / STAGING).exists()
    assert resolve_task("pick_place") == read_episode_metadata(root)[0]["env_id"]


def test_success_only_start_gate_and_state_only(tmp_path):
    # too short to succeed: every attempt is dropped, nothing is published
    s = record(RecordConfig(expert_factory=make_expert,
                            task="pick_place", root=tmp_path / "a", episodes=1, master="none", cameras=(),
                            max_steps=5, success_only=True, max_attempts=2))
    assert s["episodes"] == 0 and s["discarded"] == 2 and s["attempts"] == 2
    s = record(RecordConfig(expert_factory=make_expert,
                            task="handover", root=tmp_path / "b", episodes=1, master="sim", cameras=(),
                            max_steps=5, start_gate=True))
    ds = LeRobotDataset("local/test", root=tmp_path / "b")
    assert s["episodes"] == 1 and len(ds) == 5 and not ds.meta.video_keys
    assert replay_actions(tmp_path / "b", 0)["max_divergence"] < 1e-9
    # re-render the state-only recording with cameras, into a new dataset
    rerender(tmp_path / "b", tmp_path / "c", ("head", "right_wrist"), (32, 40))
    ds = LeRobotDataset("local/test", root=tmp_path / "c")
    assert ds.meta.video_keys == ["observation.images.head", "observation.images.right_wrist"]
    assert len(ds) == 5 and "master.gimbal" in ds.features
    assert video_frame_count(_mp4s(tmp_path / "c", "right_wrist")[0]) == 5



@pytest.mark.parametrize("loop", ["thread", "process"])
def test_dynamixel_master_against_emulators(tmp_path, loop):
    """Best effort on a loaded CPU: the shipped driver YAML with a 5 ms latency timer and a loop that tolerates
    stalls (the real-time fault rule has its own tests in test_master_loop.py), two emulated buses; the master
    loop on a thread of the recorder or in its own process (`loop_mode`)."""
    import cdpr_gym
    from cdpr_gym.testbench.emulator import EmulatorProcess

    shipped = Path(cdpr_gym.__file__).parent / "config" / "dynamixel.yaml"
    config = tmp_path / "dxl.yaml"
    text = shipped.read_text().replace("latency_timer_ms: 1 ", "latency_timer_ms: 5 ")
    config.write_text(text.replace("loop_max_misses: 25 ", "loop_max_misses: 1000 ") + f"loop_mode: {loop}\n")
    with EmulatorProcess() as left, EmulatorProcess() as right:
        s = record(RecordConfig(task="pick_place", root=tmp_path / "ds", episodes=1, master="dynamixel",
                                operator="keyboard", cameras=(), max_steps=5, dynamixel_config=config,
                                ports=(left.port, right.port)))
    assert s["episodes"] == 1 and s["frames"] == 5
    ds = LeRobotDataset("local/test", root=tmp_path / "ds")
    assert "master.cable_lengths" in ds.features and len(ds) == 5
    assert read_episode_metadata(tmp_path / "ds")[0]["master"] == "dynamixel"
    assert s["master_rate_hz"]["p50"] > 0 and s["master_overruns"] >= 0


def test_a_standard_follower_records_its_joints_beside_the_ee_action_names_its_model_and_replays_bit_exactly(
        tmp_path):
    root = tmp_path / "ds"
    cfg = RecordConfig(expert_factory=make_expert, task="pick_place", root=root, episodes=1, master="sim",
                       cameras=(), max_steps=40, follower="ur5e")
    record(cfg)
    ds = LeRobotDataset("local/cdpr", root=root)
    names = ds.features["observation.state"]["names"]
    assert names[:7] == ["left_shoulder_pan_joint", "left_shoulder_lift_joint", "left_elbow_joint",
                         "left_wrist_1_joint", "left_wrist_2_joint", "left_wrist_3_joint", "left_gripper"]
    assert ds.features["action"]["names"][:8] == ["left_x", "left_y", "left_z", "left_roll", "left_pitch",
                                                  "left_yaw", "left_gripper", "left_unused"]
    assert ds.meta.robot_type == "cdpr_bimanual_mujoco_ur5e" and follower_of(ds.meta.robot_type) == "ur5e"
    (note,) = read_episode_metadata(root)
    assert note["follower"] == "ur5e" and note["follower_model"].startswith("ur5e: Universal Robots UR5e")
    report = replay_actions(root, 0)
    assert report["steps"] == 40 and report["bit_exact"] and report["model_hash_match"]
