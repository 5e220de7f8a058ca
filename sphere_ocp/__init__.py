"""sphere_ocp: dynamics, trajectory planning and motor sizing for a spherical robot
driven by three omnidirectional wheels on an inner pendulum platform.

Planning from Python: ``from sphere_ocp import Problem, solve`` (:mod:`sphere_ocp.api`).
"""

from sphere_ocp.api import Obstacle, Problem, Result, ViaPoint, solve
from sphere_ocp.errors import CompileError, ConfigError, SingularityError, SphereOcpError
from sphere_ocp.model import PARAM_NAMES, RobotParams, SphereRobot

__version__ = "0.1.0"

__all__ = [
    "PARAM_NAMES",
    "CompileError",
    "ConfigError",
    "Obstacle",
    "Problem",
    "Result",
    "RobotParams",
    "SingularityError",
    "SphereOcpError",
    "SphereRobot",
    "ViaPoint",
    "__version__",
    "solve",
]
