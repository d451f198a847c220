"""LeRobot plugins (CLI layer): the `cdpr` eval env config, the `cdpr_follower_sim` robot and the `cdpr_master`
teleoperator, so lerobot's own CLIs (lerobot-eval, lerobot-train, lerobot-record, lerobot-teleoperate) run them.

Importing this package registers all three with lerobot. lerobot finds them through the tiny
`lerobot_robot_cdpr` distribution in `lerobot_robot_cdpr/` here (installed by `make test` / `make demo`), whose
module imports this one; lerobot locates each device class next to its config's package (here).
"""

from cdpr_gym.plugins.env import CdprEnv
from cdpr_gym.plugins.follower import CdprFollowerSim, CdprFollowerSimConfig, CdprSimCameraConfig
from cdpr_gym.plugins.master import CdprMaster, CdprMasterConfig

__all__ = ["CdprEnv", "CdprFollowerSim", "CdprFollowerSimConfig", "CdprMaster", "CdprMasterConfig",
           "CdprSimCameraConfig"]
