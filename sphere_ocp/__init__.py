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

#: Names imported on first use: closed-loop tracking pulls in matplotlib and the
#: control layer, which planning alone does not need.
_LAZY = {
    "Scenario": "sphere_ocp.control.scenario",
    "TrackResult": "sphere_ocp.outputs.track",
    "load_scenario": "sphere_ocp.control.scenario",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sphere_ocp' has no attribute {name!r}")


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
