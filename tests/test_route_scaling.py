"""The route search among many keep-out zones.

500 zones far from the route hung the solve: the visibility graph tested every pair
of polygon vertices against every zone, then searched every side word. The search
now tests an edge only when it reaches one of its nodes
(:func:`sphere_ocp.ocp.guess.visibility.shortest_paths`). These tests count its graph
operations, never seconds, and check that its paths are those of the former
all-pairs graph bit for bit, ties included (``benchmarks/bench_routes.py`` keeps that
graph as the baseline: :func:`all_pairs_shortest_paths`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.paths import PROBLEMS, ROOT, load_script

from sphere_ocp.api import Problem
from sphere_ocp.ocp.guess import obstacles, routes, visibility
from sphere_ocp.ocp.guess.visibility import NoPathError, RouteSearchStats, shortest_paths

BENCH = ROOT / "benchmarks" / "bench_routes.py"
START, GOAL = (0.0, 0.0), (2.0, 1.0)
#: A zone of keep-out radius and allowance 0.6 m centred on the straight route: its two
#: sides are equally long.
ON_ROUTE = (np.array([[1.0, 0.5]]), np.array([0.6]))

#: Small layouts ``(start, goal, centres, radii)`` where ties and rounding could break a
#: search that is not the former one: equal sides, collinear vertices, ends on rays,
#: twin and overlapping zones, start = goal, axis-parallel and diagonal routes.
DEGENERATE = {
    "on the route": (START, GOAL, [[1.0, 0.5]], [0.6]),
    "in a row": ((0, 0), (4, 0), [[1, 0], [2, 0], [3, 0]], [0.4, 0.4, 0.4]),
    "ends on rays": ((0, 0), (3, 0), [[0, -1.5], [3, -1.5], [1.5, 0.1]], [0.5, 0.5, 0.5]),
    "twins": ((0, 0), (3, 0), [[1.5, 0.1], [1.5, 0.1]], [0.5, 0.5]),
    "overlapping": ((0, 0), (3, 0), [[1.4, 0.0], [1.8, 0.3], [1.6, -0.4]], [0.5, 0.4, 0.45]),
    "start = goal": ((0, 0), (0, 0), [[1.5, 0.1]], [0.5]),
    "vertical": ((0, 0), (0, 3), [[0, 1], [0, 2]], [0.4, 0.4]),
    "diagonal row": ((0, 0), (3, 3), [[1, 1], [2, 2]], [0.4, 0.4]),
}


@pytest.fixture(scope="module")
def bench():
    return load_script(BENCH, "bench_routes_check")


def _with_far(bench, n: int, near=ON_ROUTE) -> tuple[np.ndarray, np.ndarray]:
    C, rho = bench.far_layout(n)
    return np.vstack([near[0], C]), np.r_[near[1], rho]


def _mixed_layouts(count: int, seed: int) -> list[tuple]:
    """Random layouts of 1-4 zones near the straight route and 0-3 within 2-7 m of its
    middle (in reach of the searched disc, or just out of it)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        goal = np.round(rng.uniform([1.5, -2.0], [4.0, 2.0]), 3)
        m1, m2 = int(rng.integers(1, 5)), int(rng.integers(0, 4))
        C1 = goal * rng.uniform(0.2, 0.8, (m1, 1)) + rng.normal(0.0, 0.4, (m1, 2))
        ang, rad = rng.uniform(-math.pi, math.pi, m2), rng.uniform(2.0, 7.0, m2)
        C2 = 0.5 * goal + np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        C = np.round(np.vstack([C1, C2]), 3)
        r = np.round(rng.uniform(0.3, 0.7, len(C)), 3)
        if np.all(np.hypot(*C.T) > r + 0.05) and np.all(np.hypot(*(C - goal).T) > r + 0.05):
            out.append((START, goal, C, r))
    return out


def _assert_same_as_all_pairs(bench, start, goal, C, r) -> None:
    """The paths of every ``count`` (all words, the first 1, 2, 3 and more than there
    are) are the baseline's, and no search decides more edges than all pairs."""
    base = RouteSearchStats()
    try:
        old = bench.all_pairs_shortest_paths(start, goal, C, r, counts=base)
    except NoPathError:
        with pytest.raises(NoPathError):
            shortest_paths(start, goal, C, r, count=1)
        return
    for k in (None, 1, 2, 3, len(old) + 2):
        st = RouteSearchStats()
        new = shortest_paths(start, goal, C, r, count=k, stats=st)
        assert bench.same_paths(old if k is None else old[:k], new), k
        assert st.edges <= base.edges  # each pair is decided once at most


# ----------------------------------------------------------------------- counts
def test_far_zones_add_no_edge_and_no_state(bench):
    """1,000 zones far from the route: the same edges, states and segment tests as
    without them (their rays are still tested: they set the side words' bits)."""
    alone = RouteSearchStats()
    ref = shortest_paths(START, GOAL, *ON_ROUTE, count=1, stats=alone)[0]
    assert alone.expanded > 0 and alone.edges > 0
    for n in (100, 1000):
        st = RouteSearchStats()
        path = shortest_paths(START, GOAL, *_with_far(bench, n), count=1, stats=st)[0]
        assert np.array_equal(path.points, ref.points) and path.length == ref.length
        assert (st.expanded, st.edges, st.segment_tests, st.searches) == (
            alone.expanded, alone.edges, alone.segment_tests, alone.searches,
        )  # fmt: skip
        assert st.vertices > 10 * n  # the far zones' vertices are placed, not joined
        assert st.ray_tests <= alone.edges * n


def test_route_among_500_far_zones_tests_few_segments(bench, monkeypatch):
    """``route`` among 500 far zones and one on the route calls the exact segment test a
    few hundred times; the all-pairs graph calls it for each of ~3e7 vertex pairs
    (here it stops at 20,000)."""
    calls = [0]
    exact = obstacles.segment_hits_circle

    def counted(*args):
        calls[0] += 1
        if calls[0] > 20_000:
            raise AssertionError("more than 20,000 segment-circle tests")
        return exact(*args)

    monkeypatch.setattr(visibility, "segment_hits_circle", counted)
    C, _ = bench.far_layout(500)
    zones = [{"x": float(x), "y": float(y), "radius": 0.2} for x, y in C]
    p = Problem(
        robot=str(PROBLEMS / "robot_paper.yaml"),
        horizon={"min": 1.0, "max": 30.0},
        cost={"time": 1.0, "effort": 1e-4},
        obstacles=[{"x": 1.0, "y": 0.5, "radius": 0.2}, *zones],
        initial={"preset": "zero"},
        final={"preset": "rest", "x": 2.0, "y": 1.0},
    )
    pts = routes.route(p)
    assert calls[0] < 2_000
    assert np.all(obstacles.clearances(pts, p.obstacle_centres(), p.keep_out_radii(True)) > 0)


def test_walled_in_goal_among_far_zones_is_found_from_its_side(bench):
    """A goal walled in by eight zones, with 1,000 zones far away: the A* from the goal
    runs out inside the wall, deciding as many edges as without the far zones, and no
    side-word search runs."""
    ring = np.array([[2.0 + 0.9 * math.cos(a), 1.0 + 0.9 * math.sin(a)]
                     for a in np.linspace(0.0, 2 * math.pi, 9)[:-1]])  # fmt: skip
    wall = (ring, np.full(8, 0.12 + 0.31 + 0.013))
    alone, st = RouteSearchStats(), RouteSearchStats()
    with pytest.raises(NoPathError, match="walled in"):
        shortest_paths(START, GOAL, *wall, count=1, stats=alone)
    with pytest.raises(NoPathError, match="walled in"):
        shortest_paths(START, GOAL, *_with_far(bench, 1000, near=wall), count=1, stats=st)
    assert st.edges == alone.edges and st.searches == alone.searches == 0


@pytest.mark.slow
def test_route_asks_only_for_the_side_words_it_takes(bench, monkeypatch):
    """``guess.route: k`` searches for the k + 1 shortest side words and takes the k-th
    of the all-pairs graph; a leg between via-points searches for the shortest. Never
    all of them: their number grows exponentially with the zones."""
    asked = []
    search = visibility.shortest_paths

    def recorded(*args, **kwargs):
        asked.append(kwargs.get("count"))
        return search(*args, **kwargs)

    monkeypatch.setattr(routes, "shortest_paths", recorded)
    p = Problem.from_yaml(PROBLEMS / "obstacles" / "five_field_time.yaml")
    old = bench.all_pairs_shortest_paths(*bench._legs(p)[0][1:])
    ks = (0, 1, 4, len(old) + 1)
    for k in ks:
        assert np.array_equal(routes.route(p, k), old[min(k, len(old) - 1)].points)
    via = p.replace(via=[{"x": 2.5, "y": 1.5}])
    legs = [bench.all_pairs_shortest_paths(*leg[1:])[0].points for leg in bench._legs(via)]
    assert np.array_equal(routes.route(via, 3), np.vstack([legs[0], legs[1][1:]]))
    assert asked == [k + 1 for k in ks] + [1, 1]


# ----------------------------------------------------------------------- same paths
@pytest.mark.parametrize("name", list(DEGENERATE))
def test_degenerate_layouts_give_the_all_pairs_paths(bench, name):
    start, goal, C, r = DEGENERATE[name]
    _assert_same_as_all_pairs(bench, start, goal, np.array(C, float), np.array(r, float))


@pytest.mark.slow
def test_random_layouts_give_the_all_pairs_paths(bench):
    for layout in _mixed_layouts(12, seed=7):
        _assert_same_as_all_pairs(bench, *layout)


@pytest.mark.slow
def test_benchmark_layouts_give_the_all_pairs_paths(bench):
    """The random layouts of ``bench_obstacles.py`` and ``bench_random.py`` and the
    shipped files (``bench_routes.py --compare`` runs 200)."""
    layouts = bench.compare_layouts(24, seed=11)
    assert len(layouts) >= 24
    for _, start, goal, C, r in layouts:
        _assert_same_as_all_pairs(bench, start, goal, C, r)
    for layout in _mixed_layouts(40, seed=8):
        _assert_same_as_all_pairs(bench, *layout)


@pytest.mark.slow
def test_vectorised_tests_agree_with_the_scalar_ones():
    """:class:`_Graph`'s batched segment-circle and ray tests give the answers of
    :func:`segment_hits_circle` and :func:`_crosses_ray`, on random segments and on
    segments tangent to a zone, through its centre's ray, or parallel to the rays."""
    rng = np.random.default_rng(3)
    C = np.round(rng.uniform(-3.0, 3.0, (40, 2)), 2)
    r = rng.uniform(0.2, 0.6, 40)
    g = visibility._Graph(np.zeros(2), np.array([2.0, 0.0]), C, r, 16, RouteSearchStats())
    A = rng.uniform(-4.0, 4.0, (600, 2))
    B = rng.uniform(-4.0, 4.0, (600, 2))
    # tangent to zone 0 (|d| = r exactly up to rounding), along a ray, parallel to rays
    t = np.array([C[0, 0] + r[0], C[0, 1]])
    A = np.vstack([A, t - [0.0, 1.0], C[1] + [0.0, 0.5], [C[2, 0], -5.0], A[:50] * [1, 0]])
    B = np.vstack([B, t + [0.0, 1.0], C[1] + [0.0, 2.0], [C[2, 0], 5.0], A[:50] * [1, 0] + [0, 1]])
    zones = np.arange(len(C))
    blocked = g.blocked(A, B, zones)
    flips = g.flips(A, B, zones)
    for k in range(len(A)):
        hits = [obstacles.segment_hits_circle(A[k], B[k], C[i], g.rin[i]) for i in zones]
        assert blocked[k] == any(hits), k
        word = sum(1 << i for i in zones if obstacles._crosses_ray(A[k], B[k], C[i], g.ray))
        assert flips[k] == word, k
