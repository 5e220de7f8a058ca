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
:func:`shortest_paths` builds a visibility graph: each zone, inflated to
``rho + eps`` plus :data:`GUESS_CLEARANCE_M`, is circumscribed by a regular polygon
of :data:`POLYGON_SIDES` sides whose vertices are the graph's nodes, with the start
and the goal; two nodes are joined when the segment between them misses every
inflated circle. The polygon vertices approximate the circles' tangent points.
Dijkstra's search runs on (node, side word): for each zone a ray is cast from its
centre, perpendicular to the start-goal line, and each edge that crosses the ray
flips the zone's bit, so that the word says on which side of each zone the path
passed (its homotopy class, for paths that wind round no zone). The shortest path
of each word is one guess; the shortest of all is the default. A goal that no
edge reaches (walled in) raises :class:`NoPathError`.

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

import heapq
import math
from collections.abc import Generator, Sequence
from dataclasses import dataclass

import numpy as np

from sphere_ocp.errors import ConfigError, SphereOcpError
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


class NoPathError(SphereOcpError):
    """No path leads from the start to the goal around the zones (e.g. a walled-in goal)."""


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


@dataclass(frozen=True)
class PathGuess:
    """One path of :func:`shortest_paths`: a polyline (n, 2) [m], its length [m] and
    its side word (bit i set: passed zone i on the side its ray points to)."""

    points: np.ndarray
    length: float
    word: int


@dataclass
class RouteSearchStats:
    """The graph operations of :func:`shortest_paths`, counted: pass one as ``stats``
    and each call adds its counts to it.

    Attributes
    ----------
    vertices : int
        Polygon vertices placed in the graph (those outside every zone).
    searches : int
        Side-word searches run (one more each time the searched disc has to grow).
    expanded : int
        States (node, side word) whose edges were relaxed.
    edges : int
        Node pairs whose visibility was decided.
    segment_tests : int
        Segment-circle tests (one segment against one zone).
    ray_tests : int
        Segment-ray tests (one edge against one zone's ray).
    """

    vertices: int = 0
    searches: int = 0
    expanded: int = 0
    edges: int = 0
    segment_tests: int = 0
    ray_tests: int = 0


#: Pairs (segment, zone) tested at once in :class:`_Graph` (bounds its arrays' memory).
_CHUNK = 1 << 16
#: :func:`_plain_search`: after this many hidden candidate edges of a node, the rest of
#: its candidates are first tested against the :data:`_NEAREST` zones nearest to it.
_HIDDEN_AFTER = 16
_NEAREST = 16
#: :meth:`_Graph.blocked` tests one segment zone by zone against at most this many zones.
_SCALAR = 8


def _pairs_within(C: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, k)`` of points ``C`` (m, 2) that contain every pair closer than
    ``reach`` [m] (each point paired with itself too), from a grid of cells of that
    width: each point against the points of its cell and of the eight around it."""
    cell = np.floor((C - C.min(axis=0)) / reach).astype(np.int64)
    width = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * width + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    sk = key[order]
    firsts, seconds = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            want = key + dx * width + dy
            lo = np.searchsorted(sk, want, side="left")
            n = np.searchsorted(sk, want, side="right") - lo
            first = np.repeat(np.arange(len(C)), n)
            start = np.repeat(lo - np.r_[0, np.cumsum(n)[:-1]], n)
            firsts.append(first)
            seconds.append(order[start + np.arange(len(first))])
    return np.concatenate(firsts), np.concatenate(seconds)


class _Graph:
    """The visibility graph of :func:`shortest_paths`, its edges decided only when a
    search asks for them. Node 0 is the start, node 1 the goal, then the kept polygon
    vertices zone by zone: the numbering of the whole graph, so that ties in the heap
    break as they would on all of it. Every test gives the answer of
    :func:`segment_hits_circle` or :func:`_crosses_ray` on that pair: zones are left out
    of a test only when they are farther than :attr:`tol` from deciding it."""

    def __init__(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        C: np.ndarray,
        rin: np.ndarray,
        sides: int,
        stats: RouteSearchStats,
    ) -> None:
        self.C, self.rin, self.stats = C, rin, stats
        m = len(C)
        rout = rin / math.cos(math.pi / sides) * (1.0 + 1e-6)
        ang = 2 * math.pi * (np.arange(sides) + 0.5) / sides
        ring = np.column_stack([np.cos(ang), np.sin(ang)])
        scale = 1.0 + float(np.max(np.abs(np.vstack([C, p0, p1])))) + float(np.max(rout))
        #: How far [m] a computed distance may be from deciding a test before the zone
        #: is left out of it: far above the rounding of coordinates of size ``scale``.
        self.tol = 1e-9 * scale
        self.order = np.argsort(C[:, 0], kind="stable")
        self.xs = C[self.order, 0]
        self.rmax = float(np.max(rin))
        # the polygon vertices outside every zone: each ring is tested against the zones
        # whose disc may reach it, found on a grid of cells as wide as that reach
        Q = C[:, None, :] + rout[:, None, None] * ring[None, :, :]
        ii, kk = _pairs_within(C, float(np.max(rout)) + self.rmax + self.tol)
        near = np.hypot(*(C[kk] - C[ii]).T) < rout[ii] + rin[kk] + self.tol
        ii, kk = ii[near], kk[near]
        dx = C[kk, None, 0] - Q[ii, :, 0]
        dy = C[kk, None, 1] - Q[ii, :, 1]
        inside = np.sqrt(dx * dx + dy * dy) < rin[kk, None] * (1 - 1e-9)  # as np.linalg.norm
        keep = np.ones((m, sides), dtype=bool)
        np.logical_and.at(keep, ii, ~inside)
        self.P = np.vstack([p0, p1, Q[keep]])
        stats.vertices += len(self.P) - 2
        u = p1 - p0
        nu = float(np.linalg.norm(u))
        self.ray = np.array([-u[1], u[0]]) / nu if nu > 0 else np.array([0.0, 1.0])
        self.d0 = np.linalg.norm(self.P - p0, axis=1)  # straight distances from the start
        rel = C - p0
        self.along = rel @ self.ray  # zone centres along the rays, from the start
        self.across = rel @ np.array([self.ray[1], -self.ray[0]])
        #: what is known of the pairs tested so far (:meth:`remember`), by both nodes
        self.known: dict[int, dict[int, bool | tuple[float, int]]] = {}

    def _x_window(self, lo: float, hi: float) -> np.ndarray:
        """The zones whose disc may reach x in [lo, hi]."""
        i = np.searchsorted(self.xs, lo - self.rmax - self.tol, side="left")
        j = np.searchsorted(self.xs, hi + self.rmax + self.tol, side="right")
        return self.order[i:j]

    def blocked(
        self, A: np.ndarray, B: np.ndarray, zones: np.ndarray, *, sure: bool = False
    ) -> np.ndarray:
        """Whether each segment ``A[k]``-``B[k]`` comes closer than its radius to one of
        ``zones``: :func:`segment_hits_circle` decides the pairs within :attr:`tol`.
        With ``sure``, only the segments that surely do (the others may or may not)."""
        out = np.zeros(len(A), dtype=bool)
        if len(A) == 0 or len(zones) == 0:
            return out
        if len(A) == 1 and len(zones) <= _SCALAR:  # one segment, few zones: test each
            for i in zones:
                self.stats.segment_tests += 1
                if segment_hits_circle(A[0], B[0], self.C[i], self.rin[i]):
                    out[0] = True
                    break
            return out
        c, rho = self.C[zones], self.rin[zones]
        thr = rho * (1.0 - 1e-9)
        step = max(1, _CHUNK // len(zones))
        for k0 in range(0, len(A), step):
            a, b = A[k0 : k0 + step], B[k0 : k0 + step]
            self.stats.segment_tests += len(a) * len(zones)
            ab = b - a
            L2 = ab[:, 0] ** 2 + ab[:, 1] ** 2
            wx = c[None, :, 0] - a[:, None, 0]
            wy = c[None, :, 1] - a[:, None, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (wx * ab[:, None, 0] + wy * ab[:, None, 1]) / L2[:, None]
            s = np.clip(np.where(L2[:, None] > 0, s, 0.0), 0.0, 1.0)
            dist = np.hypot(s * ab[:, None, 0] - wx, s * ab[:, None, 1] - wy)
            hit = np.any(dist < thr - self.tol, axis=1)
            if not sure:
                close = np.abs(dist - thr) <= self.tol
                for r in np.nonzero(~hit & np.any(close, axis=1))[0]:
                    self.stats.segment_tests += int(np.count_nonzero(close[r]))
                    hit[r] = any(
                        segment_hits_circle(a[r], b[r], self.C[i], self.rin[i])
                        for i in zones[close[r]]
                    )
            out[k0 : k0 + step] = hit
        return out

    def flips(self, A: np.ndarray, B: np.ndarray, zones: np.ndarray) -> list[int]:
        """The side-word flip of each edge ``A[k]``-``B[k]`` (:func:`_crosses_ray` for
        every zone, with the same floating-point operations), testing only ``zones``
        (the rays that may reach the edges) unless an edge runs within 1e-3 rad of the
        rays' direction, where the crossing point is ill-conditioned and every zone is
        tested."""
        d = self.ray
        e = B - A
        den = e[:, 0] * d[1] - e[:, 1] * d[0]
        steep = np.abs(den) < 1e-3 * np.hypot(e[:, 0], e[:, 1])
        m = len(self.C)
        cross = np.zeros((len(A), m), dtype=bool)
        for rows, zs in ((np.nonzero(~steep)[0], zones), (np.nonzero(steep)[0], np.arange(m))):
            if len(rows) == 0 or len(zs) == 0:
                continue
            step = max(1, _CHUNK // len(zs))
            for k0 in range(0, len(rows), step):
                rr = rows[k0 : k0 + step]
                self.stats.ray_tests += len(rr) * len(zs)
                a, ee, dn = A[rr], e[rr], den[rr][:, None]
                w0 = self.C[None, zs, 0] - a[:, None, 0]
                w1 = self.C[None, zs, 1] - a[:, None, 1]
                with np.errstate(divide="ignore", invalid="ignore"):
                    s = (w0 * d[1] - w1 * d[0]) / dn
                    u = (w0 * ee[:, None, 1] - w1 * ee[:, None, 0]) / dn
                cross[np.ix_(rr, zs)] = (np.abs(dn) >= 1e-15) & (s >= 0.0) & (s < 1.0) & (u > 0.0)
        packed = np.packbits(cross, axis=1, bitorder="little")
        return [int.from_bytes(row.tobytes(), "little") for row in packed]

    def zones_near_segment(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The zones whose disc may reach the segment ``a``-``b``: those whose disc's
        bounding box meets the segment's."""
        near = self._x_window(min(a[0], b[0]), max(a[0], b[0]))
        y = self.C[near, 1]
        reach = self.rin[near] + self.tol
        return near[(y + reach >= min(a[1], b[1])) & (y - reach <= max(a[1], b[1]))]

    def visible(self, a: int, b: int) -> bool:
        """Whether nodes ``a`` and ``b`` are joined (tested once, then remembered)."""
        if b not in self.known.setdefault(a, {}):
            self.stats.edges += 1
            lo, hi = min(a, b), max(a, b)
            P = self.P
            near = self.zones_near_segment(P[lo], P[hi])
            self.remember(a, b, not self.blocked(P[lo][None], P[hi][None], near)[0])
        return bool(self.known[a][b])

    def remember(self, a: int, b: int, value: bool | tuple[float, int]) -> None:
        """Record what is known of the pair ``a``, ``b``: blocked (False), joined (True),
        or joined with its length and side-word flip."""
        self.known.setdefault(a, {})[b] = value
        self.known.setdefault(b, {})[a] = value

    def edge(self, a: int, b: int) -> float:
        """The length [m] of edge ``a``-``b``, computed as on the whole graph."""
        lo, hi = min(a, b), max(a, b)
        return float(np.linalg.norm(self.P[hi] - self.P[lo]))


def _plain_search(g: _Graph, src: int, dst: int) -> Generator[None, None, float | None]:
    """A* from node ``src`` to ``dst`` over the graph without side words, each node's
    candidate edges queued one at a time in the order of their A* keys and tested when
    taken: a generator that yields after each step and returns the length of the
    shortest path [m], or None when no path leads to ``dst``.

    After :data:`_HIDDEN_AFTER` hidden candidates of a node, the rest of its candidates
    that the :data:`_NEAREST` zones nearest to it surely hide are dropped at once (no
    edges): from a walled-in end, that leaves the few inside the wall."""
    P = g.P
    h = np.linalg.norm(P - P[dst], axis=1)
    cost = {src: 0.0}
    closed: set[int] = set()
    streams: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    hidden: dict[int, int] = {}  # per node, hidden candidates so far (-1: dropped)
    heap: list[tuple[float, int, int, int]] = [(float(h[src]), 0, src, 0)]
    while heap:
        _, kind, a, j = heapq.heappop(heap)
        if kind == 0:  # a node: close it and queue its first candidate edge
            if a in closed:
                continue
            closed.add(a)
            if a == dst:
                return cost[a]
            key = np.linalg.norm(P - P[a], axis=1) + h  # |ab| + h(b)
            key[a] = math.inf
            streams[a] = (np.argsort(key, kind="stable")[:-1], key)
            hidden[a] = 0
            if len(streams[a][0]):
                heapq.heappush(heap, (cost[a] + float(key[streams[a][0][0]]), 1, a, 0))
            yield
            continue
        # the j-th candidate edge of node a: test it, then queue the next one
        order, key = streams[a]
        b = int(order[j])
        nd = cost[a] + float(key[b] - h[b])
        if b not in closed and nd < cost.get(b, math.inf):
            if g.visible(a, b):
                cost[b] = nd
                heapq.heappush(heap, (nd + float(h[b]), 0, b, 0))
            elif hidden[a] >= 0:
                hidden[a] += 1
        if hidden[a] >= _HIDDEN_AFTER:
            rest = order[j + 1 :]
            nearest = np.argsort(np.linalg.norm(g.C - P[a], axis=1) - g.rin, kind="stable")
            gone = g.blocked(np.broadcast_to(P[a], (len(rest), 2)), P[rest],
                             nearest[:_NEAREST], sure=True)  # fmt: skip
            order = np.concatenate([order[: j + 1], rest[~gone]])
            streams[a] = (order, key)
            hidden[a] = -1
        if j + 1 < len(order):
            heapq.heappush(heap, (cost[a] + float(key[order[j + 1]]), 1, a, j + 1))
        yield
    return None


def _shortest_length(g: _Graph) -> float | None:
    """The length [m] of the shortest path from the start to the goal, from an A* at
    each end taking steps in turn (the one from a walled-in end runs out first), or
    None when no path leads from one to the other."""
    runs = [_plain_search(g, 0, 1), _plain_search(g, 1, 0)]
    while True:
        for run in runs:
            try:
                next(run)
            except StopIteration as stop:
                return None if stop.value is None else float(stop.value)


def _word_search(g: _Graph, D: float, count: int | None) -> list[PathGuess]:
    """The shortest path of each side word no longer than ``D`` [m] (all of them for
    ``D = inf``), shortest first, or only the ``count`` shortest.

    This is Dijkstra's search of all (node, side word) states from the start, with its
    tie rule (a state keeps its first path unless a later one is 1e-12 m shorter), its
    heap order and its order of the goal's words, stopped once every state no longer
    than ``D`` has been settled. The nodes farther than ``D`` from the start in a
    straight line are left out: every path to them is longer than ``D``, so they are
    settled after the stop and change nothing before it. The slack on ``D`` covers the
    rounding of a path's length summed over up to about 10^5 edges."""
    g.stats.searches += 1
    P = g.P
    if math.isinf(D):
        ball = np.arange(len(P))
        seg_zones = np.arange(len(g.C))
        ray_zones = seg_zones
    else:
        R = D + 1e-9 * (1.0 + D)
        ball = np.nonzero(g.d0 <= R)[0]
        dc = np.linalg.norm(g.C - P[0], axis=1)
        # a segment between two nodes of the disc lies in it: only zones reaching the
        # disc can block it, and only rays reaching it can cross it
        seg_zones = np.nonzero(dc - g.rin <= R + g.tol)[0]
        ray_zones = np.nonzero((np.abs(g.across) <= R + g.tol) & (g.along <= R + g.tol))[0]
    inside = np.zeros(len(P), dtype=bool)
    inside[ball] = True
    adj: dict[int, dict[int, tuple[float, int]]] = {}  # node -> {neighbour: (length, flip)}

    def neighbours(a: int) -> dict[int, tuple[float, int]]:
        if a not in adj:
            known = g.known.setdefault(a, {})
            others = ball[ball != a]
            fresh = others[~np.isin(others, np.fromiter(known, dtype=int, count=len(known)))]
            seen = ~g.blocked(P[np.minimum(fresh, a)], P[np.maximum(fresh, a)], seg_zones)
            g.stats.edges += len(fresh)
            for b, v in zip(fresh.tolist(), seen.tolist(), strict=True):
                g.remember(a, b, v)
            unflipped = np.array([b for b, v in known.items() if v is True and inside[b]], int)
            lo, hi = np.minimum(unflipped, a), np.maximum(unflipped, a)
            for b, f in zip(unflipped.tolist(), g.flips(P[lo], P[hi], ray_zones), strict=True):
                g.remember(a, b, (g.edge(a, b), f))
            adj[a] = {b: v for b, v in known.items() if isinstance(v, tuple) and inside[b]}
        return adj[a]

    limit = D
    best: dict[tuple[int, int], float] = {(0, 0): 0.0}
    prev: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, 0, 0)]
    done: set[tuple[int, int]] = set()
    goals = 0
    while heap and heap[0][0] <= limit:
        dist, a, word = heapq.heappop(heap)
        if (a, word) in done:
            continue
        done.add((a, word))
        if a == 1:
            goals += 1
            if count is not None and goals == count:
                limit = min(limit, dist)  # then settle only its ties
            continue
        g.stats.expanded += 1
        for b, (L, flip) in neighbours(a).items():
            key = (b, word ^ flip)
            nd = dist + L
            if nd < best.get(key, math.inf) - 1e-12:
                best[key] = nd
                prev[key] = (a, word)
                heapq.heappush(heap, (nd, b, word ^ flip))
    out = []
    for (node, word), dist in best.items():
        if node != 1 or (node, word) not in done:
            continue
        chain = [(1, word)]
        while chain[-1] != (0, 0):
            chain.append(prev[chain[-1]])
        pts = np.array([P[k] for k, _ in reversed(chain)])
        out.append(PathGuess(pts, dist, word))
    out.sort(key=lambda p: p.length)
    return out if count is None else out[:count]


def shortest_paths(
    start: Sequence[float] | np.ndarray,
    goal: Sequence[float] | np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    *,
    clearance: float = GUESS_CLEARANCE_M,
    sides: int = POLYGON_SIDES,
    count: int | None = None,
    stats: RouteSearchStats | None = None,
) -> list[PathGuess]:
    """The shortest path of each side word around circular zones, shortest first.

    Parameters
    ----------
    start, goal : (2,)
        Ends [m], outside every zone.
    centres : (m, 2)
        Zone centres [m].
    radii : (m,)
        Radii to keep out of [m] (the keep-out radius and allowance); the paths keep
        ``clearance`` more.
    count : int or None
        Only the ``count`` shortest side words (fewer if there are fewer); None: all
        of them, whose number may grow exponentially with the zones near the ends.
    stats : RouteSearchStats or None
        Counts of the graph operations, added to.

    The first ``count`` paths are those of the search over all words. An A* without
    side words gives the shortest length ``L`` first; the side-word search then
    settles only the states within ``L`` (the disc of that radius round the start,
    grown by half while it holds fewer than ``count`` words), so zones far from the
    ends cost a few vectorised distance tests each, never an edge.

    Raises
    ------
    NoPathError
        When no path leads from ``start`` to ``goal``.
    """
    p0, p1 = np.asarray(start, float), np.asarray(goal, float)
    C = np.asarray(centres, float).reshape(-1, 2)
    rin = np.asarray(radii, float).reshape(-1) + clearance
    if len(C) == 0:
        return [PathGuess(np.vstack([p0, p1]), float(np.linalg.norm(p1 - p0)), 0)]
    g = _Graph(p0, p1, C, rin, sides, RouteSearchStats() if stats is None else stats)
    L = _shortest_length(g)
    if L is None:
        raise NoPathError(
            f"no path leads from ({p0[0]:g}, {p0[1]:g}) to ({p1[0]:g}, {p1[1]:g}) m around "
            "the obstacles (each kept out at its radius + R + margin): the goal or the start "
            "is walled in"
        )
    D = math.inf if count is None else L * (1.0 + 1e-9) + 1e-9
    while True:
        if D >= float(np.max(g.d0)):
            D = math.inf  # the disc holds every node
        out = _word_search(g, D, count)
        if math.isinf(D) or (count is not None and len(out) >= count):
            return out
        D *= 1.5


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
