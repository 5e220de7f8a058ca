"""Keep-out zones and via-points of a plan: geometry, a path around the zones, checks.

Obstacles
---------
A zone is a circle ``(x_o, y_o, r_o)`` with a ``margin`` [m]. The shell keeps out of
it when the distance from its centre to the zone's centre is at least the
*keep-out radius* ``rho = r_o + R + margin``, with ``R = l + r`` the shell radius
(model-spec). The planner imposes it at every state point (mesh and interior
collocation points) as ``d^2 / (rho + eps)^2 >= 1``, a row per zone and point of the
per-interval Function (:mod:`sphere_ocp.ocp.transcriptions.lifted`), with the *point
allowance* ``eps`` = :data:`POINT_ALLOWANCE_M`. The certificate
(:mod:`sphere_ocp.ocp.solving.certificate`) re-simulates the plan at 100 Hz and reports
``min_clearance_m = min_t min_o (d_o(t) - rho_o)``; it fails below zero.

Why ``eps`` = 3 mm (and why the default margin is :data:`DEFAULT_MARGIN_M`):
between two state points ``h`` apart the plan is not constrained, and the
re-simulation may differ from it. Two effects bound how far the path may dip into
a circle of radius ``rho`` between points where it is outside:

* the chord: a path at speed ``v`` whose ends touch the circle cuts it by the
  sagitta ``(v h)^2 / (8 rho)``, and a curved path with normal acceleration ``a``
  leaves its chord by ``a h^2 / 8``. The largest gap between the state points of
  radau-3 is 0.64 of an interval; with N = 60 on 10 s, h = 0.11 s; at v = 0.5 m/s,
  a = 0.5 m/s^2, rho = 0.3 m it is 1.2 mm + 0.8 mm = 2.0 mm;
* the re-simulation: the certificate accepts ``max_dev_xy_m`` up to 1e-3 m.

Their sum, 3 mm, is ``eps``: a certified plan's re-simulated path then keeps the
keep-out radius, margin included (measured: docs/benchmarks.md,
"sphere_ocp.ocp.guess.obstacles.POINT_ALLOWANCE_M").

The margin itself (default 0.01 m, per zone ``margin`` or the problem's
``obstacle_margin``) is the clearance a user asks for on top of contact, a few times
the allowance so that position errors of the real robot (the certificate's tolerance
and the chord again, on a coarser mesh) stay out of contact; ``min_clearance_m`` is
measured against it.

The guess around the zones
--------------------------
:func:`~sphere_ocp.ocp.guess.visibility.shortest_paths` builds a visibility graph: each
zone, inflated to ``rho + eps`` plus :data:`GUESS_CLEARANCE_M`, is circumscribed by a
regular polygon of :data:`POLYGON_SIDES` sides whose vertices are the graph's nodes, with the start
and the goal; two nodes are joined when the segment between them misses every
inflated circle. The polygon vertices approximate the circles' tangent points.
Dijkstra's search runs on (node, side word): for each zone a ray is cast from its
centre, perpendicular to the start-goal line, and each edge that crosses the ray
flips the zone's bit, so that the word says on which side of each zone the path
passed (its homotopy class, for paths that wind round no zone). The shortest path
of each word is one guess; the shortest of all is the default. A goal that no
edge reaches (walled in) raises :class:`~sphere_ocp.ocp.guess.visibility.NoPathError`.

The graph is never built whole: its edges are tested when a search reaches their
nodes. An A* without side words, from both ends in turn, finds the shortest length
``L`` (or that an end is walled in); the side-word search then settles only the states
no longer than ``L``, on the nodes within ``L`` of the start in a straight line. It
is the search over all words stopped early, with its tie rule and its order, so it
finds the same paths: a zone farther than ``L`` from the start costs its 16 vertices
and the tests of its ray, never an edge (measured: docs/benchmarks.md, "Route search
among many zones"). The polyline is then rounded by
a Gaussian over 0.1 m of arclength, pushed back out of the zones where the rounding
cut into them (:func:`sphere_ocp.ocp.guess.routes.guess_path`), and timed rest to rest
(:func:`arclength_law`, :func:`sphere_ocp.ocp.guess.routes.timed_route`) for the kinematic guess
(:func:`sphere_ocp.ocp.guess.guesses.around_obstacles`): the corners of the polygon route
would otherwise ask for spikes of acceleration that the zero torques of that guess do
not give, and an effort solve from the corner route takes more iterations (measured:
docs/benchmarks.md, "sphere_ocp.ocp.guess.obstacles: the rounded route").

The inverse-dynamics guess (``guess.kind: inverse``) of a fixed horizon times the
route by :func:`turn_limited_timing` instead, slowing down in the turns. The platform
is an undamped pendulum: along the bell-timed route the turn comes at the peak speed,
its lateral acceleration sets the platform swinging to the end of the horizon, and the
guess then asks for torques above ``tau_max`` over much of the horizon; timed by the
turns, only briefly, and the energy solves from it take fewer iterations. The
minimum-time cases keep the bell law: their optimum is not quasi-static, and the
turn-limited start gives them no gain beyond the spread of the counts (measured:
docs/benchmarks.md, "sphere_ocp.ocp.guess.obstacles.turn_limited_timing").

Iterations
----------
The suite's iteration counts and where IPOPT spends them: docs/benchmarks.md,
"sphere_ocp.ocp.guess.obstacles: iterations". The energy problem among zones has several
local minima per side word, so the plan from the default guess need not be the best
plan of its side word.

Via-points
----------
A via-point ``(x, y)`` with a tolerance ``tol`` is passed when the shell centre is
within ``tol`` of it: the NLP row ``(x - x_v)^2 + (y - y_v)^2 <= tol^2`` [m^2] on one
mesh point (unscaled: divided by ``tol^2``, its gradient far from the point would be
in the thousands). The guess's route passes through the via-points in their order,
each leg rounded with its ends held.

* At a given ``time`` (fixed horizon), the mesh gets a point at that time
  (:func:`mesh_with_times`, when the problem gives no mesh), and the guess's timing
  law is warped to reach the point then (:func:`sphere_ocp.ocp.guess.routes.timed_route`).
* At a free time, the planner chooses the mesh point before the solve: the one
  nearest the time at which the guess reaches the via-point
  (:func:`sphere_ocp.ocp.guess.routes.via_mesh_indices`). Its *fraction* of the horizon is
  then fixed, so with a free horizon its time scales with ``t_f``; with a fixed
  horizon the time is that of the guess, a choice documented here rather than an
  optimum over the time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.values import number

#: Default clearance between the shell and a zone [m] (see the module docstring).
DEFAULT_MARGIN_M = 0.01
#: The default tolerance of a via-point [m].
DEFAULT_VIA_TOLERANCE_M = 0.01
#: What the planner adds to a keep-out radius at its state points [m]: the chord
#: between points and the certificate's ``max_dev_xy_m`` (module docstring).
POINT_ALLOWANCE_M = 3e-3
#: Extra clearance of the guess's path around a zone [m].
GUESS_CLEARANCE_M = 0.03
#: :func:`turn_limited_timing`: the lateral acceleration allowed per unit of the
#: tangential one, the width of the Gaussian that smooths the speed and the ramps that
#: bring the acceleration to zero at rest, both as fractions of the horizon.
TURN_LATERAL_RATIO = 1.0
TURN_SMOOTHING = 0.03
TURN_END_RAMP = 0.15
#: Sides of the polygon that circumscribes each inflated zone in the visibility graph.
POLYGON_SIDES = 16


@dataclass(frozen=True)
class Obstacle:
    """A circular keep-out zone.

    Parameters
    ----------
    x, y : float
        Centre [m].
    radius : float
        Radius of the zone [m] (> 0).
    margin : float or None
        Clearance between the shell and the zone [m] (>= 0); None: the problem's
        default (``obstacle_margin``, else :data:`DEFAULT_MARGIN_M`).
    """

    x: float
    y: float
    radius: float
    margin: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", number(self.x, "x"))
        object.__setattr__(self, "y", number(self.y, "y"))
        object.__setattr__(self, "radius", number(self.radius, "radius", positive=True))
        if self.margin is not None:
            object.__setattr__(self, "margin", number(self.margin, "margin", nonnegative=True))

    def keep_out(self, R: float, default_margin: float = DEFAULT_MARGIN_M) -> float:
        """The keep-out radius ``radius + R + margin`` [m] for a shell of radius ``R``."""
        m = default_margin if self.margin is None else float(self.margin)
        return self.radius + R + m


@dataclass(frozen=True)
class ViaPoint:
    """A point the shell centre passes within ``tolerance`` of.

    Parameters
    ----------
    x, y : float
        The point [m].
    tolerance : float
        Largest distance [m] (> 0).
    time : float or None
        When [s] (a fixed horizon's mesh gets a point then); None: a free time (the
        planner picks the mesh point, see the module docstring).
    """

    x: float
    y: float
    tolerance: float = DEFAULT_VIA_TOLERANCE_M
    time: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", number(self.x, "x"))
        object.__setattr__(self, "y", number(self.y, "y"))
        object.__setattr__(self, "tolerance", number(self.tolerance, "tolerance", positive=True))
        if self.time is not None:
            object.__setattr__(self, "time", number(self.time, "time", nonnegative=True))


# ----------------------------------------------------------------------- geometry
def clearances(xy: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``d_o - rho_o`` for points ``xy`` (n, 2), zones ``centres`` (m, 2) and keep-out
    radii ``radii`` (m,): (n, m) [m]."""
    xy = np.atleast_2d(np.asarray(xy, dtype=float))
    d = np.linalg.norm(xy[:, None, :] - np.asarray(centres)[None, :, :], axis=2)
    return d - np.asarray(radii)[None, :]


def segment_hits_circle(a: np.ndarray, b: np.ndarray, c: np.ndarray, rho: float) -> bool:
    """Whether the segment ``a``-``b`` comes closer than ``rho`` to ``c`` (strictly)."""
    ab = b - a
    L2 = float(ab @ ab)
    s = 0.0 if L2 == 0 else float(np.clip((c - a) @ ab / L2, 0.0, 1.0))
    return float(np.linalg.norm(a + s * ab - c)) < rho * (1.0 - 1e-9)


def _crosses_ray(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> bool:
    """Whether segment ``a``-``b`` crosses the ray from ``c`` in direction ``d``."""
    e = b - a
    den = e[0] * d[1] - e[1] * d[0]
    if abs(den) < 1e-15:
        return False
    w = c - a
    s = (w[0] * d[1] - w[1] * d[0]) / den  # along the segment
    u = (w[0] * e[1] - w[1] * e[0]) / den  # along the ray
    return 0.0 <= s < 1.0 and u > 0.0


def _gauss(path: np.ndarray, width: float, ds: float) -> np.ndarray:
    """Gaussian smoothing of evenly spaced points (n, d) over ``width`` [m] of arclength
    (or of whatever ``ds`` spaces them by), the ends held (an odd reflection about each
    end keeps them and their slope)."""
    k = int(math.ceil(3 * width / ds))
    if k < 1 or len(path) < 3:
        return path
    k = min(k, len(path) - 2)
    head = 2 * path[0] - path[k:0:-1]
    tail = 2 * path[-1] - path[-2 : -k - 2 : -1]
    ext = np.vstack([head, path, tail])
    x = np.arange(-k, k + 1) * ds
    w = np.exp(-0.5 * (x / width) ** 2)
    w /= w.sum()
    out = np.column_stack([np.convolve(ext[:, i], w, mode="valid") for i in range(path.shape[1])])
    out[0], out[-1] = path[0], path[-1]
    return out


def smooth_polyline(
    points: np.ndarray,
    n: int = 400,
    width: float = 0.1,
    centres: np.ndarray | None = None,
    radii: np.ndarray | None = None,
) -> np.ndarray:
    """``n`` points (n, 2) along a polyline, evenly spaced in arclength, rounded by a
    Gaussian of ``width`` [m]; points the rounding moved inside a circle
    (``centres``, ``radii``) are pushed back out to it, and rounded again lightly."""  # fmt: skip
    pts = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    if s[-1] == 0:
        return np.repeat(pts[:1], n, axis=0)
    sq = np.linspace(0.0, s[-1], n)
    ds = float(sq[1] - sq[0])
    out = np.column_stack([np.interp(sq, s, pts[:, i]) for i in range(2)])
    out = _gauss(out, min(width, 0.2 * s[-1]), ds)
    if centres is not None and radii is not None and len(radii):
        for c, r in zip(np.asarray(centres).reshape(-1, 2), np.asarray(radii), strict=True):
            d = out - c
            dn = np.linalg.norm(d, axis=1)
            inside = dn < r
            out[inside] = c + d[inside] / np.maximum(dn[inside, None], 1e-12) * r
        out = _gauss(out, 0.25 * width, ds)
    return out


def arclength_law(u: np.ndarray, ramp: float = 0.5) -> np.ndarray:
    """Fraction of the length covered at fractions ``u`` of the horizon, rest to rest:
    the speed rises on the first ``ramp`` of the horizon (a smoothstep
    ``3 x^2 - 2 x^3``), holds, and falls on the last ``ramp`` (``0 < ramp <= 0.5``).
    ``ramp = 0.5`` is a bell; a short ramp keeps the peak speed, and so the kinetic
    energy a minimum-work plan pays for, near its least (``L / T``)."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    grid = np.linspace(0.0, 1.0, 4001)
    x = np.clip(np.minimum(grid, 1.0 - grid) / ramp, 0.0, 1.0)
    v = 3 * x**2 - 2 * x**3
    S = np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(grid))]
    return np.interp(u, grid, S / S[-1])


def turn_limited_timing(
    points: np.ndarray, T: float, n: int = 4001
) -> tuple[np.ndarray, np.ndarray]:
    """Times ``t`` (n,) [s] over ``[0, T]`` and the arclength ``s(t)`` (n,) [m] covered by
    then along the polyline ``points``, from rest to rest, slowed where it turns.

    The speed is the largest under a tangential acceleration ``a`` with the lateral one
    ``v^2 kappa`` at most :data:`TURN_LATERAL_RATIO` ``a`` (``kappa`` the curvature's
    magnitude, smoothed over 5 cm), scaled so that the path takes ``T``; then smoothed by a
    Gaussian of :data:`TURN_SMOOTHING` ``T`` and brought to rest with a smoothstep over
    :data:`TURN_END_RAMP` ``T`` at each end, so that the acceleration is continuous and
    zero at rest. On a straight path it is a trapezoid with rounded corners.

    The platform hangs like an undamped pendulum: the inverse dynamics along a path
    whose lateral acceleration changes quickly sets it swinging, and it keeps swinging
    with large torques to the end (:func:`sphere_ocp.ocp.guess.guesses.along_path`). Slowing
    down in turns keeps the swing small."""
    pts = np.asarray(points, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    L = float(s[-1])
    tg = np.linspace(0.0, T, n)
    if L <= 0:
        return tg, np.zeros(n)
    m = 2000
    su = np.linspace(0.0, L, m)
    ds = float(su[1])
    P = np.column_stack([np.interp(su, s, pts[:, i]) for i in range(2)])
    d = np.gradient(P, ds, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    # |kappa| smoothed (not kappa: an S-bend's opposite turns must not cancel)
    kappa = _gauss(np.abs(np.gradient(heading, ds))[:, None], 0.05, ds)[:, 0]
    v = np.sqrt(TURN_LATERAL_RATIO / np.maximum(kappa, 1e-6))  # a = 1 here
    v = np.minimum(v, np.sqrt(2.0 * np.minimum(su, L - su)))
    for i in range(1, m):  # accelerate at most at a = 1, forwards and backwards
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * ds))
    for i in range(m - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * ds))
    tt = np.r_[0.0, np.cumsum(ds / np.maximum(0.5 * (v[1:] + v[:-1]), 1e-9))]
    sg = np.interp(tg * tt[-1] / T, tt, su)
    dt = float(tg[1] - tg[0])
    vg = _gauss(np.gradient(sg, dt)[:, None], TURN_SMOOTHING * T, dt)[:, 0]
    x = np.clip(np.minimum(tg, T - tg) / (TURN_END_RAMP * T), 0.0, 1.0)
    vg = np.maximum(vg, 0.0) * (3 * x**2 - 2 * x**3)
    sg = np.r_[0.0, np.cumsum(0.5 * (vg[1:] + vg[:-1]) * dt)]
    return tg, sg * (L / sg[-1])


# ----------------------------------------------------------------------- via-points
def mesh_with_times(N: int, fractions: Sequence[float]) -> tuple[float, ...]:
    """N + 1 mesh fractions of the horizon, uniform between the given ``fractions``
    (each in (0, 1), which become mesh points), the intervals shared in proportion to
    the lengths.

    Raises
    ------
    ConfigError
        When N is too small for the fractions (key ``discretisation.N``).
    """
    fs = sorted({float(f) for f in fractions if 0.0 < f < 1.0})
    knots = [0.0, *fs, 1.0]
    gaps = np.diff(knots)
    if N < len(gaps):
        raise ConfigError(
            f"expected N >= {len(gaps)} for {len(fs)} timed via-points", key="discretisation.N"
        )
    counts = np.maximum(1, np.floor(gaps * N).astype(int))
    while counts.sum() < N:
        counts[int(np.argmax(gaps / counts))] += 1
    while counts.sum() > N:
        i = int(np.argmin(np.where(counts > 1, gaps / counts, np.inf)))
        counts[i] -= 1
    mesh = [0.0]
    for a, b, c in zip(knots[:-1], knots[1:], counts, strict=True):
        mesh += list(np.linspace(a, b, c + 1)[1:])
    mesh[-1] = 1.0
    return tuple(float(v) for v in mesh)
