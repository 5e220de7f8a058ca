"""sphere_ocp: dynamics, trajectory planning and motor sizing for a spherical robot
driven by three omnidirectional wheels on an inner pendulum platform.

Planning from Python: ``from sphere_ocp import Problem, solve`` (:mod:`sphere_ocp.api`,
imported on first use, so that ``import sphere_ocp`` stays light).
"""

from typing import Any

from sphere_ocp.errors import CompileError, ConfigError, SingularityError, SphereOcpError
from sphere_ocp.model import PARAM_NAMES, RobotParams, SphereRobot

__version__ = "0.1.0"

#: Names this package gives on first use, with the module that holds each.
_LAZY = {"Problem": "sphere_ocp.api", "Result": "sphere_ocp.api", "solve": "sphere_ocp.api"}

__all__ = [
    "PARAM_NAMES",
    "CompileError",
    "ConfigError",
    "Problem",
    "Result",
    "RobotParams",
    "SingularityError",
    "SphereOcpError",
    "SphereRobot",
    "__version__",
    "solve",
]


def __getattr__(name: str) -> Any:
    """``Problem``, ``Result`` and ``solve`` of :mod:`sphere_ocp.api`, imported lazily."""
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphere_ocp' has no attribute {name!r}")
