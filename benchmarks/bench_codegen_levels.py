"""Compile time, library size and evaluation speed of generated C at -O0..-O3.

Run from the repository root::

    python benchmarks/bench_codegen_levels.py            # N = 10000, all levels
    python benchmarks/bench_codegen_levels.py --n 2000 --levels -O1 -O3

The Function measured is the robot's forward dynamics
(``SphereRobot(RobotParams.paper()).forward_dynamics``) if it can be imported,
else a stand-in of similar size (a 6x6 mass matrix built from trigonometric
functions of 5 angles, solved symbolically); the output says which. For each
optimisation level three libraries are compiled into a fresh temporary cache,
so every compile is real:

* ``f``: the Function alone (``derivatives=0``),
* ``jac_f``: its Jacobian, from a ``derivatives=1`` library,
* ``jac_adj1_f``: the second-derivative function IPOPT's exact Hessian uses,
  from a ``derivatives=2`` library.

Evaluation is timed as single calls from Python (dominated by call overhead)
and batched through ``Function.map(N)`` (per point), against CasADi's virtual
machine on the same Function in the same run; ``VM/C`` is the speed-up of the
batched evaluation. The benchmark never fails on a time.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_count, compile_function


def stand_in_forward_dynamics() -> ca.Function:
    """Return an SX Function shaped like the robot's forward dynamics.

    Returns
    -------
    casadi.Function
        ``forward_dynamics(q[5], dq[6], tau[3]) -> (ddq[6])`` with a 6x6 mass
        matrix from trigonometric functions of the 5 angles, solved symbolically.
    """
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 6)
    tau = ca.SX.sym("tau", 3)
    s, c = ca.sin(q), ca.cos(q)
    a = ca.SX(6, 6)
    for i in range(6):
        for j in range(6):
            k = (i + 2 * j) % 5
            a[i, j] = (0.3 + 0.1 * i) * s[k] * c[(k + j) % 5] + 0.05 * c[(i + j) % 5]
            if i == j:
                a[i, j] += 0.5
    mass = ca.mtimes(a.T, a) + ca.DM.eye(6)
    coriolis = ca.vertcat(
        *[sum(a[i, j] * dq[j] * dq[(j + 1) % 6] for j in range(6)) for i in range(6)]
    )
    b = ca.vertcat(
        ca.horzcat(c[0], s[1], 0.2),
        ca.horzcat(-s[0], c[1], 0.1),
        ca.horzcat(0.3, c[2], s[3]),
        ca.horzcat(s[4], 0.1, c[3]),
        ca.horzcat(c[4] * s[2], 0.2, 0.4),
        ca.horzcat(0.1, s[0] * c[1], c[2]),
    )
    gravity = 0.981 * ca.vertcat(s[0], c[1] * s[2], 0, s[3], 0, c[4])
    ddq = ca.solve(mass, ca.mtimes(b, tau) - coriolis - gravity)
    return ca.Function("forward_dynamics", [q, dq, tau], [ddq], ["q", "dq", "tau"], ["ddq"])


def load_function() -> tuple[ca.Function, str]:
    """Return the Function to measure and a sentence saying where it came from."""
    try:
        from sphere_ocp import RobotParams, SphereRobot

        f = SphereRobot(RobotParams.paper()).forward_dynamics
        return f, "robot model: SphereRobot(RobotParams.paper()).forward_dynamics"
    except ImportError as exc:
        f = stand_in_forward_dynamics()
        return f, f"robot model not importable ({exc}); using the SX stand-in"


def best_time(fn: Callable[[], object], repeat: int, number: int) -> float:
    """Best wall time of ``number`` calls of ``fn`` over ``repeat`` runs, per call (s)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def eval_times(
    f: ca.Function, args: dict[str, np.ndarray], n: int, repeat: int
) -> tuple[float, float]:
    """Return (single-call time, batched per-point time) in seconds for ``f``."""
    single = {k: ca.DM(v[:, 0]) for k, v in args.items()}
    t_single = best_time(lambda: f.call(single), repeat, 300)
    fmap = f.map(n)
    batched = {k: ca.DM(v) for k, v in args.items()}
    t_batch = best_time(lambda: fmap.call(batched), repeat, 1) / n
    return t_single, t_batch


def main() -> None:
    """Parse arguments, run the measurements and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10000, help="map size for batched timing")
    parser.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    parser.add_argument("--levels", nargs="+", default=["-O0", "-O1", "-O2", "-O3"])
    args = parser.parse_args()

    f, origin = load_function()
    name = f.name()
    print(f"Function: {f}  ({origin})")
    print(
        f"SX instructions: {f.n_instructions()}; batched over map({args.n}); best of {args.repeat}"
    )

    rng = np.random.default_rng(0)
    inputs = {
        f.name_in(i): rng.uniform(-1.0, 1.0, (f.size1_in(i), args.n)) for i in range(f.n_in())
    }
    adj_inputs = dict(inputs)
    adj_inputs[f"adj_{f.name_out(0)}"] = rng.uniform(-1.0, 1.0, (f.size1_out(0), args.n))
    targets = [
        (f"{name}", 0, lambda g: g, inputs),
        (f"jac_{name}", 1, lambda g: g.jacobian(), inputs),
        (f"jac_adj1_{name}", 2, lambda g: g.reverse(1).jacobian(), adj_inputs),
    ]

    rows = []
    for label, level, pick, call_args in targets:
        vm = pick(f)
        vm_single, vm_batch = eval_times(vm, call_args, args.n, args.repeat)
        for opt in args.levels:
            with tempfile.TemporaryDirectory(prefix="sphere_ocp_bench_") as tmp:
                before = compile_count()
                t0 = time.perf_counter()
                compiled = compile_function(f, derivatives=level, opt_level=opt, cache_dir=tmp)
                t_compile = time.perf_counter() - t0
                assert compile_count() == before + 1, "expected a real compile"
                size = sum(p.stat().st_size for p in Path(tmp).glob("*.so"))
                g = pick(compiled)
                assert g.class_name() == "External", f"{g.name()} is not compiled code"
                single, batch = eval_times(g, call_args, args.n, args.repeat)
            rows.append(
                (label, level, opt, t_compile, size / 1024, single, batch, vm_single, vm_batch)
            )
            print(".", end="", flush=True)
    print()

    header = (
        f"{'function':<28} {'lib':>3} {'opt':>4} {'compile s':>9} {'lib KB':>7} "
        f"{'single us':>9} {'map us/pt':>9} {'VM single':>9} {'VM map':>9} {'VM/C':>6}"
    )
    print(header)
    print("-" * len(header))
    for label, level, opt, tc, kb, single, batch, vms, vmb in rows:
        print(
            f"{label:<28} {'d=' + str(level):>3} {opt:>4} {tc:9.2f} {kb:7.0f} "
            f"{single * 1e6:9.2f} {batch * 1e6:9.3f} {vms * 1e6:9.2f} {vmb * 1e6:9.3f} "
            f"{vmb / batch:6.1f}"
        )
    print(
        "compile s: whole compile_function call (C generation + compiler) for a library with "
        "derivatives=d;\nsingle: one call from Python (mostly call overhead); map: per point "
        "in map(N); VM/C: batched VM time over batched compiled time."
    )


if __name__ == "__main__":
    main()
