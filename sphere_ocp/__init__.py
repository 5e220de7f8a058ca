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
from sphere_ocp.control.scenario import Scenario, load_scenario
from sphere_ocp.errors import CompileError, ConfigError, SingularityError, SphereOcpError
from sphere_ocp.model import PARAM_NAMES, RobotParams, SphereRobot
from sphere_ocp.outputs.track import TrackResult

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
    "Scenario",
    "SingularityError",
    "SolverOptions",
    "SphereOcpError",
    "SphereRobot",
    "StateConstraint",
    "TrackResult",
    "ViaPoint",
    "__version__",
    "load_scenario",
    "solve",
]
