"""Sweep throughput: a 16-point S-curve sweep on 1 and 2 local workers.

Run: ``python benchmarks/bench_sweep.py``. Prints the throughput, the speed-up
(target >= 1.8x on 2 cores), the time per point and the share of time spent
compiling (target: zero after the first point). Asserts nothing.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from sphere_ocp.model.catalog import load_catalog
from sphere_ocp.sweep import Axis, SweepSpec, run_sweep
from sphere_ocp.sweep.engine import LocalBackend
from sphere_ocp.sweep.points import make_payload, solve_point

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "s_curve_sizing.yaml"
CATALOG = ROOT / "problems" / "motors.yaml"


def _spin(_: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(10_000_000):
        s += i
    return time.perf_counter() - t0


def hardware_speedup() -> float:
    """Baseline: the speed-up of a pure-CPU loop on 2 processes over 1 on this machine."""
    import concurrent.futures as cf
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(2, mp_context=ctx) as pool:
        list(pool.map(_spin, range(2)))  # start both
        t0 = time.perf_counter()
        list(pool.map(_spin, range(2)))
        two = time.perf_counter() - t0
    with cf.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        list(pool.map(_spin, range(1)))
        t0 = time.perf_counter()
        list(pool.map(_spin, range(2)))
        one = time.perf_counter() - t0
    return one / two


def main() -> None:
    hw = hardware_speedup()
    print(f"baseline: a pure-CPU loop runs {hw:.2f}x faster on 2 processes than on 1 here")
    spec = SweepSpec(
        name="bench",
        problem_file=PROBLEM,
        axes=(
            Axis("s_curve.speed", (0.2, 0.25, 0.3, 0.35)),
            Axis("s_curve.A2", (0.06, 0.08, 0.1, 0.12)),
        ),
        overrides=(("N", 100),),
    )
    payload = make_payload(PROBLEM, load_catalog(CATALOG), spec.overrides)
    n = len(spec.points())
    t0 = time.perf_counter()
    first_row, _ = solve_point(payload, spec.points()[0], None)
    warm = time.perf_counter() - t0
    print(f"{n} points in {len({p.chain for p in spec.points()})} chains, N = 100, Radau 3")
    print(f"first point in this process: {warm:.2f} s, of which compiling "
          f"{first_row['compile_s']:.2f} s ({first_row['compiles']} compiles)")  # fmt: skip
    results = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        LocalBackend(workers).close()
        startup = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            run = run_sweep(spec, tmp, solve_point, payload, workers=workers)
        rows = run.rows
        compile_s = sum(float(r["compile_s"]) for r in rows)
        busy = sum(float(r["point_wall_s"]) for r in rows)
        results[workers] = run.wall_s
        print(f"\n{workers} worker(s): {run.wall_s:.1f} s wall ({startup:.1f} s of it starting "
              f"the pool), {n / run.wall_s:.2f} points/s")  # fmt: skip
        print(f"  time per point: {busy / n:.2f} s mean; compiling {compile_s:.2f} s in all "
              f"({100 * compile_s / busy:.1f}% of point time); "
              f"{sum(int(r['compiles']) for r in rows)} compiles")  # fmt: skip
        print(f"  iterations: {[int(r['iterations']) for r in rows]}")
    speedup = results[1] / results[2]
    print(
        f"\nspeed-up 2 workers / 1 worker: {speedup:.2f}x (target >= 1.8x); the same "
        f"machine's pure-CPU speed-up is {hw:.2f}x (ratio {speedup / hw:.2f})"
    )


if __name__ == "__main__":
    main()
