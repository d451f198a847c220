"""Measurements of the real driver and the master loop against the HIL rig (`cdpr hw hil --seconds`, `cdpr bench
hil`): the loop's rate, its FK error against the rig's truth, the platforms' tilt, the deadline statistics.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.errors import ValidationError
from cdpr_gym.master.device import HandCommand
from cdpr_gym.master.dynamixel.master import DynamixelMaster, DynamixelOpener
from cdpr_gym.teleop.cycle import make_controller
from cdpr_gym.teleop.loop import CycleTrace
from cdpr_gym.teleop.runner import make_runner
from cdpr_gym.testbench.rig import HilRig
from cdpr_gym.testbench.rig_process import RigProcess

__all__ = ["hil_runner", "track", "hil_bench"]


def hil_runner(rig: HilRig, follower_home: np.ndarray | None = None, **runner_kwargs) -> make_runner:
    """A make_runner whose core loop reads the rig through the real driver (DynamixelMaster on its ptys; with
    loop="process" a DynamixelOpener: the driver opens in the loop process); follower_home (16,) defaults to
    zeros; runner_kwargs go to make_runner. close() it when done."""
    home = np.zeros(16) if follower_home is None else follower_home
    controller = make_controller((rig.geometry["left"], rig.geometry["right"]), home)
    opener = DynamixelOpener(rig.config)
    return make_runner(opener if runner_kwargs.get("loop") == "process" else opener(), controller, **runner_kwargs)


def _measurement(rig, trace: dict, wall: float) -> dict:
    """track's / hil_bench's figures from a CycleTrace's arrays over `wall` s."""
    ev, sm = rig.evaluate(trace), rig.summary()
    cycles = len(trace["t"])
    result = {"cycles": cycles, "wall_s": wall, "rate_hz": cycles / wall, "sim_s": sm["sim_s"],
              "real_time_factor": sm["real_time_factor"], "skipped_steps": sm["skipped_steps"],
              "unmatched": ev["unmatched"]}
    for side in SIDES:
        e, lag = ev[side]["errors"], ev[side]["lag"]
        result[side] = {"rate_hz": cycles / wall,
                        "error_max_m": float(e.max()) if len(e) else math.inf,
                        "error_p99_m": float(np.percentile(e, 99)) if len(e) else math.inf,
                        "lag_error_max_m": float(lag.max()) if len(lag) else math.inf,
                        "tilt_max_deg": sm[side]["tilt_max_deg"], "travel_m": ev[side]["travel"],
                        "gimbal": sm[side]["gimbal"]}
    return result


def track(rig: HilRig, master: DynamixelMaster, controller, until: float, timeout: float = 60.0) -> dict:
    """Run the core loop (controller: a DualController) over the driver in the caller's thread until the sim time
    reaches `until` s (or `timeout` wall s) and measure it: cycles, wall_s, rate_hz (cycles per wall s), sim_s,
    real_time_factor, skipped_steps, unmatched (readings whose sample instant left the plants' memory) and per
    side: rate_hz, error_max_m, error_p99_m (FK position vs the true handle position at the reading's sample
    instant), lag_error_max_m (vs the true position once the cycle is done: adds the loop's latency),
    tilt_max_deg (the platform's largest true rotation), travel_m (farthest true distance from home), last (the
    last HandReading), gimbal (true joint angles at the end)."""
    trace = CycleTrace()
    t0 = time.perf_counter()
    while rig.sim_time() < until and time.perf_counter() - t0 < timeout:
        readings = master.read()
        out = controller.cycle(readings)
        master.write(HandCommand(out.left.tensions), HandCommand(out.right.tensions))
        trace.add(time.perf_counter(), readings, out)
    result = _measurement(rig, trace.arrays(), time.perf_counter() - t0)
    for side, reading in zip(SIDES, master.read(), strict=True):
        result[side]["last"] = reading
    return result


def hil_bench(rig: HilRig | RigProcess, seconds: float, timeout: float | None = None, loop: str = "thread",
              tension_mode: str | None = None) -> dict:
    """The master loop (make_runner's, on a thread of this process or in a loop process: `loop`) over the real
    driver at the config's loop_rate_hz against the rig (a HilRig in this process, or a RigProcess) for
    `seconds` of simulated time (or `timeout` wall s, default 3 × seconds / time_scale + 10); tension_mode: the
    core's (default: the geometry's; 'nominal': the passive mode, no orientation hold). `track`'s measurement
    (JSON-safe: without the gimbal angles) with the rig's time_scale, where the rig and the loop ran, the loop's
    deadline statistics (`loop`), its fault if it stopped on one, and the load average (os.getloadavg) before and
    after."""
    if not seconds > 0:
        raise ValidationError(f"seconds: simulated seconds must be > 0, got {seconds}")
    load_before = list(os.getloadavg())
    timeout = 3 * seconds / rig.time_scale + 10 if timeout is None else timeout
    controller = make_controller((rig.geometry["left"], rig.geometry["right"]), np.zeros(16),
                                 tension_mode=tension_mode)
    tension_mode = controller.left.tension_mode
    opener = DynamixelOpener(rig.config)
    runner = make_runner(opener if loop == "process" else opener(), controller, loop=loop, trace=True)
    fault = None
    try:
        until = rig.sim_time() + seconds
        t0 = time.perf_counter()
        runner.loop.start()
        while rig.sim_time() < until and time.perf_counter() - t0 < timeout and runner.loop.running:
            time.sleep(0.01)
        wall = time.perf_counter() - t0
        try:
            runner.loop.check()
        except Exception as exc:  # the loop's fault is the measurement
            fault = exc
    finally:
        runner.close()
    result = _measurement(rig, runner.trace.arrays(), wall)
    for side in SIDES:
        del result[side]["gimbal"]
    return {"time_scale": rig.time_scale, "rig": "process" if isinstance(rig, RigProcess) else "inline",
            "loop_mode": loop, "tension_mode": tension_mode, **result, "loop": runner.loop.stats(),
            "fault": None if fault is None else str(fault), "load_avg": list(os.getloadavg()),
            "load_avg_before": load_before}
