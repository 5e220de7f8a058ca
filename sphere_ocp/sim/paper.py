"""The paper's section 4: inverse dynamics along the S-curve (eqs. 26-28).

Step 1 prescribes x, y, q4 and their derivatives; step 2 solves the three
unactuated rows for the wheel accelerations and integrates the wheel rates,
the dependent coordinates and the motor work with CVODES; step 3 reads the
torques off the three actuated rows.
"""

from __future__ import annotations

import contextlib
import io
import logging
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.errors import SingularityError, SphereOcpError
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.kinematics import wheel_geometry
from sphere_ocp.model.params import N_PARAMS
from sphere_ocp.model.robot import parametric_functions
from sphere_ocp.schema import SAMPLE_RATE_HZ  # the CSVs' rate, re-exported here
from sphere_ocp.sim.checks import COS_MARGIN, check_margin
from sphere_ocp.sim.reference import SCurve, s_curve_motion

log = logging.getLogger(__name__)


# State of the ODE: dependent coordinates, wheel angles, wheel rates, work, time.
_STATE = ("q1", "q2", "q3", "q5", "q6", "q7", "q8", "q9", "w7", "w8", "w9", "work", "t")
_Q2, _Q5 = _STATE.index("q2"), _STATE.index("q5")
_ANGLES_1_3 = slice(_STATE.index("q1"), _STATE.index("q3") + 1)  # platform q1, q2, q3
_ANGLES_5_9 = slice(_Q5, _STATE.index("q9") + 1)  # shell q5, q6 and the wheels' q7, q8, q9
_RATES = slice(_STATE.index("w7"), _STATE.index("w9") + 1)  # wheel rates [rad/s]
_WORK, _TIME = _STATE.index("work"), _STATE.index("t")


@dataclass
class PaperRun:
    """Result of :func:`run_paper`; every array is sampled on ``t`` (100 Hz).

    Attributes
    ----------
    t : (n,) [s]
    q_full : (n, 11) (x, y [m], q1..q9 [rad])
    dq : (n, 6) (x', y' [m/s], q4', q7', q8', q9' [rad/s])
    ddq_a : (n, 3) wheel accelerations [rad/s^2]
    rates : (n, 5) (q1', q2', q3', q5', q6') [rad/s]
    tau : (n, 3) motor torques [N m]
    power : (n, 3) tau_j q_{6+j}' [W]
    T, V, work : (n,) [J]; ``work`` is the motor work integrated as a quadrature.
    """

    t: np.ndarray
    q_full: np.ndarray
    dq: np.ndarray
    ddq_a: np.ndarray
    rates: np.ndarray
    tau: np.ndarray
    power: np.ndarray
    T: np.ndarray
    V: np.ndarray
    work: np.ndarray
    reference: SCurve
    wall_time_s: float
    rtol: float
    info: dict = field(default_factory=dict)

    @property
    def energy_residual(self) -> np.ndarray:
        """(T + V)(t) - (T + V)(0) - W(t) [J]."""
        E = self.T + self.V
        return E - E[0] - self.work

    @property
    def T2(self) -> np.ndarray:
        """Kinetic energy by the energy balance: T2(t_k) = T1(t_{k-1}) + dW - dV [J]."""
        T2 = np.empty_like(self.T)
        T2[0] = self.T[0]
        T2[1:] = self.T[:-1] + np.diff(self.work) - np.diff(self.V)
        return T2


def initial_wheel_rates(robot: SphereRobot, v_xy: tuple[float, float], w2z: float = 0.0):
    """Wheel rates with the platform upright and not rotating (w1 = 0) [rad/s].

    The contact constraint ``(l + r) a_j . (w2 - w1) = r q_{6+j}'`` with
    ``w2 = (-y'/R, x'/R, w2z)`` and ``R01 = I``.
    """
    p = robot.params
    R = p.R
    w2 = np.array([-v_xy[1] / R, v_xy[0] / R, w2z])
    return (R / p.r) * _wheel_axes(p.alpha, p.psi0) @ w2


@lru_cache(maxsize=64)
def _wheel_axes(alpha: float, psi0: float) -> np.ndarray:
    """The wheels' spin axes as rows a_j^T (3x3) in the platform frame (read-only)."""
    _, a = wheel_geometry(alpha, psi0)
    axes = np.ascontiguousarray(np.array(a).T)
    axes.flags.writeable = False
    return axes


def _ode_function() -> ca.Function:
    """``f(X, p_ref, p_robot) -> X'``: the step-2 ODE for any robot and any S-curve.

    ``p_ref = (A1, A2, sigma, omega, phi)``. Parameters are inputs, so one compiled
    library serves every robot and reference.
    """
    fns = parametric_functions()
    X = ca.SX.sym("X", len(_STATE))
    pref = ca.SX.sym("p_ref", 5)
    P = ca.SX.sym("p_robot", N_PARAMS)
    w = X[_RATES]
    t = X[_TIME]
    A1, A2, sigma, omega, phi = (pref[i] for i in range(5))
    pos, vel, acc = s_curve_motion(t, A1, A2, sigma, omega, phi, lib=ca)
    q = ca.vertcat(X[_ANGLES_1_3], pos[2], X[_Q5])
    dq = ca.vertcat(vel[0], vel[1], vel[2], w)
    ddq_a, tau = fns["underactuated_inverse"](q, dq, ca.vertcat(*acc), P)
    rates = fns["dependent_rates"](q, dq, P)
    ode = ca.vertcat(rates, w, ddq_a, ca.dot(tau, w), 1)
    return ca.Function("paper_ode", [X, pref, P], [ode], ["X", "p_ref", "p_robot"], ["dX"])


def run_paper(
    robot: SphereRobot | None = None,
    duration: float = 10.0,
    reference: SCurve | None = None,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    chunk_s: float = 1.0,
    compile: bool = True,
) -> PaperRun:
    """Run the paper's inverse-dynamics simulation of the S-curve.

    Parameters
    ----------
    robot : SphereRobot, optional
        Defaults to the paper's robot.
    duration : float
        Length of the run [s] (> 0).
    reference : SCurve, optional
        Defaults to the paper's S-curve.
    rtol, atol : float
        CVODES tolerances.
    chunk_s : float
        The run is integrated in chunks of this length [s]; the coordinate
        singularities are checked between samples.
    compile : bool
        Evaluate the ODE as compiled C (cached; one library for every robot and
        S-curve). False: CasADi's virtual machine.

    Returns
    -------
    PaperRun

    Raises
    ------
    SingularityError
        If cos(q5) or cos(q2) comes close to zero.
    """
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration!r}")
    robot = SphereRobot() if robot is None else robot
    ref = SCurve() if reference is None else reference
    t_start = time.perf_counter()
    n = int(round(duration * SAMPLE_RATE_HZ))
    if abs(n / SAMPLE_RATE_HZ - duration) > 1e-9:
        raise ValueError(f"duration must be a multiple of 1/{SAMPLE_RATE_HZ} s, got {duration!r}")
    t_grid = np.linspace(0.0, duration, n + 1)

    # Initial state (spec): all angles 0, platform not rotating, shell rolling with the
    # reference velocity.
    (x0, y0, q40), (vx0, vy0, q4d0), _ = ref.evaluate(0.0)
    X0 = np.zeros(len(_STATE))
    X0[_RATES] = initial_wheel_rates(robot, (vx0, vy0), q4d0)

    per_chunk = max(1, int(round(chunk_s * SAMPLE_RATE_HZ)))
    h = 1.0 / SAMPLE_RATE_HZ
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000}
    integ_cache: dict[int, ca.Function] = {}
    f = compile_function(_ode_function(), derivatives=1, compile=compile, fallback=True)
    x_sym = ca.MX.sym("X", len(_STATE))
    params = ca.MX.sym("params", 5 + N_PARAMS)
    dae = {"x": x_sym, "p": params, "ode": f(x_sym, params[:5], params[5:])}
    pvals = np.r_[ref.A1, ref.A2, ref.sigma, ref.omega, ref.phi, robot.p_robot]

    def integrator(m: int) -> ca.Function:
        if m not in integ_cache:
            grid = [h * (i + 1) for i in range(m)]
            integ_cache[m] = ca.integrator("paper", "cvodes", dae, 0.0, grid, opts)
        return integ_cache[m]

    states = [X0]

    def accept(rows: np.ndarray, k0: int) -> None:
        """Keep the samples ``k0 + 1 ..`` up to the first one past a margin (raises there)."""
        tt = t_grid[k0 + 1 : k0 + 1 + len(rows)]
        for col, what, hint in _MARGINS:
            cosv = np.cos(rows[:, col])
            bad = ~np.isfinite(cosv) | (np.abs(cosv) < COS_MARGIN)
            if np.any(bad):
                states.append(rows[: int(np.argmax(bad))])
            check_margin(tt, cosv, what, hint)
        states.append(rows)

    def integrate(m: int, x0: np.ndarray) -> tuple[np.ndarray | None, str]:
        """The next ``m`` samples from ``x0``, or None and CVODES's reason."""
        with _cvodes_messages() as messages:
            try:
                return np.array(integrator(m)(x0=x0, p=pvals)["xf"]).T, ""
            except RuntimeError as exc:
                reason = str(exc).strip().splitlines()[-1]
        return None, "\n".join([*messages, reason])

    k = 0
    Xk = X0
    try:
        while k < n:
            m = min(per_chunk, n - k)
            out, why = integrate(m, Xk)
            if out is None:
                # Redo the chunk one sample at a time: keep every sample up to the failure.
                stopped = _cvodes_time(t_grid[k], why)
                for _ in range(m):
                    row, why = integrate(1, Xk)
                    if row is None:
                        raise _failure(t_grid[k], Xk, why)
                    try:
                        accept(row, k)
                    except SingularityError as exc:
                        raise SingularityError(
                            f"{exc} (CVODES could not integrate past it: it stopped {stopped})"
                        ) from None
                    Xk = row[-1]
                    k += 1
                continue
            accept(out, k)
            Xk = out[-1]
            k += m
    except SphereOcpError as exc:
        X = np.vstack(states)
        exc.partial = _assemble(robot, ref, t_grid[: len(X)], X, t_start, rtol)
        raise
    return _assemble(robot, ref, t_grid, np.vstack(states), t_start, rtol)


#: CVODES's time in its messages ("At t = 0.726258, mxstep steps taken ...").
_CVODES_T = re.compile(r"\bt = ([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")


@contextlib.contextmanager
def _cvodes_messages() -> Iterator[list[str]]:
    """Send CVODES's own messages to the log (DEBUG), not the terminal.

    CasADi prints SUNDIALS' warnings and errors to Python's ``sys.stderr``; they are
    caught here, logged one record a line, and their lines are put into the yielded
    list (filled when the block ends).
    """
    buf = io.StringIO()
    lines: list[str] = []
    try:
        with contextlib.redirect_stderr(buf):
            yield lines
    finally:
        lines.extend(line for line in buf.getvalue().splitlines() if line.strip())
        for line in lines:
            log.debug("CVODES: %s", line)


def _cvodes_time(t0: float, messages: str) -> str:
    """Where CVODES stopped, as text: its last reported time (relative to the call's
    start ``t0``), else after the sample at ``t0``."""
    found = _CVODES_T.findall(messages)
    if found:
        return f"at t = {t0 + float(found[-1]):.3f} s"
    return f"between t = {t0:.2f} s and t = {t0 + 1.0 / SAMPLE_RATE_HZ:.2f} s"


def _failure(t0: float, X: np.ndarray, messages: str) -> SphereOcpError:
    """The error of an integration step from the sample ``X`` at ``t0`` that failed."""
    c5, c2 = float(np.cos(X[_Q5])), float(np.cos(X[_Q2]))
    when = _cvodes_time(t0, messages)
    last = messages.strip().splitlines()[-1] if messages.strip() else "no message"
    if min(abs(c5), abs(c2)) < 0.2:
        (what, c, hint) = ("cos(q5)", c5, _MARGINS[0][2]) if abs(c5) <= abs(c2) else (
            "cos(q2)", c2, _MARGINS[1][2])  # fmt: skip
        return SingularityError(
            f"CVODES stopped {when} with {what} = {c:.3g} at the last sample (t = {t0:.2f} s): "
            f"the paper's coordinates are singular at {what} = 0; {hint}"
        )
    return SphereOcpError(f"CVODES failed {when} (last sample t = {t0:.2f} s): {last}")


_MARGINS = (
    (
        _Q5,
        "cos(q5)",
        "the shell has rolled about 90 deg sideways in the paper's angles; "
        "the singularity-free variant (planner) has no such limit",
    ),
    (_Q2, "cos(q2)", "the platform has rolled about 90 deg"),
)


def _assemble(robot, ref, t_grid, X, t_start, rtol) -> PaperRun:
    """Torques (eq. 28), rates and energies on the samples, batched with map."""
    # Post-processing: references, eq. (28) torques, energies (batched with map).
    pos, vel, acc = ref.evaluate(t_grid)
    qk = np.column_stack([X[:, _ANGLES_1_3], pos[2], X[:, _Q5]])
    dq = np.column_stack([vel[0], vel[1], vel[2], X[:, _RATES]])
    ddq_u = np.column_stack(acc)
    N = len(t_grid)
    ddq_a, tau = robot.underactuated_inverse.map(N)(qk.T, dq.T, ddq_u.T)
    rates = robot.dependent_rates.map(N)(qk.T, dq.T)
    T, V = robot.energy.map(N)(qk.T, dq.T)
    ddq_a, tau, rates = (np.array(a).T for a in (ddq_a, tau, rates))
    T, V = np.array(T).ravel(), np.array(V).ravel()
    q_full = np.column_stack([pos[0], pos[1], X[:, _ANGLES_1_3], pos[2], X[:, _ANGLES_5_9]])
    power = tau * dq[:, 3:6]
    wall = time.perf_counter() - t_start
    log.info("paper run: %d samples in %.2f s", N, wall)
    return PaperRun(
        t=t_grid,
        q_full=q_full,
        dq=dq,
        ddq_a=ddq_a,
        rates=rates,
        tau=tau,
        power=power,
        T=T,
        V=V,
        work=X[:, _WORK],
        reference=ref,
        wall_time_s=wall,
        rtol=rtol,
    )
