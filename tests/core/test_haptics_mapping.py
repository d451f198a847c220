"""Virtual fixtures, vibration, gravity compensation, and the clutch/mapping (no jumps, holds)."""

import numpy as np
import pytest

from cdpr_gym.core import (
    GRAVITY,
    BoxFixture,
    CdprGeometry,
    DualMapping,
    EllipsoidFixture,
    FixtureSet,
    HandMapping,
    PlaneFixture,
    Vibration,
    gravity_wrench,
    rotation_xyz,
)


def test_ellipsoid_inside_outside_and_force_toward_centre():
    fx = EllipsoidFixture([0, 0, 0.45], [0.175, 0.175, 0.233], gain=3.0, vibration=None)
    assert fx.contains([0.17, 0, 0.45]) and not fx.contains([0.18, 0, 0.45])
    assert fx.contains([0, 0, 0.45 + 0.23]) and not fx.contains([0, 0, 0.45 + 0.24])
    np.testing.assert_array_equal(fx.force([0.1, 0, 0.45], 0.0), 0)
    p = np.array([0.2, 0.1, 0.6])
    f = fx.force(p, 0.0)
    np.testing.assert_allclose(np.linalg.norm(f), 3.0)
    np.testing.assert_allclose(f / 3.0, (fx.centre - p) / np.linalg.norm(fx.centre - p))


def test_vibration_is_pulsed_high_frequency():
    v = Vibration(amplitude=1.0, frequency=80.0, period=0.25, duty=0.5)
    t_on = np.linspace(0.0, 0.12, 400)
    t_off = np.linspace(0.13, 0.24, 400)
    on = np.array([v(t) for t in t_on])
    assert on.max() > 0.9 and on.min() < -0.9  # oscillates during the pulse
    assert np.all(np.array([v(t) for t in t_off]) == 0)  # silent between pulses
    fx = EllipsoidFixture([0, 0, 0], [0.1, 0.1, 0.1], gain=3.0, vibration=v)
    mags = [np.linalg.norm(fx.force([0.2, 0, 0], t)) for t in t_on]
    assert min(mags) >= 0 and max(mags) > 3.5 and min(mags) < 2.5


def test_box_plane_and_set():
    box = BoxFixture(np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]), gain=2.0)
    plane = PlaneFixture([0, 0, 0], [0, 0, 1], gain=1.0)
    both = FixtureSet([box, plane])
    assert both.contains([0.5, 0.5, 0.5]) and not both.contains([0.5, 0.5, -0.5])
    np.testing.assert_allclose(both.force([2.0, 0, -0.5], 0.0), [-2.0, 0, 1.0])


def test_gravity_wrench_holds_the_platform():
    g = CdprGeometry.default("left")
    w = gravity_wrench(g, g.home_pose)
    np.testing.assert_allclose(w[:3], [0, 0, g.mass * GRAVITY])
    tilted = g.home_pose + np.array([0, 0, 0, 0.3, 0, 0])
    arm = rotation_xyz(tilted[3:]) @ g.com
    np.testing.assert_allclose(gravity_wrench(g, tilted)[3:], np.cross(arm, [0, 0, g.mass * GRAVITY]))


def _mapping(**kw):
    home = np.array([0.3, 0.2, 0.9, 0.0, 0.0, 0.0, 1.0, 0.0])
    return HandMapping(home, **kw)


def test_engage_latches_without_jump_and_maps_relative_motion():
    m = _mapping(scale=2.0)
    q_m = np.zeros(5)
    out = m.update([0.1, 0.0, 0.5], q_m, engage=True)
    np.testing.assert_allclose(out.X_s[:3], [0.3, 0.2, 0.9])  # no jump at engage
    out = m.update([0.11, 0.0, 0.48], q_m, engage=True)
    np.testing.assert_allclose(out.X_s[:3], [0.32, 0.2, 0.86])
    np.testing.assert_allclose(out.X_m[:3], [0.01, 0.0, -0.02])
    # clutch: disengage, move the hand far away, re-engage → the follower continues from where it was held
    held = m.update([0.3, 0.1, 0.7], q_m, engage=False)
    assert held.halted
    np.testing.assert_allclose(held.X_s[:3], [0.32, 0.2, 0.86])
    again = m.update([0.3, 0.1, 0.7], q_m, engage=True)
    assert np.linalg.norm(again.X_s[:3] - held.X_s[:3]) < 1e-3
    np.testing.assert_allclose(m.update([0.3, 0.1, 0.71], q_m, True).X_s[:3], [0.32, 0.2, 0.88])


def test_follower_holds_outside_the_fixture_and_resumes_without_jump():
    m = _mapping()
    q_m = np.zeros(5)
    m.update([0.0, 0.0, 0.5], q_m, True)
    a = m.update([0.05, 0.0, 0.5], q_m, True, inside=True)
    b = m.update([0.09, 0.0, 0.5], q_m, True, inside=False)
    assert b.halted
    np.testing.assert_array_equal(b.X_s, a.X_s)
    c = m.update([0.07, 0.0, 0.5], q_m, True, inside=True)  # re-enters elsewhere: no jump
    np.testing.assert_allclose(c.X_s[:3], a.X_s[:3])
    d = m.update([0.08, 0.0, 0.5], q_m, True, inside=True)
    np.testing.assert_allclose(d.X_s[:3] - c.X_s[:3], [0.01, 0, 0], atol=1e-12)


def test_frame_rotation_orientation_gripper_and_rail():
    Rz90 = rotation_xyz([0, 0, np.pi / 2])
    m = _mapping(frame=Rz90, rail_gain=0.1, rail_range=(-0.2, 0.2))
    m.update([0, 0, 0], np.zeros(5), True)
    out = m.update([0.01, 0, 0], np.array([0.2, 0.0, 0.0, 0.6, 1.0]), True)
    np.testing.assert_allclose(out.X_s[:3], [0.3, 0.21, 0.9], atol=1e-12)  # master x → follower y
    # a master roll (about x) is a follower rotation about y
    np.testing.assert_allclose(rotation_xyz(out.X_s[3:6]), rotation_xyz([0, 0.2, 0]), atol=1e-12)
    assert out.X_s[6] == 0.0  # trigger fully pulled → closed
    assert out.X_s[7] == pytest.approx(0.1)
    out = m.update([0.01, 0, 0], np.array([0, 0, 0, 0.0, 5.0]), True)
    assert out.X_s[6] == 1.0 and out.X_s[7] == pytest.approx(0.2)


def test_dual_mapping_gives_16d_left_then_right():
    left, right = _mapping(), HandMapping(np.array([-0.3, 0.2, 0.9, 0, 0, 0, 1.0, 0.0]))
    dual = DualMapping(left, right)
    action, lo, ro = dual.update(([0, 0, 0], np.zeros(5), True, True), ([0, 0, 0], np.zeros(5), True, True))
    assert action.shape == (16,)
    np.testing.assert_array_equal(action[:8], lo.X_s)
    np.testing.assert_array_equal(action[8:], ro.X_s)
    assert action[0] == 0.3 and action[8] == -0.3


def test_bad_mapping_config_names_the_field():
    with pytest.raises(ValueError, match="mapping.scale"):
        _mapping(scale=0.0)
    with pytest.raises(ValueError, match="mapping.frame"):
        _mapping(frame=np.ones((3, 3)))
    with pytest.raises(ValueError, match="mapping.follower_home"):
        HandMapping(np.zeros(7))


def test_master_target_inverts_the_mapping():
    R = rotation_xyz([0.1, -0.2, np.pi / 2])
    m = _mapping(scale=1.5, frame=R, orientation_offset=[0.2, 0.1, -0.3], rail_gain=0.1)
    m.update([0.02, -0.01, 0.4], np.zeros(5), True)
    q_m = np.array([0.15, -0.1, 0.2, 0.3, 0.7])
    out = m.update([0.05, 0.02, 0.45], q_m, True)
    np.testing.assert_allclose(m.master_target(out.X_s), np.r_[[0.05, 0.02, 0.45], q_m], atol=1e-12)
