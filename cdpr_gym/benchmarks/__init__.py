"""Every benchmark, one module per layer, behind one registry: `cdpr bench NAME [--json PATH]`.

Each entry names a function ("module:function") called with no arguments; it returns its cases
[{"case", "ours", "anchor", "unit", "ratio", ...}] (ratio > 1: ours better than the anchor), or a report dict
holding them under "cases". Modules are imported only when their benchmark runs.
"""

from __future__ import annotations

import importlib

__all__ = ["BENCHMARKS", "run"]

# name -> ("module:function", one-line help)
BENCHMARKS: dict[str, tuple[str, str]] = {
    "core": ("cdpr_gym.benchmarks.core:run", "FK, tension distribution, master cycle vs scipy and the targets"),
    "env": ("cdpr_gym.benchmarks.env:run", "follower env steps/s vs gym-aloha (camera) and 1000 steps/s (state)"),
    "master": ("cdpr_gym.benchmarks.master:run", "teleop loop with the sim master, real-time factor vs the 5x target"),
    "record": ("cdpr_gym.benchmarks.record:run", "recorder overhead, waits and fps vs lerobot's own recording path"),
    "followers": ("cdpr_gym.benchmarks.followers:run", "standard followers: mink IK ms per step vs the seed's DLS and "
                  "the 1 ms target, tracking error, env steps/s"),
    "lerobot_ee": ("cdpr_gym.benchmarks.lerobot_ee:run", "SO-100 pair: tracking error through our mink IK vs lerobot's "
                   "RobotKinematics (placo) end-effector path, same targets"),
    "hw": ("cdpr_gym.benchmarks.hw:run_bench", "Dynamixel driver cycle on an emulator (options: `cdpr hw bench`)"),
    "hil": ("cdpr_gym.benchmarks.hw:run_hil", "master loop (thread and own process) over the driver against the HIL "
            "rig in its own process at real time, recording against it, bus-disconnect fault latency, vs the "
            "issue-11 targets"),
    "view": ("cdpr_gym.benchmarks.view:run", "the operator's MuJoCo view beside two CPU hogs: first frame, longest "
             "gap, frames/s, env steps/s with vs without it"),
}


def run(name: str, **options) -> list[dict] | dict:
    """Run one registered benchmark (options: its keyword arguments, e.g. record's scaling=True): its cases, or
    its report holding them under "cases"."""
    module, function = BENCHMARKS[name][0].split(":")
    return getattr(importlib.import_module(module), function)(**options)
