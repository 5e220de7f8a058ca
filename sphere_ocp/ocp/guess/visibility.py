"""The shortest routes around keep-out zones: the visibility graph and its search.

What the graph is and how it is searched: :mod:`sphere_ocp.ocp.guess.obstacles`
("The guess around the zones"); the zones' geometry and the constants used here live
there too.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Generator, Sequence
from dataclasses import dataclass

import numpy as np

from sphere_ocp.errors import SphereOcpError
from sphere_ocp.ocp.guess.obstacles import (
    GUESS_CLEARANCE_M,
    POLYGON_SIDES,
    segment_hits_circle,
)


class NoPathError(SphereOcpError):
    """No path leads from the start to the goal around the zones (e.g. a walled-in goal)."""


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
