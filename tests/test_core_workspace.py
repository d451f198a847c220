"""Workspace analysis: the capacity margin agrees with an LP, the fixture fits the default geometry."""

import numpy as np
from scipy.optimize import linprog

from cdpr_gym.commands.plots import plot_workspace
from cdpr_gym.core import CdprGeometry, structure_matrix
from cdpr_gym.core.workspace import analyse_workspace, capacity_margin, wrench_set


def _lp_feasible(g, pose, wrenches):
    W = structure_matrix(g, pose)
    for w in wrenches:
        r = linprog(np.zeros(g.m), A_eq=W, b_eq=w, bounds=[(g.f_min, g.f_max)] * g.m, method="highs")
        if r.status != 0:
            return False
    return True


def test_capacity_margin_agrees_with_linear_programming():
    g = CdprGeometry.default("left")
    rng = np.random.default_rng(0)
    pts = g.home_pose[:3] + rng.uniform(-1, 1, (60, 3)) * [0.3, 0.3, 0.4]
    poses = np.hstack([pts, np.zeros_like(pts)])
    ws = wrench_set(g, 5.0)
    margin = capacity_margin(g, poses, ws)
    clear = np.abs(margin) > 1e-6
    lp = np.array([_lp_feasible(g, q, ws) for q in poses])
    assert clear.sum() > 50
    np.testing.assert_array_equal(margin[clear] >= 0, lp[clear])
    assert lp.any() and not lp.all()


def test_default_fixture_fits_the_wrench_feasible_workspace(tmp_path):
    g = CdprGeometry.default("right")
    res = analyse_workspace(g, spacing=0.05, orientation_samples=2)
    fixture_litres = 4 / 3 * np.pi * np.prod(g.fixture_radii) * 1000
    assert res.fixture_inside and res.fixture_margin > 0.1
    assert res.zero_orientation_litres > fixture_litres
    assert res.orientation_litres >= res.zero_orientation_litres
    assert np.all(res.ellipsoid_radii >= g.fixture_radii)
    png = tmp_path / "ws.png"
    plot_workspace(res, g, str(png))
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_bigger_haptic_forces_shrink_the_workspace():
    g = CdprGeometry.default("left")
    small = analyse_workspace(g, spacing=0.06, haptic_force=2.0, orientation_samples=1)
    big = analyse_workspace(g, spacing=0.06, haptic_force=12.0, orientation_samples=1)
    assert big.zero_orientation_litres < small.zero_orientation_litres
