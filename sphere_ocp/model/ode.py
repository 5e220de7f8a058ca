"""The full-state ODE of the shell-singularity-free variant, ``f(X, tau) -> dX``.

The state ``X`` (18) is laid out by :mod:`sphere_ocp.state`; its derivative is
assembled there too. Simulations, the certificate and the C export's RK4 step all
take the ODE from here; the planner, whose speed derivatives ``dv`` are decision
variables, takes its kinematic half (:func:`state_rates`).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from sphere_ocp.model.params import N_DRIVE, N_PARAMS
from sphere_ocp.model.robot import SphereRobot, parametric_functions
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, SPEEDS, assemble_derivative

#: Entries of the speed derivatives ``dv`` (the speeds' rates, see :data:`sphere_ocp.state.SPEEDS`).
N_DV = SPEEDS.stop - SPEEDS.start


def state_rates(X, dv, params: Sequence, *, drive: bool = False):
    """``dX`` of the state ``X`` with its speed derivatives ``dv`` given (symbolic).

    The kinematic half of the ODE: platform and quaternion rates from ``rates_sf``,
    positions' and wheel angles' rates from the speeds, then ``dv``. The caller
    supplies ``dv``: the forward dynamics in a simulation, decision variables in the
    planner.

    Parameters
    ----------
    X : SX or MX (18,)
        The state (:mod:`sphere_ocp.state`).
    dv : SX or MX (6,)
        Speed derivatives [m/s^2, rad/s^2].
    params : sequence
        ``(p_robot,)``, or ``(p_robot, p_drive)`` with ``drive``.
    drive : bool
        Use the model with geared rotors (``*_drive_p`` Functions).
    """
    p, quat, v = X[PLATFORM], X[QUAT], X[SPEEDS]
    dp, dquat = parametric_functions(drive)["rates_sf"](p, v, quat, *params)
    return assemble_derivative(v, dp, dquat, dv)


def state_rates_p(drive: bool = False) -> ca.Function:
    """``F(X, dv, p_robot) -> dX`` (:func:`state_rates` as a Function).

    With ``drive``: ``F(X, dv, p_robot, p_drive) -> dX``.
    """
    X = ca.SX.sym("X", N_STATE)
    dv = ca.SX.sym("dv", N_DV)
    extra = _parameter_symbols(drive)
    names = ["X", "dv", "p_robot", "p_drive"] if drive else ["X", "dv", "p_robot"]
    name = "state_rates_drive_p" if drive else "state_rates_p"
    dX = state_rates(X, dv, extra, drive=drive)
    return ca.Function(name, [X, dv, *extra], [dX], names, ["dX"])


def state_derivative(robot: SphereRobot) -> ca.Function:
    """``f(X, tau) -> dX``, the full-state ODE of the variant, this robot's numbers built in
    (its drive's too, if it has one)."""
    X = ca.SX.sym("X", N_STATE)
    tau = ca.SX.sym("tau", 3)
    if robot.p_drive is None:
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
    extra = _parameter_symbols(drive)
    names = ["X", "tau", "p_robot", "p_drive"] if drive else ["X", "tau", "p_robot"]
    dv = fns["forward_dynamics_sf"](X[PLATFORM], X[SPEEDS], tau, *extra)
    dX = state_rates(X, dv, extra, drive=drive)
    name = "state_derivative_sf_drive_p" if drive else "state_derivative_sf_p"
    return ca.Function(name, [X, tau, *extra], [dX], names, ["dX"])


def _parameter_symbols(drive: bool) -> list[ca.SX]:
    """``[p_robot]`` or ``[p_robot, p_drive]`` as SX symbols."""
    P = ca.SX.sym("p_robot", N_PARAMS)
    return [P, ca.SX.sym("p_drive", N_DRIVE)] if drive else [P]
