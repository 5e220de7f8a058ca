"""The robot model: parameters, kinematics and dynamics as CasADi Functions."""

from sphere_ocp.model.params import PARAM_NAMES, RobotParams
from sphere_ocp.model.robot import FUNCTION_NAMES, SIGNATURES, SphereRobot

__all__ = ["FUNCTION_NAMES", "PARAM_NAMES", "SIGNATURES", "RobotParams", "SphereRobot"]
