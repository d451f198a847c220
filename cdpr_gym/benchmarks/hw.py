"""The Dynamixel driver's cycle benchmark, `cdpr hw bench`: one hand reads its state and writes goal currents.

Measured against a port (by default a freshly started emulator process on a pty): sustained cycle rate,
software cost per cycle (CPU time of the calling thread, which excludes waiting for bytes), the fast-sync-read
fallback, both hands through DynamixelMaster (emulators only), and lerobot's DynamixelMotorsBus reading the
same three registers on the same kind of emulator. Beside them: the wire-time budget at the bus baud rate
(computed from packet sizes; a pty has no wire time). Cases: {"case", "ours", "anchor", "unit", "ratio"},
ratio > 1 = better than the anchor.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np

from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel.config import DynamixelConfig
from cdpr_gym.master.dynamixel.hand import DynamixelHand
from cdpr_gym.master.dynamixel.master import DynamixelMaster
from cdpr_gym.master.dynamixel.protocol import SPOOL_MODEL
from cdpr_gym.testbench.emulator import EmulatorProcess

__all__ = ["wire_budget", "bench_hand", "bench_master", "bench_lerobot", "run_bench", "run_hil"]

TARGET_RATE_HZ = 300.0
TARGET_SOFTWARE_MS = 0.3


def wire_budget(n_motors: int, baudrate: int, data_len: int = 10) -> dict:
    """Bytes and ms on the wire per cycle (8N1: 10 bits per byte), without turnarounds or USB latency."""
    ms_per_byte = 10_000.0 / baudrate
    sync_read = (14 + n_motors) + n_motors * (11 + data_len)
    fast_read = (14 + n_motors) + 8 + n_motors * (data_len + 4)
    sync_write = 14 + n_motors * 3
    return {
        "baudrate": baudrate,
        "motors": n_motors,
        "sync_read_bytes": sync_read,
        "fast_sync_read_bytes": fast_read,
        "sync_write_bytes": sync_write,
        "cycle_ms_sync_read": (sync_read + sync_write) * ms_per_byte,
        "cycle_ms_fast_sync_read": (fast_read + sync_write) * ms_per_byte,
        "max_rate_hz_fast_sync_read": 1000.0 / ((fast_read + sync_write) * ms_per_byte),
    }


def bench_hand(port: str, config: DynamixelConfig, cycles: int, fast: str = "auto") -> dict:
    """Run `cycles` read+write cycles on the left hand's motors at `port`; timings per cycle."""
    cfg = dataclasses.replace(config.with_ports(left=port), fast_sync_read=fast)
    hand = DynamixelHand(cfg.hands["left"], cfg)
    hand.start()
    try:
        cmd = HandCommand(tensions=np.full(hand.n_spool, 2.0))
        for _ in range(50):  # warm up
            hand.read()
            hand.write(cmd)
        cpu, wall, read_ms = [], [], []
        t_start = time.perf_counter()
        for _ in range(cycles):
            c0, t0 = time.thread_time(), time.perf_counter()
            hand.read()
            t1 = time.perf_counter()
            hand.write(cmd)
            cpu.append((time.thread_time() - c0) * 1e3)
            wall.append((time.perf_counter() - t0) * 1e3)
            read_ms.append((t1 - t0) * 1e3)
        total = time.perf_counter() - t_start
        return {
            "fast_sync_read": hand.fast,
            "rate_hz": cycles / total,
            "software_ms_median": statistics.median(cpu),
            "software_ms_p99": float(np.percentile(cpu, 99)),
            "cycle_ms_median": statistics.median(wall),
            "cycle_ms_p99": float(np.percentile(wall, 99)),
            "read_ms_median": statistics.median(read_ms),
            "counters": dict(hand.counters),
        }
    finally:
        hand.close()


def bench_master(config: DynamixelConfig, cycles: int) -> dict:
    """Both hands through DynamixelMaster (buses in parallel), each on its own emulator process: cycles per s."""
    with EmulatorProcess() as left, EmulatorProcess() as right:
        master = DynamixelMaster(dataclasses.replace(config, calibration=None).with_ports(left=left.port,
                                                                                          right=right.port))
        try:
            cmd = HandCommand(tensions=np.full(len(config.hands["left"].spool_ids), 2.0))
            for _ in range(50):
                master.read()
                master.write(cmd, cmd)
            t0 = time.perf_counter()
            for _ in range(cycles):
                master.read()
                master.write(cmd, cmd)
            return {"rate_hz": cycles / (time.perf_counter() - t0)}
        finally:
            master.close()


def bench_lerobot(n_motors: int, cycles: int) -> dict:
    """lerobot's DynamixelMotorsBus: Present_Position, _Velocity, _Current by sync_read (one register each) on an
    emulator of `n_motors` XL330-M077 (lerobot has no XC330-M181 entry; same table layout).
    {"unavailable": why} when lerobot's motor bus cannot be imported."""
    with EmulatorProcess({"motors": [{"id": i, "model": SPOOL_MODEL} for i in range(1, n_motors + 1)]}) as emu:
        try:
            from lerobot.motors import Motor, MotorNormMode
            from lerobot.motors.dynamixel import DynamixelMotorsBus

            motors = {f"m{i}": Motor(i, "xl330-m077", MotorNormMode.RANGE_M100_100) for i in range(1, n_motors + 1)}
            bus = DynamixelMotorsBus(emu.port, motors)  # needs lerobot's optional deepdiff dependency
        except ImportError as exc:
            return {"unavailable": str(exc)}
        bus.connect()
        try:
            bus.set_baudrate(4_000_000)
            bus.configure_motors()  # Return_Delay_Time 0
            names = ("Present_Position", "Present_Velocity", "Present_Current")
            for _ in range(20):
                for name in names:
                    bus.sync_read(name, normalize=False)
            times = []
            for _ in range(cycles):
                t0 = time.perf_counter()
                for name in names:
                    bus.sync_read(name, normalize=False)
                times.append((time.perf_counter() - t0) * 1e3)
            return {"read_ms_median": statistics.median(times), "rate_hz": 1000.0 / statistics.mean(times)}
        finally:
            bus.disconnect(disable_torque=False)


def run_bench(port: str | None = None, cycles: int = 2000, config: DynamixelConfig | str | None = None,
              anchor: bool = True) -> dict:
    """The benchmark report: cases, wire budget, raw measurements. cycles: measured cycles, >= 1; config: the
    driver config or its YAML (default: the shipped one)."""
    if isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 1:
        raise ValidationError(f"cycles: must be an integer >= 1, got {cycles!r}")
    config = DynamixelConfig.load(config)
    n = len(config.hands["left"].ids)
    emu = EmulatorProcess() if port is None else None
    try:
        where = emu.port if emu is not None else port
        ours = bench_hand(where, config, cycles)
        fallback = bench_hand(where, config, max(200, cycles // 4), fast="off")
    finally:
        if emu is not None:
            emu.close()
    both = bench_master(config, max(200, cycles // 4)) if port is None else None
    wire = wire_budget(n, config.baudrate)
    cases = [
        {"case": "cycle_rate_one_hand", "ours": ours["rate_hz"], "anchor": TARGET_RATE_HZ, "unit": "Hz",
         "ratio": ours["rate_hz"] / TARGET_RATE_HZ},
        {"case": "software_cost_per_cycle", "ours": ours["software_ms_median"], "anchor": TARGET_SOFTWARE_MS,
         "unit": "ms", "ratio": TARGET_SOFTWARE_MS / ours["software_ms_median"]},
        {"case": "cycle_rate_sync_read_fallback", "ours": fallback["rate_hz"], "anchor": TARGET_RATE_HZ,
         "unit": "Hz", "ratio": fallback["rate_hz"] / TARGET_RATE_HZ},
        {"case": "wire_time_per_cycle_4mbps", "ours": wire["cycle_ms_fast_sync_read"],
         "anchor": 1000.0 / TARGET_RATE_HZ, "unit": "ms", "ratio": (1000.0 / TARGET_RATE_HZ) /
         wire["cycle_ms_fast_sync_read"]},
    ]
    if both is not None:
        cases.append({"case": "cycle_rate_per_hand_two_hands", "ours": both["rate_hz"], "anchor": TARGET_RATE_HZ,
                      "unit": "Hz", "ratio": both["rate_hz"] / TARGET_RATE_HZ})
    lerobot = bench_lerobot(n, max(100, cycles // 10)) if anchor else None
    if lerobot is not None and "unavailable" not in lerobot:
        cases.append({"case": "state_read_vs_lerobot_sync_read", "ours": ours["read_ms_median"],
                      "anchor": lerobot["read_ms_median"], "unit": "ms",
                      "ratio": lerobot["read_ms_median"] / ours["read_ms_median"]})
    return {
        "device": "emulator process on a pty (software cost only; no USB latency or wire time)" if emu is not None
        else f"port {port}",
        "cases": cases,
        "wire_budget": wire,
        "ours": ours,
        "sync_read_fallback": fallback,
        "two_hands": both,
        "lerobot": lerobot,
    }


def _hil_record(seconds: float, fps: int = 40, loop_rate: float = TARGET_RATE_HZ, loop: str | None = None,
                geometry: str | None = None, rig_nice: int = 0, loop_nice: int | None = None) -> dict:
    """`cdpr record --master dynamixel --operator keyboard --cameras head --fps 40 [--master-loop LOOP]` for
    `seconds` against the HIL rig served at real time by another process (`cdpr hw hil --serve [--geometry G]`,
    master loop at `loop_rate` Hz, on a thread of the recorder or in its own process: `loop`, default the driver
    config's; loop_nice: the loop process's niceness change; rig_nice: the rig's): the record summary with
    `load_avg` (after), or {"fault": message} when the master loop stopped on one. (40 fps: above the 29 fps
    target with margin; the recorder also takes the issue's 30 fps.)"""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from cdpr_gym.errors import DeviceError
    from recorder.session import RecordConfig, record

    with tempfile.TemporaryDirectory(prefix="cdpr-bench-hil-") as tmp:
        yaml_path = Path(tmp) / "hil.yaml"
        serve = subprocess.Popen([sys.executable, "-m", "cdpr_gym.cli", "hw", "hil", "--serve", "--write-config",
                                  str(yaml_path), "--loop-rate", str(loop_rate),
                                  "--rig-nice", str(rig_nice), *(("--geometry", geometry) if geometry else ())],
                                 stdout=subprocess.PIPE, text=True)
        try:
            for _ in range(2):
                serve.stdout.readline()  # 'left PTY', 'right PTY': the buses are up
            config = DynamixelConfig.from_yaml(yaml_path)
            if loop is not None:
                config = dataclasses.replace(config, loop_mode=loop)
            if loop_nice is not None:
                config = dataclasses.replace(config, loop_nice=loop_nice)
            cfg = RecordConfig(task="pick_place", root=Path(tmp) / "ds", episodes=1, master="dynamixel",
                               operator="keyboard", fps=fps, cameras=("head",), dynamixel_config=config,
                               max_steps=round(seconds * fps))
            try:
                return {**record(cfg), "loop_mode": config.loop_mode, "load_avg": list(os.getloadavg())}
            except DeviceError as exc:  # the master loop missed its deadlines: that is the measurement
                return {"fault": str(exc), "loop_mode": config.loop_mode, "load_avg": list(os.getloadavg())}
        finally:
            serve.terminate()
            serve.wait(timeout=10)


def _disconnect_to_fault_ms() -> float:
    """ms from killing one hand's emulator process to the master loop's DynamixelFault naming that hand."""
    from cdpr_gym.teleop.loop import MasterLoop

    with EmulatorProcess() as left, EmulatorProcess() as right:
        config = dataclasses.replace(DynamixelConfig.default(), latency_timer_ms=3.0)  # emulators on a loaded CPU
        master = DynamixelMaster(config.with_ports(left=left.port, right=right.port))
        cmd = HandCommand(tensions=np.full(8, 2.0))
        loop = MasterLoop(lambda t: (master.read(), master.write(cmd, cmd)), master, master.loop_period, 10**6)
        try:
            loop.start()
            time.sleep(0.3)
            t0 = time.perf_counter()
            left.proc.kill()
            while loop.fault is None and time.perf_counter() - t0 < 5.0:
                time.sleep(0.0005)
            return (time.perf_counter() - t0) * 1e3
        finally:
            loop.stop()
            master.close()


def _disconnect_to_fault_ms_process() -> float:
    """ms from killing the HIL rig's process (both buses gone) to the loop process's DynamixelFault reaching the
    env side (the loop at TARGET_RATE_HZ in its own process)."""
    from cdpr_gym.testbench.hil_bench import hil_runner
    from cdpr_gym.testbench.rig_process import RigProcess

    with RigProcess(time_scale=1.0, loop_rate=TARGET_RATE_HZ) as rig:
        runner = hil_runner(rig, loop="process")
        try:
            runner.loop.start()
            time.sleep(0.5)
            t0 = time.perf_counter()
            rig.proc.kill()
            while runner.loop.running and time.perf_counter() - t0 < 5.0:
                time.sleep(0.0005)
            return (time.perf_counter() - t0) * 1e3
        finally:
            runner.close()


def _record_without_master(seconds: float, fps: int = 40) -> dict:
    """The same recording with no master (`--master none`, the scripted expert): the render- and encode-bound fps
    of this machine, the ceiling of the recording cases."""
    import os
    import tempfile
    from pathlib import Path

    from policies.experts import make_expert
    from recorder.session import RecordConfig, record

    with tempfile.TemporaryDirectory(prefix="cdpr-bench-hil-") as tmp:
        s = record(RecordConfig(task="pick_place", root=Path(tmp) / "ds", episodes=1, master="none",
                                operator="scripted", fps=fps, cameras=("head",), max_steps=round(seconds * fps),
                                expert_factory=make_expert))
    return {**s, "load_avg": list(os.getloadavg())}


def run_hil(seconds: float = 5.0, rig_nice: int = 0, loop_nice: int = 0) -> dict:
    """`cdpr bench hil`: at time scale 1.0, with the HIL rig (buses + physics) in a process of its own, the master
    loop over the real driver on a thread of the measuring process and in a process of its own (per hand: rate,
    tracking p99, tilt vs the issue-11 targets); recording against the rig served by `cdpr hw hil --serve` with
    the loop on a thread of the recorder and in its own process (fps, dropped frames, loop p1 rate vs the targets)
    beside the same recording without a master (this machine's render-bound fps); the bus-disconnect fault
    latency (vs 50 ms) in both modes. Anchors are the targets; the 1-min load average is reported beside each
    figure (the rig, the recorder and anything else share the machine's cores). rig_nice, loop_nice: niceness
    changes of the rig and of the loop process (negative needs root)."""
    from cdpr_gym.testbench.hil_bench import hil_bench
    from cdpr_gym.testbench.rig_process import RigProcess

    cases, hil, rec = [], {}, {}
    for mode in ("thread", "process"):
        with RigProcess(nice=rig_nice, motion=0.05, time_scale=1.0, loop_rate=TARGET_RATE_HZ,
                        loop_nice=loop_nice) as rig:
            hil[mode] = h = hil_bench(rig, seconds, loop=mode)
        load = h["load_avg"][0]
        for side in ("left", "right"):
            hs = h[side]
            cases += [
                {"case": f"hil_{mode}_loop_rate_{side}", "ours": hs["rate_hz"], "anchor": TARGET_RATE_HZ,
                 "unit": "Hz", "ratio": hs["rate_hz"] / TARGET_RATE_HZ, "load_avg": load},
                {"case": f"hil_{mode}_error_p99_{side}", "ours": hs["error_p99_m"] * 1e3, "anchor": 1.0,
                 "unit": "mm", "ratio": 1.0 / max(hs["error_p99_m"] * 1e3, 1e-9), "load_avg": load},
                {"case": f"hil_{mode}_tilt_max_{side}", "ours": hs["tilt_max_deg"], "anchor": 15.0, "unit": "deg",
                 "ratio": 15.0 / max(hs["tilt_max_deg"], 1e-9), "load_avg": load},
            ]
    none = _record_without_master(seconds)
    cases.append({"case": "record_fps_without_master", "ours": none["loop_fps"], "anchor": 29.0, "unit": "fps",
                  "ratio": none["loop_fps"] / 29.0, "load_avg": none["load_avg"][0]})
    for mode in ("thread", "process"):
        rec[mode] = r = _hil_record(seconds, loop=mode, rig_nice=rig_nice, loop_nice=loop_nice)
        p1 = (r.get("master_rate_hz") or {}).get("p1", 0.0)
        fps, dropped, load = r.get("fps", 0.0), r.get("dropped_frames", -1), r["load_avg"][0]
        cases += [
            {"case": f"record_{mode}_fps_achieved", "ours": fps, "anchor": 29.0, "unit": "fps", "ratio": fps / 29.0,
             "load_avg": load},
            {"case": f"record_{mode}_dropped_frames", "ours": dropped, "anchor": 0, "unit": "frames",
             "ratio": 1.0 / (1 + dropped) if dropped >= 0 else 0.0, "load_avg": load},
            {"case": f"record_{mode}_master_rate_p1", "ours": p1, "anchor": TARGET_RATE_HZ, "unit": "Hz",
             "ratio": p1 / TARGET_RATE_HZ, "load_avg": load},
        ]
    for mode, measure in (("thread", _disconnect_to_fault_ms), ("process", _disconnect_to_fault_ms_process)):
        fault_ms = measure()
        cases.append({"case": f"disconnect_to_fault_{mode}", "ours": fault_ms, "anchor": 50.0, "unit": "ms",
                      "ratio": 50.0 / fault_ms})
    return {"device": "HIL rig (emulated buses + MuJoCo sim master, its own process) at time scale 1.0; anchors: "
            "the issue-11 targets", "cases": cases, "hil": hil, "record": rec, "record_without_master": none}
