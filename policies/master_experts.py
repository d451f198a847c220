"""Scripted experts run through the simulated master: each task's expert drives the teleop rig
(cdpr_gym.teleop.scripted: scripted operator on the SimMaster handles → shared core loop → follower), and its
success rate and the platforms' tilt are counted over seeds."""

from __future__ import annotations

import collections

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode

__all__ = ["run_through_master", "tilt_stats", "loop_options", "shipped_geometries"]


def tilt_stats(tilts_rad: np.ndarray) -> dict:
    """{"platform_tilt_deg": {p50, p98, max}, "tilt_below_15_fraction"} over tilt samples (rad)."""
    deg = np.degrees(np.asarray(tilts_rad, dtype=float).ravel())
    if deg.size == 0:
        return {"platform_tilt_deg": None, "tilt_below_15_fraction": None}
    p50, p98 = np.percentile(deg, [50, 98])
    return {
        "platform_tilt_deg": {k: round(float(v), 3) for k, v in (("p50", p50), ("p98", p98), ("max", deg.max()))},
        "tilt_below_15_fraction": round(float(np.mean(deg < 15.0)), 5),
    }


def run_through_master(task: str, episodes: int = 50, seed: int = 0, progress=None, **rig_kwargs) -> dict:
    """Run the task's scripted expert through the simulated master for seeds seed .. seed+episodes−1.

    Returns {"task", "episodes", "successes", "success_rate", "clutches", "per_episode", "platform_tilt_deg",
    "tilt_below_15_fraction"} (clutches: re-centrings in all episodes; per_episode: success of each seed; tilt:
    both platforms' rotation angle at every core cycle of every episode). progress(ep, success) is called after
    each episode. rig_kwargs go to ScriptedTeleop (control_every, delay, jitter, controller, SimMaster options such as
    loop_latency).
    """
    import gymnasium as gym

    from cdpr_gym.registration import resolve_task, task_name
    from policies.experts import make_expert

    env = gym.make(resolve_task(task), obs_type="state")
    base = env.unwrapped
    expert = make_expert(task, control_dt=base.control_dt)
    rig = ScriptedTeleop(base, seed=seed, **rig_kwargs)
    tilts: list[float] = []
    rig.monitors.append(lambda master: tilts.extend(master.tilt(s) for s in SIDES))
    per_episode: list[bool] = []
    clutches = 0
    try:
        for ep in range(episodes):
            (_, info), = collections.deque(teleop_episode(env, expert, rig, seed + ep), maxlen=1)
            success = bool(info["is_success"])
            per_episode.append(success)
            clutches += rig.operator.clutches
            if progress is not None:
                progress(ep, success)
    finally:
        env.close()
    successes = int(sum(per_episode))
    return {
        "task": task_name(task),
        "episodes": episodes,
        "successes": successes,
        "success_rate": successes / episodes if episodes else 0.0,
        "clutches": clutches,
        "per_episode": per_episode,
        **tilt_stats(np.array(tilts) if tilts else np.zeros(0)),
    }


def loop_options(loop_rate: float | None, loop_latency: float = 0.0, timestep: float = 1e-3) -> dict:
    """ScriptedTeleop options for a core loop rate (Hz; None = the rig's default) and a reading → tension latency (s;
    SimMaster validates it)."""
    from cdpr_gym.master.sim.device import cycle_substeps

    out: dict = {"loop_latency": loop_latency}
    if loop_rate is not None:
        out["control_every"] = cycle_substeps(loop_rate, timestep)
    return out


def shipped_geometries(variant: str) -> tuple:
    """(left, right) CdprGeometry of a shipped geometry variant: cdpr_<side>_<variant>.yaml."""
    from cdpr_gym.config import geometry_variant
    from cdpr_gym.core.geometry import CdprGeometry

    return tuple(CdprGeometry.from_yaml(p) for p in geometry_variant(variant))
