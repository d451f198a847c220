"""CdprGeometry: defaults, YAML round trip, and validation errors that name the field."""

import numpy as np
import pytest
import yaml

from cdpr_gym.config import shipped
from cdpr_gym.core import CdprGeometry, HandController, HandMapping, check_home_statics
from cdpr_gym.core.geometry import ConfigError


@pytest.mark.parametrize("side", ["left", "right"])
def test_default_geometry_is_paper_sized(side):
    g = CdprGeometry.default(side)
    assert g.m == 8
    assert g.anchors.shape == (8, 3) and g.attachments.shape == (8, 3)
    assert 24.0 <= g.motor_force_limit <= 26.0  # XL330-M077 torque at the current limit → ~25 N
    assert g.f_max <= g.motor_force_limit
    assert 0.3 < g.mass < 0.5
    np.testing.assert_allclose(g.fixture_radii, [0.175, 0.175, 0.233])
    assert g.encoder_resolution == pytest.approx(2 * np.pi * g.spool_radius / 4096)


def test_left_and_right_sit_side_by_side():
    left, right = CdprGeometry.default("left"), CdprGeometry.default("right")
    assert left.home_pose[0] < 0 < right.home_pose[0]
    assert left.anchors[:, 0].max() < right.anchors[:, 0].min()


def test_yaml_round_trip(tmp_path):
    g = CdprGeometry.default("left")
    path = tmp_path / "g.yaml"
    g.to_yaml(path)
    h = CdprGeometry.from_yaml(path)
    for field in ("anchors", "attachments", "home_pose", "pose_lower", "pose_upper", "com", "fixture_radii"):
        np.testing.assert_array_equal(getattr(g, field), getattr(h, field))
    assert (h.f_min, h.f_max, h.mass, h.spool_radius) == (g.f_min, g.f_max, g.mass, g.spool_radius)
    assert (h.tension_mode, h.orientation_hold) == (g.tension_mode, g.orientation_hold) == ("nominal", None)
    crossed = CdprGeometry.from_yaml(shipped("cdpr_left_crossed.yaml"))
    crossed.to_yaml(path)
    assert CdprGeometry.from_yaml(path).orientation_hold == crossed.orientation_hold == (1.0, 0.03)


def _write(tmp_path, data):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(attachments=d["attachments"][:7]), r"cdpr_left\.attachments: expected shape \(8, 3\)"),
        (lambda d: d["anchors"][2].__setitem__(1, float("nan")), r"cdpr_left\.anchors: contains NaN"),
        (lambda d: d["anchors"].__setitem__(3, list(d["anchors"][0])), r"cdpr_left\.anchors: anchors 0 and 3 coincide"),
        (lambda d: d.pop("mass"), r"cdpr_left\.mass: missing"),
        (lambda d: d.update(mass="heavy"), r"cdpr_left\.mass: expected a number"),
        (lambda d: d.update(f_max=80.0), r"cdpr_left\.f_max: .* exceeds the motor"),
        (lambda d: d.update(f_min=-1.0), r"cdpr_left\.f_min"),
        (lambda d: d.update(home_pose=[9, 0, 0, 0, 0, 0]), r"cdpr_left\.home_pose: outside"),
        (lambda d: d.update(colour="red"), r"cdpr_left\.colour: unknown field"),
        (lambda d: d.update(anchors=[[0, 0, 0]] * 3), r"cdpr_left\.anchors: need at least 6 cables"),
        (lambda d: d.update(encoder_counts=4096.5), r"cdpr_left\.encoder_counts: expected an integer, got 4096\.5"),
        (lambda d: d.update(tension_mode="active"), r"cdpr_left\.tension_mode: expected one of nominal, measured"),
        (lambda d: d.update(orientation_hold=[1.0]), r"cdpr_left\.orientation_hold: expected shape \(2,\)"),
        (lambda d: d.update(tension_mode="measured", orientation_hold=[-1.0, 0.03]),
         r"cdpr_left\.orientation_hold: expected \[k N·m/rad, d N·m·s/rad\], both finite and >= 0"),
        (lambda d: d.update(orientation_hold=[1.0, 0.03]), r"cdpr_left\.orientation_hold: needs tension_mode measured"),
    ],
)
def test_bad_yaml_names_the_field(tmp_path, change, message):
    data = CdprGeometry.default("left").to_dict()
    change(data)
    with pytest.raises(ConfigError, match=message):
        CdprGeometry.from_yaml(_write(tmp_path, data))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(attachments=[[0.0, 0.0, 0.0]] * 8),  # all cables meet in one point: no moments
         r"cdpr_left\.anchors: structure matrix .* rank deficient"),
        (lambda d: d.update(mass=30.0), r"cdpr_left\.mass: tensions in \[f_min, f_max\] .* cannot hold"),
    ],
)
def test_a_geometry_that_cannot_hold_home_loads_for_analysis_but_drives_no_device(tmp_path, change, message):
    data = CdprGeometry.default("left").to_dict()
    change(data)
    g = CdprGeometry.from_yaml(_write(tmp_path, data))  # a design to analyse (cdpr workspace) ...
    with pytest.raises(ConfigError, match=message):
        check_home_statics(g)
    with pytest.raises(ConfigError, match=message):  # ... but no controller drives it
        HandController(g, HandMapping(np.zeros(8)))
    assert check_home_statics(CdprGeometry.default("left")).name == "cdpr_left"


def test_not_yaml_is_a_clear_error(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("anchors: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        CdprGeometry.from_yaml(path)


def test_weight_check_at_home_uses_the_tension_limits():
    g = CdprGeometry.default("left")
    with pytest.raises(ConfigError, match=r"cdpr_left\.mass: .* cannot hold the platform's 5\.0 kg"):
        check_home_statics(g.replace(mass=5.0, f_max=6.0))
    assert check_home_statics(g.replace(mass=1.0)).mass == 1.0  # heavier, still held by 8 cables up to 25 N
