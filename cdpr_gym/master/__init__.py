"""Master devices (simulated MuJoCo CDPR, real Dynamixel) behind one protocol.

Importing the package (as `import cdpr_gym` does) registers the teleop envs, the master as the action source of
a follower task: cdpr_gym/PickPlaceTeleop-v0, cdpr_gym/TubeSortingTeleop-v0, cdpr_gym/HandoverTeleop-v0
(cdpr_gym.master.teleop_env), by string entry point: nothing heavy loads until one is made.
"""

from types import MappingProxyType

from cdpr_gym.envs import ENV_IDS, register_tasks

TELEOP_IDS = MappingProxyType({short: env_id.replace("-v0", "Teleop-v0") for short, env_id in ENV_IDS.items()})


register_tasks(TELEOP_IDS, "cdpr_gym.master.teleop_env:make_teleop")


def __getattr__(name: str):
    """`Teleop` and `make_teleop` on first use (they load MuJoCo)."""
    if name in ("Teleop", "make_teleop"):
        from cdpr_gym.master import teleop_env

        return getattr(teleop_env, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["TELEOP_IDS", "Teleop", "make_teleop"]
