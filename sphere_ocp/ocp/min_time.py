"""The free-horizon (minimum-time) start: IPOPT options of its two stages and the
horizon the fixed-time stage's plan is stretched to.

A free horizon is solved in two stages by :func:`sphere_ocp.ocp.solver.solve`:

1. the effort-optimal plan at the fixed horizon ``horizon.guess`` (IPOPT with
   :data:`FIXED_STAGE_OPTIONS`);
2. the free-horizon problem, started from that plan stretched in time to
   :func:`torque_limited_horizon` (IPOPT with :data:`FREE_STAGE_OPTIONS`).

Measured on ``problems/point_to_point_min_time.yaml`` (N = 80, OPENBLAS_NUM_THREADS=1),
iterations of the two stages: 18 + 217 with IPOPT's defaults and the plan at 8 s
unstretched; 6 + 73 stretched, adaptive barrier; 6 + 72 with a monotone barrier from
0.1; 6 + 49 with these options (the Hessian's regularisation, below). The problem has
several local minima (e.g. t_f = 4.444 s and 4.553 s at N = 80): the path IPOPT takes
decides which one it finds, and the iteration counts are erratic under small changes
of options or guess. ``benchmarks/bench_min_time.py`` measures them on cases these
options were not chosen on.

Where the iterations go. Even started from the optimum itself (primal only, the duals
cold), the free stage takes 32-96 iterations: 32 with bound pushes of 1e-8 and mu from
1e-5, 56 from mu 1e-3, 96 from mu 0.1. A better primal start alone therefore cannot
bring the total near 60, and the ones measured were worse than the stretched effort plan
(free-stage iterations, N = 80): a second effort stage at the torque-limited horizon
(67 + 136), a min-max-torque stage with an auxiliary peak variable (104-144 + 88-118),
a smooth ``sum tau^4`` or ``tau^8`` stage (118-232 + 53-113; it also finds other
minima, 4.353 and 4.366 s), a homotopy on the effort weight (1 -> 0.1 -> 0.01 -> 1e-4
with primal-dual warm starts: 26 + 39 + 20 + 27). What does pay is how IPOPT
regularises the Hessian: the problem is non-convex (the platform's yaw and the shell's
spin grow from zero; the optimum has them at -1.1 rad and 6 rad/s), IPOPT adds
``delta I`` to the Hessian's block at almost every iteration, and by default grows it 8x
per failed inertia test and shrinks it only 3x after: the steps are then short,
gradient-like steps.
"""

from __future__ import annotations

import math

import numpy as np

from sphere_ocp.ocp.problem import OcpProblem
from sphere_ocp.ocp.result import OcpResult

#: The fixed-time effort stage. Bound multipliers start at mu / slack instead of 1:
#: measured 6 iterations (Solve_Succeeded) against 18 (Solved_To_Acceptable_Level).
FIXED_STAGE_OPTIONS = {"ipopt.bound_mult_init_method": "mu-based"}

#: The free-horizon stage. IPOPT's adaptive barrier drops mu to 1e-9 within a few
#: iterations of the (stationary but for t_f) start, and then crawls along the bounds,
#: mu jumping back up many times; a monotone barrier from 0.1 keeps the iterates
#: central while t_f moves by 25 %. The Hessian's regularisation grows 2x per failed
#: inertia test (IPOPT: 8x) and shrinks 10x after a step (IPOPT: 3x), so that it stays
#: near the least that makes the step a descent step. Free-stage iterations measured
#: with these options against without the two (``bench_min_time.py``): N = 80 49 / 72,
#: N = 40 44 / 51, N = 160 129 / 326, to (3, -1) 62 / 72, to (1, 2) 39 / 48, the compact
#: robot 68 / 63, tau_max 0.3 101 / 133, the same t_f in each (to (3, -1): 5.3514
#: against 5.3553 s, a slightly better minimum). Other factors were worse on some of
#: these (grow, shrink): (4x, 10x) 59 at N = 80; (2x, 5x) 62; (2x, 3x) 109 and t_f =
#: 4.353 s; (2x, 20x) 148 with tau_max 0.3 and 149 on the compact robot. The count
#: still depends on where stage 2 starts: with ``horizon.guess`` 6 / 7 / 8 / 9 / 10 s,
#: both stages together take 91 / 58 / 55 / 67 / 71 iterations (86 / 67 / 78 / 86 / 81
#: without the two options), every one to t_f = 4.44418 s.
FREE_STAGE_OPTIONS = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 0.1,
    "ipopt.bound_mult_init_method": "mu-based",
    "ipopt.perturb_inc_fact": 2.0,
    "ipopt.perturb_dec_fact": 0.1,
}


#: A free-horizon solve from a guess in one stage (``solver.warm_start_fixed_time:
#: false``, or a guess given without duals): IPOPT minimises 100 t_f instead of t_f
#: (its internal scaling only ever scales an objective down, and t_f's gradient is 1).
#: Against the barrier terms of a few thousand bounds, t_f alone barely pulls: the
#: iterates crept towards the shorter horizon in steps cut by the fraction to the
#: boundary. Measured (iterations, unscaled / scaled): the obstacle suite's minimum-time
#: files 113 / 76, 114 / 47, 109 / 48, 67 / 38 (``one_zone`` / ``two_zones`` /
#: ``three_gates`` / ``five_field``); 30 random layouts (``bench_obstacles.py --random
#: 30 --seed 11 --kind time``) a median of 123 / 72.5, per layout 54.6 fewer (standard
#: error 8.7), all certified, t_f the same on 13, lower on 6 (down to -1.8 %) and
#: higher on 11 (up to +4.4 %; +0.5 % on average): other local optima. From
#: ``point_to_point_min_time.yaml``'s seven cases of ``bench_min_time.py`` in one stage,
#: from ``straight``: 102 / 48, 109 / 81, 212 / 51, 177 / 104, 120 / 44, 141 / 54, 144
#: / 98 (default, N 40, N 160, to (3, -1), to (1, 2), compact robot, tau_max 0.3), t_f
#: lower on four (the default's 4.444 s instead of 4.553 s), higher on tau_max 0.3
#: (+2.0 %). A factor of 10 gave 115.8 on average over the 30 layouts (130.3 unscaled),
#: 30 gave 89.9 and 100 75.7; 1000 on the suite 101 / 37 / 44 / 43. The two-stage solve
#: keeps :data:`FREE_STAGE_OPTIONS`: with the factor 100 added there, the seven cases
#: took 751 iterations in all against 559.
#: The other way round, :data:`FREE_STAGE_OPTIONS`' pieces added to this one on the
#: suite's time files, each from the guess's horizon of its file and at 6, 7 and 10 s
#: (16 cases; mean / within 60 / largest): 54.1 / 12 / 113 without; the regularisation
#: factors 65.4 / 8 / 117; the monotone barrier from 0.1 64.4 / 7 / 91. Every case
#: certified; the counts and the optima (``one_zone`` at 5.506 or 5.670 s, 5.433 s with
#: the factors) move with the guess's horizon (43-113 iterations on ``one_zone`` alone).
#: On the 28 variants of those files (``bench_obstacles.py --variants --kind time``: 51
#: / 57.4 / 18 / 102 as median / mean / within 60 / largest): mu-based bound multipliers
#: 89 / 89.5 / 3 / 174; the LOQO barrier oracle 670.5 / 596.5 / 0, several at 1000;
#: IPOPT's penalty line search (``cg-penalty``) instead of its filter 55 / 57.4 / 16 / 96.
SINGLE_FREE_OPTIONS: dict[str, object] = {"ipopt.obj_scaling_factor": 100.0}


def torque_bound(problem: OcpProblem) -> float:
    """The bound on |tau_j| the transcription imposes [N m] (the motor's peak if lower)."""
    tau_max = problem.limits.tau_max
    return tau_max if problem.motor is None else min(tau_max, problem.motor.tau_peak)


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
        J_w += m.ratio**2 * m.rotor_inertia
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
        bounds.append(problem.motor.no_load_speed)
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
