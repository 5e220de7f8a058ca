"""The robot model: parameters, kinematics and dynamics as CasADi Functions."""

from sphere_ocp.model.params import DRIVE_NAMES, PARAM_NAMES, DriveParams, RobotParams
from sphere_ocp.model.robot import FUNCTION_NAMES, SIGNATURES, ModelFunction, SphereRobot

__all__ = [
    "DRIVE_NAMES",
    "FUNCTION_NAMES",
    "PARAM_NAMES",
    "SIGNATURES",
    "DriveParams",
    "ModelFunction",
    "RobotParams",
    "SphereRobot",
]
