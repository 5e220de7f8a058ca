"""The full-state ODE of the shell-singularity-free variant, ``f(X, tau) -> dX``.

The state ``X`` (18) is laid out by :mod:`sphere_ocp.state`; its derivative is
assembled there too. Simulations, the certificate and the C export's RK4 step all
take the ODE from here.
"""

from __future__ import annotations

import casadi as ca

from sphere_ocp.model.params import N_DRIVE, N_PARAMS
from sphere_ocp.model.robot import SphereRobot, parametric_functions
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, SPEEDS, assemble_derivative


def state_derivative(robot: SphereRobot) -> ca.Function:
    """``f(X, tau) -> dX``, the full-state ODE of the variant, this robot's numbers built in
    (its drive's too, if it has one)."""
    X = ca.SX.sym("X", N_STATE)
    tau = ca.SX.sym("tau", 3)
    if robot.drive is None:
        dX = state_derivative_p()(X, tau, robot.p_robot)
    else:
        dX = state_derivative_p(drive=True)(X, tau, robot.p_robot, robot.p_drive)
    return ca.Function("state_derivative_sf", [X, tau], [dX], ["X", "tau"], ["dX"])


def state_derivative_p(drive: bool = False) -> ca.Function:
    """``f(X, tau, p_robot) -> dX``, the full-state ODE of the variant for any robot.

    With ``drive``: ``f(X, tau, p_robot, p_drive) -> dX`` (``state_derivative_sf_drive_p``),
    the model with geared rotors, ``p_drive = (G, J_rotor)``.
    """
    fns = parametric_functions(drive)
    X = ca.SX.sym("X", N_STATE)
    tau = ca.SX.sym("tau", 3)
    P = ca.SX.sym("p_robot", N_PARAMS)
    extra = [P, ca.SX.sym("p_drive", N_DRIVE)] if drive else [P]
    names = ["X", "tau", "p_robot", "p_drive"] if drive else ["X", "tau", "p_robot"]
    p, quat, v = X[PLATFORM], X[QUAT], X[SPEEDS]
    dp, dquat = fns["rates_sf"](p, v, quat, *extra)
    dv = fns["forward_dynamics_sf"](p, v, tau, *extra)
    dX = assemble_derivative(v, dp, dquat, dv)
    name = "state_derivative_sf_drive_p" if drive else "state_derivative_sf_p"
    return ca.Function(name, [X, tau, *extra], [dX], names, ["dX"])
