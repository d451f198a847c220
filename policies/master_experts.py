"""Scripted experts run through the simulated master: each task's expert drives the teleop scripted
(cdpr_gym.teleop.scripted: scripted operator on the SimMaster handles → shared core loop → follower), and its
success rate and the platforms' tilt are counted over seeds."""

from __future__ import annotations

import collections

import numpy as np

from cdpr_gym.config import SIDES
from cdpr_gym.teleop.scripted import ScriptedTeleop, teleop_episode

__all__ = ["run_through_master", "tilt_stats", "loop_options", "master_setup", "expert_report"]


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


def run_through_master(task: str, episodes: int = 50, seed: int = 0, progress=None, follower: str = "seed",
                       **scripted_kwargs) -> dict:
    """Run the task's scripted expert through the simulated master for seeds seed .. seed+episodes−1.

    Returns {"task", "episodes", "successes", "success_rate", "clutches", "per_episode", "platform_tilt_deg",
    "tilt_below_15_fraction"} (clutches: re-centrings in all episodes; per_episode: success of each seed; tilt:
    both platforms' rotation angle at every core cycle of every episode). progress(ep, success) is called after
    each episode. scripted_kwargs go to ScriptedTeleop (control_every, delay, jitter, controller, SimMaster options
    such as loop_latency).
    """
    import gymnasium as gym

    from cdpr_gym.registration import resolve_task, task_name
    from policies.experts import make_expert

    env = gym.make(resolve_task(task), obs_type="state", follower=follower)
    base = env.unwrapped
    expert = make_expert(task, control_dt=base.control_dt)
    scripted = ScriptedTeleop(base, seed=seed, **scripted_kwargs)
    tilts: list[float] = []
    scripted.monitors.append(lambda master: tilts.extend(master.tilt(s) for s in SIDES))
    per_episode: list[bool] = []
    clutches = 0
    try:
        for ep in range(episodes):
            (_, info), = collections.deque(teleop_episode(env, expert, scripted, seed + ep), maxlen=1)
            success = bool(info["is_success"])
            per_episode.append(success)
            clutches += scripted.operator.clutches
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


def master_setup(loop_rate: float | None = None, loop_latency: float = 0.0, orientation_hold: str | None = None,
                 tension_mode: str | None = None, geometry: str | None = None) -> tuple[dict, dict]:
    """The sim master's ScriptedTeleop options for these settings and what the report says of them (geometry,
    loop rate, latency, tension mode, hold), each validated (a ValidationError / ConfigError naming it)."""
    from cdpr_gym.core.controller import FROM_GEOMETRY, control_mode
    from cdpr_gym.core.geometry import CdprGeometry
    from cdpr_gym.teleop.cycle import CORE_RATE_HZ

    scripted = loop_options(loop_rate, loop_latency)
    if geometry:
        scripted["geometries"] = CdprGeometry.variant(geometry)
    g = scripted["geometries"][0] if geometry else CdprGeometry.default("left")
    mode, hold = control_mode(g, tension_mode or {"on": "measured", "off": "nominal"}.get(orientation_hold),
                              {"on": "on", "off": None}.get(orientation_hold, FROM_GEOMETRY))
    scripted["controller"] = {"tension_mode": mode, "orientation_hold": hold}
    return scripted, {"geometry": geometry or "default", "loop_rate_hz": loop_rate or CORE_RATE_HZ,
                      "loop_latency_s": loop_latency, "tension_mode": mode, "orientation_hold": "on" if hold else "off"}


def expert_report(task: str, episodes: int, seed: int = 0, direct: bool = False, loop_rate: float | None = None,
                  loop_latency: float = 0.0, orientation_hold: str | None = None, tension_mode: str | None = None,
                  geometry: str | None = None, progress=None, follower: str = "seed") -> dict:
    """A task's scripted expert over seeds seed .. seed+episodes−1, fed straight to the env (direct) or through
    the simulated master: {task, follower, episodes, successes, success_rate} and, through the master, the settings
    of master_setup and the platforms' tilt over every core cycle. orientation_hold: "on" (asks for the measured
    mode), "off" (the nominal one) or None (the geometry's own); geometry: a shipped variant name (default: the
    default layout); follower: the env's arms (cdpr_gym.follower.standard.FOLLOWERS)."""
    from policies.experts import run_direct

    master: dict = {}
    if direct:
        results = run_direct(task, episodes, seed, progress, follower)
    else:
        scripted, master = master_setup(loop_rate, loop_latency, orientation_hold, tension_mode, geometry)
        out = run_through_master(task, episodes, seed, progress=progress, follower=follower, **scripted)
        results = out["per_episode"]
        master = {**master, "platform_tilt_deg": out["platform_tilt_deg"],
                  "tilt_below_15_fraction": out["tilt_below_15_fraction"]}
    successes = int(sum(bool(r) for r in results))
    return {"task": task, "follower": follower, "episodes": len(results), "successes": successes,
            "success_rate": successes / len(results),
            **master}
