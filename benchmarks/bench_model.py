"""Model benchmark: instruction counts, VM evaluation time, the paper run's wall time.

Run: ``python benchmarks/bench_model.py``. Prints figures; asserts nothing.
The baseline of each ratio is measured in the same run.
"""

from __future__ import annotations

import time

import numpy as np

from sphere_ocp import RobotParams, SphereRobot
from sphere_ocp.model import FUNCTION_NAMES
from sphere_ocp.sim import run_paper


def per_eval_single(f, args, repeat: int = 2000) -> float:
    f(*args)
    t0 = time.perf_counter()
    for _ in range(repeat):
        f(*args)
    return (time.perf_counter() - t0) / repeat


def per_eval_map(f, args, n: int = 20000, repeat: int = 5) -> float:
    fm = f.map(n)
    batch = [np.tile(np.asarray(a, dtype=float).reshape(-1, 1), (1, n)) for a in args]
    rng = np.random.default_rng(0)
    batch = [b + 1e-3 * rng.standard_normal(b.shape) for b in batch]
    fm(*batch)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fm(*batch)
        best = min(best, time.perf_counter() - t0)
    return best / n


def main() -> None:
    t0 = time.perf_counter()
    robot = SphereRobot(RobotParams.paper())
    fns = robot.functions()
    t_build = time.perf_counter() - t0
    print(f"building all {len(fns)} model Functions: {t_build:.3f} s")
    print()
    print(f"{'Function':24s} {'instructions':>12s} {'(_p variant)':>13s}")
    for name in FUNCTION_NAMES:
        f = fns[name]
        fp = getattr(robot, name + "_p")
        print(f"{name:24s} {f.n_instructions():12d} {fp.n_instructions():13d}")
    print()
    q = np.array([0.1, 0.2, -0.1, 0.3, 0.2])
    dq = np.array([0.2, 0.1, 0.05, 1.0, -2.0, 1.5])
    tau = np.array([0.1, -0.2, 0.05])
    fd = robot.forward_dynamics
    single = per_eval_single(fd, (q, dq, tau))
    batched = per_eval_map(fd, (q, dq, tau))
    print("forward_dynamics on CasADi's virtual machine (SX):")
    print(f"  single call from Python : {single * 1e6:8.2f} us/eval")
    print(f"  batched with map(20000) : {batched * 1e6:8.2f} us/eval")
    print(f"  ratio single / batched  : {single / batched:8.1f}")
    fdp = robot.forward_dynamics_p
    batched_p = per_eval_map(fdp, (q, dq, tau, robot.p_robot))
    print(
        f"  _p variant, batched     : {batched_p * 1e6:8.2f} us/eval "
        f"({batched_p / batched:.2f}x the fixed one)"
    )
    print()
    times = []
    for _ in range(3):
        run = run_paper(robot, duration=10.0)
        times.append(run.wall_time_s)
    resid = np.max(np.abs(run.energy_residual))
    print(
        f"paper run, 10 s S-curve, CVODES rtol {run.rtol:g}: best {min(times):.3f} s of 3 "
        f"(target < 5 s); energy residual {resid:.2e} J"
    )


if __name__ == "__main__":
    main()
