"""LeRobot plugins (CLI layer): the `cdpr` eval env config, the `cdpr_follower_sim` robot, the `cdpr_master`
teleoperator and the image policy `act_cnn` (policies.act_cnn), so lerobot's own CLIs (lerobot-eval, lerobot-train,
lerobot-record, lerobot-teleoperate) run them.

Importing this package registers all four with lerobot. lerobot finds them through the tiny
`lerobot_robot_cdpr` distribution in `lerobot_robot_cdpr/` here (installed by `make test` / `make demo`), whose
module imports this one; lerobot locates each device class next to its config's package (here).
"""

from cdpr_gym.plugins.env import CdprEnv
from cdpr_gym.plugins.follower import CdprFollowerSim, CdprFollowerSimConfig, CdprSimCameraConfig
from cdpr_gym.plugins.master import CdprMaster, CdprMasterConfig
from policies.act_cnn import ACTCNNConfig

__all__ = ["ACTCNNConfig", "CdprEnv", "CdprFollowerSim", "CdprFollowerSimConfig", "CdprMaster", "CdprMasterConfig",
           "CdprSimCameraConfig"]
