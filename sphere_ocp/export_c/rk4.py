"""The exported RK4 step: one classical fixed-step RK4 step of the variant's full state."""

from __future__ import annotations

import casadi as ca

from sphere_ocp.export_c.names import RK4_NAME
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, SPEEDS, assemble_derivative


def rk4_step_function(
    forward_dynamics_sf: ca.Function,
    rates_sf: ca.Function,
    *,
    name: str = RK4_NAME,
) -> ca.Function:
    """One classical RK4 step of the variant's full state, as an SX Function.

    The state derivative is assembled as in
    :func:`sphere_ocp.model.ode.state_derivative_p`: the parts of ``X`` are
    taken by the slices of :mod:`sphere_ocp.state` and ``dX`` is put together
    by :func:`sphere_ocp.state.assemble_derivative`. The two model Functions
    are arguments (not :func:`~sphere_ocp.model.ode.state_derivative_p`
    itself), so that the step can be built from Functions with the robot's
    numbers built in as well as from the ``*_p`` ones.

    Parameters
    ----------
    forward_dynamics_sf : casadi.Function
        ``(p[3], v[6], tau[3] [, p_robot]) -> dv[6]``.
    rates_sf : casadi.Function
        ``(p[3], v[6], quat[4] [, p_robot]) -> (dp[3], dquat[4])``; must take the
        same extra inputs as ``forward_dynamics_sf`` (none, or ``p_robot``).
    name : str
        Name of the returned Function.

    Returns
    -------
    casadi.Function
        ``(X[18], tau[3], h [, p_robot]) -> X_next[18]`` with ``X`` laid out as
        :data:`sphere_ocp.state.STATE_NAMES` (SI units, rad, h in s). The rates
        of x, y are x', y' and those of q7, q8, q9 the wheel speeds. The
        quaternion of ``X_next`` is divided by its norm after the step.
    """
    n_extra = forward_dynamics_sf.n_in() - 3
    if n_extra not in (0, 1) or rates_sf.n_in() - 3 != n_extra:
        raise ValueError("forward_dynamics_sf and rates_sf must both take 3 or both take 4 inputs")
    X = ca.SX.sym("X", N_STATE)
    tau = ca.SX.sym("tau", 3)
    h = ca.SX.sym("h")
    extra = [
        ca.SX.sym(forward_dynamics_sf.name_in(i), forward_dynamics_sf.sparsity_in(i))
        for i in range(3, 3 + n_extra)
    ]

    def rhs(x: ca.SX) -> ca.SX:
        p, quat, v = x[PLATFORM], x[QUAT], x[SPEEDS]
        dv = forward_dynamics_sf(p, v, tau, *extra)
        dp, dquat = rates_sf(p, v, quat, *extra)
        return assemble_derivative(v, dp, dquat, dv)

    k1 = rhs(X)
    k2 = rhs(X + h / 2 * k1)
    k3 = rhs(X + h / 2 * k2)
    k4 = rhs(X + h * k3)
    xn = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    quat = xn[QUAT]
    xn = ca.vertcat(xn[: QUAT.start], quat / ca.norm_2(quat), xn[QUAT.stop :])
    names_in = ["X", "tau", "h"] + [forward_dynamics_sf.name_in(i) for i in range(3, 3 + n_extra)]
    return ca.Function(name, [X, tau, h, *extra], [ca.cse(xn)], names_in, ["X_next"])
