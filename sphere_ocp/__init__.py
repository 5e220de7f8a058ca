"""sphere_ocp: dynamics, trajectory planning and motor sizing for a spherical robot
driven by three omnidirectional wheels on an inner pendulum platform."""

from sphere_ocp.errors import CompileError, ConfigError, SingularityError, SphereOcpError
from sphere_ocp.model import PARAM_NAMES, RobotParams, SphereRobot

__version__ = "0.1.0"

__all__ = [
    "PARAM_NAMES",
    "CompileError",
    "ConfigError",
    "RobotParams",
    "SingularityError",
    "SphereOcpError",
    "SphereRobot",
    "__version__",
]
