"""The free-horizon (minimum-time) start: IPOPT options of its two stages and the
horizon the fixed-time stage's plan is stretched to.

A free horizon is solved in two stages by :func:`sphere_ocp.ocp.solver.solve`:

1. the effort-optimal plan at the fixed horizon ``horizon.guess`` (IPOPT with
   :data:`FIXED_STAGE_OPTIONS`);
2. the free-horizon problem, started from that plan stretched in time to
   :func:`torque_limited_horizon` (IPOPT with :data:`FREE_STAGE_OPTIONS`).

Measured on ``problems/point_to_point_min_time.yaml`` (N = 80, OPENBLAS_NUM_THREADS=1),
iterations of the two stages: 18 + 217 with IPOPT's defaults and the plan at 8 s
unstretched; 6 + 73 stretched, adaptive barrier; 6 + 72 with these options. The
problem has several local minima (e.g. t_f = 4.444 s and 4.553 s at N = 80): the path
IPOPT takes decides which one it finds, and the iteration counts are erratic under
small changes of options or guess. ``benchmarks/bench_min_time.py`` measures them on
cases these options were not chosen on.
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
#: central while t_f moves by 25 %.
FREE_STAGE_OPTIONS = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 0.1,
    "ipopt.bound_mult_init_method": "mu-based",
}


def torque_bound(problem: OcpProblem) -> float:
    """The bound on |tau_j| the transcription imposes [N m] (the motor's peak if lower)."""
    tau_max = problem.limits.tau_max
    return tau_max if problem.motor is None else min(tau_max, problem.motor.tau_peak)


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
