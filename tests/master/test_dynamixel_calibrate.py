"""`cdpr hw scan | emulate | bench` and `cdpr calibrate` against emulator processes."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cdpr_gym.cli import main
from cdpr_gym.config import shipped
from cdpr_gym.core.geometry import CdprGeometry
from cdpr_gym.core.kinematics import cable_lengths
from cdpr_gym.master.dynamixel.calibrate import calibrate_hand
from cdpr_gym.master.dynamixel.config import DynamixelConfig, load_calibration
from cdpr_gym.master.dynamixel.hand import DynamixelHand
from cdpr_gym.master.dynamixel.master import DynamixelMaster
from cdpr_gym.testbench.emulator import Emulator, EmulatorConfig, EmulatorProcess

BASE = yaml.safe_load(shipped("dynamixel.yaml").read_text())


def test_hw_scan_lists_motors(tmp_path):
    with EmulatorProcess() as emu:
        assert main(["hw", "scan", "--port", emu.port, "--json", str(tmp_path / "scan.json")]) == 0
    motors = json.loads((tmp_path / "scan.json").read_text())
    assert [m["id"] for m in motors] == list(range(1, 14))
    assert motors[0] == {"id": 1, "model_number": 1190, "model_name": "XL330-M077", "firmware": 52}
    assert motors[-1]["model_name"] == "XC330-M181"


def test_hw_scan_bad_port_is_a_clear_error(capsys):
    assert main(["hw", "scan", "--port", "/dev/does-not-exist"]) == 2
    assert "cannot open /dev/does-not-exist" in capsys.readouterr().err


def test_hw_emulate_prints_pty_first(tmp_path):
    cfg = tmp_path / "emu.yaml"
    cfg.write_text(yaml.safe_dump({"motors": [{"id": 4, "model": "XL330-M077"}]}))
    proc = subprocess.Popen([sys.executable, "-m", "cdpr_gym.cli", "hw", "emulate", "--config", str(cfg)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/")
        assert main(["hw", "scan", "--port", port, "--json", str(tmp_path / "s.json")]) == 0
        assert [m["id"] for m in json.loads((tmp_path / "s.json").read_text())] == [4]
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_hw_bench_report(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["hw", "bench", "--cycles", "100", "--no-anchor", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    names = {c["case"] for c in report["cases"]}
    assert {"cycle_rate_one_hand", "software_cost_per_cycle", "wire_time_per_cycle_4mbps"} <= names
    for c in report["cases"]:
        assert set(c) == {"case", "ours", "anchor", "unit", "ratio"} and c["ratio"] > 0
    assert report["wire_budget"]["fast_sync_read_bytes"] == 27 + 8 + 13 * 14
    assert report["ours"]["counters"]["read_ok"] >= 100


def test_hw_bench_zero_cycles_is_one_line(capsys):
    assert main(["hw", "bench", "--cycles", "0", "--no-anchor"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "cdpr hw: cycles: must be an integer >= 1, got 0"


def _config(tmp_path, left: str, right: str) -> Path:
    data = copy.deepcopy(BASE)
    data["latency_timer_ms"] = 3
    data["hands"]["left"]["port"], data["hands"]["right"]["port"] = left, right
    path = tmp_path / "dxl.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_calibrate_home_and_gimbal_offsets(tmp_path):
    with EmulatorProcess() as left, EmulatorProcess() as right:
        for emu, pulses in ((left, 100), (right, -300)):
            emu.control("set_position", id=9, position=pulses)  # roll sits off zero at home
        cfg = _config(tmp_path, left.port, right.port)
        out = tmp_path / "cal.yaml"
        assert main(["calibrate", "--config", str(cfg), "--out", str(out), "--yes", "--samples", "10"]) == 0
        cal = load_calibration(out)
        home = cable_lengths(CdprGeometry.default("left"), CdprGeometry.default("left").home_pose)
        # delta_l counts from start-up; the spools turn a little under pretension while the samples are taken
        assert np.abs(cal["left"].l0 - home).max() < 0.01
        assert cal["left"].gimbal_offsets[0] == pytest.approx(100 * 2 * math.pi / 4096)
        assert cal["right"].gimbal_offsets[0] == pytest.approx(-300 * 2 * math.pi / 4096)
        master = DynamixelMaster(cfg, calibration=out)
        try:
            lr, rr = master.read()
            assert lr.gimbal[0] == pytest.approx(0.0) and rr.gimbal[0] == pytest.approx(0.0)
            assert np.array_equal(master.l0["left"], cal["left"].l0)
        finally:
            master.close()


def test_calibrate_bad_config_names_field(tmp_path, capsys):
    data = copy.deepcopy(BASE)
    data["hands"]["left"]["spools"]["spool_radius"] = -1
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["calibrate", "--config", str(path), "--yes"]) == 2
    assert "dynamixel.hands.left.spools.spool_radius" in capsys.readouterr().err


class PosePlant:
    """Emulator plant: spool angles follow the cable lengths of a scripted handle motion that starts on go()."""

    def __init__(self, geometry, directions, radius, start_pose):
        self.geometry, self.directions, self.radius = geometry, np.asarray(directions), radius
        self.start_pose = np.asarray(start_pose, dtype=float)
        self.l_start = cable_lengths(geometry, self.start_pose)
        self.t = 0.0
        self.moving = False

    def go(self, _text=""):
        self.moving = True

    def pose(self, t):
        w = 2 * math.pi * np.array([0.9, 1.3, 1.7, 1.1, 1.5, 0.7])
        amp = np.array([0.04, 0.04, 0.05, 0.15, 0.15, 0.15])
        return self.start_pose + amp * np.sin(w * t)

    def step(self, dt, goal_current, mode, goal_position, torque_on):
        self.t += dt if self.moving else 0.0
        dl = cable_lengths(self.geometry, self.pose(self.t)) - self.l_start
        position = np.concatenate([self.directions * dl / self.radius, np.zeros(5)])
        return position, np.zeros(13), np.asarray(goal_current, dtype=float)


def test_self_calibration_through_the_driver():
    pytest.importorskip("cdpr_gym.core.calibration")
    geometry = CdprGeometry.default("left")
    start = geometry.home_pose + np.array([0.012, -0.008, 0.01, 0, 0, 0])  # not quite at home
    cfg0 = DynamixelConfig.from_dict(copy.deepcopy(BASE))
    plant = PosePlant(geometry, cfg0.hands["left"].directions, cfg0.hands["left"].spool_radius, start)
    emu = Emulator(EmulatorConfig.default(), plant=plant)
    cfg = cfg0.with_ports(left=emu.start_thread())
    hand = DynamixelHand(cfg.hands["left"], cfg, gimbal_offsets=np.zeros(5))
    try:
        hand.start()
        cal, info = calibrate_hand(hand, samples=5, self_seconds=1.5, rate=20, wait=plant.go)
    finally:
        hand.close()
        emu.stop()
    truth = cable_lengths(geometry, start)  # l0: the lengths where delta_l was zero (start-up)
    home_error = np.abs(cable_lengths(geometry, geometry.home_pose) - truth).max()
    assert home_error > 5e-3  # the home capture alone is off by the start offset
    assert np.abs(cal.l0 - truth).max() < home_error / 5
    assert info["samples"] >= 10 and info["residual_rms"] < 1e-3
