"""The real master's loop in a process of its own (ProcessLoop, make_runner(loop="process")) against the emulated
buses through the real dynamixel-sdk over the ptys: it runs, publishes the follower action, the master channels and
its statistics through the shared memory; a bus pulled mid-loop is the same DynamixelFault naming the hand here,
and close() leaves every motor torque-off and no process or thread behind. Timings are `cdpr bench hil`'s."""

import copy
import multiprocessing as mp
import os
import threading
import time

import numpy as np
import pytest
import yaml

from cdpr_gym.cli import main
from cdpr_gym.config import SIDES, shipped
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.master.dynamixel.hand import DynamixelError, DynamixelFault
from cdpr_gym.master.dynamixel.master import DynamixelOpener
from cdpr_gym.processes import portable_exception, restore_exception
from cdpr_gym.teleop.cycle import make_controller
from cdpr_gym.teleop.loop import MasterLoopFault
from cdpr_gym.teleop.runner import ProcessRunner, make_runner
from cdpr_gym.testbench.emulator import EmulatorProcess
from cdpr_gym.testbench.hil_bench import hil_runner
from cdpr_gym.testbench.rig import HilRig

BASE = yaml.safe_load(shipped("dynamixel.yaml").read_text())
ONE_HAND = [{"id": i, "model": 1190} for i in range(1, 9)] + [{"id": i, "model": 1230} for i in range(9, 14)]
DRIVER_THREADS = ("dxl-right", "dxl-watchdog", "master-loop")


def config(**overrides) -> DynamixelConfig:
    """The shipped driver config with a packet timeout and a loop that tolerate a loaded CPU."""
    data = copy.deepcopy(BASE)
    data.update({"latency_timer_ms": 3, "loop_rate_hz": 200, "loop_max_misses": 1000, **overrides})
    return DynamixelConfig.from_dict(data)


def motors(emu) -> dict[int, dict]:
    return {int(k): v for k, v in emu.control("state")["motors"].items()}


def no_loop_left_behind(runner) -> None:
    assert not runner.loop.proc.is_alive() and runner.loop.proc.exitcode == 0
    assert runner.loop.proc not in mp.active_children()
    assert not [t.name for t in threading.enumerate() if t.name.startswith(DRIVER_THREADS)]


def test_the_loop_process_runs_the_core_and_publishes_actions_channels_and_stats():
    with HilRig(config=config(loop_nice=2), time_scale=0.1) as rig:
        runner = hil_runner(rig, env_dt=0.05, loop="process")
        try:
            assert isinstance(runner, ProcessRunner) and runner.loop.period == pytest.approx(1 / 200)
            assert not runner.loop.running  # the device is open there; the first act() starts the loop
            a = runner.act()
            assert a.shape == (16,) and a.dtype == np.float32 and np.all(np.isfinite(a))
            assert runner.loop.running
            out, (rl, rr) = runner.output, runner.readings
            assert out.action.shape == (16,) and out.left.tensions.shape == (8,) and out.right.pose.shape == (6,)
            assert out.left.geometry is runner.controller.left.geometry
            assert rl.spool_counts.dtype == np.int64 and rr.gimbal.shape == (5,) and rl.ok
            assert set(rl.buttons) == {"clutch", "keep", "rerecord", "discard", "stop"}
            # the cables hold the core's tensions, written by the loop process
            assert np.all(out.left.tensions > 0)
            assert abs(int(motors(rig.emulators["left"])[1]["goal_current"])) > 0
            before = runner.loop.cycles
            time.sleep(0.3)  # the env side is busy: the loop keeps reading and writing on its own
            assert runner.loop.cycles > before + 5
            runner.act()
            stats = runner.loop.stats()
            assert stats["cycles"] >= before + 5 and stats["period_ms"]["p50"] > 0 and stats["rate_hz"]["p50"] > 0
            assert stats["period_s"] == pytest.approx(1 / 200)
            assert stats["nice"] == min(19, os.getpriority(os.PRIO_PROCESS, 0) + 2)  # the config's loop_nice
            target = runner.act()
            runner.reset(target)  # synchronous: the loop process reset its controller and aligned it to target
            assert runner.output is None
            np.testing.assert_allclose(runner.act(), target, atol=1e-3)
            runner.feedback({"contact_force": np.zeros(2)})  # grip feedback currents go over the pipe
            runner.act()
        finally:
            runner.close()
        no_loop_left_behind(runner)
        for side in SIDES:
            assert all(m["torque_enable"] == 0 for m in motors(rig.emulators[side]).values())
        assert runner.loop.stats()["cycles"] > 0  # the statistics outlive the process


def test_a_bus_pulled_under_the_loop_process_is_the_named_fault_and_everything_ends():
    with EmulatorProcess({"motors": ONE_HAND}) as left, EmulatorProcess({"motors": ONE_HAND}) as right:
        cfg = config(safe_state="pretension", pretension=1.0, loop_rate_hz=100).with_ports(left=left.port,
                                                                                            right=right.port)
        geometries = tuple(cfg.hands[s].load_geometry() for s in SIDES)
        runner = make_runner(DynamixelOpener(cfg), make_controller(geometries, np.zeros(16)), env_dt=0.02,
                            loop="process")
        try:
            runner.act()
            assert runner.loop.running and runner.loop.fault is None
            t_kill = time.perf_counter()
            left.proc.kill()  # the bus is gone mid-loop
            with pytest.raises(DynamixelFault, match=r"^left hand: bus lost") as caught:
                while time.perf_counter() - t_kill < 10.0:
                    runner.act()
            detected = time.perf_counter() - t_kill
            assert detected < 2.0  # measured by `cdpr bench hil` (target 50 ms); loose here on a loaded machine
            assert caught.value.missing == list(range(1, 14))  # the fault's attributes came across too
            assert not runner.loop.running
            with pytest.raises(DynamixelFault, match="left hand"):
                runner.loop.check()
            state = motors(right)  # the other hand is in its safe state
            safe_ma = 1.0 * 0.0085 / 0.146 * 1000
            assert [abs(state[i]["goal_current"]) for i in range(1, 9)] == pytest.approx([safe_ma] * 8, abs=1)
            assert all(state[i]["goal_current"] == 0 for i in range(9, 14))
        finally:
            runner.close()  # quiet: the lost bus's fault is already raised
        no_loop_left_behind(runner)
        assert all(m["torque_enable"] == 0 for m in motors(right).values())


def test_a_port_that_does_not_open_is_the_drivers_error_and_no_process_stays():
    cfg = config().with_ports(left="/dev/does-not-exist-left", right="/dev/does-not-exist-right")
    geometries = tuple(cfg.hands[s].load_geometry() for s in SIDES)
    before = set(mp.active_children())
    with pytest.raises(DynamixelError, match=r"^left: cannot open /dev/does-not-exist-left"):
        make_runner(DynamixelOpener(cfg), make_controller(geometries, np.zeros(16)), loop="process")
    assert set(mp.active_children()) <= before


def test_a_loop_process_takes_an_opener_and_a_known_mode():
    with pytest.raises(ValidationError, match="loop: expected one of thread, process"):
        make_runner(object(), None, loop="fiber")
    with pytest.raises(ValidationError, match=r"master: loop='process' takes an opener"):
        make_runner(object(), None, loop="process")


def test_faults_cross_the_process_boundary_as_themselves():
    fault = DynamixelFault("left hand: bus lost on /dev/pts/9", missing=[1, 2], hardware_errors={3: ["overload"]})
    back = restore_exception(portable_exception(fault))
    assert type(back) is DynamixelFault and str(back) == str(fault)
    assert back.missing == [1, 2] and back.hardware_errors == {3: ["overload"]}
    loop_fault = restore_exception(portable_exception(MasterLoopFault("master loop: 25 missed deadlines", cause=fault)))
    assert type(loop_fault) is MasterLoopFault and type(loop_fault.cause) is DynamixelFault


def test_record_master_loop_is_for_the_real_master(capsys, tmp_path):
    assert main(["record", "--task", "pick_place", "--root", str(tmp_path / "ds"), "--master-loop", "process"]) == 2
    assert "master_loop: the real master's loop (--master dynamixel)" in capsys.readouterr().err


def test_loop_mode_is_a_validated_driver_config_field():
    assert DynamixelConfig.default().loop_mode in ("thread", "process")
    data = copy.deepcopy(BASE)
    data["loop_mode"] = "fiber"
    with pytest.raises(Exception, match=r"dynamixel.loop_mode: expected one of thread, process, got 'fiber'"):
        DynamixelConfig.from_dict(data)
