"""`cdpr bench env`: follower env step rate (steps/s), with one 480×640 camera rendered on the CPU and state-only.

Anchor for the camera case: gym-aloha's `gym_aloha/AlohaInsertion-v0` (`pixels_agent_pos`, 480×640 `top`),
measured in the same run. gym-aloha pins mujoco < 3.9, so it lives in its own interpreter: `CDPR_ALOHA_PYTHON`,
else `out/venv-aloha/bin/python` (make it with `python3 -m venv out/venv-aloha && out/venv-aloha/bin/pip install
gym-aloha`), else this interpreter if it can import gym_aloha; without one the anchor is None. gym-aloha has
no state-only observation (`obs_type="state"` raises), so the state-only case is compared with the 1000
steps/s target. Cases: {"case", "ours", "anchor", "unit", "ratio", "note"}, ratio > 1 = better for us.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

STATE_TARGET = 1000.0  # steps/s
ALOHA_SCRIPT = r"""
import json, sys, time
import numpy as np, gymnasium as gym, gym_aloha  # noqa: F401
steps = int(sys.argv[1])
env = gym.make("gym_aloha/AlohaInsertion-v0", obs_type="pixels_agent_pos").unwrapped
env.reset(seed=0)
env.action_space.seed(0)
action = env.action_space.sample()
for _ in range(3):
    env.step(action)
best = 0.0
for _ in range(2):
    t = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    best = max(best, steps / (time.perf_counter() - t))
print(json.dumps({"steps_per_s": best}))
"""


def _aloha_python() -> str | None:
    """Interpreter that can import gym_aloha, or None."""
    candidates = [os.environ.get("CDPR_ALOHA_PYTHON"), str(Path("out/venv-aloha/bin/python"))]
    for c in candidates:
        if c and Path(c).exists():
            return c
    return sys.executable if importlib.util.find_spec("gym_aloha") is not None else None


def aloha_steps_per_second(steps: int) -> tuple[float | None, str]:
    """gym-aloha AlohaInsertion-v0 step rate with its default 480×640 camera (steps/s), and a note."""
    python = _aloha_python()
    if python is None:
        return None, "gym-aloha not installed (its mujoco<3.9 pin conflicts with ours; see module docstring)"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [python, "-c", ALOHA_SCRIPT, str(steps)], capture_output=True, text=True, env=env, timeout=900
    )
    if proc.returncode != 0:
        return None, f"gym-aloha run failed: {proc.stderr.strip().splitlines()[-1:]}"
    version = subprocess.run(
        [python, "-c", "import mujoco; print(mujoco.__version__)"], capture_output=True, text=True, env=env
    ).stdout.strip()
    rate = json.loads(proc.stdout.strip().splitlines()[-1])["steps_per_s"]
    return rate, f"gym-aloha AlohaInsertion-v0, same run, its own interpreter (mujoco {version})"


def ours_steps_per_second(obs_type: str, steps: int) -> float:
    """Our PickPlace env step rate (steps/s) for an obs type; pixels = the head camera at 480×640."""
    import gymnasium as gym

    import cdpr_gym.envs  # noqa: F401  (registers the envs)

    env = gym.make("cdpr_gym/PickPlace-v0", obs_type=obs_type, image_size=(480, 640)).unwrapped
    env.reset(seed=0)
    action = env.home_target()
    action[0] += 0.05
    action[8] -= 0.05
    for _ in range(3):
        env.step(action)
    best = 0.0
    for _ in range(2):
        t = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        best = max(best, steps / (time.perf_counter() - t))
    env.close()
    return best


def _case(name: str, ours: float, anchor: float | None, note: str) -> dict:
    ratio = None if anchor is None else ours / anchor
    return {"case": name, "ours": ours, "anchor": anchor, "unit": "steps/s", "ratio": ratio, "note": note}


def run(camera_steps: int = 60, state_steps: int = 1000) -> list[dict]:
    """Measure the cases (best of two timed runs each)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    ours_cam = ours_steps_per_second("pixels_agent_pos", camera_steps)
    aloha_cam, note = aloha_steps_per_second(camera_steps)
    ours_state = ours_steps_per_second("state", state_steps)
    return [
        _case("env step, 1 cam 480x640, CPU render", ours_cam, aloha_cam, note),
        _case(
            "env step, state only",
            ours_state,
            STATE_TARGET,
            "anchor = the 1000 steps/s target; gym-aloha has no state-only observation",
        ),
    ]

