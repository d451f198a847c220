"""The real master's loop on its own thread: deadline accounting, the fault after missed deadlines in a row, and
make_runner running it between env steps against the HIL buses (real dynamixel-sdk over the ptys)."""

import copy
import threading
import time

import numpy as np
import pytest
import yaml

from cdpr_gym.config import shipped
from cdpr_gym.errors import DeviceError
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.teleop.loop import MasterLoop, MasterLoopFault
from cdpr_gym.testbench.hil_bench import hil_runner
from cdpr_gym.testbench.rig import HilRig

BASE = yaml.safe_load(shipped("dynamixel.yaml").read_text())


class Device:
    """Counts the loop's calls of safe()."""

    def __init__(self):
        self.safe_calls = 0

    def safe(self):
        self.safe_calls += 1

    def close(self):
        pass


def _wait_stopped(loop: MasterLoop, timeout: float = 10.0) -> None:
    t_end = time.monotonic() + timeout
    while loop.running and time.monotonic() < t_end:
        time.sleep(0.01)
    assert not loop.running


def test_missed_deadlines_in_a_row_fault_to_the_safe_state():
    device = Device()
    # a stalled cycle: 8 ms without a write at a 1 ms period is 7 whole periods missed
    loop = MasterLoop(lambda t: time.sleep(0.008), device, period=0.001, max_misses=5, warmup=0)
    loop.start()
    _wait_stopped(loop)
    assert isinstance(loop.fault, MasterLoopFault) and "missed deadlines in a row" in str(loop.fault)
    assert device.safe_calls == 1
    assert loop.cycles == 1 and loop.max_misses_in_row >= 5
    with pytest.raises(MasterLoopFault):
        loop.check()
    loop.stop()


def test_a_loop_a_little_slower_than_its_period_keeps_running():
    calls = []
    done = threading.Event()

    def cycle(t):
        calls.append(t)
        time.sleep(0.013)  # 1.3 periods: every cycle overruns, but the cables are written every 13 ms
        if len(calls) == 20:
            done.set()

    device = Device()
    loop = MasterLoop(cycle, device, period=0.01, max_misses=3, warmup=0)
    loop.start()
    assert done.wait(10.0)
    loop.stop()
    assert loop.fault is None and device.safe_calls == 0
    assert loop.overruns >= 19


def test_deadline_accounting_counts_overruns_and_periods():
    calls = []
    done = threading.Event()

    def cycle(t):
        calls.append(t)
        if len(calls) % 2 == 0 and len(calls) <= 10:
            time.sleep(0.3)  # every other cycle overruns the 200 ms period; the next one catches up
        if len(calls) == 10:
            done.set()

    device = Device()
    # a period of 200 ms: the cycles that do not sleep keep it even when a loaded CPU (a load of 4 and more on 2
    # cores) delays a thread by tens of ms, so only the sleeping ones overrun
    loop = MasterLoop(cycle, device, period=0.2, max_misses=2, warmup=0)
    loop.start()
    assert done.wait(10.0)
    loop.stop()
    assert loop.fault is None and device.safe_calls == 0
    assert loop.overruns == 5 and loop.max_misses_in_row == 1
    stats = loop.stats()
    assert stats["cycles"] == len(calls) >= 10 and stats["overruns"] == 5
    assert stats["period_ms"]["p99"] >= 300.0  # an overrunning cycle's period is its own duration
    assert stats["rate_hz"]["p1"] == pytest.approx(1e3 / stats["period_ms"]["p99"])
    assert all(b > a for a, b in zip(calls, calls[1:], strict=False))  # t: s since the loop's start


def test_a_device_fault_stops_the_loop_safe_and_reaches_the_caller():
    device = Device()

    def cycle(t):
        raise DeviceError("left hand: bus lost")

    loop = MasterLoop(cycle, device, period=0.002)
    loop.start()
    _wait_stopped(loop)
    assert device.safe_calls == 1
    with pytest.raises(DeviceError, match="left hand: bus lost"):
        loop.check()


def test_agent_runs_the_real_master_loop_between_env_steps():
    data = copy.deepcopy(BASE)
    data.update(latency_timer_ms=3, loop_rate_hz=200, loop_max_misses=1000)
    with HilRig(config=DynamixelConfig.from_dict(data), time_scale=0.1) as rig:
        runner = hil_runner(rig, env_dt=0.05)
        try:
            assert runner.loop.period == pytest.approx(1 / 200)
            assert not runner.loop.running  # the first act() starts it
            a = runner.act()
            assert a.shape == (16,) and np.all(np.isfinite(a)) and runner.output is not None
            before = runner.loop.cycles
            time.sleep(0.3)  # the env side is busy: the loop keeps reading and writing on its own
            assert runner.loop.cycles > before + 5
            goal = abs(int(rig.emulators["left"].control("state")["motors"]["1"]["goal_current"]))
            assert goal > 0  # the cables hold the core's tensions
            runner.act()
            stats = runner.loop.stats()
            assert stats["cycles"] == runner.loop.cycles and stats["period_ms"]["p50"] > 0
        finally:
            runner.close()
        assert not runner.loop.running
        assert not [t.name for t in threading.enumerate() if t.name.startswith(("dxl-right", "dxl-watchdog",
                                                                                "master-loop"))]
        assert all(m["torque_enable"] == 0 for m in rig.emulators["right"].control("state")["motors"].values())
