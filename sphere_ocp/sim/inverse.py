"""Under-actuated inverse dynamics along any path, on the singularity-free speeds.

This generalises the paper's section 4 (eqs. 26-28) from its Euler coordinates to
the speeds ``v = (x', y', w2z, q7', q8', q9')`` of :mod:`sphere_ocp.state`:

1. the path prescribes ``x'', y''`` and the heading prescribes ``w2z'`` (the shell's
   spin about the vertical; its reference, 0 by default, and its derivative);
2. the three unactuated rows of ``inverse_dynamics_sf(p, v, dv) = (0, 0, 0, tau)``,
   which are affine in ``dv``, are solved for the wheel accelerations
   ``dv_a = -D_ua^-1 (D_uu dv_u + F_u)``, and CVODES integrates the wheel rates, the
   platform angles (``rates_sf``), the shell quaternion, the wheel angles and the
   motor work ``W = int tau . q_w' dt`` as a quadrature;
3. the torques are read from the three actuated rows.

Nothing here depends on the shell's Euler angles, so a path may roll the shell any
distance sideways. The platform is a pendulum: a prescribed path can excite a swing
that never settles (nothing damps it). :class:`InverseRun` reports the largest tilt,
and the planner's guess falls back to a kinematic one when it leaves its domain.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.params import N_DRIVE, N_PARAMS
from sphere_ocp.model.robot import parametric_functions
from sphere_ocp.sim.checks import COS_MARGIN
from sphere_ocp.sim.paper import initial_wheel_rates
from sphere_ocp.state import (
    N_STATE,
    PLATFORM,
    QUAT,
    SPEEDS,
    W2Z,
    WHEEL_ANGLES,
    WHEEL_RATES,
    XY,
    XY_RATES,
)

log = logging.getLogger(__name__)

SAMPLE_RATE_HZ = 100

#: ODE state of step 2: platform angles (3), quaternion (4), wheel angles (3),
#: wheel rates (3), motor work (1), time (1).
_Z_P, _Z_QUAT, _Z_ANG, _Z_RATE, _Z_WORK, _Z_T = (
    slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13), 13, 14,
)  # fmt: skip
_NZ = 15

#: Drive parameters of a robot without rotors: exactly the plain model.
_NO_DRIVE = np.array([1.0, 0.0])


def underactuated_sf_p() -> ca.Function:
    """``f(p, v, dv_u, p_robot, p_drive) -> (dv_a, tau)``: eqs. 26-28 on the variant.

    ``dv_u = (x'', y'', w2z')`` is prescribed; ``dv_a`` (3) are the wheel
    accelerations that make the three unactuated rows vanish and ``tau`` (3) the
    torques of the actuated rows [N m].
    """
    fns = parametric_functions(True)
    p = ca.SX.sym("p", 3)
    v = ca.SX.sym("v", 6)
    dvu = ca.SX.sym("dv_u", 3)
    dva = ca.SX.sym("dv_a", 3)
    P = ca.SX.sym("p_robot", N_PARAMS)
    Pd = ca.SX.sym("p_drive", N_DRIVE)
    Q = fns["inverse_dynamics_sf"](p, v, ca.vertcat(dvu, dva), P, Pd)
    # Q is affine in dv_a: Q = M dv_a + Q0.
    M = ca.jacobian(Q, dva)
    Q0 = ca.substitute(Q, dva, ca.DM.zeros(3))
    sol = -ca.solve(M[0:3, :], Q0[0:3])
    tau = ca.mtimes(M[3:6, :], sol) + Q0[3:6]
    return ca.Function(
        "underactuated_sf_p", [p, v, dvu, P, Pd], [sol, tau],
        ["p", "v", "dv_u", "p_robot", "p_drive"], ["dv_a", "tau"],
    )  # fmt: skip


def _inverse_ode(compile: bool) -> ca.Function:
    """``f(Z, path(t), p_robot, p_drive) -> Z'``; path(t) = (vel 2, acc 2, w2z, w2z')."""
    fns = parametric_functions(True)
    Z = ca.SX.sym("Z", _NZ)
    ref = ca.SX.sym("ref", 6)
    P = ca.SX.sym("p_robot", N_PARAMS)
    Pd = ca.SX.sym("p_drive", N_DRIVE)
    p, quat, wr = Z[_Z_P], Z[_Z_QUAT], Z[_Z_RATE]
    v = ca.vertcat(ref[0], ref[1], ref[4], wr)
    dvu = ca.vertcat(ref[2], ref[3], ref[5])
    dva, tau = underactuated_sf_p()(p, v, dvu, P, Pd)
    dp, dquat = fns["rates_sf"](p, v, quat, P, Pd)
    dZ = ca.vertcat(dp, dquat, wr, dva, ca.dot(tau, wr), 1)
    f = ca.Function("inverse_sf_ode", [Z, ref, P, Pd], [dZ], ["Z", "ref", "p_robot", "p_drive"],
                    ["dZ"])  # fmt: skip
    return compile_function(f, derivatives=1, compile=compile, fallback=True)


@dataclass
class InverseRun:
    """Result of :func:`run_inverse`, sampled on ``t`` (100 Hz unless asked otherwise).

    Attributes
    ----------
    t : (n,) [s]
    X : (n, 18) states, laid out as :mod:`sphere_ocp.state`
    dv : (n, 6) speed derivatives (the prescribed x'', y'', w2z' and the wheel
        accelerations)
    tau : (n, 3) motor torques [N m]
    work : (n,) motor work since the start, integrated as a quadrature [J]
    T, V : (n,) kinetic and potential energy [J]
    max_tilt_deg : float
        Largest platform tilt from the vertical, acos(cos q2 cos q3) [deg].
    wall_time_s : float
    error : str
        Why the run stopped early ("" if it reached the end).
    """

    t: np.ndarray
    X: np.ndarray
    dv: np.ndarray
    tau: np.ndarray
    work: np.ndarray
    T: np.ndarray
    V: np.ndarray
    max_tilt_deg: float
    wall_time_s: float
    error: str = ""

    @property
    def power(self) -> np.ndarray:
        """tau_j q_{6+j}' (n, 3) [W]."""
        return self.tau * self.X[:, WHEEL_RATES]

    @property
    def energy_residual(self) -> np.ndarray:
        """(T + V)(t) - (T + V)(0) - W(t) [J]; zero for the exact motion."""
        E = self.T + self.V
        return E - E[0] - self.work

    @property
    def success(self) -> bool:
        """The run reached the end of its horizon."""
        return not self.error


def run_inverse(
    robot: SphereRobot,
    path: Callable[[ca.MX], tuple],
    duration: float,
    *,
    spin: Callable[[ca.MX], tuple] | None = None,
    quat0=(1.0, 0.0, 0.0, 0.0),
    wheel_angles0=(0.0, 0.0, 0.0),
    tilt_limit_deg: float | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    chunk_s: float = 0.5,
    compile: bool = True,
) -> InverseRun:
    """Inverse dynamics along ``path`` for ``duration`` seconds, from the upright platform.

    Parameters
    ----------
    robot : SphereRobot
    path : callable
        ``path(t) -> (pos, vel, acc)``, each a (2,) CasADi column of the MX symbol
        ``t`` (e.g. :meth:`sphere_ocp.sim.paths.Path.symbolic`).
    duration : float
        A multiple of 0.01 s [s].
    spin : callable, optional
        ``spin(t) -> (w2z, w2z')`` [rad/s, rad/s^2], the heading reference; default 0.
    quat0, wheel_angles0 :
        The shell's initial orientation and wheel angles.
    tilt_limit_deg : float, optional
        Stop (with ``error`` set) once the platform tilts further than this [deg].
    rtol, atol : float
        CVODES tolerances.
    chunk_s : float
        Integration chunk [s]; the tilt and cos(q2) are checked between chunks.
    compile : bool
        Evaluate the ODE as compiled C (one cached library for every robot and path).

    Returns
    -------
    InverseRun
        On a singular or out-of-domain motion: the samples up to there, with ``error``.
    """
    t_start = time.perf_counter()
    n = int(round(duration * SAMPLE_RATE_HZ))
    if n < 1 or abs(n / SAMPLE_RATE_HZ - duration) > 1e-9:
        raise ValueError(f"duration must be a positive multiple of 0.01 s, got {duration!r}")
    t_grid = np.linspace(0.0, duration, n + 1)
    tsym = ca.MX.sym("t")
    pos, vel, acc = path(tsym)
    w2z, dw2z = spin(tsym) if spin is not None else (ca.MX(0), ca.MX(0))
    ref_f = ca.Function("ref", [tsym], [ca.vertcat(vel, acc, w2z, dw2z), pos])
    ode = _inverse_ode(compile)
    pd = _NO_DRIVE if robot.p_drive is None else np.asarray(robot.p_drive, float)
    Z = ca.MX.sym("Z", _NZ)
    P = ca.MX.sym("P", N_PARAMS + N_DRIVE)
    rhs = ode(Z, ref_f(Z[_Z_T])[0], P[:N_PARAMS], P[N_PARAMS:])
    dae = {"x": Z, "p": P, "ode": rhs}
    pvals = np.r_[robot.p_robot, pd]
    h = 1.0 / SAMPLE_RATE_HZ
    per_chunk = max(1, int(round(chunk_s * SAMPLE_RATE_HZ)))
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 100000}
    integrators: dict[int, ca.Function] = {}

    def integrator(m: int) -> ca.Function:
        if m not in integrators:
            grid = [h * (i + 1) for i in range(m)]
            integrators[m] = ca.integrator("inverse_sf", "cvodes", dae, 0.0, grid, opts)
        return integrators[m]

    r0 = np.array(ref_f(0.0)[0]).ravel()
    Z0 = np.zeros(_NZ)
    q0 = np.asarray(quat0, dtype=float)
    Z0[_Z_QUAT] = q0 / np.linalg.norm(q0)
    Z0[_Z_ANG] = wheel_angles0
    Z0[_Z_RATE] = initial_wheel_rates(robot, (r0[0], r0[1]), r0[4])
    rows = [Z0[None, :]]
    k, Zk, error = 0, Z0, ""
    cos_tilt_min = None if tilt_limit_deg is None else np.cos(np.radians(tilt_limit_deg))
    while k < n:
        m = min(per_chunk, n - k)
        try:
            out = np.array(integrator(m)(x0=Zk, p=pvals)["xf"]).T
        except RuntimeError as exc:
            error = f"CVODES failed at t = {t_grid[k]:.3f} s ({exc})".splitlines()[0]
            break
        c2 = np.cos(out[:, 1])
        tilt = c2 * np.cos(out[:, 2])
        bad = ~np.all(np.isfinite(out), axis=1) | (np.abs(c2) < COS_MARGIN)
        if cos_tilt_min is not None:
            bad |= tilt < cos_tilt_min
        if np.any(bad):
            j = int(np.argmax(bad))
            rows.append(out[:j])
            tj = t_grid[k + 1 + j]
            if np.abs(c2[j]) < COS_MARGIN or not np.all(np.isfinite(out[j])):
                error = f"cos(q2) = {c2[j]:.3g} at t = {tj:.3f} s: the platform rolled 90 deg"
            else:
                error = (f"the platform tilted {np.degrees(np.arccos(tilt[j])):.1f} deg at "
                         f"t = {tj:.3f} s, past the limit of {tilt_limit_deg:g} deg")  # fmt: skip
            break
        rows.append(out)
        Zk = out[-1]
        k += m
    Zs = np.vstack(rows)
    t = t_grid[: len(Zs)]
    return _assemble(robot, ref_f, t, Zs, pd, t_start, error)


def _assemble(robot, ref_f, t, Zs, pd, t_start, error) -> InverseRun:
    """States, torques and energies on the samples (batched with map)."""
    n = len(t)
    refs, poss = ref_f.map(n)(t[None, :])
    refs, poss = np.array(refs).T, np.array(poss).T
    X = np.zeros((n, N_STATE))
    X[:, XY] = poss
    X[:, PLATFORM] = Zs[:, _Z_P]
    X[:, QUAT] = Zs[:, _Z_QUAT]
    X[:, WHEEL_ANGLES] = Zs[:, _Z_ANG]
    X[:, XY_RATES] = refs[:, 0:2]
    X[:, W2Z] = refs[:, 4]
    X[:, WHEEL_RATES] = Zs[:, _Z_RATE]
    p, v = X[:, PLATFORM].T, X[:, SPEEDS].T
    dvu = refs[:, [2, 3, 5]].T
    dva, tau = underactuated_sf_p().map(n)(p, v, dvu, robot.p_robot, pd)
    fns = parametric_functions(True)
    T, V = fns["energy_sf"].map(n)(p, v, robot.p_robot, pd)
    tilt = np.degrees(np.arccos(np.clip(np.cos(Zs[:, 1]) * np.cos(Zs[:, 2]), -1, 1)))
    wall = time.perf_counter() - t_start
    if error:
        log.info("inverse dynamics stopped: %s", error)
    return InverseRun(
        t=t,
        X=X,
        dv=np.column_stack([dvu.T, np.array(dva).T]),
        tau=np.array(tau).T,
        work=Zs[:, _Z_WORK],
        T=np.array(T).ravel(),
        V=np.array(V).ravel(),
        max_tilt_deg=float(np.max(tilt)),
        wall_time_s=wall,
        error=error,
    )
