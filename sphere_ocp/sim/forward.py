"""Forward simulation of the singularity-free formulation with CVODES.

State ``X`` (18), the same as the exported RK4 step, laid out by :mod:`sphere_ocp.state`:
``(x, y [m], q1, q2, q3 [rad], quat_w, quat_x, quat_y, quat_z, q7, q8, q9 [rad],
x', y' [m/s], w2z, q7', q8', q9' [rad/s])``.
The motor work ``W = integral of tau . (q7', q8', q9')`` [J] is integrated as a quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.errors import SingularityError, SphereOcpError
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.ode import state_derivative, state_derivative_p
from sphere_ocp.model.params import N_DRIVE, N_PARAMS
from sphere_ocp.sim.checks import check_margin
from sphere_ocp.state import N_STATE, Q2, QUAT, STATE_NAMES, WHEEL_RATES

__all__ = [
    "N_STATE",
    "STATE_NAMES",
    "Simulation",
    "simulate_sf",
    "state_derivative",
    "state_derivative_p",
]


@dataclass
class Simulation:
    """A forward simulation sampled on ``t``.

    Attributes
    ----------
    t : (n,) [s]
    X : (n, 18) states (see module docstring)
    work : (n,) motor work since the start [J]
    """

    t: np.ndarray
    X: np.ndarray
    work: np.ndarray


def simulate_sf(
    robot: SphereRobot,
    X0,
    t_grid,
    tau=None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    compile: bool = True,
) -> Simulation:
    """Integrate the variant from ``X0`` over ``t_grid``.

    Parameters
    ----------
    robot : SphereRobot
        With a drive, its rotors are simulated (``state_derivative_p(drive=True)``).
    X0 : array (18,)
        Initial state; the quaternion is normalised.
    t_grid : array (n,)
        Increasing sample times [s]; the run starts at ``t_grid[0]``.
    tau : None, array (3,) or array (n-1, 3)
        Motor torques [N m]: zero, constant, or constant on each sample interval.
    rtol, atol : float
        CVODES tolerances.
    compile : bool
        Evaluate the ODE as compiled C (cached, one library for every robot);
        False: CasADi's virtual machine.

    Raises
    ------
    SingularityError
        If the platform's cos(q2) comes close to zero (the only singularity left).
    """
    t_grid = np.asarray(t_grid, dtype=float)
    X0 = np.array(X0, dtype=float).ravel()
    X0[QUAT] /= np.linalg.norm(X0[QUAT])
    n = len(t_grid)
    taus = np.zeros((n - 1, 3)) if tau is None else np.asarray(tau, dtype=float)
    if taus.shape == (3,):
        taus = np.tile(taus, (n - 1, 1))
    if taus.shape != (n - 1, 3):
        raise ValueError(f"tau must be None, (3,) or ({n - 1}, 3); got {taus.shape}")
    drive = robot.drive is not None
    f = compile_function(state_derivative_p(drive), derivatives=1, compile=compile, fallback=True)
    X = ca.MX.sym("X", N_STATE)
    u = ca.MX.sym("u", 3)
    h = ca.MX.sym("h")
    P = ca.MX.sym("p_robot", N_PARAMS + (N_DRIVE if drive else 0))
    pars = [P[:N_PARAMS], P[N_PARAMS:]] if drive else [P]
    p_num = np.r_[robot.p_robot, robot.p_drive] if drive else robot.p_robot
    # Time is scaled to [0, 1] per interval so one integrator serves every step length.
    dae = {
        "x": X,
        "p": ca.vertcat(u, h, P),
        "ode": h * f(X, u, *pars),
        "quad": h * ca.dot(u, X[WHEEL_RATES]),
    }
    integ = ca.integrator("sim_sf", "cvodes", dae, 0.0, 1.0, {"abstol": atol, "reltol": rtol})
    out = np.empty((n, N_STATE))
    work = np.zeros(n)
    out[0] = X0
    for k in range(n - 1):
        try:
            res = integ(x0=out[k], p=np.r_[taus[k], t_grid[k + 1] - t_grid[k], p_num])
        except RuntimeError as exc:
            if abs(np.cos(out[k, Q2])) < 0.2:
                raise SingularityError(
                    f"integration failed at t = {t_grid[k]:.3f} s near cos(q2) = 0 "
                    f"(cos(q2) = {np.cos(out[k, Q2]):.3g}): the platform has rolled about 90 deg"
                ) from None
            raise SphereOcpError(f"CVODES failed at t = {t_grid[k]:.3f} s: {exc}") from None
        out[k + 1] = np.array(res["xf"]).ravel()
        work[k + 1] = work[k] + float(res["qf"])
        check_margin(
            t_grid[k + 1 : k + 2],
            np.cos(out[k + 1 : k + 2, Q2]),
            "cos(q2)",
            "the platform has rolled about 90 deg; no plan should get there",
        )
    return Simulation(t=t_grid, X=out, work=work)
