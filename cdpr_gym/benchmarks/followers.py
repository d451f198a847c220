"""`cdpr bench followers`: per follower, the IK time per control step for both arms, the tracking error and the
env's state-only step rate, over one pick_place expert episode fed straight to the env (seed 0).

- IK per step (ms, p50 and p99 of every step of the episode): the standard followers' mink QP for both arms
  (cdpr_gym.follower.standard.StandardArms.command), the anchor the seed arms' DLS IK (command_arms) timed on the
  same episode in the same run; a second case per follower against the issue's 1 ms target.
- tracking error (mm, p50 / p99): hand target (the action's position) vs the gripper site after the step, over
  the steps where the target has settled (moved < 0.1 mm since the last step), so it measures where the arm
  holds, not its lag behind a moving target; reported in the case's note and under "tracking".
- env steps/s, state only, the same episode's actions; anchor the seed env on its own episode.

Ratios > 1 are better for us: anchor / ours for times, ours / anchor for rates.
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["run", "follower_episode", "settled_errors"]

IK_TARGET_MS = 1.0
SETTLED = 1e-4  # a target that moved less than this since the last step (m, rad) has settled


def settled_errors(env, action: np.ndarray, prev: np.ndarray | None) -> list[tuple[float, float]]:
    """Per arm, the gripper site's position error (mm) and orientation error (deg) against the action's target
    after the step, where the target has settled; [] while it moves. env: the unwrapped follower env."""
    from cdpr_gym.config import SIDES
    from cdpr_gym.core.kinematics import rotation_xyz

    if prev is None or np.abs(action - prev).max() >= SETTLED:
        return []
    out = []
    for k, side in enumerate(SIDES):
        pose, target = env.gripper_pose(side), action[8 * k : 8 * k + 6]
        turn = rotation_xyz(target[3:6]).T @ rotation_xyz(pose[3:6])
        angle = np.degrees(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0)))
        out.append((1e3 * float(np.linalg.norm(pose[:3] - target[:3])), float(angle)))
    return out


def follower_episode(follower: str, seed: int = 0) -> dict:
    """One direct pick_place expert episode on `follower`: per-step IK time (ms), tracking errors at settled
    targets (mm), env step rate (steps/s), success."""
    import gymnasium as gym

    import cdpr_gym.envs  # noqa: F401  (registers the envs)
    from cdpr_gym.follower.arms import command_arms
    from policies.experts import make_expert

    env = gym.make("cdpr_gym/PickPlace-v0", obs_type="state", follower=follower)
    u = env.unwrapped
    expert = make_expert("pick_place", control_dt=u.control_dt)
    expert.reset(seed)
    env.reset(seed=seed)
    ik_ms, errors, actions = [], [], []
    prev = None
    info = {}
    while True:
        a = expert.act(env)
        actions.append(a.copy())
        d = u.data
        if u.standard is None:  # timed on a copy of the data: the env's own step then runs unchanged
            import mujoco

            trial = mujoco.MjData(u.model)
            trial.qpos[:], trial.ctrl[:] = d.qpos, d.ctrl
            t = time.perf_counter()
            command_arms(u.arms, trial, u._scratch, a.astype(np.float64))
        else:
            ctrl = d.ctrl.copy()
            t = time.perf_counter()
            u.standard.command(d, a.astype(np.float64))
        ik_ms.append(1e3 * (time.perf_counter() - t))
        if u.standard is not None:
            d.ctrl[:] = ctrl
        _, _, term, trunc, info = env.step(a)
        errors.extend(mm for mm, _ in settled_errors(u, a, prev))
        prev = a
        if term or trunc:
            break
    success = bool(info.get("is_success", False))
    env.reset(seed=seed)
    t = time.perf_counter()
    for a in actions:
        env.step(a)
    rate = len(actions) / (time.perf_counter() - t)
    env.close()
    return {"ik_ms": np.array(ik_ms), "tracking_mm": np.array(errors), "steps_per_s": rate, "success": success,
            "steps": len(actions)}


def _pct(x: np.ndarray, q: float) -> float:
    return round(float(np.percentile(x, q)), 4) if x.size else float("nan")


def run(followers: tuple[str, ...] | None = None) -> dict:
    """The cases for every follower (default: every standard one), and per follower a summary."""
    from cdpr_gym.follower.models import MODELS

    os.environ.setdefault("MUJOCO_GL", "egl")
    followers = tuple(followers or MODELS)
    seed = follower_episode("seed")
    cases, summary = [], {}
    seed_p50, seed_p99 = _pct(seed["ik_ms"], 50), _pct(seed["ik_ms"], 99)
    summary["seed"] = {"ik_ms_p50": seed_p50, "ik_ms_p99": seed_p99, "steps_per_s": round(seed["steps_per_s"], 1),
                       "tracking_mm_p50": _pct(seed["tracking_mm"], 50),
                       "tracking_mm_p99": _pct(seed["tracking_mm"], 99), "expert_success_seed0": seed["success"]}
    for f in followers:
        r = follower_episode(f)
        p50, p99 = _pct(r["ik_ms"], 50), _pct(r["ik_ms"], 99)
        track = (_pct(r["tracking_mm"], 50), _pct(r["tracking_mm"], 99))
        note = f"tracking p50/p99 {track[0]:.2f}/{track[1]:.2f} mm; {r['steps']} steps, success {r['success']}"
        cases += [
            {"case": f"{f}: mink IK per step, both arms, p50", "ours": p50, "anchor": seed_p50, "unit": "ms",
             "ratio": seed_p50 / p50, "note": "anchor: the seed arms' DLS IK, same run; " + note},
            {"case": f"{f}: mink IK per step, both arms, p99", "ours": p99, "anchor": IK_TARGET_MS, "unit": "ms",
             "ratio": IK_TARGET_MS / p99, "note": "anchor: the issue's 1 ms target"},
            {"case": f"{f}: env step, state only", "ours": r["steps_per_s"], "anchor": seed["steps_per_s"],
             "unit": "steps/s", "ratio": r["steps_per_s"] / seed["steps_per_s"],
             "note": "anchor: the seed follower's env on its own episode, same run"},
        ]
        summary[f] = {"ik_ms_p50": p50, "ik_ms_p99": p99, "steps_per_s": round(r["steps_per_s"], 1),
                      "tracking_mm_p50": track[0], "tracking_mm_p99": track[1], "expert_success_seed0": r["success"]}
    return {"cases": cases, "followers": summary, "load_average": list(os.getloadavg())}
