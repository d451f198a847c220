"""The simulated dual CDPR master: real MuJoCo physics, encoders, the shared core loop, the operator model."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_gym.config import SIDES
from cdpr_gym.core.fk import ForwardKinematics
from cdpr_gym.inputs.buttons import ManualButtons
from cdpr_gym.master.device import HandCommand, MasterDevice, SimulatedDevice
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import VirtualHand, hand_target_at
from cdpr_gym.teleop.cycle import make_controller
from cdpr_gym.teleop.targets import RateLimitedTarget, WaypointTrajectory


def _controller(sm: SimMaster):
    return make_controller((sm.geometry["left"], sm.geometry["right"]), np.zeros(16))


def _loop(sm: SimMaster, ctl, steps: int, every=None):
    """Core loop every physics step; `every(k, reading, out)` sees each cycle before the step."""
    out = None
    for k in range(steps):
        readings = sm.read()
        out = ctl.cycle(readings)
        if every is not None:
            every(k, readings, out)
        sm.write(HandCommand(out.left.tensions), HandCommand(out.right.tensions))
        sm.step(1)
    return out


@pytest.fixture
def sim():
    buttons = (ManualButtons(), ManualButtons())
    sm = SimMaster(buttons=buttons)
    return sm, buttons


def test_model_is_a_master_device_with_geometry_masses():
    sm = SimMaster()
    assert isinstance(sm, MasterDevice) and isinstance(sm, SimulatedDevice)
    assert sm.timestep == pytest.approx(1e-3)
    for s in SIDES:
        g, h = sm.geometry[s], sm.hand(s)
        sub = sm.model.body_subtreemass[h.platform]
        assert sub == pytest.approx(g.mass)  # platform + gimbal
        assert len(h.tendons) == g.m
        # winches can only pull: ctrl and force ranges within [0, f_max]
        assert np.all(sm.model.actuator_ctrlrange[h.winches] == [0.0, g.f_max])
        assert np.all(sm.model.actuator_gear[h.winches, 0] == -1.0)
        # true anchors == nominal without calibration error
        assert np.allclose(sm.true_anchors[s], g.anchors)
        np.testing.assert_allclose(sm.true_pose(s), g.home_pose, atol=1e-12)


def test_encoders_quantise_length_change_relative_to_calibration():
    sm = SimMaster()
    g, h = sm.geometry["left"], sm.hand("left")
    sm.data.qpos[h.free_qpos : h.free_qpos + 3] += [0.03, -0.02, 0.05]
    sm.step(0)
    left, _ = sm.read()
    true_dl = sm.true_lengths("left") - sm.l0["left"]
    assert left.spool_counts.dtype.kind == "i"
    np.testing.assert_array_equal(left.delta_l, left.spool_counts * g.encoder_resolution)
    assert np.max(np.abs(left.delta_l - true_dl)) <= 0.5 * g.encoder_resolution + 1e-12
    assert np.any(left.spool_counts != 0)


def test_fk_matches_true_position_within_encoder_resolution():
    sm = SimMaster()
    ctl = _controller(sm)
    x0 = hand_target_at(sm, "left")
    wp = np.array([x0, x0 + [0.08, 0.05, 0.08, 0, 0, 0, 0.4, 1.0], x0 + [-0.06, -0.07, -0.08, 0, 0, 0, 0, 0]])
    op = VirtualHand(sm, "left", WaypointTrajectory(wp, max_speed=0.3))
    VirtualHand(sm, "right")
    fk = ForwardKinematics(sm.geometry["left"])
    res = sm.geometry["left"].encoder_resolution
    errors, moved = [], []

    def check(k, readings, out):
        if k % 25 == 0:
            sol = fk.solve(sm.l0["left"] + readings[0].delta_l, out.left.pose)
            errors.append(np.abs(sol.pose[:3] - sm.true_pose("left")[:3]).max())
            moved.append(np.linalg.norm(sm.true_pose("left")[:3] - x0[:3]))

    _loop(sm, ctl, int(op.source.duration * 1000) + 100, check)
    assert max(moved) > 0.06  # the platform really travelled
    assert max(errors) < 3 * res, f"FK error {max(errors):.2e} m vs resolution {res:.2e} m"


def test_calibration_error_moves_true_anchors_and_fk_sees_it():
    sm = SimMaster(anchor_error=0.002, seed=3)
    d = sm.true_anchors["left"] - sm.geometry["left"].anchors
    assert 0 < np.abs(d).max() <= 0.002
    h = sm.hand("left")
    sm.data.qpos[h.free_qpos : h.free_qpos + 3] += [0.1, 0.05, 0.1]
    sm.step(0)
    left, _ = sm.read()
    sol = ForwardKinematics(sm.geometry["left"]).solve(sm.l0["left"] + left.delta_l)
    err = np.abs(sol.pose[:3] - sm.true_pose("left")[:3]).max()
    assert err > 3 * sm.geometry["left"].encoder_resolution  # FK uses the nominal anchors: off by the error


def test_cables_never_push_and_platform_holds_still_under_gravity():
    sm = SimMaster()
    ctl = _controller(sm)
    tensions = []
    _loop(sm, ctl, 600, lambda k, r, out: tensions.append(np.concatenate([sm.cable_tensions(s) for s in SIDES])))
    tensions = np.array(tensions)
    assert tensions.min() >= sm.geometry["left"].f_min - 1e-9
    for s in SIDES:
        dev = sm.true_pose(s) - sm.geometry[s].home_pose
        assert np.abs(dev[:3]).max() < 2e-4, dev  # gravity compensation holds the platform (0.2 mm)
        # and level: the default layout is mirror-symmetric, so at home its nominal tensions leave no moment
        # (the twisted_wide preset rests at 4.6° of yaw and 4 mm low there)
        assert sm.tilt(s) < np.radians(0.1), np.degrees(sm.tilt(s))
    # without cable tension the platform falls: gravity is really there
    sm.write(HandCommand(np.zeros(8)), HandCommand(np.zeros(8)))  # clipped up to f_min, not below
    assert np.all(sm.cable_tensions("left") >= 0)
    z0 = sm.true_pose("left")[2]
    sm.step(200)
    assert sm.true_pose("left")[2] < z0 - 0.01


def test_write_clips_tensions_to_limits_and_rejects_bad_shapes():
    sm = SimMaster()
    g = sm.geometry["left"]
    sm.write(HandCommand(np.full(8, -5.0)), HandCommand(np.full(8, 1e3)))
    sm.step(1)
    assert np.allclose(sm.cable_tensions("left"), g.f_min)
    assert np.allclose(sm.cable_tensions("right"), sm.geometry["right"].f_max)
    with pytest.raises(ValueError, match="left.tensions"):
        sm.write(HandCommand(np.zeros(3)), HandCommand(np.zeros(8)))
    with pytest.raises(ValueError, match="gimbal_mode"):
        sm.write(HandCommand(np.zeros(8), gimbal_mode="torque"), HandCommand(np.zeros(8)))


def test_write_turns_nan_or_infinite_gimbal_currents_into_safe_ones():
    sm = SimMaster()
    lim = sm.gimbal_spec.current_limit
    cmd = HandCommand(np.full(8, 5.0), gimbal_current=np.array([np.nan, np.inf, -np.inf, 0.4, -9.0]))
    sm.write(cmd, HandCommand(np.full(8, 5.0)))
    np.testing.assert_array_equal(sm.data.ctrl[sm.hand("left").motors], [0.0, lim, -lim, 0.4, -lim])
    np.testing.assert_array_equal(sm.data.ctrl[sm.hand("right").motors], np.zeros(5))


def test_pre_step_hooks_run_once_per_control_period():
    sm = SimMaster()
    calls = []
    sm.pre_step.append(lambda m: calls.append(m.time))
    sm.step(2)
    sm.step(3)
    sm.step(0)
    assert calls == pytest.approx([0.0, 0.002])
    assert sm.time == pytest.approx(0.005)


def test_operator_hand_is_a_spring_damper_and_lets_go_on_detach():
    sm = SimMaster()
    ctl = _controller(sm)
    x0 = hand_target_at(sm, "left")
    op = VirtualHand(sm, "left", RateLimitedTarget(x0))
    VirtualHand(sm, "right")
    _loop(sm, ctl, 200)
    op.source.set_goal(x0 + [0.0, 0.0, -0.01, 0, 0, 0, 0, 0])  # hold the handle 1 cm lower than it sits
    _loop(sm, ctl, 400)
    # at rest the hand's force balances the cables (spring stretch × kp), felt as the reaction
    stretch = op.target[:3] - sm.handle_pose("left")[0]
    np.testing.assert_allclose(op.force, op.kp * stretch, atol=0.05)
    np.testing.assert_allclose(op.felt_force, -op.force)
    assert op.force[2] < 0.0  # pushing down against the cables' friction (the master is otherwise transparent)
    op.detach()
    before = sm.handle_pose("left")[0]
    sm.data.mocap_pos[sm.hand("left").mocap] = before + [0.03, 0.0, -0.03]  # where a still-attached hand would pull
    _loop(sm, ctl, 300)
    assert np.linalg.norm(op.force) == 0.0
    assert np.linalg.norm(sm.handle_pose("left")[0] - before) < 2e-3  # released: nothing pulls the handle


def test_gimbal_position_mode_drives_joints():
    sm = SimMaster()
    ctl = _controller(sm)
    goal = np.array([0.2, -0.1, 0.3, 0.3, 0.5])
    for _ in range(300):
        out = ctl.cycle(sm.read())
        sm.write(HandCommand(out.left.tensions, gimbal_mode="position", gimbal_goal=goal),
                 HandCommand(out.right.tensions))
        sm.step(1)
    np.testing.assert_allclose(sm.true_gimbal("left"), goal, atol=0.03)
    np.testing.assert_allclose(sm.read()[0].gimbal, sm.true_gimbal("left"), atol=2 * np.pi / 4096)


def test_clutch_reengage_moves_follower_target_less_than_1mm(sim):
    sm, (bl, _) = sim
    ctl = _controller(sm)
    start = hand_target_at(sm, "left")
    src = RateLimitedTarget(start, max_speed=0.3)
    VirtualHand(sm, "left", src)
    VirtualHand(sm, "right")
    src.set_goal(start + [0.06, 0, 0, 0, 0, 0, 0, 0])
    _loop(sm, ctl, 400)
    engaged = ctl.cycle(sm.read()).left.X_s.copy()
    assert engaged[1] < -0.04  # master +x → follower −y (R_MASTER_TO_FOLLOWER), followed while engaged
    bl.set("clutch", True)  # disengage and move the hand back to the centre
    src.set_goal(start)
    held = []
    _loop(sm, ctl, 400, lambda k, r, out: held.append(out.left.X_s[:3].copy()))
    assert np.ptp(np.array(held), axis=0).max() < 1e-3  # target held while the clutch is pressed
    before = ctl.cycle(sm.read()).left.X_s[:3].copy()
    bl.set("clutch", False)
    after = []
    _loop(sm, ctl, 20, lambda k, r, out: after.append(out.left.X_s[:3].copy()))
    assert np.linalg.norm(after[0] - before) < 1e-3
    assert np.linalg.norm(after[-1] - before) < 1e-3


def test_follower_halts_outside_fixture_and_haptic_force_points_to_centre(sim):
    sm, _ = sim
    ctl = _controller(sm)
    g = sm.geometry["left"]
    start = hand_target_at(sm, "left")
    src = RateLimitedTarget(start, max_speed=0.3)
    op = VirtualHand(sm, "left", src)
    VirtualHand(sm, "right")
    src.set_goal(start + [0, 0, 0, 0, 0, 0, 0, 0])
    _loop(sm, ctl, 10)
    src.set_goal(start + [0, 0, g.fixture_radii[2] + 0.05, 0, 0, 0, 0, 0])  # up, out of the ellipsoid
    log = []
    _loop(sm, ctl, 1200, lambda k, r, out: log.append((out.left.inside, out.left.halted, out.left.X_s.copy(),
                                                          op.felt_force.copy(), out.left.wrench.copy())))
    outside = [e for e in log if not e[0]]
    assert len(outside) > 200
    xs = np.array([e[2] for e in outside])
    assert np.ptp(xs[:, :3], axis=0).max() < 1e-9  # the follower target is held
    assert all(e[1] for e in outside)
    felt = np.mean([e[3] for e in outside[-200:]], axis=0)
    to_centre = g.home_pose[:3] - sm.handle_pose("left")[0]
    assert felt @ to_centre / (np.linalg.norm(felt) * np.linalg.norm(to_centre)) > 0.9
    assert np.linalg.norm(felt) > 1.0  # N: the wall is really felt


def test_operator_tracks_scripted_trajectory():
    sm = SimMaster()
    ctl = _controller(sm)
    x0 = hand_target_at(sm, "right")
    wp = np.array([x0, x0 + [0.1, 0.0, 0.05, 0, 0, 0, 0.5, -1.0], x0 + [0.0, 0.1, -0.05, 0, 0, 0, 0.1, 0.5]])
    traj = WaypointTrajectory(wp, max_speed=0.25, holds=[0.0, 0.1, 0.2])
    op = VirtualHand(sm, "right", traj)
    VirtualHand(sm, "left")
    err = []
    _loop(sm, ctl, int(traj.duration * 1000), lambda k, r, out: err.append(
        np.linalg.norm(op.target[:3] - sm.handle_pose("right")[0])))
    assert np.sqrt(np.mean(np.square(err))) < 5e-3  # m: spring-damper lag against cable friction
    np.testing.assert_allclose(sm.handle_pose("right")[0], wp[-1, :3], atol=4e-3)
    np.testing.assert_allclose(sm.true_gimbal("right")[3:], wp[-1, 6:], atol=0.05)
    # the follower target followed the hand: right X_s is [x, y, z] of R·(q_t − q_t0), gripper from the trigger
    out = ctl.cycle(sm.read())
    np.testing.assert_allclose(out.right.X_s[2], wp[-1, 2] - x0[2], atol=3e-3)
    assert 0.7 < out.right.X_s[6] < 0.9  # trigger 0.1 rad of 0.6 → gripper ~0.83 open


def test_seeded_determinism():
    def run(seed):
        sm = SimMaster(anchor_error=0.002, encoder_noise=0.5, seed=seed)
        x0 = hand_target_at(sm, "left")
        VirtualHand(sm, "left", WaypointTrajectory(np.array([x0, x0 + [0.02, 0.01, 0.02, 0, 0, 0, 0.2, 0]])))
        VirtualHand(sm, "right")
        for _ in range(100):
            sm.write(HandCommand(np.full(8, 6.0)), HandCommand(np.full(8, 6.0)))
            sm.step(1)
        left, right = sm.read()
        return np.concatenate([left.spool_counts, right.spool_counts]), sm.true_pose("left")

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_render_overview():
    sm = SimMaster()
    img = sm.render(width=160, height=120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 5  # frames and cables are drawn, not a blank image
