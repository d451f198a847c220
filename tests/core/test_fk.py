"""Forward kinematics: round trips from the coarse start, warm start, restarts (also past sub-noise wrong minima),
batch, NaN, translation-only."""

import numpy as np
import pytest

from cdpr_gym.config import shipped
from cdpr_gym.core import CdprGeometry, ForwardKinematics, cable_lengths
from tests.strategies import random_geometry, random_poses


def _errors(results, poses):
    return np.array([np.abs(r.pose - q).max() for r, q in zip(results, poses)])


@pytest.mark.parametrize("variant", ["", "_crossed", "_twisted_wide"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_round_trip_from_the_coarse_start(side, variant):
    g = CdprGeometry.from_yaml(shipped(f"cdpr_{side}{variant}.yaml"))
    poses = random_poses(g, np.random.default_rng(7), 400)
    fk = ForwardKinematics(g, exact_tol=1e-9 if variant == "_twisted_wide" else None)  # sub-noise wrong minima
    results = [fk.solve(l) for l in cable_lengths(g, poses)]
    err = _errors(results, poses)
    assert np.mean(err < 1e-8) >= 0.99
    conv = np.array([r.converged for r in results])
    assert not np.any(conv & (err > 1e-6)), "reported converged on a wrong pose"
    assert all(r.residual < 1e-9 for r, e in zip(results, err) if e < 1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_round_trip_on_random_geometries_never_falsely_converges(seed):
    rng = np.random.default_rng(100 + seed)
    g = random_geometry(rng)
    poses = random_poses(g, rng, 150)
    fk = ForwardKinematics(g)
    results = [fk.solve(l) for l in cable_lengths(g, poses)]
    err = _errors(results, poses)
    assert np.mean(err < 1e-8) >= 0.99
    for r, e in zip(results, err):
        if r.converged:
            assert e < 1e-6


def test_restarts_continue_until_the_residual_reaches_noise_level():
    """A first LM run from the coarse start that ends above the noise level (here: cut to 3 iterations) is
    not reported; the solver restarts from orientation seeds around the best position until the residual is at
    noise level. Warm-started solves never restart (they must stay cheap when lengths are inconsistent).
    (The default layout, whose LM from the coarse start finds every sampled pose, as the crossed one's does; 3
    iterations are too few for the weakly observed orientation of the twisted_wide preset, see the next test.)"""
    g = CdprGeometry.default("left")
    q = g.home_pose + np.array([0.15, -0.12, 0.2, 0.15, -0.13, 0.12])
    lengths = cable_lengths(g, q)
    fk = ForwardKinematics(g, max_iterations=3)
    fk.reuse_radius = 0.0  # full LM steps only
    first = fk._lm(lengths, fk.coarse_start)
    assert np.sqrt(first[1] / g.m) > fk.residual_tol
    r = fk.solve(lengths)
    assert r.restarts > 0 and r.converged and r.residual <= fk.residual_tol
    assert np.abs(r.pose[:3] - q[:3]).max() < 3 * g.encoder_resolution
    warm = fk.solve(lengths + 0.01, q)  # inconsistent lengths, warm start: flagged without restarts
    assert not warm.converged and warm.restarts == 0


def test_a_wrong_minimum_below_the_noise_level_is_not_accepted_from_the_coarse_start():
    """The radial passive preset (twisted_wide) observes its orientation weakly: from the coarse start a plain LM
    sometimes ends in a wrong minimum (cm off) whose residual is below the noise level (residual_tol). The solver
    does not take it: short of an exact fit it restarts from orientation seeds and keeps the lowest residual."""
    g = CdprGeometry.from_yaml(shipped("cdpr_left_twisted_wide.yaml"))
    fk = ForwardKinematics(g, exact_tol=1e-9)
    poses = random_poses(g, np.random.default_rng(7), 200)
    lengths = cable_lengths(g, poses)
    traps = []
    for q, l in zip(poses, lengths):
        p, cost, _ = fk._lm(l, fk.coarse_start)
        if fk.exact_tol < np.sqrt(cost / g.m) <= fk.residual_tol and np.abs(p - q).max() > 1e-3:
            traps.append((q, l))
    assert len(traps) >= 3
    for q, l in traps:
        r = fk.solve(l)
        assert r.restarts > 0 and r.converged and r.residual < 1e-9
        np.testing.assert_allclose(r.pose, q, atol=1e-8)


def test_warm_start_tracks_a_trajectory_in_few_iterations():
    g = CdprGeometry.default("right")
    fk = ForwardKinematics(g)
    t = np.arange(0, 1.0, 2e-3)
    poses = g.home_pose + np.c_[0.1 * np.sin(3 * t), 0.08 * np.cos(2 * t) - 0.08, 0.15 * np.sin(t), 0.05 * np.sin(t),
                                np.zeros_like(t), 0.03 * t]
    prev = None
    iters = []
    for q, l in zip(poses, cable_lengths(g, poses)):
        r = fk.solve(l, prev)
        assert r.converged
        np.testing.assert_allclose(r.pose, q, atol=1e-9)
        prev = r.pose
        iters.append(r.iterations)
    assert np.median(iters[1:]) <= 6


def test_batch_matches_single_solves():
    g = CdprGeometry.default("left")
    poses = random_poses(g, np.random.default_rng(4), 64)
    lengths = cable_lengths(g, poses)
    batch = ForwardKinematics(g).solve_batch(lengths)
    assert batch.pose.shape == (64, 6) and batch.converged.all()
    np.testing.assert_allclose(batch.pose, poses, atol=1e-8)
    lengths[3, 2] = np.nan
    batch = ForwardKinematics(g).solve_batch(lengths)
    assert not batch.converged[3] and batch.converged[np.arange(64) != 3].all()


def test_nan_and_wrong_shape_lengths_give_non_converged_results():
    g = CdprGeometry.default("left")
    fk = ForwardKinematics(g)
    l = cable_lengths(g, g.home_pose)
    l[0] = np.nan
    r = fk.solve(l)
    assert not r.converged and r.residual == np.inf and np.all(np.isfinite(r.pose))
    assert not fk.solve(np.ones(7)).converged
    assert not fk.solve(cable_lengths(g, g.home_pose), initial=np.full(6, np.nan)).converged


def test_inconsistent_lengths_are_not_converged():
    g = CdprGeometry.default("left")
    l = cable_lengths(g, g.home_pose)
    l[0] += 0.01  # one cable 1 cm off: no pose explains these lengths
    r = ForwardKinematics(g).solve(l)
    assert not r.converged and r.residual > 1e-4


@pytest.mark.parametrize("variant", ["", "_crossed"])
def test_noise_level_lengths_still_converge_close_to_truth(variant):
    """12-bit encoder quantisation, coarse start: the default layout observes its orientation as well as the crossed
    one (twisted_wide: ~5 mm off here, its orientation is weakly observed), so the position stays within 2
    encoder counts."""
    g = CdprGeometry.from_yaml(shipped(f"cdpr_left{variant}.yaml"))
    rng = np.random.default_rng(5)
    fk = ForwardKinematics(g)
    res = g.encoder_resolution
    for q in random_poses(g, rng, 50):
        l = cable_lengths(g, q)
        l = np.round(l / res) * res  # encoder quantisation
        r = fk.solve(l)
        assert r.converged
        assert np.abs(r.pose[:3] - q[:3]).max() < 2 * res


def test_translation_only_solve():
    g = CdprGeometry.default("left")
    q = g.home_pose + np.array([0.05, 0.02, -0.1, 0, 0, 0])
    fk = ForwardKinematics(g, translation_only=True)
    r = fk.solve(cable_lengths(g, q))
    assert r.converged
    np.testing.assert_allclose(r.pose, q, atol=1e-9)
    np.testing.assert_array_equal(r.pose[3:], 0.0)
