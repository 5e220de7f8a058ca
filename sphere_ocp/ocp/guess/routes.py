"""A problem's route around its zones and through its via-points, and the mesh points
of its via-points (the geometry: :mod:`sphere_ocp.ocp.guess.obstacles`, whose docstring
says how the route is found and timed)."""

from __future__ import annotations

import numpy as np

from sphere_ocp.ocp.guess.obstacles import (
    GUESS_CLEARANCE_M,
    arclength_law,
    smooth_polyline,
    turn_limited_timing,
)
from sphere_ocp.ocp.guess.visibility import shortest_paths
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.min_time import minimum_time_estimate

#: A free horizon's guess, without ``horizon.guess``: this many times the robot's
#: minimum-time estimate along the route (:func:`guess_horizon`).
GUESS_HORIZON_FACTOR = 1.0
#: The two-stage start's fixed-time stage (``solver.warm_start_fixed_time: true``),
#: without ``horizon.guess``: this many times the estimate (:func:`fixed_stage_horizon`).
FIXED_STAGE_FACTOR = 1.75


def _boundary_xy(cons, default: np.ndarray) -> np.ndarray:
    out = default.copy()
    for c in cons:
        for i, n in enumerate(("x", "y")):
            if c.name == n and np.isfinite(c.lower + c.upper):
                out[i] = 0.5 * (c.lower + c.upper)
    return out


def problem_ends(problem: OcpProblem) -> tuple[np.ndarray, np.ndarray]:
    """The start and the goal [m] of a point-to-point problem: the boundary positions
    (the middle of their bounds; 0 for a free start, the start for a free goal)."""
    p0 = _boundary_xy(problem.initial, np.zeros(2))
    return p0, _boundary_xy(problem.final, p0)


def _legs(problem: OcpProblem, choice: int) -> list[np.ndarray]:
    p0, p1 = problem_ends(problem)
    stops = [p0, *[np.array([v.x, v.y]) for v in problem.via], p1]
    C, rho = problem.obstacle_centres(), problem.keep_out_radii(allowance=True)
    k = choice if len(stops) == 2 else 0  # the side word a single leg's choice picks
    legs = []
    for a, b in zip(stops[:-1], stops[1:], strict=True):
        paths = shortest_paths(a, b, C, rho, count=k + 1)
        legs.append(paths[min(k, len(paths) - 1)].points)
    return legs


def route(problem: OcpProblem, choice: int = 0) -> np.ndarray:
    """The polyline (n, 2) [m] of the guess around the zones: from the start through the
    via-points (in their order) to the goal, each leg the shortest path around the
    zones (:func:`shortest_paths`); ``choice`` picks, for a single leg, the
    ``choice``-th shortest side word (the last one there is, if fewer).

    Raises
    ------
    NoPathError
        When a leg has no path (a walled-in goal, start or via-point).
    """
    legs = _legs(problem, choice)
    return np.vstack([legs[0][:1], *[leg[1:] for leg in legs]])


def guess_path(problem: OcpProblem, choice: int = 0, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """:func:`route`, each leg rounded (:func:`smooth_polyline`, its ends held, so the
    path passes through every via-point) and kept outside every zone's keep-out radius
    and allowance plus half :data:`GUESS_CLEARANCE_M`: about ``n`` points (m, 2) [m],
    and the index of each via-point in them."""
    rho = problem.keep_out_radii(allowance=True) + 0.5 * GUESS_CLEARANCE_M
    legs = _legs(problem, choice)
    lengths = [float(np.sum(np.linalg.norm(np.diff(leg, axis=0), axis=1))) for leg in legs]
    total = max(sum(lengths), 1e-12)
    parts: list[np.ndarray] = []
    stops: list[int] = []
    count = 0
    for leg, L in zip(legs, lengths, strict=True):
        m = max(20, int(round(n * L / total)))
        pts = smooth_polyline(leg, m, centres=problem.obstacle_centres(), radii=rho)
        parts.append(pts if not parts else pts[1:])
        count += len(parts[-1])
        stops.append(count - 1)
    return np.vstack(parts), np.array(stops[:-1], dtype=int)


def route_length(problem: OcpProblem) -> float:
    """The length [m] of :func:`route`: the shortest route from the start through the
    via-points to the goal around the zones (the straight distance without either)."""
    pts = route(problem)
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def _horizon(problem: OcpProblem, factor: float) -> float:
    """A fixed horizon's duration; a free horizon's ``horizon.guess`` if the file gives
    one, else ``factor`` times the robot's minimum time along the route
    (:func:`sphere_ocp.ocp.solving.min_time.minimum_time_estimate` of :func:`route_length`),
    within ``[min, max]``; without a goal position (no route) the middle of
    ``[min, max]`` [s]."""
    hz = problem.horizon
    if not hz.free or hz.guess is not None:
        return float(hz.initial)
    assert hz.t_min is not None and hz.t_max is not None  # a free horizon has both
    if not any(c.name in ("x", "y") for c in problem.final) and not problem.via:
        return 0.5 * (hz.t_min + hz.t_max)
    T = factor * minimum_time_estimate(problem, route_length(problem))
    return float(np.clip(T, hz.t_min, hz.t_max))


def guess_horizon(problem: OcpProblem) -> float:
    """The horizon of a problem's guess [s] (:func:`_horizon` with
    :data:`GUESS_HORIZON_FACTOR`)."""
    return _horizon(problem, GUESS_HORIZON_FACTOR)


def fixed_stage_horizon(problem: OcpProblem) -> float:
    """The horizon of the fixed-time effort stage of a two-stage free-horizon solve [s]
    (:func:`_horizon` with :data:`FIXED_STAGE_FACTOR`): an effort solve at the minimum
    time itself is nearly infeasible, so this stage gets room (measured:
    docs/benchmarks.md, "Minimum time (former defaults)")."""
    return _horizon(problem, FIXED_STAGE_FACTOR)


def route_count(problem: OcpProblem) -> int:
    """How many side words the single leg of a problem without via-points has."""
    p0, p1 = problem_ends(problem)
    return len(shortest_paths(p0, p1, problem.obstacle_centres(),
                              problem.keep_out_radii(allowance=True)))  # fmt: skip


def guess_ramp(problem: OcpProblem) -> float:
    """The :func:`arclength_law` ramp of a problem's guess: 0.5, a bell; a near-constant
    speed does not help (measured: docs/benchmarks.md,
    "sphere_ocp.ocp.guess.routes.guess_ramp")."""
    return 0.5


def _warp(problem: OcpProblem, s_stops: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Knots ``(u, phi)`` of the piecewise-linear time warp that brings the arclength law
    to each timed via-point at its time (those out of order in time are left free)."""
    grid = np.linspace(0.0, 1.0, 4001)
    law = arclength_law(grid, guess_ramp(problem))
    T = guess_horizon(problem)
    ku, kp = [0.0], [0.0]
    for v, sv in zip(problem.via, s_stops, strict=True):
        if v.time is None or L <= 0:
            continue
        u, phi = v.time / T, float(np.interp(sv / L, law, grid))
        if u > ku[-1] and phi > kp[-1] and u < 1 and phi < 1:
            ku.append(u)
            kp.append(phi)
    ku.append(1.0)
    kp.append(1.0)
    return np.array(ku), np.array(kp)


def timed_route(
    problem: OcpProblem, t: np.ndarray, choice: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (len(t), 2) [m] along :func:`guess_path` from rest at 0 to rest at the
    guess's horizon, and the time of each via-point along it [s].

    For ``guess.kind: inverse`` over a fixed horizon without timed via-points the
    arclength follows :func:`turn_limited_timing` (slowed in turns; the module
    docstring of :mod:`sphere_ocp.ocp.guess.obstacles` says why and what it gives); otherwise
    :func:`arclength_law`, warped to reach each timed via-point at its time."""
    T = guess_horizon(problem)
    path, stops = guess_path(problem, choice)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    L = float(s[-1])
    if (
        problem.guess_kind == "inverse"
        and not problem.horizon.free
        and all(v.time is None for v in problem.via)
    ):
        tg, sg = turn_limited_timing(path, T)
        sq = np.interp(np.asarray(t, float), tg, sg)
        pos = np.column_stack([np.interp(sq, s, path[:, i]) for i in range(2)])
        return pos, np.interp(s[stops], sg, tg)
    ku, kp = _warp(problem, s[stops], L)
    law_u = np.linspace(0.0, 1.0, 4001)
    law = arclength_law(law_u, guess_ramp(problem))

    def arclength(tq):
        return L * arclength_law(np.interp(np.asarray(tq, float) / T, ku, kp),
                                 guess_ramp(problem))  # fmt: skip

    sq = arclength(t)
    pos = np.column_stack([np.interp(sq, s, path[:, i]) for i in range(2)])
    phis = np.interp(s[stops] / L, law, law_u) if L > 0 else np.full(len(stops), 0.5)
    times = np.interp(phis, kp, ku) * T
    return pos, times


def via_mesh_indices(problem: OcpProblem, fractions: np.ndarray) -> list[int]:
    """The mesh point of each via-point (module docstring): at its ``time`` the mesh
    point there; at a free time, along a reference where it passes closest, else the
    mesh point nearest the time :func:`timed_route` reaches it. Never the first mesh
    point."""
    f = np.asarray(fractions, float)
    T = guess_horizon(problem)
    out = []
    times = None
    for i, v in enumerate(problem.via):
        if v.time is not None:
            k = int(np.argmin(np.abs(f * T - v.time)))
        elif problem.reference is not None and not problem.horizon.free:
            xy = problem.reference.evaluate(f * T)[:, :2]
            d = np.hypot(xy[:, 0] - v.x, xy[:, 1] - v.y)
            d[0] = np.inf
            k = int(np.argmin(d))
        else:
            if times is None:
                times = timed_route(problem, np.zeros(1))[1]
            k = int(np.argmin(np.abs(f * T - times[i])))
        out.append(max(k, 1))
    return out
