"""`cdpr paper` and its protocol (cdpr_gym.studies.protocol): the seed's mode's passive map and volumes, the largest
renderable force, the haptic pulses at the wall, and the command's table and JSON end to end (small sizes), on the
default layout (alternating, nominal mode, passive orientation) that `cdpr paper` runs by default."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cdpr_gym.cli import main
from cdpr_gym.config import shipped
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.studies import protocol


def _layout(name: str = "default") -> CdprGeometry:
    return CdprGeometry.from_yaml(shipped("cdpr_left.yaml" if name == "default" else f"cdpr_left_{name}.yaml"))


@pytest.mark.parametrize("layout", ["default", "twisted_wide"])  # the default and the older passive preset
def test_passive_layout_stays_under_15_degrees_and_the_crossed_layout_tips(layout):
    rng = np.random.default_rng(0)
    passive, workspace, grid = protocol.passive_workspace(_layout(layout), 0.08, 500, rng)
    assert passive["below_15deg_fraction"] >= 0.985 and passive["tipped_fraction"] == 0
    assert 0 < workspace["used_l"] <= workspace["fixture_l"] and workspace["overall_l"] > workspace["used_l"]
    # the seed's crossed layout (each top anchor's cable to the bottom attachment of its corner) on the same frame
    crossed_layout = CdprGeometry.from_yaml(shipped("cdpr_left_crossed.yaml"))
    crossed, _, _ = protocol.passive_workspace(crossed_layout, 0.08, 200, rng)
    assert crossed["below_15deg_fraction"] == 0 and crossed["tipped_fraction"] == 1


def test_max_force_is_what_the_cables_render_along_every_axis_at_home():
    g = _layout()
    f = protocol.max_force(g)
    assert g.f_max < f < g.m * g.f_max
    from cdpr_gym.core.workspace import capacity_margin, wrench_set

    assert capacity_margin(g, g.home_pose[None], wrench_set(g, f), rows=3)[0] >= 0
    assert capacity_margin(g, g.home_pose[None], wrench_set(g, f + 0.5), rows=3)[0] < 0


def test_haptic_trace_pulses_toward_the_centre_outside_the_wall():
    tr = protocol.haptic_trace()  # the default layout with its own controller settings, as `cdpr paper` runs it
    out = ~tr["inside"]
    assert out.sum() > 200 and np.all(np.linalg.norm(tr["commanded"][~out], axis=1) < 1e-9)
    cmd = tr["commanded"][out]
    assert np.all(cmd[:, 2] <= 1e-9)  # the handle left through the top: the force points down, to the centre
    assert np.ptp(np.linalg.norm(cmd, axis=1)) > 2.0  # the vibration's pulses ride on σ
    assert np.linalg.norm(tr["felt"][out], axis=1).max() > 2.0  # the hand feels the wall


def test_cdpr_paper_writes_the_figures_the_table_and_the_json(tmp_path, capsys):
    out, js = tmp_path / "paper", tmp_path / "paper.json"
    rc = main(["paper", "--quick", "--poses", "120", "--episodes", "1", "--spacing", "0.1",
               "--out", str(out), "--json", str(js)])  # the default layout in its nominal mode by default
    assert rc == 0
    s = json.loads(js.read_text())
    assert s["geometry"] == "cdpr_left"
    assert s["controller"] == {"tension_mode": "nominal", "orientation_hold": None}
    for c in ("uncalibrated", "calibrated"):
        assert set(s["displacement"][c]) >= {"below_4mm_fraction", "below_2mm_fraction", "median_m", "poses"}
    assert s["displacement"]["calibrated"]["poses"] >= 120
    assert s["passive_rotation"]["below_15deg_fraction"] >= 0.985 and s["passive_rotation"]["points"] >= 9000
    assert set(s["workspace"]) >= {"used_l", "overall_l"}
    assert [x["delay_s"] for x in s["latency"]] == [0.0, 0.05, 0.1]
    assert all(set(x) >= {"success_rate", "task_time_s"} for x in s["latency"])
    for png in ("fig5a_passive_rotation", "fig6_displacement_cdf", "fig7_orientation_coarse_guess",
                "haptic_wall_trace"):
        assert (out / f"{png}.png").stat().st_size > 10_000
    table = (out / "table.md").read_text()
    assert "| Item | Seed paper | This sim |" in table and "98.5 %" in table and "30 L" in table
    assert main(["paper", "--spacing", "-1", "--out", str(out)]) == 2
    assert "--spacing" in capsys.readouterr().err
