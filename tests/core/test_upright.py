"""Upright at real latencies (issue 11): the geometric stiffness against finite differences, the crossed layout's
negative rotational stiffness and the default (radial, alternating) layout's and the twisted candidate's passive
stability, the 'nominal' tension mode and the mode each geometry names, the sim master's loop latency delay line
and loop rate, the experts' new options, and the slow-loop case (100 Hz core loop, 10 ms reading → tension) through
the master on the default."""

import numpy as np
import pytest

from cdpr_gym.cli import main
from cdpr_gym.config import shipped
from cdpr_gym.core import CdprGeometry, HandMapping, distribute_tensions, gravity_wrench, structure_matrix
from cdpr_gym.core.controller import HandController
from cdpr_gym.core.stiffness import (
    analyse_passive,
    geometric_stiffness,
    min_rotational_stiffness,
    nominal_tensions,
    rotational_stiffness,
)
from cdpr_gym.errors import ValidationError
from tests.strategies import random_geometry


def _twisted(side: str = "left") -> CdprGeometry:
    return CdprGeometry.from_yaml(shipped(f"cdpr_{side}_twisted.yaml"))


def _crossed(side: str = "left") -> CdprGeometry:
    return CdprGeometry.from_yaml(shipped(f"cdpr_{side}_crossed.yaml"))


def _fixture_points(g: CdprGeometry, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return g.home_pose[:3] + d * g.fixture_radii * rng.uniform(0, 1, (n, 1)) ** (1 / 3)


@pytest.mark.parametrize("seed", range(3))
def test_geometric_stiffness_matches_central_differences(seed):
    rng = np.random.default_rng(seed)
    g = CdprGeometry.default("left") if seed == 0 else random_geometry(rng)
    q = g.home_pose + np.concatenate([rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.3, 0.3, 3)])
    f = rng.uniform(g.f_min, g.f_max, g.m)
    h = 1e-6
    fd = np.empty((6, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        fd[:, j] = -(structure_matrix(g, q + dq) @ f - structure_matrix(g, q - dq) @ f) / (2 * h)
    K = geometric_stiffness(g, q, f)
    np.testing.assert_allclose(K, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))
    batch = geometric_stiffness(g, np.stack([q, g.home_pose]), np.stack([f, f]))
    np.testing.assert_allclose(batch[0], K)


def test_crossed_layout_is_rotationally_unstable_and_the_radial_layouts_are_stable():
    g = _crossed()
    f = distribute_tensions(structure_matrix(g, g.home_pose), gravity_wrench(g, g.home_pose), g.f_min, g.f_max).tensions
    eig = np.linalg.eigvalsh(rotational_stiffness(g, g.home_pose, f, gravity=False))
    np.testing.assert_allclose(eig, [-5.9, -1.3, -0.355], atol=0.01)  # issue 11's measurement
    assert np.all(np.linalg.eigvalsh(geometric_stiffness(g, g.home_pose, f)[:3, :3]) > 50)
    for radial, floor in ((CdprGeometry.default("left"), 5.0), (_twisted(), 1.0)):
        pts = _fixture_points(radial, 80)
        k = min_rotational_stiffness(radial, np.hstack([pts, 0 * pts]), nominal_tensions(radial, pts))
        assert k.min() > floor, (radial.name, k.min())


@pytest.mark.parametrize("side", ["left", "right"])
def test_passive_rotation_of_the_radial_layouts_stays_under_15_degrees_in_the_fixture(side):
    for g, limit in ((CdprGeometry.default(side), 10.0), (_twisted(side), 15.0)):
        res = analyse_passive(g, _fixture_points(g, 60, seed=1))
        s = res.summary()
        assert s["passive_below_15_fraction_fixture"] == 1.0 and s["passive_rotation_deg_fixture_max"] < limit, s
        assert s["fixture_renderable_at_passive_orientation"] and s["force_margin_fixture_min_N"] > 5.0, s
    crossed = _crossed(side)
    assert np.isnan(analyse_passive(crossed, _fixture_points(crossed, 10)).rotation_deg).all()  # tips without hold


def test_each_geometry_names_the_tension_mode_its_layout_needs():
    """The default (radial) layout: nominal mode, no hold; the crossed one: measured mode with the hold. Controllers
    built with the defaults follow the geometry; an explicit mode or hold overrides it."""
    default, crossed = CdprGeometry.default("left"), _crossed()
    assert (default.tension_mode, default.orientation_hold) == ("nominal", None)
    assert (crossed.tension_mode, crossed.orientation_hold) == ("measured", (1.0, 0.03))
    from cdpr_gym.teleop.cycle import make_controller

    ctl = make_controller((default, CdprGeometry.default("right")), np.zeros(16))
    assert all(h.tension_mode == "nominal" and h.orientation_hold is None for h in (ctl.left, ctl.right))
    ctl = make_controller((crossed, _crossed("right")), np.zeros(16))
    assert all(h.tension_mode == "measured" and h.orientation_hold == (1.0, 0.03) for h in (ctl.left, ctl.right))
    assert HandController(crossed, HandMapping(np.zeros(8)), orientation_hold=None).orientation_hold is None
    measured = HandController(default, HandMapping(np.zeros(8)), tension_mode="measured")
    assert measured.tension_mode == "measured" and measured.orientation_hold == (1.0, 0.03)
    assert HandController(crossed, HandMapping(np.zeros(8)), tension_mode="nominal").orientation_hold is None
    with pytest.raises(ValueError, match="orientation_hold"):
        HandController(default, HandMapping(np.zeros(8)), orientation_hold="auto")


def test_nominal_tension_mode_regulates_the_force_at_the_nominal_orientation():
    tw = _twisted()
    hand = HandController(tw, HandMapping(np.zeros(8)), tension_mode="nominal", pretension=10.0)
    assert hand.orientation_hold is None
    q = tw.home_pose + np.array([0.05, -0.04, 0.03, 0.0, 0.0, 0.0])
    tilted = q + np.array([0, 0, 0, 0.1, -0.1, 0.05])
    from cdpr_gym.core import cable_lengths

    outs = []
    for pose in (q, tilted):
        hand.reset()
        outs.append(hand.cycle(cable_lengths(tw, pose) - hand.l0, np.zeros(5), True, 0.0))
    # the tension pattern does not follow the tilt, and it gives the gravity force at the nominal orientation
    np.testing.assert_allclose(outs[0].tensions, outs[1].tensions, atol=1e-6)
    W = structure_matrix(tw, np.concatenate([q[:3], np.zeros(3)]))
    np.testing.assert_allclose(W[:3] @ outs[0].tensions, gravity_wrench(tw, q)[:3], atol=1e-6)
    with pytest.raises(ValueError, match="tension_mode"):
        HandController(tw, HandMapping(np.zeros(8)), tension_mode="bogus")
    with pytest.raises(ValueError, match="pretension"):
        HandController(tw, HandMapping(np.zeros(8)), pretension=100.0)


def test_sim_master_delays_the_tensions_by_the_loop_latency():
    from cdpr_gym.master.device import HandCommand
    from cdpr_gym.master.sim.device import SimMaster, cycle_substeps

    sm = SimMaster(loop_latency=0.01)
    assert sm.latency_steps == 10
    hands = [sm.hand(s) for s in ("left", "right")]
    f = np.full(8, 7.0)
    sm.write(HandCommand(f), HandCommand(f))
    sm.step(9)
    assert np.allclose(sm.data.ctrl[hands[0].winches], sm.geometry["left"].f_min)
    sm.step(1)
    sm.step(1)
    assert np.allclose(sm.data.ctrl[hands[0].winches], 7.0) and np.allclose(sm.data.ctrl[hands[1].winches], 7.0)
    assert cycle_substeps(100) == 10 and cycle_substeps(500) == 2
    for bad in (300.0, 0.0, -5.0, 2000.0, float("nan")):
        with pytest.raises(ValidationError, match="loop rate"):
            cycle_substeps(bad)
    with pytest.raises(ValidationError, match="loop latency"):
        SimMaster(loop_latency=-0.01)


def test_slow_loop_pick_place_through_the_master_stays_upright(tmp_path, capsys):
    """100 Hz core loop, 10 ms from reading to tension: the default master (radial layout, nominal tension mode, no
    orientation hold) as it comes, no options."""
    import json

    out = tmp_path / "experts.json"
    code = main(["experts", "--task", "pick_place", "--episodes", "1", "--loop-rate", "100", "--loop-latency",
                 "0.01", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    report = json.loads(out.read_text())
    assert report["successes"] == 1
    assert report["tilt_below_15_fraction"] >= 0.985 and report["platform_tilt_deg"]["p98"] < 15.0, report
    assert report["tension_mode"] == "nominal" and report["orientation_hold"] == "off", report
    assert report["geometry"] == "default" and report["loop_rate_hz"] == 100.0


def test_experts_take_the_crossed_layouts_mode_and_hold_from_its_geometry(tmp_path, capsys):
    """--geometry crossed alone runs the measured mode with the orientation hold (the YAML's), at the default 500 Hz
    loop where the hold keeps it upright."""
    import json

    out = tmp_path / "crossed.json"
    assert main(["experts", "--task", "pick_place", "--episodes", "1", "--geometry", "crossed", "--json",
                 str(out)]) == 0, capsys.readouterr().err
    report = json.loads(out.read_text())
    assert (report["tension_mode"], report["orientation_hold"], report["geometry"]) == ("measured", "on", "crossed")
    assert report["successes"] == 1 and report["platform_tilt_deg"]["p98"] < 15.0, report
