"""A-posteriori certificate of a plan (Kelly 2017, section 5).

Two independent checks:

1. Re-simulation: CVODES integrates the full model (explicit forward dynamics,
   not the implicit form the planner imposes) from the plan's initial state under
   the plan's piecewise-constant torques on the plan's mesh. Its states are
   compared with the plan's at the mesh points.
2. Residual: the collocation polynomial ``P`` is differentiated and compared with
   ``f(P, tau)`` halfway between consecutive collocation points, where the NLP
   imposes nothing.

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
* ``max_midpoint_residual <= 1e-2``: the residual of each state component is
  taken relative to that component's largest derivative along the plan, so 1e-2
  means the polynomial's slope is off by at most 1 % of its range between the
  collocation points; this catches a polynomial that is right at the collocation
  points but wrong in between (too coarse a mesh), which the mesh-point check
  above cannot see.
* ``quat_norm_error <= 1e-4``: the quaternion's norm is an invariant of the exact
  motion, so its drift measures the discretisation error of the orientation
  directly; 1e-4 is a tenth of the angle thresholds.
* ``min_clearance_m >= 0`` (only with obstacles; null otherwise): the plan is
  re-simulated again on a 100 Hz grid that holds the mesh points, and the smallest
  distance of the shell centre to a zone's centre minus its keep-out radius
  ``radius + R + margin`` (R = l + r) is taken. Below zero the robot enters a zone's
  margin between the plan's points or off the plan. The planner keeps a point
  allowance on top of the keep-out radius at its state points, which covers the chord
  between points and ``max_dev_xy_m`` (:mod:`sphere_ocp.ocp.obstacles`).
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from sphere_ocp.errors import SphereOcpError
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.collocation import make_scheme
from sphere_ocp.ocp.obstacles import clearances
from sphere_ocp.ocp.result import Certificate, OcpResult
from sphere_ocp.ocp.transcription import shell_angles
from sphere_ocp.schema import (
    CERTIFICATE_CRITERIA,
    CERTIFICATE_Q4_MAX_Q5_DEG,
    CERTIFICATE_THRESHOLDS,
    DEVIATION_CRITERIA,
)
from sphere_ocp.sim.forward import simulate_sf, state_derivative
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, XY

if TYPE_CHECKING:
    from sphere_ocp.ocp.problem import OcpProblem

log = logging.getLogger(__name__)

#: Rate of the re-simulation that measures the clearance to the obstacles [Hz].
CLEARANCE_RATE_HZ = 100.0

THRESHOLDS = CERTIFICATE_THRESHOLDS
"""Each criterion's threshold (re-exported from :mod:`sphere_ocp.schema`; why: above)."""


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


def fine_resimulation(
    result: OcpResult,
    robot: SphereRobot,
    *,
    rate_hz: float = CLEARANCE_RATE_HZ,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Re-simulate the plan under its torques on a grid of at least ``rate_hz`` that
    holds the mesh points exactly (each mesh interval cut into equal steps, so that
    each step takes its own interval's torques): times (n,) [s] and states (n, 18)."""
    t = np.asarray(result.t, dtype=float)
    steps = [np.linspace(a, b, max(1, math.ceil((b - a) * rate_hz - 1e-9)) + 1)[:-1]
             for a, b in zip(t[:-1], t[1:], strict=True)]  # fmt: skip
    k = np.concatenate([np.full(len(s), i) for i, s in enumerate(steps)])
    grid = np.r_[np.concatenate(steps), t[-1]]
    sim = simulate_sf(robot, result.X[0], grid, result.U[k], rtol=rtol, atol=atol)
    return grid, sim.X


def min_clearance(
    result: OcpResult,
    robot: SphereRobot,
    problem: OcpProblem,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> float | None:
    """``min_clearance_m``: smallest ``d - (radius + R + margin)`` over the zones of
    ``problem`` along the 100 Hz re-simulation [m] (R = l + r of ``robot``); None
    without obstacles; ``-inf`` if the re-simulation fails."""  # fmt: skip
    if not problem.obstacles:
        return None
    R = robot.params.l + robot.params.r
    rho = np.array([ob.keep_out(R, problem.obstacle_margin) for ob in problem.obstacles])
    try:
        _, X = fine_resimulation(result, robot, rtol=rtol, atol=atol)
    except (SphereOcpError, RuntimeError) as exc:
        log.warning("certificate: the 100 Hz re-simulation failed: %s", exc)
        return float("-inf")
    return float(np.min(clearances(X[:, XY], problem.obstacle_centres(), rho)))


def certify(
    result: OcpResult,
    robot: SphereRobot,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    thresholds: dict[str, float] | None = None,
    problem: OcpProblem | None = None,
) -> Certificate:
    """Certificate of ``result`` (see the module docstring).

    A failed re-simulation (e.g. a singular motion) gives infinite deviations,
    ``passed = False`` and the reason in ``error``. ``max_dev_q4_rad`` is None where
    the plan (its mesh and collocation points) has |q5| past
    :data:`~sphere_ocp.schema.CERTIFICATE_Q4_MAX_Q5_DEG`. ``thresholds`` replaces
    :data:`THRESHOLDS` (every criterion needed). ``problem``, if given, supplies the
    obstacles of ``min_clearance_m`` (None without it or without obstacles).
    """
    th = dict(THRESHOLDS if thresholds is None else thresholds)
    plan_quats = np.concatenate([result.X[:, QUAT], result.Xs.reshape(-1, N_STATE)[:, QUAT]])
    qn = float(np.max(np.abs(np.linalg.norm(result.X[:, QUAT], axis=1) - 1.0)))
    error = ""
    try:
        sim = simulate_sf(robot, result.X[0], result.t, result.U, rtol=rtol, atol=atol)
        dev = deviations(result.X, sim.X)
        resim = sim.X
    except (SphereOcpError, RuntimeError) as exc:
        error = str(exc)
        log.warning("certificate: re-simulation failed: %s", exc)
        dev = {k: float("inf") for k in DEVIATION_CRITERIA}
        resim = np.zeros((0, N_STATE))
    res = midpoint_residual(result, robot)
    figures: dict[str, float | None] = {
        **dev,
        "max_midpoint_residual": res,
        "quat_norm_error": qn,
        "min_clearance_m": (
            None if problem is None else min_clearance(result, robot, problem, rtol=rtol, atol=atol)
        ),  # fmt: skip
    }
    if not q4_defined(plan_quats):
        figures["max_dev_q4_rad"] = None
    if figures["min_clearance_m"] == float("-inf") and not error:
        error = "the 100 Hz re-simulation for the clearance failed (see the log)"
    cert = Certificate(
        **{k: figures[k] for k in CERTIFICATE_CRITERIA},  # type: ignore[arg-type]
        thresholds=th,
        resim_X=resim,
        error=error,
    )
    if not cert.passed:
        log.info("certificate not passed: %s", "; ".join(cert.failure_messages()))
    return cert
