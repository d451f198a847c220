"""Pedal/button sources and operator target sources (no physics)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from cdpr_gym.inputs.buttons import AnyButtons, ManualButtons, ScriptedButtons
from cdpr_gym.inputs.keyboard import (
    CLUTCH_KEYS,
    EVENT_KEYS,
    HAND_KEYS,
    JOG_KEYS,
    KEY_MAP,
    RECORD_KEYS,
    STOP_KEYS,
    KeyboardButtons,
    KeyReader,
)
from cdpr_gym.teleop.targets import KeyboardTarget, RateLimitedTarget, ReplayTrajectory, WaypointTrajectory


def test_scripted_buttons_follow_the_timeline():
    src = ScriptedButtons.holds([("clutch", 0.5, 1.0), ("stop", 2.0, 2.0)])
    assert src.poll(0.4)["clutch"] is False
    assert src.poll(0.5)["clutch"] is True
    assert src.poll(0.99)["clutch"] is True
    assert src.poll(1.0)["clutch"] is False
    assert set(src.poll(0.0)) == {"clutch", "keep", "rerecord", "discard", "stop"}
    with pytest.raises(ValueError, match="unknown name 'brake'"):
        ScriptedButtons([(0.0, "brake", True)])
    with pytest.raises(ValueError, match="end"):
        ScriptedButtons.holds([("keep", 2.0, 1.0)])


def test_manual_and_any_buttons():
    a, b = ManualButtons(), ManualButtons()
    both = AnyButtons(a, b)
    assert not any(both.poll(0).values())
    b.set("keep", True)
    assert both.poll(0)["keep"] and not both.poll(0)["clutch"]
    with pytest.raises(ValueError):
        a.set("pedal9", True)


def test_keyboard_buttons_from_a_pipe():
    r, w = os.pipe()
    with os.fdopen(r, "rb", buffering=0) as stream:
        reader = KeyReader(stream)
        assert not reader.is_tty
        keys = KeyboardButtons(reader, hold_s=0.3)
        os.write(w, b" nw")
        s = keys.poll(1.0)
        assert s["clutch"] and s["keep"] and not s["stop"]
        assert keys.unmapped == ["w"]  # a jog key, left for the hand
        assert keys.poll(1.5)["keep"] is False  # momentary: released after hold_s
        assert keys.poll(1.5)["clutch"] is True  # toggle: latched
        os.write(w, b" ")
        assert keys.poll(2.0)["clutch"] is False
        assert reader.keys() == []  # never blocks
    os.close(w)


def test_waypoint_trajectory_respects_speed_limits_and_ends_at_last_waypoint():
    wp = np.array([np.zeros(8), [0.2, 0.1, 0, 0.5, 0, 0, 0.3, 1.0], [0.2, 0.1, -0.1, 0, 0, 0, 0, 0]])
    traj = WaypointTrajectory(wp, max_speed=0.2, max_ang_speed=1.5, holds=0.1)
    ts = np.arange(0.0, traj.duration + 0.2, 1e-3)
    xs = np.array([traj.sample(t)[0] for t in ts])
    vs = np.array([traj.sample(t)[1] for t in ts])
    assert np.abs(np.diff(xs[:, :3], axis=0) / 1e-3).max() <= 0.2 * 1.01
    assert np.abs(np.diff(xs[:, 3:], axis=0) / 1e-3).max() <= 1.5 * 1.01
    np.testing.assert_allclose(xs[-1], wp[-1])
    np.testing.assert_allclose(vs[1:-1], np.diff(xs, axis=0)[1:] / 1e-3, atol=2e-3)  # velocity is consistent


def test_replay_and_rate_limited_targets():
    times = np.array([10.0, 10.5, 11.0])
    targets = np.array([np.zeros(8), np.full(8, 1.0), np.full(8, 2.0)])
    rep = ReplayTrajectory(times, targets)
    x, v = rep.sample(0.25)
    np.testing.assert_allclose(x, 0.5)
    np.testing.assert_allclose(v, 2.0)
    np.testing.assert_allclose(rep.sample(5.0)[0], 2.0)
    with pytest.raises(ValueError, match="increasing"):
        ReplayTrajectory(np.array([0.0, 0.0]), targets[:2])
    rl = RateLimitedTarget(np.zeros(8), max_speed=0.1, max_ang_speed=1.0)
    rl.set_goal(np.array([1.0, 0, 0, 1.0, 0, 0, 0, 0]))
    rl.sample(0.0)
    x, _ = rl.sample(0.5)
    assert x[0] == pytest.approx(0.05) and x[3] == pytest.approx(0.5)
    assert not rl.reached()


def test_keyboard_target_jogs():
    class Keys:
        def __init__(self):
            self.buf = ["w", "w", "e", "t"]

        def keys(self):
            out, self.buf = self.buf, []
            return out

    kt = KeyboardTarget(np.zeros(8), keys=Keys(), step=0.01, ang_step=0.05)
    kt.sample(0.0)
    x, _ = kt.sample(1.0)
    np.testing.assert_allclose(x[:3], [0.02, 0, 0.01])
    assert x[6] == pytest.approx(0.05)


def test_one_key_map_gives_every_key_one_meaning():
    tables = {"jog": set(JOG_KEYS), "hand": set(HAND_KEYS), "clutch": set(CLUTCH_KEYS), "events": set(EVENT_KEYS)}
    names = list(tables)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not tables[a] & tables[b], (a, b, tables[a] & tables[b])
    assert set(STOP_KEYS) <= set(EVENT_KEYS)
    shown = " ".join(k for k, _ in KEY_MAP + RECORD_KEYS)  # the view's and the README's key map, from the tables
    assert all(k in shown for k in JOG_KEYS) and "n / r / x" in shown and "space" in shown
