"""Faults end safe, against the emulator through the real dynamixel-sdk on a pty: a bus lost mid-loop, close()
under packet loss, position goals outside the joint ranges, and a missing port on `cdpr record`."""

import copy
import threading
import time

import numpy as np
import pytest
import yaml

from cdpr_gym.cli import main
from cdpr_gym.config import shipped
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.master.dynamixel.hand import DynamixelFault, DynamixelHand
from cdpr_gym.master.dynamixel.master import DynamixelMaster
from cdpr_gym.teleop.loop import MasterLoop
from cdpr_gym.testbench.emulator import EmulatorProcess

BASE = yaml.safe_load(shipped("dynamixel.yaml").read_text())
ONE_HAND = [{"id": i, "model": 1190} for i in range(1, 9)] + [{"id": i, "model": 1230} for i in range(9, 14)]
DRIVER_THREADS = ("dxl-right", "dxl-watchdog", "master-loop")


def config(left: str, right: str | None = None, **overrides) -> DynamixelConfig:
    data = copy.deepcopy(BASE)
    data.update({"latency_timer_ms": 3, **overrides})
    data["hands"]["left"]["port"], data["hands"]["right"]["port"] = left, right or left
    return DynamixelConfig.from_dict(data)


def motors(emu) -> dict[int, dict]:
    return {int(k): v for k, v in emu.control("state")["motors"].items()}


def driver_threads() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith(DRIVER_THREADS)]


def test_bus_disconnect_is_a_fault_naming_the_hand_and_the_other_hand_goes_safe():
    with EmulatorProcess({"motors": ONE_HAND}) as left, EmulatorProcess({"motors": ONE_HAND}) as right:
        master = DynamixelMaster(config(left.port, right.port, safe_state="pretension", pretension=1.0))
        cmd = HandCommand(tensions=np.full(8, 4.0))
        loop = MasterLoop(lambda t: (master.read(), master.write(cmd, cmd)), master, period=0.005,
                          max_misses=1000)
        try:
            loop.start()
            time.sleep(0.2)
            assert loop.fault is None and loop.cycles > 0
            ma_run = abs(motors(right)[1]["goal_current"])
            t_kill = time.perf_counter()
            left.proc.kill()  # the bus is gone mid-loop
            while loop.fault is None and time.perf_counter() - t_kill < 5.0:
                time.sleep(0.001)
            detected = time.perf_counter() - t_kill
            assert isinstance(loop.fault, DynamixelFault), loop.fault
            assert str(loop.fault).startswith("left hand: bus lost"), loop.fault
            assert detected < 0.5  # measured by `cdpr bench hil` (target 50 ms); loose here on a loaded machine
            with pytest.raises(DynamixelFault, match="left hand"):
                loop.check()
            state = motors(right)
            safe_ma = 1.0 * 0.0085 / 0.146 * 1000
            assert [abs(state[i]["goal_current"]) for i in range(1, 9)] == pytest.approx([safe_ma] * 8, abs=1)
            assert ma_run > safe_ma + 50  # it really left the running tensions
            assert all(state[i]["goal_current"] == 0 for i in range(9, 14))
        finally:
            loop.stop()
            master.close()  # quiet: the lost bus's fault is already raised
        assert not driver_threads()
        assert all(m["torque_enable"] == 0 for m in motors(right).values())


def test_close_ends_with_every_motor_torque_off_under_packet_loss():
    with EmulatorProcess({"motors": ONE_HAND, "faults": {"drop_rate": 0.05}, "seed": 5}) as emu:
        for _ in range(8):
            cfg = config(emu.port, safe_state="zero")
            hand = DynamixelHand(cfg.hands["left"], cfg)
            try:
                hand.start()
            except Exception:  # start-up may lose a read-back under 5 % loss: close() must still switch off
                pass
            hand.close()
            state = motors(emu)
            assert all(m["torque_enable"] == 0 for m in state.values()), state
        assert emu.control("state")["stats"]["dropped"] > 0


@pytest.mark.parametrize("goal,match", [
    ([100.0, 0, 0, 0.2, 0], r"left gimbal roll: position goal 100.0 rad outside its range \[-1.4, 1.4\]"),
    ([0, float("nan"), 0, 0.2, 0], r"left gimbal pitch: position goal nan"),
    ([0, 0, 0, float("inf"), 0], r"left gimbal trigger: position goal inf"),
    ([0, 0, 0, 0.2], r"gimbal_goal: expected \(5,\)"),
])
def test_gimbal_position_goals_outside_the_ranges_are_refused_before_any_write(goal, match):
    with EmulatorProcess({"motors": ONE_HAND}) as emu:
        cfg = config(emu.port, safe_state="zero")
        hand = DynamixelHand(cfg.hands["left"], cfg)
        hand.start()
        try:
            emu.control("log", clear=True)
            sync_writes = emu.control("state")["stats"]["sync_writes"]
            with pytest.raises(ValidationError, match=match):
                hand.write(HandCommand(np.zeros(8), gimbal_mode="position", gimbal_goal=np.array(goal)))
            assert hand.gimbal_mode == "current" and hand.counters["mode_switches"] == 0
            assert emu.control("log")["log"] == []  # no mode switch, no write
            state = emu.control("state")
            # what reached the bus since is the host watchdog's safe state (zero), never the refused goals
            assert state["stats"]["sync_writes"] >= sync_writes
            assert all(state["motors"][str(i)]["operating_mode"] == 0 for i in range(9, 14))
            assert all(state["motors"][str(i)]["goal_current"] == 0 for i in range(1, 14))
        finally:
            hand.close()


def test_record_on_a_missing_port_is_one_line(capsys, tmp_path):
    code = main(["record", "--task", "pick_place", "--master", "dynamixel", "--operator", "keyboard",
                 "--root", str(tmp_path / "ds"), "--episodes", "1", "--port", "/dev/nope-left,/dev/nope-right"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and "Warning" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("cdpr record:")]
    assert errors == ["cdpr record: left: cannot open /dev/nope-left: [Errno 2] could not open port /dev/nope-left: "
                      "[Errno 2] No such file or directory: '/dev/nope-left'"], err
    assert not driver_threads()
