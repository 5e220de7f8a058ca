"""The free-horizon (minimum-time) start: IPOPT options of its two stages and the
horizon the fixed-time stage's plan is stretched to.

A free horizon is solved in two stages by :func:`sphere_ocp.ocp.solving.solver.solve`:

1. the effort-optimal plan at the fixed horizon ``horizon.guess`` (IPOPT with
   :data:`FIXED_STAGE_OPTIONS`);
2. the free-horizon problem, started from that plan stretched in time to
   :func:`torque_limited_horizon` (IPOPT with :data:`FREE_STAGE_OPTIONS`).

The stretched plan and these options take fewer iterations than IPOPT's defaults from
the unstretched plan. The problem has several local minima: the path IPOPT takes
decides which one it finds, and the iteration counts are erratic under small changes
of options or guess (measured: docs/benchmarks.md, "sphere_ocp.ocp.solving.min_time").

The free stage's iterations depend less on its start than on how IPOPT regularises the
Hessian: the problem is non-convex (the platform's yaw and the shell's spin grow from
zero), IPOPT adds ``delta I`` to the Hessian's block at almost every iteration, and by
default grows it 8x per failed inertia test and shrinks it only 3x after: the steps are
then short, gradient-like steps. :data:`FREE_STAGE_OPTIONS` grows it more gently and
shrinks it faster.
"""

from __future__ import annotations

import math

import numpy as np

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.result import OcpResult

#: The fixed-time effort stage: bound multipliers start at mu / slack (measured:
#: docs/benchmarks.md, "Solver options").
FIXED_STAGE_OPTIONS = {"ipopt.bound_mult_init_method": "mu-based"}

#: The two-stage start's free-horizon stage: a monotone barrier from 0.1, and the
#: Hessian's regularisation grown 2x per failed inertia test and shrunk 10x after a
#: step (measured: docs/benchmarks.md, "Solver options").
FREE_STAGE_OPTIONS = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 0.1,
    "ipopt.bound_mult_init_method": "mu-based",
    "ipopt.perturb_inc_fact": 2.0,
    "ipopt.perturb_dec_fact": 0.1,
}


#: A free-horizon solve in one stage (the default): IPOPT minimises 100 t_f, since its
#: own scaling only scales an objective down and t_f alone barely pulls against the
#: barrier terms of the bounds (measured: docs/benchmarks.md, "Solver options").
SINGLE_FREE_OPTIONS: dict[str, object] = {"ipopt.obj_scaling_factor": 100.0}


def torque_bound(problem: OcpProblem) -> float:
    """The bound on |tau_j| the transcription imposes [N m] (the motor's peak if lower)."""
    return problem.tau_bound


def acceleration_limit(problem: OcpProblem) -> float:
    """The shell's largest sustained acceleration on level ground [m/s^2], an estimate.

    Two bounds, the lower one taken:

    * the torques: rolling at speed ``v`` with the platform not turning, wheel j turns
      at ``q' = (v / r) sin(alpha) |cos(psi_j - heading)|`` (the contact constraint), so
      the three motors deliver at most ``tau_max (v / r) sin(alpha) sqrt(3)`` (the sum of
      the three cosines is at least ``sqrt(3)``). That power accelerates the rolling
      robot, whose kinetic energy is ``M_eff v^2 / 2`` with ``M_eff = m1 + m2 + 3 m3 +
      J_B2 / R^2 + 1.5 J_w (sin(alpha) / r)^2`` (``J_w`` the wheel's axial inertia, plus
      the rotors' ``G^2 J_rotor`` with a modelled drive; R = l + r);
    * the tilt: the pendulum's offset ``L1 sin(tilt_max)`` gives the gravity torque
      ``m1 g L1 sin(tilt_max)`` about the shell's centre, which turns the shell with
      ``M_eff R``.

    Parameters
    ----------
    problem : OcpProblem
        Its robot, torque bound (:func:`torque_bound`), tilt limit and motor.

    Returns
    -------
    float
        A [m/s^2] (> 0).
    """
    p = problem.robot
    R = p.l + p.r
    sa = math.sin(math.radians(p.alpha_deg))
    J_w = float(p.J_B3[1])
    m = problem.motor
    if m is not None and m.rotor_dynamics:
        J_w += m.geared.reflected_inertia
    M_eff = p.m1 + p.m2 + 3.0 * p.m3 + float(p.J_B2) / R**2 + 1.5 * J_w * (sa / p.r) ** 2
    a_tau = torque_bound(problem) * sa * math.sqrt(3.0) / (p.r * M_eff)
    tilt = problem.limits.tilt_max_deg
    if tilt is None:
        return a_tau
    a_tilt = p.m1 * p.g * p.L1 * math.sin(math.radians(tilt)) / (M_eff * R)
    return min(a_tau, a_tilt)


def speed_limit(problem: OcpProblem) -> float | None:
    """The shell's largest speed that keeps every wheel within its speed bound [m/s]:
    ``w_max r / sin(alpha)`` (the fastest wheel of a straight roll turns at most at
    ``(v / r) sin(alpha)``), ``w_max`` the smaller of ``limits.speed_max`` and the
    motor's no-load speed; None without either."""
    bounds = [problem.limits.speed_max]
    if problem.motor is not None:
        bounds.append(problem.motor.geared.no_load_speed)
    w = [b for b in bounds if b is not None and b > 0]
    if not w:
        return None
    p = problem.robot
    return min(w) * p.r / math.sin(math.radians(p.alpha_deg))


def minimum_time_estimate(problem: OcpProblem, distance: float) -> float:
    """The robot's minimum time over ``distance`` [m] from rest to rest [s]:
    ``max(2 sqrt(D / A), D / V)`` with A :func:`acceleration_limit` and V
    :func:`speed_limit` (bang-bang acceleration, or cruising at the speed bound)."""
    D = max(float(distance), 0.0)
    t = 2.0 * math.sqrt(D / acceleration_limit(problem))
    V = speed_limit(problem)
    return t if V is None else max(t, D / V)


def torque_limited_horizon(first: OcpResult, problem: OcpProblem) -> float:
    """The horizon at which the plan ``first``, stretched in time, meets the torque bound [s].

    Stretching a plan from ``T`` to ``T_n`` scales its accelerations, and, neglecting
    gravity's share, its torques, by ``(T / T_n)^2``; ``T_n = T sqrt(peak |tau| / tau_max)``
    brings the peak torque to the bound. Clipped to the problem's ``[t_min, t_max]``.

    Parameters
    ----------
    first : OcpResult
        A fixed-horizon plan of the problem (the effort stage).
    problem : OcpProblem
        The free-horizon problem.

    Returns
    -------
    float
        ``T_n`` [s]; ``first``'s horizon if its torques are all zero.
    """
    T = first.final_time
    peak = float(np.max(np.abs(first.U))) if first.U.size else 0.0
    if not peak > 0.0:
        return T
    Tn = T * math.sqrt(peak / torque_bound(problem))
    return float(np.clip(Tn, problem.horizon.t_min, problem.horizon.t_max))
