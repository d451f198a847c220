"""Workspace analysis: the capacity margin agrees with an LP (all six rows and the force rows), the fixture fits the
workspace: the default (radial, passive) layout's and the twisted_wide preset's at their passive equilibrium
orientation (their design relies on passive orientation: too little moment authority at zero orientation), the
crossed layout's at zero orientation."""

import numpy as np
import pytest
from scipy.optimize import linprog

from cdpr_gym.config import shipped
from cdpr_gym.core import CdprGeometry, structure_matrix
from cdpr_gym.core.stiffness import analyse_passive
from cdpr_gym.core.workspace import analyse_workspace, capacity_margin, wrench_set
from cdpr_gym.studies.plots import plot_stiffness, plot_workspace


def _shipped(side: str, variant: str = "") -> CdprGeometry:
    """A shipped layout: '' the default (radial, alternating), 'crossed' the seed's, 'twisted_wide' a radial preset."""
    return CdprGeometry.from_yaml(shipped(f"cdpr_{side}{'_' + variant if variant else ''}.yaml"))


def _lp_feasible(g, pose, wrenches, rows=6):
    W = structure_matrix(g, pose)[:rows]
    for w in wrenches[:, :rows]:
        r = linprog(np.zeros(g.m), A_eq=W, b_eq=w, bounds=[(g.f_min, g.f_max)] * g.m, method="highs")
        if r.status != 0:
            return False
    return True


@pytest.mark.parametrize(("variant", "rows", "force"), [("crossed", 6, 5.0), ("", 3, 12.0), ("", 6, 3.0)])
def test_capacity_margin_agrees_with_linear_programming(variant, rows, force):
    g = _shipped("left", variant)
    rng = np.random.default_rng(0)
    pts = g.home_pose[:3] + rng.uniform(-1, 1, (60, 3)) * [0.3, 0.3, 0.4]
    poses = np.hstack([pts, rng.uniform(-0.2, 0.2, (60, 3)) if rows == 3 else np.zeros_like(pts)])
    ws = wrench_set(g, force)
    margin = capacity_margin(g, poses, ws, rows=rows)
    clear = np.abs(margin) > 1e-6
    lp = np.array([_lp_feasible(g, q, ws, rows) for q in poses])
    assert clear.sum() > 50
    np.testing.assert_array_equal(margin[clear] >= 0, lp[clear])
    assert lp.any() and not lp.all()


@pytest.mark.parametrize(("side", "variant"), [("left", ""), ("right", ""), ("left", "twisted_wide")])
def test_radial_fixture_is_renderable_at_the_passive_orientation(side, variant, tmp_path):
    """The radial layouts hold their orientation passively (nominal tension mode): inside the whole fixture the
    platform settles under 15° and the cables can render ±5 N there (force rows at the settled orientation)."""
    g = _shipped(side, variant)
    rng = np.random.default_rng(3)
    d = rng.normal(size=(150, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    radius = np.r_[np.full(100, 0.999), rng.uniform(0, 1, 50) ** (1 / 3)]  # the shell and the inside
    shell = g.home_pose[:3] + d * g.fixture_radii * radius[:, None]
    res = analyse_passive(g, shell, haptic_force=5.0)
    s = res.summary()
    assert res.in_fixture.all() and s["fixture_renderable_at_passive_orientation"], s
    assert s["passive_below_15_fraction_fixture"] == 1.0 and s["min_rotational_stiffness_fixture"] > 1.0, s
    assert s["force_margin_fixture_min_N"] > 2.0, s
    # the same test fails where the fixture does not fit: ±25 N cannot be rendered on the fixture's shell
    assert not analyse_passive(g, shell[:20], haptic_force=25.0).summary()["fixture_renderable_at_passive_orientation"]
    png = tmp_path / "stiffness.png"
    grid = analyse_workspace(g, spacing=0.08, orientation_samples=1)
    plot_stiffness(analyse_passive(g, grid.points), g, 0.08, str(png))
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_crossed_fixture_fits_the_zero_orientation_wrench_feasible_workspace(tmp_path):
    """The crossed layout has the moment authority to hold zero orientation with all six rows (its measured mode);
    the default radial layout has not (it relies on passive orientation, the test above)."""
    g = _shipped("right", "crossed")
    res = analyse_workspace(g, spacing=0.05, orientation_samples=2)
    fixture_litres = 4 / 3 * np.pi * np.prod(g.fixture_radii) * 1000
    assert res.fixture_inside and res.fixture_margin > 0.1
    assert res.zero_orientation_litres > fixture_litres
    assert res.orientation_litres >= res.zero_orientation_litres
    assert np.all(res.ellipsoid_radii >= g.fixture_radii)
    png = tmp_path / "ws.png"
    plot_workspace(res, g, str(png))
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert not analyse_workspace(CdprGeometry.default("right"), spacing=0.05, orientation_samples=1).fixture_inside


def test_bigger_haptic_forces_shrink_the_workspace():
    g = CdprGeometry.default("left")
    small = analyse_workspace(g, spacing=0.06, haptic_force=2.0, orientation_samples=1)
    big = analyse_workspace(g, spacing=0.06, haptic_force=12.0, orientation_samples=1)
    assert big.zero_orientation_litres < small.zero_orientation_litres
