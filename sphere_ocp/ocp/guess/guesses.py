"""Initial guesses: trajectories ``X(t)`` (18 states) and per-interval torques."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess.routes import guess_horizon, route, timed_route
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.problem.reference import Reference
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.sim.inverse import InverseRun, run_inverse
from sphere_ocp.sim.paths import TablePath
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


@dataclass(frozen=True)
class Trajectory:
    """A guess: ``X_of_t(t) -> (n, 18)`` and ``tau_of_t(t) -> (n, 3)`` on ``[0, T]``.

    ``source`` is the earlier result it was taken from (:func:`from_result`, not
    stretched): a solve of the same layout starts from its primal and dual vectors.
    """

    T: float
    X_of_t: Callable[[np.ndarray], np.ndarray]
    tau_of_t: Callable[[np.ndarray], np.ndarray]
    source: OcpResult | None = None


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.column_stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])  # fmt: skip


def quat_from_zxy(a1, a2, a3) -> np.ndarray:
    """Quaternions (n, 4) of Rz(a1) Rx(a2) Ry(a3)."""
    a1, a2, a3 = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (a1, a2, a3))
    z = np.zeros_like(a1)
    qz = np.column_stack([np.cos(a1 / 2), z, z, np.sin(a1 / 2)])
    qx = np.column_stack([np.cos(a2 / 2), np.sin(a2 / 2), z, z])
    qy = np.column_stack([np.cos(a3 / 2), z, np.sin(a3 / 2), z])
    return _quat_mul(_quat_mul(qz, qx), qy)


def integrate_quat(t: np.ndarray, w_world: np.ndarray, q0=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """Integrate ``quat' = 1/2 (0, w) (x) quat`` on samples by the exponential map, (n, 4)."""
    out = np.empty((len(t), 4))
    out[0] = q0
    for k in range(len(t) - 1):
        wm = 0.5 * (w_world[k] + w_world[k + 1])
        ang = np.linalg.norm(wm) * (t[k + 1] - t[k])
        axis = wm / np.linalg.norm(wm) if ang > 0 else np.zeros(3)
        dq = np.r_[np.cos(ang / 2), np.sin(ang / 2) * axis]
        out[k + 1] = _quat_mul(dq[None, :], out[k : k + 1])[0]
    return out


def _interpolator(t: np.ndarray, X: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def f(tq):
        tq = np.atleast_1d(np.asarray(tq, dtype=float))
        return np.column_stack([np.interp(tq, t, X[:, i]) for i in range(X.shape[1])])

    return f


def wheel_rates_upright(robot: SphereRobot, vxy: np.ndarray, w2z: np.ndarray) -> np.ndarray:
    """Wheel rates (n, 3) with the platform upright and not rotating."""
    from sphere_ocp.sim.paper import initial_wheel_rates

    return np.array(
        [initial_wheel_rates(robot, (a, b), c) for (a, b), c in zip(vxy, w2z, strict=True)]
    )


def from_paper_run(robot: SphereRobot, problem: OcpProblem) -> Trajectory:
    """The paper's under-actuated inverse dynamics along an S-curve reference."""
    from sphere_ocp.sim.paper import run_paper

    T = guess_horizon(problem)
    ref = _reference(problem)
    run = run_paper(robot, duration=round(T * 100) / 100, reference=ref.s_curve)
    q = run.q_full
    quat = quat_from_zxy(q[:, 5], q[:, 6], q[:, 7])
    w2z = run.dq[:, 2] + np.sin(q[:, 6]) * run.rates[:, 4]
    # q_full = (x, y, q1 .. q9), dq = (x', y', q4', q7', q8', q9'): the paper's coordinates.
    X = np.empty((len(run.t), N_STATE))
    X[:, XY] = q[:, 0:2]
    X[:, PLATFORM] = q[:, 2:5]
    X[:, QUAT] = quat
    X[:, WHEEL_ANGLES] = q[:, 8:11]
    X[:, XY_RATES] = run.dq[:, 0:2]
    X[:, W2Z] = w2z
    X[:, WHEEL_RATES] = run.dq[:, 3:6]
    return Trajectory(T, _interpolator(run.t, X), _interpolator(run.t, run.tau))


def kinematic(
    robot: SphereRobot, T: float, t: np.ndarray, pos: np.ndarray, w2z: np.ndarray | None = None
) -> Trajectory:
    """Platform upright, shell rolling along ``pos`` with spin ``w2z``, zero torques.

    ``pos`` is (n, 2) (x, y) [m], or (n, 3) (x, y, q4) whose q4 rate is the spin
    when ``w2z`` is not given (the paper's heading); ``w2z`` (n,) [rad/s]."""
    vel = np.gradient(pos, t, axis=0)
    spin = (vel[:, 2] if pos.shape[1] > 2 else np.zeros(len(t))) if w2z is None else w2z
    R = robot.params.R
    w_world = np.column_stack([-vel[:, 1] / R, vel[:, 0] / R, spin])
    quat = integrate_quat(t, w_world)
    wr = wheel_rates_upright(robot, vel[:, :2], spin)
    ang = np.vstack(
        [np.zeros(3), np.cumsum(0.5 * (wr[1:] + wr[:-1]) * np.diff(t)[:, None], axis=0)]
    )
    X = np.zeros((len(t), N_STATE))
    X[:, XY] = pos[:, 0:2]
    X[:, QUAT] = quat
    X[:, WHEEL_ANGLES] = ang
    X[:, XY_RATES] = vel[:, 0:2]
    X[:, W2Z] = spin
    X[:, WHEEL_RATES] = wr
    return Trajectory(T, _interpolator(t, X), lambda tq: np.zeros((len(np.atleast_1d(tq)), 3)))


def _boundary(cons, name: str, default: float) -> float:
    """The middle of a boundary constraint's bounds, or ``default`` if it has none."""
    for c in cons:
        if c.name == name:
            return 0.5 * (c.lower + c.upper) if np.isfinite(c.lower + c.upper) else default
    return default


def _samples(T: float) -> np.ndarray:
    return np.linspace(0.0, T, max(201, int(round(T * 100)) + 1))


def _spin_reference(problem: OcpProblem, t: np.ndarray) -> np.ndarray:
    """The spin w2z [rad/s] a guess should have: the heading reference under ``spin``,
    else 0."""
    hd = problem.heading_term
    if hd is not None and hd.kind == "spin":
        return problem.heading_reference(t)
    return np.zeros(len(t))


def kinematic_from_reference(robot: SphereRobot, problem: OcpProblem) -> Trajectory:
    """``kinematic`` along the reference (``guess.kind: kinematic``)."""
    ref = _reference(problem)
    T = guess_horizon(problem)
    t = _samples(T)
    hd = problem.heading_term
    if hd is not None and hd.kind == "shell_q4":
        return kinematic(robot, T, t, ref.evaluate(t))  # q4 column (or 0): its rate spins
    return kinematic(robot, T, t, ref.evaluate(t)[:, :2], _spin_reference(problem, t))


def around_obstacles(
    robot: SphereRobot, problem: OcpProblem, choice: int = 0, *, inverse: bool = False
) -> Trajectory:
    """The kinematic guess along the route around the zones and through the via-points
    (:func:`sphere_ocp.ocp.guess.routes.route`, its ``choice``-th side word): the polyline
    rounded, then timed from rest to rest over the guess's horizon; spin as at the start.

    With ``inverse``, the under-actuated inverse dynamics along that timed route
    instead (:func:`along_path`; ``guess.kind: inverse``).

    Raises
    ------
    sphere_ocp.ocp.guess.visibility.NoPathError
        When no path leads around the zones.
    """
    T = guess_horizon(problem)
    t = _samples(T)
    pos = timed_route(problem, t, choice)[0]
    return along_path(robot, problem, t, pos, inverse=inverse)


def along_path(
    robot: SphereRobot, problem: OcpProblem, t: np.ndarray, pos: np.ndarray, *, inverse: bool
) -> Trajectory:
    """A guess along the timed path ``pos`` (len(t), 2) [m] on ``t`` [s] from 0 to the
    guess's horizon: the kinematic one (platform upright, zero torque, the initial
    spin), or with ``inverse`` the under-actuated inverse dynamics along it (the
    platform's swing and the torques that roll the shell along the path without spin),
    falling back to the kinematic guess where the inverse dynamics leaves its domain."""
    T = float(t[-1])
    if inverse:
        Tr = round(T * 100) / 100
        run = run_inverse(
            robot, TablePath(tuple(t), tuple(pos[:, 0]), tuple(pos[:, 1])).symbolic, Tr,
            tilt_limit_deg=inverse_domain_deg(problem), compile=problem.solver.compile,
        )  # fmt: skip
        if run.success:
            return Trajectory(T, _interpolator(run.t, run.X), _interpolator(run.t, run.tau))
        log.info("guess: the inverse dynamics stopped (%s); a kinematic guess instead", run.error)
    return kinematic(robot, T, t, pos, np.full(len(t), _boundary(problem.initial, "w2z", 0.0)))


def straight(robot: SphereRobot, problem: OcpProblem, *, inverse: bool = False) -> Trajectory:
    """Along the reference's path if there is one (:func:`kinematic_from_reference`);
    without one, around the obstacles and through the via-points if there are any
    (:func:`around_obstacles`); else from the initial position and velocity to the final
    ones on a cubic (the smoothstep between rest states), or on at the initial velocity
    without a final position.

    With ``inverse`` (``guess.kind: inverse``), the under-actuated inverse dynamics
    along the same path (:func:`from_reference` along a reference)."""
    if problem.reference is not None:
        return from_reference(robot, problem) if inverse else kinematic_from_reference(
            robot, problem)  # fmt: skip
    if problem.obstacles or problem.via:
        return around_obstacles(robot, problem, problem.guess.route, inverse=inverse)
    T = guess_horizon(problem)
    ini, fin = problem.initial, problem.final
    p0 = np.array([_boundary(ini, n, 0.0) for n in ("x", "y")])
    v0 = np.array([_boundary(ini, n, 0.0) for n in ("dx", "dy")])
    has_final = any(c.name in ("x", "y") for c in fin)
    if not has_final:
        p1 = p0 + v0 * T
        v1 = v0
    else:
        p1 = np.array([_boundary(fin, n, p0[i] + v0[i] * T) for i, n in enumerate(("x", "y"))])
        v1 = np.array([_boundary(fin, n, 0.0) for n in ("dx", "dy")])
    t = np.linspace(0.0, T, 401)
    s = (t / T)[:, None]
    # cubic Hermite: positions and velocities at both ends
    pos = ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * T * v0
           + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * T * v1)  # fmt: skip
    return along_path(robot, problem, t, pos, inverse=inverse)


def _reference(problem: OcpProblem) -> Reference:
    """The problem's reference; a guess taken from it needs one."""
    if problem.reference is None:
        raise ValueError(f"problem {problem.name!r} has no reference to take a guess from")
    return problem.reference


def inverse_domain_deg(problem: OcpProblem) -> float:
    """The largest platform tilt [deg] the inverse-dynamics guess may reach.

    Past it, the prescribed path has excited a swing of the pendulum that the plan
    will have to avoid, and a kinematic guess is better. It is the problem's tilt
    limit plus 15 deg (at most 60 deg), and 60 deg without a limit: a guess that
    overshoots the limit by a few degrees is still far better than a kinematic one,
    while one that swings far past it is worse (measured: docs/benchmarks.md,
    "sphere_ocp.ocp.guess.guesses.inverse_domain_deg").
    """
    lim = problem.limits.tilt_max_deg
    return 60.0 if lim is None else min(lim + 15.0, 60.0)


def inverse_spin(problem: OcpProblem) -> Callable[[ca.MX], tuple] | None:
    """The shell spin the under-actuated inverse holds along a problem's reference:
    ``spin(t) -> (w2z, w2z')`` for :func:`sphere_ocp.sim.inverse.run_inverse`.

    Under the heading ``spin``: its reference, the table's ``w2z`` column or
    ``heading.value`` (default 0). Under ``platform_yaw``, ``shell_q4`` or no heading:
    None, a shell that rolls without spinning (w2z = 0); the inverse then prescribes
    no platform yaw or q4, which follow from the dynamics.
    """
    ref, hd = problem.reference, problem.heading_term
    if hd is None or hd.kind != "spin":
        return None
    if ref is not None and ref.kind == "table" and ref.heading:
        return ref.heading_symbolic
    value = 0.0 if hd.value is None else float(hd.value)
    return lambda t: (ca.MX(value), ca.MX(0.0))


def from_inverse(robot: SphereRobot, problem: OcpProblem) -> InverseRun:
    """The under-actuated inverse dynamics along the reference, with the spin held to
    its reference (:func:`inverse_spin`, :func:`sphere_ocp.sim.inverse.run_inverse`);
    it stops at the tilt of :func:`inverse_domain_deg`."""
    ref = _reference(problem)
    T = guess_horizon(problem)
    return run_inverse(
        robot, ref.symbolic, round(T * 100) / 100, spin=inverse_spin(problem),
        tilt_limit_deg=inverse_domain_deg(problem), compile=problem.solver.compile,
    )  # fmt: skip


def from_reference(robot: SphereRobot, problem: OcpProblem) -> Trajectory:
    """The default guess of a reference (``guess.kind: reference``).

    * heading ``shell_q4``: the paper's inverse dynamics for an S-curve, else the
      kinematic guess (:func:`kinematic_from_reference`);
    * heading ``spin`` or ``platform_yaw``: the under-actuated inverse dynamics on the
      singularity-free speeds (:func:`from_inverse`), the spin held to its reference
      (``spin``) or to 0 (``platform_yaw``: the platform's yaw then follows from the
      dynamics, and the plan turns it to its reference); where the inverse leaves
      its domain, the kinematic guess, with one log line saying so.
    """
    ref = _reference(problem)
    hd = problem.heading_term
    if hd is not None and hd.kind == "shell_q4":
        if ref.kind == "s_curve":
            return from_paper_run(robot, problem)
        return kinematic_from_reference(robot, problem)
    run = from_inverse(robot, problem)
    if run.success:
        T = guess_horizon(problem)
        return Trajectory(T, _interpolator(run.t, run.X), _interpolator(run.t, run.tau))
    log.info("guess: the inverse dynamics stopped (%s); a kinematic guess instead", run.error)
    return kinematic_from_reference(robot, problem)


def from_result(result: OcpResult, T: float | None = None) -> Trajectory:
    """An earlier solution, stretched to horizon ``T`` if given.

    Unstretched, the trajectory keeps ``result`` as its ``source``: a problem with the
    same scheme, mesh and constraint rows (a neighbouring robot, motor, reference or
    weights) is then warm-started from the result's primal and dual vectors
    (:func:`sphere_ocp.ocp.solving.solver.solve`); otherwise from the sampled trajectory.
    """
    Tr = result.final_time
    T = Tr if T is None else T
    source = result if T == Tr else None
    scale = Tr / T

    def X_of_t(t):
        X = result.sample(np.asarray(t) * scale)
        X[:, SPEEDS] *= scale  # speeds scale with the time stretch
        return X

    return Trajectory(
        T, X_of_t, lambda t: result.controls(np.asarray(t) * scale) * scale**2, source=source
    )


def make_guess(robot: SphereRobot, problem: OcpProblem) -> Trajectory:
    """The guess the problem asks for (:attr:`OcpProblem.guess_kind`), over
    :func:`sphere_ocp.ocp.guess.routes.guess_horizon`.

    Raises
    ------
    sphere_ocp.ocp.guess.visibility.NoPathError
        With obstacles, when no path leads from the start to the goal around them.
    """
    g, kind = problem.guess, problem.guess_kind
    if problem.obstacles:
        route(problem)  # a walled-in goal fails here, before any solve
    if kind == "file":
        if g.file is None:
            raise ValueError("a guess of kind 'file' needs its file")
        return from_result(OcpResult.load(g.file), guess_horizon(problem))
    if kind == "reference":
        return from_reference(robot, problem)
    if kind == "kinematic":
        return kinematic_from_reference(robot, problem)
    return straight(robot, problem, inverse=kind == "inverse")
