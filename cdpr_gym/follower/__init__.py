"""MuJoCo bimanual follower: scene assets, task-space arm controller (DLS IK) and pan-tilt head."""

from cdpr_gym.follower.arms import ArmController, HeadController
from cdpr_gym.follower.scene import SCENES, load_scene, xml_hash

__all__ = ["ArmController", "HeadController", "SCENES", "load_scene", "xml_hash"]
