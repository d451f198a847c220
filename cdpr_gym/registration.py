"""Every gym id of the package, in one place, registered by entry-point string when `cdpr_gym` is imported (MuJoCo
loads only when an env is made): per task (cdpr_gym.envs.tasks.TASKS) the follower env `cdpr_gym/<Task>-v0`
(cdpr_gym.envs.follower_env.FollowerEnv) and the teleop env `cdpr_gym/<Task>Teleop-v0` (the master as its action
source, cdpr_gym.teleop.env.make_teleop), with the task's step limit.
"""

from __future__ import annotations

from types import MappingProxyType

import gymnasium as gym

from cdpr_gym.envs.tasks import TASKS
from cdpr_gym.errors import UnknownNameError

__all__ = ["ENV_IDS", "TASK_CONTROL_DT", "TELEOP_IDS", "episode_steps", "register", "resolve_task", "task_name"]

FOLLOWER_ENTRY_POINT = "cdpr_gym.envs.follower_env:FollowerEnv"
TELEOP_ENTRY_POINT = "cdpr_gym.teleop.env:make_teleop"


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


#: task name → follower env id (cdpr_gym/PickPlace-v0, ...)
ENV_IDS = MappingProxyType({name: f"cdpr_gym/{_camel(name)}-v0" for name in TASKS})
#: task name → teleop env id (cdpr_gym/PickPlaceTeleop-v0, ...)
TELEOP_IDS = MappingProxyType({name: f"cdpr_gym/{_camel(name)}Teleop-v0" for name in TASKS})


def resolve_task(name: str) -> str:
    """Registered follower env id for a short task name (`pick_place`, ...) or a full id."""
    if name in ENV_IDS:
        return ENV_IDS[name]
    if name in ENV_IDS.values():
        return name
    choices = ", ".join([*ENV_IDS, *ENV_IDS.values()])
    raise UnknownNameError(f"task: unknown task {name!r}; choose from {choices}")


def task_name(env_id: str) -> str:
    """Short task name of a registered follower env id or short name."""
    env_id = resolve_task(env_id)
    return next(k for k, v in ENV_IDS.items() if v == env_id)


TASK_CONTROL_DT = 0.02  # s: the control step the tasks' max_episode_steps count (50 Hz)


def episode_steps(task: str, fps: int) -> int:
    """A task's episode limit in steps at `fps`: its max_episode_steps (counted at 50 Hz) over the same sim time."""
    return round(TASKS[task_name(task)].max_episode_steps * TASK_CONTROL_DT * fps)


def register() -> None:
    """Register every id (those already registered are left alone)."""
    for ids, entry_point in ((ENV_IDS, FOLLOWER_ENTRY_POINT), (TELEOP_IDS, TELEOP_ENTRY_POINT)):
        for name, env_id in ids.items():
            if env_id not in gym.registry:
                gym.register(id=env_id, entry_point=entry_point, max_episode_steps=TASKS[name].max_episode_steps,
                             kwargs={"task": name})


register()
