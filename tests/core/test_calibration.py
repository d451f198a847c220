"""Calibration of l0: from the home pose, and self-calibration from sampled Δl (with anchor errors)."""

import numpy as np
import pytest

from cdpr_gym.core import CdprGeometry, ForwardKinematics, cable_lengths, l0_from_home, self_calibrate
from tests.strategies import random_poses


def test_l0_from_home():
    g = CdprGeometry.default("left")
    dl = np.linspace(-0.01, 0.01, 8)
    l0 = l0_from_home(g, dl)
    np.testing.assert_allclose(l0 + dl, cable_lengths(g, g.home_pose))


def _samples(g_true, rng, K=20):
    poses = random_poses(g_true, rng, K, max_angle_deg=5)
    poses[0] = g_true.home_pose
    return poses, cable_lengths(g_true, poses)


def test_self_calibration_recovers_l0_exactly_with_exact_anchors():
    g = CdprGeometry.default("left")
    rng = np.random.default_rng(0)
    poses, lengths = _samples(g, rng)
    l0_true = cable_lengths(g, g.home_pose) + rng.uniform(-0.02, 0.02, 8)  # unknown spool zero
    dl = lengths - l0_true
    res = self_calibrate(g, dl)  # guess: home lengths, 2 cm off
    assert res.success
    np.testing.assert_allclose(res.l0, l0_true, atol=1e-7)
    np.testing.assert_allclose(res.poses, poses, atol=1e-6)


@pytest.mark.parametrize("anchors", [False, True])
def test_self_calibration_with_2mm_anchor_error(anchors):
    """Anchors off by up to ±2 mm and the power-up pose 6 mm away from home: self-calibration gives FK
    positions far better than assuming the handle started at home."""
    g = CdprGeometry.default("left")
    rng = np.random.default_rng(1)
    g_true = g.replace(anchors=g.anchors + rng.uniform(-2e-3, 2e-3, (8, 3)))
    poses, lengths = _samples(g_true, rng, K=30)
    start = g_true.home_pose + np.array([0.006, -0.004, 0.005, 0.0, 0.0, 0.0])
    l0_true = cable_lengths(g_true, start)  # Δl counts from power-up, wherever the handle was
    dl = lengths - l0_true
    res = self_calibrate(g, dl + rng.normal(0, 5e-6, dl.shape), anchors=anchors)
    test = random_poses(g_true, rng, 50, max_angle_deg=5)
    true_dl = cable_lengths(g_true, test) - l0_true

    def fk_error(geometry, l0):
        fk = ForwardKinematics(geometry, residual_tol=1e-3)
        est = np.array([fk.solve(l0 + d).pose for d in true_dl])
        return np.abs(est[:, :3] - test[:, :3]).max()

    err = fk_error(res.geometry(g), res.l0)
    naive = fk_error(g, l0_from_home(g))
    assert err < 2.5e-3, err
    assert err < 0.5 * naive, (err, naive)


def test_self_calibration_rejects_too_few_samples():
    g = CdprGeometry.default("left")
    with pytest.raises(ValueError, match="need ≥ 4"):
        self_calibrate(g, np.zeros((3, 8)))


def test_self_calibration_minimises_the_map_objective_with_its_priors():
    """The result is a stationary point of data misfit + anchor and spool priors (the priors' Jacobian rows were
    once scaled by noise_sigma, so the solver stopped where the priors had not pulled their weight)."""
    g = CdprGeometry.default("left")
    rng = np.random.default_rng(3)
    g_true = g.replace(anchors=g.anchors + rng.uniform(-2e-3, 2e-3, (8, 3)))
    poses, lengths = _samples(g_true, rng, K=30)
    dl = lengths - cable_lengths(g_true, g_true.home_pose) + rng.normal(0, 2e-5, lengths.shape)
    opts = {"noise_sigma": 2e-5, "anchor_sigma": 1.15e-3, "scale_sigma": 0.014}
    res = self_calibrate(g, dl, anchors=True, spool_scale=True, **opts)
    assert res.success

    def objective(anchors, scale):
        r = (cable_lengths(g.replace(anchors=anchors, validate=False), res.poses) - res.l0 - scale * dl)
        prior = np.sum(((anchors - g.anchors) / opts["anchor_sigma"]) ** 2)
        prior += np.sum(((scale - 1) / opts["scale_sigma"]) ** 2)
        return 0.5 * (np.sum((r / opts["noise_sigma"]) ** 2) + prior)

    h = 1e-8
    for i, j in [(0, 0), (3, 2), (6, 1)]:
        e = np.zeros((8, 3))
        e[i, j] = h
        grad = (objective(res.anchors + e, res.spool_scale) - objective(res.anchors - e, res.spool_scale)) / (2 * h)
        prior_pull = (res.anchors[i, j] - g.anchors[i, j]) / opts["anchor_sigma"] ** 2
        assert abs(grad) < 1e-3 * max(abs(prior_pull), 1.0 / opts["anchor_sigma"]), (i, j, grad, prior_pull)
