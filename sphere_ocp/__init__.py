"""sphere_ocp: dynamics, trajectory planning and motor sizing for a spherical robot
driven by three omnidirectional wheels on an inner pendulum platform.

Planning from Python: ``from sphere_ocp import Problem, solve`` (:mod:`sphere_ocp.api`).
"""

from sphere_ocp.api import (
    Circle,
    CostWeights,
    Discretisation,
    FigureEight,
    Guess,
    Heading,
    Horizon,
    LaneChange,
    Limits,
    Line,
    MotorSpec,
    Obstacle,
    Problem,
    Reference,
    Result,
    SolverOptions,
    StateConstraint,
    ViaPoint,
    solve,
)
from sphere_ocp.errors import CompileError, ConfigError, SingularityError, SphereOcpError
from sphere_ocp.model import PARAM_NAMES, RobotParams, SphereRobot

__version__ = "0.1.0"

__all__ = [
    "PARAM_NAMES",
    "Circle",
    "CompileError",
    "ConfigError",
    "CostWeights",
    "Discretisation",
    "FigureEight",
    "Guess",
    "Heading",
    "Horizon",
    "LaneChange",
    "Limits",
    "Line",
    "MotorSpec",
    "Obstacle",
    "Problem",
    "Reference",
    "Result",
    "RobotParams",
    "SingularityError",
    "SolverOptions",
    "SphereOcpError",
    "SphereRobot",
    "StateConstraint",
    "ViaPoint",
    "__version__",
    "solve",
]
