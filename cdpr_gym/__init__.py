"""cdpr-gym: a dual cable-driven parallel robot teleoperation master and its bimanual follower.

Importing the package registers the follower's gymnasium envs (cdpr_gym/PickPlace-v0, cdpr_gym/TubeSorting-v0,
cdpr_gym/Handover-v0) and the teleop envs with the master as their action source (cdpr_gym/PickPlaceTeleop-v0,
cdpr_gym/TubeSortingTeleop-v0, cdpr_gym/HandoverTeleop-v0) by string entry point: MuJoCo loads only when an env
is made.
"""

import cdpr_gym.envs  # noqa: F401  (registers the envs)
import cdpr_gym.master  # noqa: F401  (registers the teleop envs)

__version__ = "0.1.0"
