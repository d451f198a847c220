"""Tension distribution and tension → current: W·f = w within bounds, nearest feasible otherwise."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from cdpr_gym.config import shipped
from cdpr_gym.core import (
    CdprGeometry,
    currents_to_tensions,
    distribute_tensions,
    gravity_wrench,
    structure_matrix,
    tensions_to_currents,
)
from cdpr_gym.errors import ValidationError
from tests.strategies import random_geometry, random_poses


@pytest.mark.parametrize("seed", range(5))
def test_feasible_wrenches_are_met_within_bounds(seed):
    rng = np.random.default_rng(seed)
    g = CdprGeometry.default("left") if seed == 0 else random_geometry(rng)
    n_ok = 0
    for q in random_poses(g, rng, 40, max_angle_deg=5):
        W = structure_matrix(g, q)
        # a wrench known to be feasible: W·f for random tensions inside the bounds
        f_true = rng.uniform(g.f_min + 1, g.f_max - 1, g.m)
        w = W @ f_true
        res = distribute_tensions(W, w, g.f_min, g.f_max)
        assert res.feasible
        np.testing.assert_allclose(W @ res.tensions, w, atol=1e-6)
        assert np.all(res.tensions >= g.f_min - 1e-12) and np.all(res.tensions <= g.f_max + 1e-12)
        n_ok += res.method == "closed_form"
    assert n_ok > 0


def test_gravity_and_haptic_force_at_home():
    g = CdprGeometry.default("left")
    W = structure_matrix(g, g.home_pose)
    w = gravity_wrench(g, g.home_pose) + np.array([3.0, -2.0, 1.0, 0, 0, 0])
    res = distribute_tensions(W, w, g.f_min, g.f_max)
    assert res.feasible and res.method == "closed_form"
    np.testing.assert_allclose(W @ res.tensions, w, atol=1e-8)


@pytest.mark.parametrize("yaml", ["cdpr_left.yaml", "cdpr_left_crossed.yaml"])
def test_infeasible_wrench_returns_nearest_feasible_tensions(yaml):
    """The rows each layout's tension mode solves (the default's nominal mode: the force rows; the crossed layout's
    measured mode: all six): the answer within bounds is the nearest one (scipy's bounded least squares)."""
    g = CdprGeometry.from_yaml(shipped(yaml))
    rows = 3 if g.tension_mode == "nominal" else 6
    W = structure_matrix(g, g.home_pose)[:rows]
    w = np.array([500.0, 0, 0, 0, 0, 0])[:rows]  # far beyond 8 × 25 N
    res = distribute_tensions(W, w, g.f_min, g.f_max)
    assert not res.feasible
    assert np.all(res.tensions >= g.f_min) and np.all(res.tensions <= g.f_max)
    assert res.wrench_error > 100
    best = lsq_linear(W, w, bounds=(g.f_min, g.f_max), method="bvls")
    assert res.wrench_error <= np.linalg.norm(best.fun) * (1 + 1e-6), (res.wrench_error, np.linalg.norm(best.fun))
    # the best feasible answer pushes as hard as it can along +x
    assert (W @ res.tensions)[0] > 30


def test_bad_inputs():
    g = CdprGeometry.default("left")
    with pytest.raises(ValueError, match="W must be"):
        distribute_tensions(np.zeros((3, 8)), np.zeros(6), 1, 25)
    res = distribute_tensions(structure_matrix(g, g.home_pose), np.full(6, np.nan), g.f_min, g.f_max)
    assert not res.feasible and np.all(res.tensions == g.f_min)


def test_currents_always_clipped_to_the_motor_limit():
    g = CdprGeometry.default("left")
    rng = np.random.default_rng(0)
    f = np.concatenate([rng.uniform(-100, 100, 200), [np.nan, np.inf, -np.inf]])
    i = tensions_to_currents(f, g)
    assert np.all(np.isfinite(i))
    assert np.all(i >= 0) and np.all(i <= g.current_limit)
    ok = (f >= 0) & (f <= g.f_max)
    np.testing.assert_allclose(currents_to_tensions(i[ok], g), f[ok])


def test_non_finite_tensions_follow_the_documented_rule():
    g = CdprGeometry.default("left")
    i = tensions_to_currents(np.array([np.nan, np.inf, -np.inf, 5.0]), g)
    np.testing.assert_allclose(currents_to_tensions(i, g), [g.f_min, g.f_max, g.f_min, 5.0])
    assert tensions_to_currents(np.array([np.inf]), g, current_limit=0.5)[0] == 0.5


@pytest.mark.parametrize("f_min,f_max,why", [(5.0, 5.0, "below f_max"), (6.0, 5.0, "below f_max"),
                                             (1.0, np.inf, "finite"), (np.nan, 25.0, "finite"),
                                             (-np.inf, 25.0, "finite")])
def test_bad_tension_limits_are_rejected(f_min, f_max, why):
    g = CdprGeometry.default("left")
    with pytest.raises(ValidationError, match=why):
        distribute_tensions(structure_matrix(g, g.home_pose), np.zeros(6), f_min, f_max)
    lo = np.full(8, 1.0)
    lo[3] = 30.0  # one cable's limits crossed
    with pytest.raises(ValidationError, match="below f_max"):
        distribute_tensions(structure_matrix(g, g.home_pose), np.zeros(6), lo, 25.0)
