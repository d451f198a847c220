"""Hardware-in-the-loop: the real driver (dynamixel-sdk + pyserial on the ptys) and the core DualController
against emulated buses whose motors are the simulated master's MuJoCo cables and gimbal joints."""

import copy
import json
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from cdpr_gym.cli import main
from cdpr_gym.config import SIDES, shipped
from cdpr_gym.errors import ConfigError, DeviceError
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.master.dynamixel.master import DynamixelMaster
from cdpr_gym.master.sim.device import SimMaster
from cdpr_gym.master.sim.hand import hand_target_at
from cdpr_gym.teleop.cycle import make_controller
from cdpr_gym.teleop.targets import WaypointTrajectory
from cdpr_gym.testbench.hil_bench import hil_runner, track
from cdpr_gym.testbench.rig import HilRig
from cdpr_gym.testbench.rig_process import RigProcess

BASE = yaml.safe_load(shipped("dynamixel.yaml").read_text())
# The physics runs at a tenth of real time: on a shared CPU the driver loop's latency is 5-30 ms, which in real time
# tips the light platform over (see HilPhysics); the bus timing stays real.
TIME_SCALE = 0.1


def config(**overrides) -> DynamixelConfig:
    """The shipped driver config with a flipped trigger sign and a rotation offset (both must cancel out), a
    packet timeout that tolerates a loaded CPU, and top-level overrides."""
    data = copy.deepcopy(BASE)
    data.update({"latency_timer_ms": 3, **overrides})
    for side in SIDES:
        joints = data["hands"][side]["gimbal"]["joints"]
        joints["trigger"]["sign"] = -1
        joints["rotation"]["offset"] = 0.2
    return DynamixelConfig.from_dict(data)


def motion(sim: SimMaster, side: str, mirror: float) -> WaypointTrajectory:
    """Out along a diagonal (x mirrored per side), pulling the trigger and turning the knob, then partway back."""
    x0 = hand_target_at(sim, side)
    out = x0 + [mirror * 0.03, 0.02, 0.02, 0, 0, 0, 0.3, 0.5]
    back = x0 + [mirror * 0.01, 0.0, 0.005, 0, 0, 0, 0.3, 0.5]
    return WaypointTrajectory(np.array([x0, out, back]), max_speed=0.1, t0=0.05)


def test_teleop_over_the_buses_tracks_the_true_handle_position():
    sim = SimMaster()
    sources = {"left": motion(sim, "left", 1.0), "right": motion(sim, "right", -1.0)}
    end = max(s.t0 + s.duration for s in sources.values()) + 0.2
    with HilRig(sim, config(), sources, time_scale=TIME_SCALE) as rig:
        time.sleep(0.05)
        assert sim.time == 0.0  # held at the calibration pose until the driver has commissioned every bus
        master = DynamixelMaster(rig.config)
        try:
            ctl = make_controller((sim.geometry["left"], sim.geometry["right"]), np.zeros(16))
            result = track(rig, master, ctl, until=end)
        finally:
            master.close()
    assert result["sim_s"] >= end, "the physics did not reach the end of the motion"
    assert result["unmatched"] <= 0.05 * 2 * result["cycles"]
    for side in SIDES:
        r, res = result[side], sim.geometry[side].encoder_resolution
        assert r["travel_m"] > 0.03  # the operator really moved the handle
        assert r["error_max_m"] < 3 * res, f"{side}: FK error {r['error_max_m']:.2e} m vs resolution {res:.2e} m"
        # gimbal angles through signs and offsets: the held trigger and knob read as the sim has them
        np.testing.assert_allclose(r["last"].gimbal, r["gimbal"], atol=2 * 2 * np.pi / 4096)
        assert r["last"].gimbal[3] > 0.2 and r["last"].gimbal[4] > 0.4


def _derived_tensions(emulator, hand) -> np.ndarray:
    """Cable tensions N from the spools' Goal Current registers (mA) by the documented HIL mapping."""
    motors = emulator.control("state")["motors"]
    current = np.array([motors[str(i)]["goal_current"] for i in hand.spool_ids]) / 1000.0
    return np.maximum(0.0, -np.array(hand.directions) * current) * hand.torque_constant / hand.spool_radius


def test_commanded_tensions_arrive_in_the_sim_within_the_current_limit():
    sim = SimMaster()
    # no watchdog may change the goals while the test looks at them between writes
    cfg = config(host_watchdog_ms=2000, bus_watchdog=0)
    with HilRig(sim, cfg, time_scale=TIME_SCALE) as rig:
        runner = hil_runner(rig)
        try:
            for _ in range(15):  # the teleop loop (make_runner over DynamixelMaster) holds both handles
                runner.act()
            assert rig.physics.running and sim.time > 0
            runner.loop.stop()  # the agent's own loop thread would overwrite the commands written below
            wild = np.array([np.nan, -1.0, 0.0, 5.0, 30.0, 1e3, 2.0, 3.0])
            commands = [(runner.output.left.tensions, runner.output.right.tensions), (wild, wild[::-1])]
            for left, right in commands:
                runner.master.write(HandCommand(left), HandCommand(right))
                time.sleep(0.05)  # several physics steps under these goals
                for side, cmd in zip(SIDES, (left, right), strict=True):
                    hand, g = rig.config.hands[side], sim.geometry[side]
                    derived = _derived_tensions(rig.emulators[side], hand)
                    with rig.physics.lock:
                        force = sim.cable_tensions(side)
                    np.testing.assert_allclose(force, np.minimum(derived, g.f_max), atol=1e-9)
                    # the driver's mA truncation: at most one mA of tension below the command, never above
                    quantum = 1e-3 * hand.torque_constant / hand.spool_radius
                    # NaN means pretension (tensions_to_currents's rule)
                    wanted = np.clip(np.nan_to_num(cmd, nan=g.f_min), 0.0, hand.current_limit / 1e-3 * quantum)
                    assert np.all(derived <= wanted + 1e-9) and np.all(derived > wanted - quantum)
        finally:
            runner.master.close()
        for side in SIDES:
            hand = rig.config.hands[side]
            peak = rig.emulators[side].max_goal_current
            assert max(peak[i] for i in hand.spool_ids) <= round(hand.current_limit * 1000)
            assert max(peak[i] for i in hand.spool_ids) == round(hand.current_limit * 1000)  # the limit was hit


def test_gimbal_position_mode_drives_the_sim_joints():
    sim = SimMaster()
    goal = np.array([0.2, -0.1, 0.3, 0.3, 0.5])
    with HilRig(sim, config(), time_scale=TIME_SCALE) as rig:
        for op in rig.hands.values():
            op.detach()  # nobody holds the handles: the motors alone move the joints
        master = DynamixelMaster(rig.config)
        try:
            ctl = make_controller((sim.geometry["left"], sim.geometry["right"]), np.zeros(16))
            deadline = time.monotonic() + 30.0
            while sim.time < 0.4 and time.monotonic() < deadline:
                out = ctl.cycle(master.read())
                master.write(HandCommand(out.left.tensions, gimbal_mode="position", gimbal_goal=goal),
                             HandCommand(out.right.tensions))
            left, _ = master.read()
            with rig.physics.lock:
                true = sim.true_gimbal("left")
        finally:
            master.close()
    assert sim.time >= 0.4
    np.testing.assert_allclose(true, goal, atol=0.03)  # through the trigger's sign and the knob's offset
    np.testing.assert_allclose(left.gimbal, true, atol=2 * 2 * np.pi / 4096)


def test_rig_rejects_a_config_with_the_wrong_cable_count():
    data = copy.deepcopy(BASE)
    data["hands"]["left"]["spools"]["ids"] = [1, 2, 3, 4, 5, 6]
    data["hands"]["left"]["spools"]["directions"] = [1] * 6
    with pytest.raises(ConfigError, match=r"dynamixel.hands.left.spools.ids: 6 spools, the simulated master has 8"):
        HilRig(SimMaster(), DynamixelConfig.from_dict(data))


def test_hw_hil_serves_both_buses_and_writes_their_config(tmp_path):
    out = tmp_path / "hil.yaml"
    proc = subprocess.Popen([sys.executable, "-m", "cdpr_gym.cli", "hw", "hil", "--write-config", str(out)],
                            stdout=subprocess.PIPE, text=True)
    try:
        ports = dict(proc.stdout.readline().split() for _ in SIDES)
        assert set(ports) == set(SIDES)
        written = yaml.safe_load(out.read_text())
        assert {s: written["hands"][s]["port"] for s in SIDES} == ports
        assert written["latency_timer_ms"] == 3.0
        scan = tmp_path / "scan.json"
        assert main(["hw", "scan", "--port", ports["left"], "--json", str(scan)]) == 0
        assert [m["id"] for m in json.loads(scan.read_text())] == list(range(1, 14))
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.parametrize(("loop", "rig"), [("thread", "process"), ("process", "process"), ("thread", "inline")])
def test_hw_hil_runs_the_master_loop_and_writes_the_measurement(capsys, tmp_path, loop, rig):
    out = tmp_path / "hil.json"
    assert main(["hw", "hil", "--seconds", "0.02", "--time-scale", str(TIME_SCALE), "--loop-rate", "100",
                 "--loop", loop, "--rig", rig, "--json", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert json.loads(out.read_text()) == result
    assert result["time_scale"] == TIME_SCALE and result["motion_m"] == 0.0
    assert result["loop_mode"] == loop and result["rig"] == rig and result["unmatched"] == 0
    assert result["cycles"] > 0 and result["sim_s"] >= 0.02
    assert set(result["left"]) == {"rate_hz", "error_max_m", "error_p99_m", "lag_error_max_m", "tilt_max_deg",
                                   "travel_m"}
    assert result["loop"]["period_s"] == 0.01 and result["loop"]["cycles"] == result["cycles"]
    assert len(result["load_avg"]) == 3


def test_hw_hil_runs_a_passive_geometry_in_its_mode(capsys):
    assert main(["hw", "hil", "--seconds", "0.02", "--time-scale", str(TIME_SCALE), "--loop-rate", "100",
                 "--geometry", "twisted_wide", "--tension-mode", "nominal"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["geometry"] == "twisted_wide" and result["tension_mode"] == "nominal" and result["cycles"] > 0
    assert result["left"]["tilt_max_deg"] < 15


def test_hw_hil_unknown_geometry_is_one_line(capsys):
    assert main(["hw", "hil", "--seconds", "1", "--geometry", "nope"]) == 2
    assert capsys.readouterr().err.strip() == ("cdpr hw: geometry: no shipped variant 'nope' "
                                               "(cdpr_<side>_nope.yaml)")


def test_hw_hil_bad_time_scale_is_one_line(capsys):
    assert main(["hw", "hil", "--seconds", "1", "--time-scale", "0"]) == 2
    assert capsys.readouterr().err.strip() == "cdpr hw: time_scale: must be > 0, got 0.0"


def test_a_rig_process_that_dies_is_a_device_error_naming_the_rig():
    with RigProcess(time_scale=TIME_SCALE) as rig:
        assert rig.sim_time() >= 0.0
        rig.proc.kill()
        rig.proc.join(timeout=10)
        for _ in range(2):  # the first call may find the pipe reset, the next one broken
            with pytest.raises(DeviceError, match=r"^HIL rig process exited \(code -9\): both emulated buses are gone"):
                rig.sim_time()
