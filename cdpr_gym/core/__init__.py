"""The master core (pure numpy/scipy): geometry, kinematics, FK, calibration, tensions, haptics, mapping,
the shared control loop and workspace analysis. No MuJoCo, torch or serial imports here."""

from cdpr_gym.core.calibration import CalibrationResult, l0_from_home, self_calibrate
from cdpr_gym.core.controller import DualController, DualOutput, HandController, HandOutput
from cdpr_gym.core.fk import FkBatchResult, FkResult, ForwardKinematics
from cdpr_gym.core.geometry import GRAVITY, CdprGeometry, ConfigError
from cdpr_gym.core.haptics import (
    BoxFixture,
    EllipsoidFixture,
    FixtureSet,
    PlaneFixture,
    Vibration,
)
from cdpr_gym.core.kinematics import (
    cable_lengths,
    cable_vectors,
    euler_from_rotation,
    euler_rate_matrix,
    length_jacobian,
    rotation_xyz,
    structure_matrix,
    unit_vectors,
)
from cdpr_gym.core.mapping import DualMapping, HandMapping, MappingOutput
from cdpr_gym.core.statics import check_home_statics, gravity_wrench
from cdpr_gym.core.tension import TensionResult, currents_to_tensions, distribute_tensions, tensions_to_currents

__all__ = [
    "GRAVITY", "BoxFixture", "CalibrationResult", "CdprGeometry", "ConfigError", "DualController", "DualMapping",
    "DualOutput", "EllipsoidFixture", "FixtureSet", "FkBatchResult", "FkResult", "ForwardKinematics",
    "HandController", "HandMapping", "HandOutput", "MappingOutput", "PlaneFixture", "TensionResult", "Vibration",
    "cable_lengths", "cable_vectors", "check_home_statics", "currents_to_tensions", "distribute_tensions",
    "euler_from_rotation",
    "euler_rate_matrix", "gravity_wrench", "l0_from_home", "length_jacobian", "rotation_xyz", "self_calibrate",
    "structure_matrix", "tensions_to_currents", "unit_vectors",
]
