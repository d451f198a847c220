"""The operator's view (issue 15): `cdpr teleop` / `cdpr record --view mujoco` under a real X server (Xvfb), the
screenshot shows the scene, the overlay follows keys typed on the keyboard (a pipe), and the keyboard inputs
behind it (hand switch, key feeds, pacing)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cdpr_gym.inputs.keyboard import KEY_MAP, AnyKeys, HandKeys, KeyFeed, KeyReader, add_key_feed, remove_key_feed
from cdpr_gym.timing import RealTime
from cdpr_gym.view import make_view
from cdpr_gym.view.base import NoView, default_view

CDPR = [sys.executable, "-m", "cdpr_gym.cli"]


@pytest.fixture(scope="module")
def display():
    """A fresh Xvfb server's DISPLAY (skipped only when there is no Xvfb binary)."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no Xvfb binary (apt-get install xvfb; .ci/run installs it)")
    r, w = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    assert number, "Xvfb gave no display number"
    yield f":{number}"
    proc.terminate()
    proc.wait(10)


def _env(display: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    return {**env, "DISPLAY": display, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}


def _scene_shown(path: Path) -> np.ndarray:
    """The screenshot as RGB, checked to be a drawn scene: not blank, not one colour, many colours, the table's
    brown and the overlay's light text present."""
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert img.shape[0] >= 400 and img.shape[1] >= 700
    assert img.std() > 20.0, "a blank or loading frame"
    colours = np.unique((img[::4, ::4] // 32).reshape(-1, 3), axis=0)
    assert len(colours) > 40, f"only {len(colours)} colours"
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert np.mean((r > 150) & (g > 100) & (b < 130) & (r > b + 50)) > 0.05, "no table in view"
    assert np.mean(img.min(axis=-1) > 200) > 0.002, "no overlay text"
    return img


def test_teleop_mujoco_view_shows_the_scene_and_the_clutch_pressed_on_the_keyboard(display, tmp_path):
    shot, summary = tmp_path / "view.png", tmp_path / "teleop.json"
    # Tab: the jog keys move the left hand; space: clutch pressed (both hands); w: jog the left hand
    out = subprocess.run([*CDPR, "teleop", "--view", "mujoco", "--seconds", "4", "--screenshot", str(shot),
                          "--json", str(summary)], input="\t ww", capture_output=True, text=True,
                         env=_env(display), timeout=240)
    assert out.returncode == 0, out.stderr
    assert "view: mujoco (asked" in out.stderr
    s = json.loads(summary.read_text())
    assert s["view"] == "mujoco" and s["view_frames"] >= 1 and s["screenshot"] == str(shot)
    overlay = "\n".join(s["overlay"])
    assert "left (jog): clutch pressed" in overlay and "right: clutch pressed" in overlay
    assert "master loop" in overlay and "faults" in overlay and "Tab, 1, 2" in overlay
    _scene_shown(shot)


def test_record_mujoco_view_reports_fps_and_writes_the_screenshot(display, tmp_path):
    shot, summary = tmp_path / "record.png", tmp_path / "record.json"
    out = subprocess.run([*CDPR, "record", "--task", "pick_place", "--root", str(tmp_path / "ds"), "--episodes", "1",
                          "--max-steps", "60", "--cameras", "none", "--view", "mujoco", "--screenshot", str(shot),
                          "--json", str(summary)], capture_output=True, text=True, env=_env(display), timeout=300)
    assert out.returncode == 0, out.stderr
    s = json.loads(summary.read_text())
    assert s["view"] == "mujoco" and s["episodes"] == 1 and s["fps_target"] == 50
    assert 0 < s["fps"] <= 52  # the achieved rate: the sim paced to real time under the view
    assert any(line.startswith("episode 0") for line in s["overlay"])
    assert any("keep / re-record / discard" in line for line in s["overlay"])
    _scene_shown(shot)


def test_the_default_view_follows_the_display(monkeypatch):
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    assert default_view() == "none"
    monkeypatch.setenv("DISPLAY", ":5")
    assert default_view() == "mujoco"


def test_no_view_and_a_bad_view_name():
    from cdpr_gym.errors import ValidationError

    with pytest.raises(ValidationError, match="screenshot"):
        NoView().screenshot("x.png")
    with pytest.raises(ValidationError, match="view: 'vr'"):
        make_view("vr", env=None)


def test_rerun_view_streams_to_a_file(tmp_path):
    pytest.importorskip("rerun")
    import gymnasium as gym

    import cdpr_gym  # noqa: F401  (registers the envs)

    env = gym.make("cdpr_gym/PickPlaceTeleop-v0", master="sim", operator="agent", obs_type="state")
    rrd = tmp_path / "view.rrd"
    view = make_view("rerun", env, keys=KEY_MAP, rerun_save=rrd)
    try:
        env.reset(seed=0)
        for _ in range(10):
            obs, _, _, _, info = env.step(env.unwrapped.hold_action())
            view.update(env, info, {"episode": 0, "state": "recording"}, obs)
            time.sleep(0.04)
    finally:
        view.close()
        env.close()
    assert view.frames_drawn >= 1 and rrd.stat().st_size > 1000
    assert any(label.startswith("left") for label, _ in view.last_overlay)


def test_hand_keys_switch_the_jogged_hand():
    class Keys:
        def __init__(self, *batches):
            self.batches = list(batches)

        def keys(self):
            return self.batches.pop(0) if self.batches else []

    hands = HandKeys(Keys(["w", "\t", "a", "d"], ["2", "s", "1", "e"]))
    left, right = hands.side("left"), hands.side("right")
    assert right.keys() == ["w"]  # pulls the first batch: w to the right hand, then Tab: a, d to the left
    assert left.keys() == ["a", "d", "e"]  # pulls the second: 2 → s to the right, 1 → e to the left
    assert right.keys() == ["s"] and hands.active == "left"
    assert AnyKeys(Keys(["x"]), Keys(["y", "z"])).keys() == ["x", "y", "z"]
    with pytest.raises(ValueError):
        hands.side("middle")


def test_a_key_feed_reaches_every_key_reader():
    r, w = os.pipe()
    feed = KeyFeed()
    with os.fdopen(r) as stream:
        reader = KeyReader(stream)
        add_key_feed(feed)
        try:
            os.write(w, b"q")
            feed.put("\t")
            assert sorted(reader.keys()) == ["\t", "q"]
        finally:
            remove_key_feed(feed)
            os.close(w)
        feed.put("x")
        assert reader.keys() == []


def test_real_time_pacing_catches_up_after_a_late_tick():
    clock = RealTime(0.01)
    t0 = time.perf_counter()
    for k in range(20):
        clock.wait()
        if k == 5:
            time.sleep(0.05)  # a late tick: the next ones run at once until caught up
    assert 0.18 < time.perf_counter() - t0 < 0.35


def test_gamepad_sticks_jog_both_hands():
    evdev = pytest.importorskip("evdev")
    from cdpr_gym.inputs.devices import EvdevGamepad

    pad = EvdevGamepad.__new__(EvdevGamepad)  # the event mapping without a device
    pad._ec = evdev.ecodes
    pad._range, pad.rate, pad.deadzone = {}, 20.0, 0.15
    pad.deflection = dict.fromkeys(EvdevGamepad.AXES, 0.0)
    pad.state = {"clutch": False}
    pad.lower = {"left": False, "right": False}
    pad._credit = dict.fromkeys(EvdevGamepad.AXES, 0.0)
    pad._pending, pad._t = {"left": [], "right": []}, None
    pad.handle(evdev.ecodes.EV_ABS, evdev.ecodes.ABS_X, 32767)
    pad.handle(evdev.ecodes.EV_ABS, evdev.ecodes.ABS_RY, -32768)
    pad.handle(evdev.ecodes.EV_KEY, evdev.ecodes.BTN_SOUTH, 1)
    pad.device = type("NoEvents", (), {"read": lambda self: iter(())})()
    pad.poll(0.0)
    assert pad.poll(1.0)["clutch"]
    assert set(pad.side("left").keys()) == {"w"} and set(pad.side("right").keys()) == {"a"}
