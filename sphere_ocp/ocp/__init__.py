"""Trajectory planning by direct collocation: problems, transcription, solve, certificate.

Typical use::

    from sphere_ocp.ocp.problem.ocp_problem import load_problem
    from sphere_ocp.ocp import solve

    result = solve(load_problem("problems/s_curve_tracking.yaml"))
    result.certificate.passed, result.sample([0.5, 1.0])
"""

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, model_of
from sphere_ocp.ocp.problem.reference import Reference
from sphere_ocp.ocp.problem.sections import (
    CostWeights,
    Discretisation,
    Guess,
    Horizon,
    Limits,
    MotorSpec,
    SolverOptions,
    StateConstraint,
)
from sphere_ocp.ocp.solving.certificate import THRESHOLDS, certify
from sphere_ocp.ocp.solving.result import Certificate, OcpResult
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.ocp.transcriptions.lifted import Transcription

__all__ = [
    "THRESHOLDS",
    "Certificate",
    "CostWeights",
    "Discretisation",
    "Guess",
    "Horizon",
    "Limits",
    "MotorSpec",
    "OcpProblem",
    "OcpResult",
    "Reference",
    "SolverOptions",
    "StateConstraint",
    "Transcription",
    "certify",
    "model_of",
    "solve",
]
