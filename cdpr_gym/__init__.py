"""cdpr-gym: a dual cable-driven parallel robot teleoperation master and its bimanual follower.

Importing the package registers every gym id (cdpr_gym.registration): the follower's envs (cdpr_gym/PickPlace-v0,
...) and the teleop envs with the master as their action source (cdpr_gym/PickPlaceTeleop-v0, ...), by string
entry point: MuJoCo loads only when an env is made.
"""

import cdpr_gym.registration  # noqa: F401  (registers the envs)

__version__ = "0.1.0"
