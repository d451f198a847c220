"""The sim master's error sources (cdpr_gym.core.errors_model, SimMaster(errors=)): each one's effect on what the
encoders read, and self-calibration removing what it models. Real MuJoCo, static poses."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_gym.core.errors_model import (
    ErrorModel,
    compensate_delta_l,
    pulley_path_lengths,
    spool_angles,
    unstretched_lengths,
)
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_lengths, rotation_xyz
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.studies import protocol


def _home_points(g: CdprGeometry) -> np.ndarray:
    return g.home_pose[:3] + g.attachments @ rotation_xyz(g.home_pose[3:6]).T


def _read_at(sm: SimMaster, pose: np.ndarray, tension: float) -> np.ndarray:
    """Left encoder Δl (m,) with the left platform placed at pose and every winch at `tension` N."""
    sm.data.ctrl[sm.hand("left").winches] = tension
    sm.set_pose("left", pose)  # forward dynamics: the winch forces follow ctrl
    return sm.read()[0].delta_l


def test_paper_preset_cites_the_seed_tolerances_and_none_is_ideal():
    p, n = ErrorModel.paper(), ErrorModel.none()
    assert p.anchor_error == 2e-3 and p.tracker_noise == 1.2e-3 and p.quantise
    assert not n.active and n.anchor_error == 0 and n.tracker_noise == 0
    with pytest.raises(ValueError, match="anchor_error"):
        ErrorModel(anchor_error=-1.0)
    with pytest.raises(ValueError, match="not both"):
        SimMaster(anchor_error=1e-3, errors=ErrorModel.paper())


def test_anchor_error_draws_true_anchors_within_the_tolerance():
    sm = SimMaster(errors=ErrorModel(anchor_error=2e-3), seed=4)
    d = sm.true_anchors["left"] - sm.geometry["left"].anchors
    assert 0.5e-3 < np.abs(d).max() <= 2e-3


def test_quantisation_bounds_the_encoder_error_and_can_be_switched_off():
    pose = np.array([-0.38, 0.05, 0.5, 0.0, 0.0, 0.0])
    for quantise, bound in ((True, 0.5), (False, 1e-6)):
        sm = SimMaster(errors=ErrorModel(quantise=quantise))
        g = sm.geometry["left"]
        dl = _read_at(sm, pose, g.f_min)
        true = sm.true_lengths("left") - cable_lengths(g, g.home_pose)
        assert np.abs(dl - true).max() <= bound * g.encoder_resolution + 1e-12


def test_spool_radius_error_scales_the_reading():
    sm = SimMaster(errors=ErrorModel(spool_radius_tolerance=2e-4, quantise=False), seed=1)
    g, dev = sm.geometry["left"], sm.device_errors["left"]
    dl = _read_at(sm, np.array([-0.35, 0.08, 0.55, 0, 0, 0]), g.f_min)
    true = sm.true_lengths("left") - cable_lengths(g, g.home_pose)
    np.testing.assert_allclose(dl, true * g.spool_radius / dev.spool_radii, rtol=1e-6, atol=1e-9)


def test_winding_changes_the_radius_per_layer_and_its_compensation_undoes_it():
    model = ErrorModel(cable_diameter=4e-4, spool_width=0.01, quantise=False)
    r, pitch = 0.0085, model.layer_pitch
    assert pitch == pytest.approx(4e-4 / (2 * np.pi * 0.01 / 4e-4))  # one diameter per layer of width/d turns
    payout = np.array([-0.2, 0.0, 0.15])
    phi = spool_angles(payout, r, pitch)
    np.testing.assert_allclose(r * phi - 0.5 * pitch * phi**2, payout, atol=1e-12)
    g = CdprGeometry.default("left")
    np.testing.assert_allclose(compensate_delta_l(phi * r, g, model, np.zeros(3)), payout, atol=1e-12)


def test_elasticity_lengthens_cables_under_tension():
    ea = 2600.0
    np.testing.assert_allclose(unstretched_lengths(np.array([0.5]), np.array([13.0]), ea), 0.5 * ea / (ea + 13.0))
    sm = SimMaster(errors=ErrorModel(cable_ea=ea, quantise=False))
    g = sm.geometry["left"]
    slack = _read_at(sm, g.home_pose, g.f_min)
    taut = _read_at(sm, g.home_pose, 20.0)
    home = cable_lengths(g, g.home_pose)
    # same geometry, more tension: the stretched cable is longer, so the spools paid out less
    np.testing.assert_allclose(slack, 0.0, atol=1e-9)
    np.testing.assert_allclose(taut, home * ea / (ea + 20.0) - home * ea / (ea + g.f_min), rtol=1e-6)
    np.testing.assert_allclose(compensate_delta_l(taut, g, sm.errors, np.full(g.m, 20.0)), 0.0, atol=2e-7)


def test_outlet_pulley_moves_the_exit_point_with_the_cable_angle():
    g = CdprGeometry.default("left")
    dev = ErrorModel(pulley_radius=5e-3).draw(g, np.random.default_rng(0))
    home = _home_points(g)
    straight = lambda p: np.linalg.norm(p - dev.anchors, axis=-1)  # noqa: E731
    at_home = pulley_path_lengths(dev.anchors, dev.feed, 5e-3, home, home)
    assert np.all(at_home > straight(home)) and np.all(at_home - straight(home) < 5e-3 * np.pi)  # wrap r·β
    np.testing.assert_allclose(pulley_path_lengths(dev.anchors, dev.feed, 0.0, home, home + 0.1), straight(home + 0.1))
    # small moves: the exit point is the anchor at home, so the length changes as the straight cable's does
    for step in (np.array([1e-4, 0, 0]), np.array([0, 0, 1e-4])):
        np.testing.assert_allclose(pulley_path_lengths(dev.anchors, dev.feed, 5e-3, home, home + step) - at_home,
                                   straight(home + step) - straight(home), atol=1e-8)
    # large moves: the path differs from the point-outlet model by a fraction of the radius (the exit point moved)
    far = home + np.array([0.15, -0.1, 0.2])
    diff = (pulley_path_lengths(dev.anchors, dev.feed, 5e-3, home, far) - at_home) - (straight(far) - straight(home))
    assert 1e-5 < np.abs(diff).max() < 5e-3


def test_tracker_noise_adds_to_the_measured_error():
    sm = SimMaster(errors=ErrorModel(tracker_noise=1.2e-3), seed=2)
    true = sm.handle_pose("left")[0]
    d = np.array([sm.tracked_position("left") - true for _ in range(4000)])
    assert np.sqrt((d**2).sum(1).mean()) == pytest.approx(1.2e-3, rel=0.05)
    np.testing.assert_allclose(SimMaster().tracked_position("left"), true)


def test_spool_radius_error_grows_the_displacement_error_and_self_calibration_removes_it():
    ideal = protocol.displacement(SimMaster(seed=1), 120, seed=0, calibration_samples=40)
    worn = protocol.displacement(SimMaster(errors=ErrorModel(spool_radius_tolerance=2e-4), seed=1), 120, seed=0,
                              calibration_samples=40)
    p95 = lambda e: np.percentile(e, 95)  # noqa: E731
    assert p95(ideal["uncalibrated"]["true"]) < 0.5e-3
    assert p95(worn["uncalibrated"]["true"]) > 3 * p95(ideal["uncalibrated"]["true"])
    assert p95(worn["calibrated"]["true"]) < 0.5 * p95(worn["uncalibrated"]["true"])
    assert np.mean(worn["calibrated"]["true"] < 2e-3) >= 0.95
    cal = worn["calibration"]["left"]
    truth = SimMaster(errors=ErrorModel(spool_radius_tolerance=2e-4), seed=1).device_errors["left"].spool_radii
    assert np.abs(cal.spool_scale - truth / CdprGeometry.default("left").spool_radius).max() < 0.006


@pytest.mark.slow  # a study (a few s a layout): `cdpr paper` measures the same goal on 9000 poses
@pytest.mark.parametrize("layout", ["default", "twisted_wide"])
def test_paper_error_model_self_calibrated_under_2mm_on_95_percent(layout):
    r = protocol.displacement(SimMaster(_geometries(layout), errors=ErrorModel.paper(), seed=0), 200, seed=0)
    assert np.mean(r["calibrated"]["true"] < 2e-3) >= 0.95
    assert np.median(r["uncalibrated"]["true"]) > np.median(r["calibrated"]["true"])
    assert np.median(r["calibrated"]["tracked"]) > np.median(r["calibrated"]["true"])  # tracker noise adds


@pytest.mark.slow  # ~20 s: `cdpr paper`'s walk (4501 poses a hand) sweeps the whole fixture, where the shortfall showed
def test_paper_default_layout_self_calibrated_over_the_whole_fixture():
    """The default layout's platform barely yaws on its own, so its orientation offset trades against the anchors;
    the twisting calibration motion and the prior weighed at the residuals' level pin it (68 % < 2 mm before)."""
    r = protocol.displacement(SimMaster(_geometries("default"), errors=ErrorModel.paper(), seed=0), 4501, seed=0)
    assert np.mean(r["calibrated"]["true"] < 2e-3) >= 0.95
    assert np.percentile(r["calibrated"]["true"], 95) < 1.5e-3
    yaw = np.ptp(np.concatenate([c.poses[:, 5] for c in r["calibration"].values()]))
    assert np.degrees(yaw) > 5  # the calibration motion turned the platform


def test_twist_pretension_turns_the_passive_platform_and_keeps_the_force():
    from cdpr_gym.core.kinematics import structure_matrix
    from cdpr_gym.core.stiffness import nominal_tensions, passive_rotation

    g = CdprGeometry.default("left")
    mid = 0.5 * (g.f_min + g.f_max)
    pre = protocol.twist_pretension(g, 6, np.random.default_rng(0), 4.0)
    assert pre.shape == (6, g.m) and 1.0 < np.abs(pre - mid).max() <= 4.0
    points = np.tile(g.home_pose[:3], (6, 1))
    f = nominal_tensions(g, points, pre)
    W = structure_matrix(g, np.hstack([points, np.zeros_like(points)]))
    np.testing.assert_allclose(np.einsum("nji,ni->nj", W[:, :3], f), np.einsum("nji,ni->nj", W[:, :3],
                               nominal_tensions(g, points)), atol=1e-9)  # the same force: only a moment added
    yaw = np.degrees(passive_rotation(g, points, f)[:, 2])
    amplitude = np.einsum("nji,ni->nj", W[:, 5:], f)[:, 0]  # the yaw moment at the level pose
    assert np.corrcoef(yaw, amplitude)[0, 1] > 0.99 and np.abs(yaw).max() > 2.0
    flat = protocol.twist_pretension(g, 3, np.random.default_rng(0), 0.0)
    np.testing.assert_array_equal(flat, np.full((3, g.m), mid))


def _geometries(layout: str) -> tuple[CdprGeometry, ...]:
    from cdpr_gym.config import SIDES, shipped

    if layout == "default":
        return tuple(CdprGeometry.default(s) for s in SIDES)
    return tuple(CdprGeometry.from_yaml(shipped(f"cdpr_{s}_{layout}.yaml")) for s in SIDES)
