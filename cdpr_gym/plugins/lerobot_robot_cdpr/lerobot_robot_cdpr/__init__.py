"""lerobot plugin entry: importing it registers cdpr-gym's robot, teleoperator and env config (cdpr_gym.plugins)."""

import cdpr_gym.plugins  # noqa: F401
