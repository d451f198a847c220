"""Scripted experts run through the simulated master: each task's expert drives the teleop rig
(cdpr_gym.master.teleop: scripted operator on the SimMaster handles → shared core loop → follower), and its
success rate is counted over seeds."""

from __future__ import annotations

import collections

from cdpr_gym.master.teleop import MasterRig, teleop_episode

__all__ = ["run_through_master"]


def run_through_master(task: str, episodes: int = 50, seed: int = 0, progress=None, **rig_kwargs) -> dict:
    """Run the task's scripted expert through the simulated master for seeds seed .. seed+episodes−1.

    Returns {"task", "episodes", "successes", "success_rate", "clutches", "per_episode"} (clutches: re-centrings
    in all episodes; per_episode: success of each seed). progress(ep, success) is called after each episode.
    rig_kwargs go to MasterRig (control_every, delay, jitter, SimMaster options).
    """
    import gymnasium as gym

    from cdpr_gym.envs import resolve_task, task_name
    from policies.experts import make_expert

    env = gym.make(resolve_task(task), obs_type="state")
    base = env.unwrapped
    expert = make_expert(task, control_dt=base.control_dt)
    rig = MasterRig(base, seed=seed, **rig_kwargs)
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
    }
