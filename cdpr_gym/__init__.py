"""cdpr-gym: a dual cable-driven parallel robot teleoperation master and its bimanual follower.

Importing the package registers the follower's gymnasium envs (cdpr_gym/PickPlace-v0, cdpr_gym/TubeSorting-v0,
cdpr_gym/Handover-v0) by string entry point: MuJoCo loads only when an env is made.
"""

import cdpr_gym.envs  # noqa: F401  (registers the envs)

__version__ = "0.1.0"
