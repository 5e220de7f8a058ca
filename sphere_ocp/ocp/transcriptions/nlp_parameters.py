"""The NLP's parameter vector ``p``: the robot's numbers, the drive, the motor, the cost
weights and the keep-out zones, in that order (:mod:`sphere_ocp.ocp.transcriptions.lifted`
describes the NLP that reads it), 28 + 3 n_o entries::

    p = [ p_robot (18)   sphere_ocp.model.params.PARAM_NAMES
          p_drive (2)    (G, J_rotor); (1, 0) without rotors (the plain model)
          p_motor (3)    (c, b, R_m / (G eta k_t)^2) of the motor; (0, 1, 0) without
          p_cost  (5)    weights (tracking, effort, work, copper_loss, heading)
          p_zones (3 n_o) (x_o, y_o, radius + margin + allowance) of each zone [m] ]
"""

from __future__ import annotations

import numpy as np

from sphere_ocp.model import SphereRobot
from sphere_ocp.model.params import N_DRIVE, N_PARAMS
from sphere_ocp.ocp.guess.obstacles import POINT_ALLOWANCE_M
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem

#: Entries of ``p_motor`` = (c, b, R_m / (G eta k_t)^2) and ``p_cost`` =
#: (tracking, effort, work, copper_loss, heading) weights.
N_MOTOR = 3
COST_WEIGHTS = ("tracking", "effort", "work", "copper_loss", "heading")
"""The entries of ``p_cost``, in order."""
N_COST = len(COST_WEIGHTS)
#: (offset, length) of p_robot, p_drive, p_motor, p_cost in the NLP parameter ``p``.
P_SLICES = ((0, N_PARAMS), (N_PARAMS, N_DRIVE), (N_PARAMS + N_DRIVE, N_MOTOR),
             (N_PARAMS + N_DRIVE + N_MOTOR, N_COST))  # fmt: skip
N_P = N_PARAMS + N_DRIVE + N_MOTOR + N_COST


def cost_index(name: str) -> int:
    """Position of the cost weight ``name`` (one of :data:`COST_WEIGHTS`) in ``p``."""
    return N_PARAMS + N_DRIVE + N_MOTOR + COST_WEIGHTS.index(name)


def drive_vector(robot: SphereRobot) -> np.ndarray:
    """``p_drive`` of a robot; (1, 0) without a drive, which is exactly the plain model."""
    return np.array([1.0, 0.0]) if robot.p_drive is None else np.asarray(robot.p_drive, float)


def parameter_vector(problem: OcpProblem, robot: SphereRobot) -> np.ndarray:
    """The NLP's parameter vector ``p`` (see the module docstring), (N_P,)."""
    m = problem.motor
    p_motor = (
        [0.0, 1.0, 0.0]
        if m is None
        else [m.geared.torque_speed_slope, m.geared.stall_torque, m.geared.copper_coefficient]
    )
    cw = problem.cost
    p_cost = [cw.tracking, cw.effort, cw.work, cw.copper_loss, problem.heading_weight]
    parts = (robot.p_robot, drive_vector(robot), p_motor, p_cost, zone_vector(problem))
    return np.concatenate([np.asarray(v, dtype=float).ravel() for v in parts])


def zone_vector(problem: OcpProblem) -> np.ndarray:
    """``p_zones``: ``(x_o, y_o, radius + margin + allowance)`` of each zone o [m],
    flattened, (3 n_o,); ``R = l + r`` is added from ``p_robot``."""
    return np.array(
        [
            (ob.x, ob.y, ob.keep_out(0.0, problem.obstacle_margin) + POINT_ALLOWANCE_M)
            for ob in problem.obstacles
        ],
        dtype=float,
    ).reshape(-1)
