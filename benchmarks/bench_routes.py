"""The route search among many keep-out zones: the side-word search of
:func:`sphere_ocp.ocp.guess.visibility.shortest_paths` against the former all-pairs
visibility graph (:func:`all_pairs_shortest_paths`, kept here as the baseline).

Layouts (:func:`far_layout`): the point-to-point problem's ends, (0, 0) to (2, 1) m,
among N zones of radius 0.2 m whose centres are drawn uniformly in angle and distance
8-40 m from the route's middle (``--layout far``), or set 1 m apart on the line
y = 20 m (``--layout row``); the paper's robot's keep-out radius and allowance, as
:func:`sphere_ocp.ocp.guess.routes.route` passes them. No zone is within 5 m of
the route.

Parts:

* timing (``--sizes``): for each N, the best of ``--repeat`` route searches
  (``count=1``, what the guess takes) and its growth (the time over the first size's),
  with the graph operations of one search
  (:class:`~sphere_ocp.ocp.guess.visibility.RouteSearchStats`); the vertex pairs the
  baseline decides (all of them); for the sizes up to ``--baseline-max`` also the
  baseline's time, in a child process stopped after ``--baseline-timeout`` s, and the
  ratio baseline / search.
* ``--compare K``: the paths (points, lengths and side words, bit for bit) of both
  searches on K random layouts, half from ``benchmarks/bench_obstacles.py``'s
  :func:`random_layouts`, half from ``benchmarks/bench_random.py``'s obstacle cases,
  and on the shipped files of ``problems/obstacles/``: all side words, and the first
  1, 2 and 3. It prints how many differ (expected: none).

Run: ``python benchmarks/bench_routes.py [--sizes 50 100 500 1000] [--layout far]
[--baseline-max 20] [--baseline-timeout 300] [--compare 200]``. It prints figures and
never fails on them.
"""

from __future__ import annotations

import argparse
import heapq
import importlib.util
import math
import multiprocessing
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np

from sphere_ocp.ocp.guess.obstacles import (
    GUESS_CLEARANCE_M,
    POINT_ALLOWANCE_M,
    POLYGON_SIDES,
    _crosses_ray,
    segment_hits_circle,
)
from sphere_ocp.ocp.guess.visibility import NoPathError, PathGuess, RouteSearchStats, shortest_paths

HERE = Path(__file__).resolve().parent
SUITE = HERE.parent / "problems" / "obstacles"
#: The paper's robot's shell radius l + r [m] and the default margin [m].
R_PAPER = 0.25 + 0.06
MARGIN_M = 0.01
START, GOAL = np.zeros(2), np.array([2.0, 1.0])


def all_pairs_shortest_paths(
    start,
    goal,
    centres,
    radii,
    *,
    clearance: float = GUESS_CLEARANCE_M,
    sides: int = POLYGON_SIDES,
    counts: RouteSearchStats | None = None,
) -> list[PathGuess]:
    """The former :func:`~sphere_ocp.ocp.guess.visibility.shortest_paths`: every
    visibility edge of all node pairs against every zone, then Dijkstra's search of all
    (node, side word) states to the end. The baseline of this benchmark and of
    ``tests/test_route_scaling.py``; ``counts`` adds up its graph operations
    (``vertices``, ``edges``, ``segment_tests``, ``expanded``)."""
    c = RouteSearchStats() if counts is None else counts
    p0, p1 = np.asarray(start, float), np.asarray(goal, float)
    C = np.asarray(centres, float).reshape(-1, 2)
    rin = np.asarray(radii, float).reshape(-1) + clearance
    m = len(C)
    if m == 0:
        return [PathGuess(np.vstack([p0, p1]), float(np.linalg.norm(p1 - p0)), 0)]
    rout = rin / math.cos(math.pi / sides) * (1.0 + 1e-6)
    ang = 2 * math.pi * (np.arange(sides) + 0.5) / sides
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    nodes = [p0, p1]
    for i in range(m):
        for v in ring:
            q = C[i] + rout[i] * v
            if np.all(np.linalg.norm(C - q, axis=1) >= rin * (1 - 1e-9)):
                nodes.append(q)
    P = np.array(nodes)
    n = len(P)
    c.vertices += n - 2
    u = p1 - p0
    nu = float(np.linalg.norm(u))
    ray = np.array([-u[1], u[0]]) / nu if nu > 0 else np.array([0.0, 1.0])
    adj: list[list[tuple[int, float, int]]] = [[] for _ in range(n)]
    for a in range(n):
        for b in range(a + 1, n):
            c.edges += 1
            hit = False
            for i in range(m):
                c.segment_tests += 1
                if segment_hits_circle(P[a], P[b], C[i], rin[i]):
                    hit = True
                    break
            if hit:
                continue
            L = float(np.linalg.norm(P[b] - P[a]))
            flip = 0
            for i in range(m):
                if _crosses_ray(P[a], P[b], C[i], ray):
                    flip |= 1 << i
            adj[a].append((b, L, flip))
            adj[b].append((a, L, flip))
    best: dict[tuple[int, int], float] = {(0, 0): 0.0}
    prev: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, 0, 0)]
    done: set[tuple[int, int]] = set()
    while heap:
        dist, a, word = heapq.heappop(heap)
        if (a, word) in done:
            continue
        done.add((a, word))
        if a == 1:
            continue
        c.expanded += 1
        for b, L, flip in adj[a]:
            key = (b, word ^ flip)
            nd = dist + L
            if nd < best.get(key, math.inf) - 1e-12:
                best[key] = nd
                prev[key] = (a, word)
                heapq.heappush(heap, (nd, b, word ^ flip))
    out = []
    for (node, word), dist in best.items():
        if node != 1:
            continue
        chain = [(1, word)]
        while chain[-1] != (0, 0):
            chain.append(prev[chain[-1]])
        pts = np.array([P[k] for k, _ in reversed(chain)])
        out.append(PathGuess(pts, dist, word))
    if not out:
        raise NoPathError("no path")
    return sorted(out, key=lambda g: g.length)


def far_layout(n: int, kind: str = "far", seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 2) [m] and the radii to keep out of (n,) [m] (keep-out radius and
    point allowance) of ``n`` zones of radius 0.2 m far from the route (module
    docstring): ``far``, drawn with ``seed``, or ``row``."""
    if kind == "row":
        C = np.column_stack([-0.5 * n + np.arange(n) * 1.0, np.full(n, 20.0)])
    else:
        rng = np.random.default_rng(seed)
        r = rng.uniform(8.0, 40.0, n)
        th = rng.uniform(-math.pi, math.pi, n)
        mid = 0.5 * (START + GOAL)
        C = np.round(mid + np.column_stack([r * np.cos(th), r * np.sin(th)]), 3)
    return C, np.full(n, 0.2 + R_PAPER + MARGIN_M + POINT_ALLOWANCE_M)


def same_paths(a: list[PathGuess], b: list[PathGuess]) -> bool:
    """Whether two lists of paths are equal bit for bit (points, lengths, words)."""
    return len(a) == len(b) and all(
        x.length == y.length and x.word == y.word and np.array_equal(x.points, y.points)
        for x, y in zip(a, b, strict=True)
    )


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"bench_routes_{name}", HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _legs(problem) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The legs ``(name, start, goal, centres, radii)`` a problem's route searches, with
    the radii :func:`sphere_ocp.ocp.guess.routes.route` passes."""
    from sphere_ocp.ocp.guess.routes import problem_ends

    p0, p1 = problem_ends(problem)
    stops = [p0, *[np.array([v.x, v.y]) for v in problem.via], p1]
    C, rho = problem.obstacle_centres(), problem.keep_out_radii(allowance=True)
    return [
        (f"{problem.name}[{k}]", a, b, C, rho)
        for k, (a, b) in enumerate(zip(stops[:-1], stops[1:], strict=True))
    ]


def compare_layouts(count: int, seed: int = 2027) -> list:
    """The legs (:func:`_legs`) of ``count`` random problems, half from
    ``bench_obstacles._random_problems``, half from ``bench_random``'s obstacle cases,
    and of the shipped files of ``problems/obstacles/``."""
    from sphere_ocp.api import Problem

    problems = list(_load("bench_obstacles")._random_problems(("time",), count - count // 2, seed))
    bench_random = _load("bench_random")
    with tempfile.TemporaryDirectory() as wd:
        problems += [
            bench_random.build(c, wd) for c in bench_random.generate(seed, count // 2, "time")
        ]
    problems += [Problem.from_yaml(f) for f in sorted(SUITE.glob("*.yaml"))]
    return [leg for p in problems for leg in _legs(p)]


def compare(count: int, seed: int) -> int:
    """Print and return how many layouts of :func:`compare_layouts` the two searches
    give different paths on."""
    layouts = compare_layouts(count, seed)
    differ = 0
    for name, a, b, C, rho in layouts:
        try:
            old = all_pairs_shortest_paths(a, b, C, rho)
        except NoPathError:
            old = None
        for k in (None, 1, 2, 3):
            try:
                new = shortest_paths(a, b, C, rho, count=k)
            except NoPathError:
                new = None
            want = old if old is None or k is None else old[:k]
            if (want is None) != (new is None) or (
                want is not None and new is not None and not same_paths(want, new)
            ):
                differ += 1
                print(f"  DIFFERENT: {name}, count={k}")
    print(f"compared {len(layouts)} layouts (all side words, and the first 1, 2, 3): "
          f"{differ} differ")  # fmt: skip
    return differ


def _baseline_child(n: int, kind: str, queue) -> None:
    C, rho = far_layout(n, kind)
    counts = RouteSearchStats()
    t = time.perf_counter()
    all_pairs_shortest_paths(START, GOAL, C, rho, counts=counts)
    queue.put((time.perf_counter() - t, counts))


def baseline_time(
    n: int, kind: str, timeout: float
) -> tuple[float | None, RouteSearchStats | None]:
    """The baseline's time [s] and counts on ``n`` zones, or None after ``timeout`` s."""
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_baseline_child, args=(n, kind, queue))
    proc.start()
    proc.join(timeout)
    if proc.is_alive():
        proc.terminate()
        proc.join()
        return None, None
    return queue.get()


def timing(sizes: list[int], kind: str, repeat: int, baseline_max: int, timeout: float) -> None:
    """Print the table of the module docstring's timing part."""
    print(f"route search among zones far from the route ({kind}), best of {repeat}:")
    print(f"{'zones':>6s} {'search_ms':>9s} {'growth':>7s} {'vertices':>8s} {'edges':>6s} "
          f"{'expanded':>8s} {'seg_tests':>9s} {'ray_tests':>9s} | {'baseline_s':>10s} "
          f"{'b_edges':>9s} {'b_seg_tests':>11s} {'ratio':>8s}")  # fmt: skip
    shortest_paths(START, GOAL, *far_layout(sizes[0], kind), count=1)  # warm up
    first = None
    for n in sizes:
        C, rho = far_layout(n, kind)
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            shortest_paths(START, GOAL, C, rho, count=1)
            times.append(time.perf_counter() - t)
        st = RouteSearchStats()
        shortest_paths(START, GOAL, C, rho, count=1, stats=st)
        t_new = min(times)  # the machine is shared: the least disturbed run
        first = t_new if first is None else first
        pairs = (st.vertices + 2) * (st.vertices + 1) // 2  # what the baseline decides
        base, b_seg, ratio = "not run", "", ""
        if n <= baseline_max:
            t_old, counts = baseline_time(n, kind, timeout)
            if t_old is None:
                base, ratio = f">{timeout:g}", f">{timeout / t_new:.0f}"
            else:
                assert counts is not None and counts.edges == pairs
                base, b_seg, ratio = (
                    f"{t_old:.2f}",
                    f"{counts.segment_tests}",
                    f"{t_old / t_new:.0f}",
                )
        print(f"{n:6d} {1e3 * t_new:9.2f} {t_new / first:7.2f} {st.vertices:8d} {st.edges:6d} "
              f"{st.expanded:8d} {st.segment_tests:9d} {st.ray_tests:9d} | {base:>10s} "
              f"{pairs:9d} {b_seg:>11s} {ratio:>8s}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 50, 100, 500, 1000])
    ap.add_argument("--layout", choices=("far", "row"), default="far")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--baseline-max", type=int, default=20,
                    help="run the baseline up to this many zones (default 20)")  # fmt: skip
    ap.add_argument("--baseline-timeout", type=float, default=300.0)
    ap.add_argument("--compare", type=int, default=0, help="compare on this many layouts")
    ap.add_argument("--seed", type=int, default=2027)
    args = ap.parse_args()
    if args.compare:
        compare(args.compare, args.seed)
    if args.sizes:
        timing(args.sizes, args.layout, args.repeat, args.baseline_max, args.baseline_timeout)


if __name__ == "__main__":
    main()
