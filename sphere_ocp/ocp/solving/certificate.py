"""A-posteriori certificate of a plan (Kelly 2017, section 5).

One re-simulation: CVODES integrates the full model (explicit forward dynamics, not
the implicit form the planner imposes) from the plan's initial state under the plan's
piecewise-constant torques, on a dense grid (:func:`dense_grid`: at least
:data:`DENSE_RATE_HZ` and :data:`MIN_DENSE_STEPS` steps per mesh interval, the mesh
points included). From that one run:

1. at the mesh points, its states are compared with the plan's (``max_dev_*``);
2. on the whole grid, its states are compared with the collocation polynomial ``P``,
   which is what ``solution.csv`` and :meth:`~sphere_ocp.ocp.solving.result.OcpResult.sample`
   give between the mesh points (``max_dense_dev_*``): a polynomial that is right at
   the mesh points but wrong between them (too coarse a mesh for the motion) fails
   here, in metres and radians;
3. ``min_clearance_m`` takes its path.

Thresholds (:data:`THRESHOLDS`, owned by :data:`sphere_ocp.schema.CERTIFICATE_THRESHOLDS`)
and why:

* ``max_dev_xy_m <= 1e-3``: 1 mm, a hundredth of the S-curve's 0.1 m amplitude
  and well under any tracking error that matters for a 0.31 m ball.
* ``max_dev_q4_rad``, ``max_dev_platform_rad`` and ``max_dev_shell_rad <= 1e-3``
  rad (0.06 deg): the same relative size for angles (1 mm at the shell's radius is
  3e-3 rad). ``max_dev_shell_rad`` is the rotation angle between the planned and the
  re-simulated shell orientations, ``2 atan2(|vec(q1^-1 q2)|, |w|)``
  (:func:`rotation_angle`): it bounds every Euler angle's change away from the
  gimbal point and, unlike q4, is defined at every orientation (model-spec,
  "Heading"). So the same 1e-3 rad applies.
* ``max_dev_q4_rad`` is None, and decides nothing, where the plan's |q5| exceeds
  :data:`~sphere_ocp.schema.CERTIFICATE_Q4_MAX_Q5_DEG` (80 deg) anywhere: at
  |q5| = 90 deg q4 is undefined, and near it a tiny rotation moves q4 by a large
  angle, so its deviation would fail plans that are right. ``max_dev_shell_rad``
  covers the shell's orientation there. The threshold map keeps the q4 key (the
  summary's ``thresholds`` shows it as null then), so the set of keys never changes.
* ``max_dense_dev_xy_m``, ``max_dense_dev_platform_rad`` and
  ``max_dense_dev_shell_rad <= 1e-3`` (m, rad): the same quantities as the mesh
  points' and the same reasons; between the points the plan is what a user reads
  and executes (the CSV at 100 Hz), so it is held to the same bound. q4 has no dense
  figure: the shell's rotation angle covers the orientation everywhere.
* ``quat_norm_error <= 1e-4``: the quaternion's norm is an invariant of the exact
  motion, so its drift measures the discretisation error of the orientation
  directly; 1e-4 is a tenth of the angle thresholds.
* ``min_clearance_m >= 0`` (only with obstacles; null otherwise): the smallest
  distance of the re-simulated shell centre on the dense grid to a zone's centre
  minus its keep-out radius ``radius + R + margin`` (R = l + r). Below zero the robot
  enters a zone's margin between the plan's points or off the plan. The planner keeps
  a point allowance on top of the keep-out radius at its state points, which covers
  the chord between points and ``max_dev_xy_m`` (:mod:`sphere_ocp.ocp.guess.obstacles`).
* ``max_midpoint_residual`` has no threshold (a diagnostic, null in ``thresholds``):
  ``|P' - f(P, tau)|`` halfway between collocation points, each component relative to
  its largest derivative along the plan. It is dimensionless, and a relative slope
  error says nothing of how far the plan is from the motion: a 1 % slope error on a
  component that barely moves is far under a millimetre. The dense deviations measure
  that in metres and radians.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from sphere_ocp.errors import SphereOcpError
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess.obstacles import clearances
from sphere_ocp.ocp.solving.result import Certificate, OcpResult
from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.ocp.transcriptions.heading import shell_angles
from sphere_ocp.schema import (
    CERTIFICATE_FIGURES,
    CERTIFICATE_Q4_MAX_Q5_DEG,
    CERTIFICATE_THRESHOLDS,
    DENSE_DEVIATION_CRITERIA,
    DEVIATION_CRITERIA,
)
from sphere_ocp.sim.forward import simulate_sf, state_derivative
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, XY

if TYPE_CHECKING:
    from sphere_ocp.ocp.problem.ocp_problem import OcpProblem

log = logging.getLogger(__name__)

#: The dense grid's least rate [Hz]: that of ``solution.csv`` (model-spec, "CSV outputs").
DENSE_RATE_HZ = 100.0
#: The dense grid's least number of steps per mesh interval, so that every interval is
#: also seen between its mesh points, however short.
MIN_DENSE_STEPS = 2

THRESHOLDS = CERTIFICATE_THRESHOLDS
"""Each criterion's threshold (re-exported from :mod:`sphere_ocp.schema`; why: above)."""

_DENSE_NAMES = dict(zip(("max_dev_xy_m", "max_dev_platform_rad", "max_dev_shell_rad"),
                        DENSE_DEVIATION_CRITERIA, strict=True))  # fmt: skip


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def rotation_angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """The angle of the rotation that takes orientation ``q1`` to ``q2`` [rad], in [0, pi].

    ``q1``, ``q2``: unit quaternions, scalar first, ``(4,)`` or ``(n, 4)`` (normalised
    here, so a norm drift does not count as a rotation). With ``r = q1^-1 q2``, the
    angle is ``2 atan2(|vec(r)|, |w(r)|)``: well conditioned for small and large
    angles alike, and the same for ``q`` and ``-q``.
    """
    a = np.atleast_2d(np.asarray(q1, dtype=float))
    b = np.atleast_2d(np.asarray(q2, dtype=float))
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    w1, v1 = a[:, 0], a[:, 1:]
    w2, v2 = b[:, 0], b[:, 1:]
    w = w1 * w2 + np.sum(v1 * v2, axis=1)
    v = w1[:, None] * v2 - w2[:, None] * v1 - np.cross(v1, v2)
    angle = 2.0 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))
    return angle if np.ndim(q1) > 1 or np.ndim(q2) > 1 else angle[0]


def q4_defined(quat: np.ndarray) -> bool:
    """Whether the Euler heading q4 is a fair criterion along quaternions ``(n, 4)``:
    |q5| stays within :data:`~sphere_ocp.schema.CERTIFICATE_Q4_MAX_Q5_DEG`."""
    q = np.asarray(quat, dtype=float).reshape(-1, 4)
    q = q[np.all(np.isfinite(q), axis=1)]  # a failed solve's non-finite points say nothing
    if len(q) == 0:
        return True
    q5 = shell_angles(q)[:, 1]
    return bool(np.max(np.abs(q5)) <= np.radians(CERTIFICATE_Q4_MAX_Q5_DEG))


def deviations(plan_X: np.ndarray, sim_X: np.ndarray) -> dict[str, float]:
    """Largest xy, q4, platform-angle and shell-orientation differences between two
    state arrays (n, 18) (q4 always: :func:`certify` drops it past the gimbal limit)."""
    d = plan_X[:, XY] - sim_X[:, XY]
    dxy = np.hypot(d[:, 0], d[:, 1])
    q4p = shell_angles(plan_X[:, QUAT])[:, 0]
    q4s = shell_angles(sim_X[:, QUAT])[:, 0]
    shell = rotation_angle(plan_X[:, QUAT], sim_X[:, QUAT])
    return {
        "max_dev_xy_m": float(np.max(dxy)),
        "max_dev_q4_rad": float(np.max(np.abs(_wrap(q4p - q4s)))),
        "max_dev_platform_rad": float(np.max(np.abs(plan_X[:, PLATFORM] - sim_X[:, PLATFORM]))),
        "max_dev_shell_rad": float(np.max(shell)),
    }


def midpoint_residual(result: OcpResult, robot: SphereRobot) -> float:
    """Largest relative ``|P'(t) - f(P(t), tau)|`` halfway between collocation points.

    Component i is divided by ``max(max_t |f_i|, 1e-3)`` over the same points, so
    the figure is dimensionless: a fraction of each derivative's own range.
    """
    sc = make_scheme(result.scheme, result.degree)
    h = np.diff(result.t)
    tm = (result.t[:-1, None] + h[:, None] * sc.midpoints()[None, :]).ravel()
    P = result.sample(tm)
    dP = result.sample_derivative(tm)
    U = np.repeat(result.U, len(sc.midpoints()), axis=0)
    f = state_derivative(robot).map(len(tm))
    fx = np.array(f(P.T, U.T)).T
    scale = np.maximum(np.max(np.abs(fx), axis=0), 1e-3)
    return float(np.max(np.abs(dP - fx) / scale))


def dense_grid(t, rate_hz: float = DENSE_RATE_HZ) -> tuple[np.ndarray, np.ndarray]:
    """The dense grid of mesh times ``t`` (N+1,) [s]: each mesh interval cut into
    ``max(MIN_DENSE_STEPS, ceil(h rate_hz))`` equal steps. Returns the grid (n,) [s] and
    the index of each mesh point in it (N+1,)."""
    t = np.asarray(t, dtype=float)
    n = np.maximum(MIN_DENSE_STEPS, np.ceil(np.diff(t) * rate_hz - 1e-9)).astype(int)
    steps = [np.linspace(a, b, m + 1)[:-1] for a, b, m in zip(t[:-1], t[1:], n, strict=True)]
    mesh_idx = np.r_[0, np.cumsum(n)]
    return np.r_[np.concatenate(steps), t[-1]], mesh_idx


def fine_resimulation(
    result: OcpResult,
    robot: SphereRobot,
    *,
    rate_hz: float = DENSE_RATE_HZ,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Re-simulate the plan under its torques on its dense grid (:func:`dense_grid`; each
    step takes its own interval's torques): times (n,) [s] and states (n, 18)."""
    grid, mesh_idx = dense_grid(result.t, rate_hz)
    k = np.repeat(np.arange(result.N), np.diff(mesh_idx))
    sim = simulate_sf(robot, result.X[0], grid, result.U[k], rtol=rtol, atol=atol)
    return grid, sim.X


def dense_deviations(plan_X: np.ndarray, sim_X: np.ndarray) -> dict[str, float]:
    """``max_dense_dev_xy_m``, ``max_dense_dev_platform_rad`` and
    ``max_dense_dev_shell_rad`` between the polynomial's states and the re-simulation's
    on the same grid, (n, 18) each."""
    dev = deviations(plan_X, sim_X)
    return {name: dev[k] for k, name in _DENSE_NAMES.items()}


def interval_deviations(
    result: OcpResult,
    robot: SphereRobot,
    *,
    rate_hz: float = DENSE_RATE_HZ,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> np.ndarray | None:
    """Each mesh interval's own dense deviation [m, rad], (N,): the interval re-simulated
    alone, from the plan's state at its first mesh point under its torque, against the
    collocation polynomial, at ``max(MIN_DENSE_STEPS, ceil(h_max rate_hz))`` equally
    spaced points of each interval (its end included); the largest of the (x, y)
    distance [m], the platform angles' differences and the rotation angle between the
    shell orientations [rad] (the quantities of
    :data:`~sphere_ocp.schema.DENSE_DEVIATION_CRITERIA`).

    Started from the plan's own state, an interval's figure leaves out what the ones
    before it left (which the whole run, :func:`certify`, adds up): it says where the
    mesh is too coarse. One mapped CVODES call integrates every interval. None if
    CVODES fails (logged).
    """
    h = np.diff(np.asarray(result.t, dtype=float))
    steps = max(MIN_DENSE_STEPS, math.ceil(float(np.max(h)) * rate_hz - 1e-9))
    s = np.linspace(0.0, 1.0, steps + 1)[1:]
    X = ca.SX.sym("X", N_STATE)
    u = ca.SX.sym("u", 3)
    dt = ca.SX.sym("h")
    # time scaled to [0, 1] on each interval, so that one integrator serves every length
    dae = {"x": X, "p": ca.vertcat(u, dt), "ode": dt * state_derivative(robot)(X, u)}
    opts = {"abstol": atol, "reltol": rtol}
    try:
        run = ca.integrator("interval_resimulation", "cvodes", dae, 0.0, s, opts).map(result.N)
        out = run(x0=result.X[:-1].T, p=np.vstack([result.U.T, h[None, :]]))
    except RuntimeError as exc:
        log.warning("certificate: the intervals' re-simulation failed: %s", exc)
        return None
    S = np.array(out["xf"]).T  # (N * steps, 18): interval by interval
    P = result.sample((result.t[:-1, None] + h[:, None] * s[None, :]).ravel())
    d = P[:, XY] - S[:, XY]
    dev = np.maximum.reduce([
        np.hypot(d[:, 0], d[:, 1]),
        np.max(np.abs(P[:, PLATFORM] - S[:, PLATFORM]), axis=1),
        rotation_angle(P[:, QUAT], S[:, QUAT]),
    ])  # fmt: skip
    dev = np.where(np.isfinite(dev), dev, np.inf)
    return np.max(dev.reshape(result.N, steps), axis=1)


def _clearance(X: np.ndarray, robot: SphereRobot, problem: OcpProblem | None) -> float | None:
    """``min_clearance_m`` along states ``X`` (n, 18): the smallest ``d - (radius + R +
    margin)`` over the zones of ``problem`` [m] (R = l + r of ``robot``); None without
    obstacles."""
    if problem is None or not problem.obstacles:
        return None
    R = robot.params.l + robot.params.r
    rho = np.array([ob.keep_out(R, problem.obstacle_margin) for ob in problem.obstacles])
    return float(np.min(clearances(X[:, XY], problem.obstacle_centres(), rho)))


def certify(
    result: OcpResult,
    robot: SphereRobot,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    thresholds: dict[str, float | None] | None = None,
    problem: OcpProblem | None = None,
) -> Certificate:
    """Certificate of ``result`` (see the module docstring): one dense re-simulation.

    A failed re-simulation (e.g. a singular motion) gives infinite deviations (and
    ``min_clearance_m`` ``-inf`` with obstacles), ``passed = False`` and the reason in
    ``error``. ``max_dev_q4_rad`` is None where the plan (its mesh and collocation
    points) has |q5| past :data:`~sphere_ocp.schema.CERTIFICATE_Q4_MAX_Q5_DEG`.
    ``thresholds`` replaces :data:`THRESHOLDS` (every criterion needed; None decides
    nothing). ``problem``, if given, supplies the obstacles of ``min_clearance_m``
    (None without it or without obstacles).
    """
    th = dict(THRESHOLDS if thresholds is None else thresholds)
    plan_quats = np.concatenate([result.X[:, QUAT], result.Xs.reshape(-1, N_STATE)[:, QUAT]])
    qn = float(np.max(np.abs(np.linalg.norm(result.X[:, QUAT], axis=1) - 1.0)))
    error = ""
    grid, mesh_idx = dense_grid(result.t)
    try:
        _, dense = fine_resimulation(result, robot, rtol=rtol, atol=atol)
    except (SphereOcpError, RuntimeError) as exc:
        error = str(exc)
        log.warning("certificate: re-simulation failed: %s", exc)
        dense = None
    if dense is None:
        dev = {k: math.inf for k in (*DEVIATION_CRITERIA, *DENSE_DEVIATION_CRITERIA)}
        clearance = None if _clearance(result.X, robot, problem) is None else -math.inf
        grid, dense, resim = np.zeros(0), np.zeros((0, N_STATE)), np.zeros((0, N_STATE))
    else:
        resim = dense[mesh_idx]
        dev = {**deviations(result.X, resim), **dense_deviations(result.sample(grid), dense)}
        clearance = _clearance(dense, robot, problem)
    figures: dict[str, float | None] = {
        **dev,
        "max_midpoint_residual": midpoint_residual(result, robot),
        "quat_norm_error": qn,
        "min_clearance_m": clearance,
    }
    if not q4_defined(plan_quats):
        figures["max_dev_q4_rad"] = None
    cert = Certificate(
        **{k: figures[k] for k in CERTIFICATE_FIGURES},  # type: ignore[arg-type]
        thresholds=th,
        resim_X=resim,
        dense_t=grid,
        dense_X=dense,
        error=error,
    )
    if not cert.passed:
        log.info("certificate not passed: %s", "; ".join(cert.failure_messages()))
    return cert
