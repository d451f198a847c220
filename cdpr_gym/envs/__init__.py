"""Gymnasium envs of the bimanual follower, registered on import: cdpr_gym/PickPlace-v0 (400 steps),
cdpr_gym/TubeSorting-v0 (700 steps), cdpr_gym/Handover-v0 (650 steps), at 50 Hz control, 1 kHz physics.

    env = gym.make("cdpr_gym/PickPlace-v0", obs_type="pixels_agent_pos", cameras=("head", "left_wrist"),
                   image_size=(480, 640), control_dt=0.02, head_tracking=True, render_mode="rgb_array")

Action Box(16, float32) = left ‖ right [x, y, z, roll, pitch, yaw, gripper, rail] (world m, XYZ Euler rad,
0 closed .. 1 open, carriage m). Observation dict: `agent_pos` (30: per arm rail, j1..j6, gripper; then head
pan, tilt; then per arm the gripper site's x, y, z, roll, pitch, yaw in the action's frame; names in
`env.unwrapped.state_names`), `environment_state` (object poses x, y, z, qw, qx, qy, qz and
zone x, y; `env.unwrapped.environment_state_names`), `pixels` (camera → uint8 H×W×3). `info`: `is_success`,
`contact_force` (2, N: finger-pad normal force per gripper), `ik_error` (2, m), `follower_halted` (2, bool: the
IK stopped more than 1 cm short of the target), `stages` (the task's stage of each of its `units`: an arm, an
object; stage k = its first k `phases` done).
"""

from __future__ import annotations

from types import MappingProxyType

import gymnasium as gym

from cdpr_gym.envs.tasks import TASKS, Handover, PickPlace, Task, TubeSorting
from cdpr_gym.errors import UnknownNameError

ENV_IDS = MappingProxyType(
    {
        "pick_place": "cdpr_gym/PickPlace-v0",
        "tube_sorting": "cdpr_gym/TubeSorting-v0",
        "handover": "cdpr_gym/Handover-v0",
    }
)


def resolve_task(name: str) -> str:
    """Registered env id for a short task name (`pick_place`, `tube_sorting`, `handover`) or a full id."""
    if name in ENV_IDS:
        return ENV_IDS[name]
    if name in ENV_IDS.values():
        return name
    choices = ", ".join([*ENV_IDS, *ENV_IDS.values()])
    raise UnknownNameError(f"task: unknown task {name!r}; choose from {choices}")


def task_name(env_id: str) -> str:
    """Short task name of a registered env id or short name."""
    env_id = resolve_task(env_id)
    return next(k for k, v in ENV_IDS.items() if v == env_id)


TASK_CONTROL_DT = 0.02  # s: the control step the tasks' max_episode_steps count (50 Hz)


def episode_steps(task: str, fps: int) -> int:
    """A task's episode limit in steps at `fps`: its max_episode_steps (counted at 50 Hz) over the same sim time."""
    return round(TASKS[task_name(task)].max_episode_steps * TASK_CONTROL_DT * fps)


def register_tasks(ids, entry_point: str) -> None:
    """Register one gym id per task (short name → id) with a string entry point (nothing is imported) and the
    task's step limit; ids already registered are left alone."""
    for short, env_id in ids.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=TASKS[short].max_episode_steps,
                kwargs={"task": short},
            )


register_tasks(ENV_IDS, "cdpr_gym.envs.follower_env:FollowerEnv")


def __getattr__(name: str):
    """`FollowerEnv` on first use, so registering the envs (`import cdpr_gym`) loads no MuJoCo."""
    if name == "FollowerEnv":
        from cdpr_gym.envs.follower_env import FollowerEnv

        return FollowerEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ENV_IDS",
    "FollowerEnv",
    "Handover",
    "PickPlace",
    "Task",
    "TASK_CONTROL_DT",
    "TubeSorting",
    "episode_steps",
    "register_tasks",
    "resolve_task",
    "task_name",
]
