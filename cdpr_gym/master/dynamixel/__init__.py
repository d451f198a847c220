"""The real master on Dynamixel motors (Protocol 2.0, dynamixel-sdk 4.x): one U2D2 bus per hand.

config: the YAML schema and calibration files; port: the SDK port with low-latency waits; hand: one bus
(`DynamixelHand`); master: both hands as a `MasterDevice` (`DynamixelMaster`). Units: m, rad, N, A.
"""

from cdpr_gym.master.dynamixel.config import (
    DynamixelConfig,
    HandCalibration,
    HandConfig,
    JointConfig,
    load_calibration,
    save_calibration,
)
from cdpr_gym.master.dynamixel.hand import DynamixelError, DynamixelFault, DynamixelHand
from cdpr_gym.master.dynamixel.master import DynamixelMaster, DynamixelOpener

__all__ = [
    "DynamixelConfig",
    "HandConfig",
    "JointConfig",
    "HandCalibration",
    "DynamixelError",
    "DynamixelFault",
    "DynamixelHand",
    "DynamixelMaster",
    "DynamixelOpener",
    "load_calibration",
    "save_calibration",
]
