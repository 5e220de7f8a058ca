"""Per-evaluation cost of the forward dynamics, five ways, in one run.

Run from the repository root (with the package importable, e.g. installed or
``PYTHONPATH=.``)::

    python benchmarks/bench_eval.py                 # map(10000), 1e6 C calls, best of 5
    python benchmarks/bench_eval.py --n 2000 --n-c 200000 --repeat 3

The NumPy baseline is the test oracle ``tests/support/numpy_model.py``, loaded by its
path relative to this file, so the command works from any directory.

The Function is ``SphereRobot(RobotParams.paper()).forward_dynamics``
(q[5], dq[6], tau[3]) -> ddq[6]. Every way is fed inputs that change from one
evaluation to the next (random states with |q2|, |q5| < 1.2):

1. ``python call``: one call of the CasADi Function from Python per state,
   with NumPy inputs (each call converts them to DM) and with DM inputs made
   beforehand; either way mostly overhead;
2. ``VM map``: CasADi's SX virtual machine, batched with ``f.map(N)``;
3. ``compiled map``: :func:`sphere_ocp.codegen.compile_function` into a fresh
   temporary cache (so the compile is real and timed), batched with ``map``;
4. ``exported C``: :func:`sphere_ocp.export_c.export_c`, built with
   :func:`~sphere_ocp.export_c.build_export` at -O2, timed in a C loop
   (``sphere_forward_dynamics_eval`` and the raw CasADi-convention
   ``sphere_forward_dynamics``) cycling over a table of states, summing the
   outputs so nothing is optimised away;
5. ``numpy``: :func:`numpy_forward_dynamics` (from ``tests/support/numpy_model.py``),
   an independent NumPy implementation of the same formulation, vectorised
   over the batch.

Each figure is the best of ``--repeat`` runs (other processes share the
cores). The targets are <= 1 us per evaluation for both compiled forms and a
speed-up of >= 5x over the VM; the verdict line reports them and the script
never fails on a time. The five results are cross-checked against each other.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp import export_c as ex
from sphere_ocp.codegen import compile_count, compile_function, find_compiler
from sphere_ocp.codegen.build import DEFAULT_OPT_LEVEL
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.params import RobotParams

TARGET_NS = 1000.0
TARGET_SPEEDUP = 5.0
#: States in the C driver's input table (cycled through; every call sees new inputs).
C_TABLE = 512


# --------------------------------------------------------------------------- NumPy baseline
def _load_numpy_model() -> ModuleType:
    """``tests/support/numpy_model.py``, the test oracle, loaded by its path (no ``sys.path``
    edit)."""
    path = Path(__file__).resolve().parents[1] / "tests" / "support" / "numpy_model.py"
    spec = importlib.util.spec_from_file_location("sphere_ocp_bench_numpy_model", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load the NumPy baseline from {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: The independent NumPy forward dynamics of ``tests/support/numpy_model.py``.
numpy_forward_dynamics: Callable[..., np.ndarray] = _load_numpy_model().numpy_forward_dynamics


# --------------------------------------------------------------------------- inputs, timing
def random_states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random (q (n,5), dq (n,6), tau (n,3)) with |q2|, |q5| < 1.2 (clear of singularities)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, 5))
    q[:, [0, 3]] = rng.uniform(-math.pi, math.pi, (n, 2))
    dq = rng.uniform(-1.0, 1.0, (n, 6))
    dq[:, 3:] *= 5.0
    tau = rng.uniform(-1.0, 1.0, (n, 3))
    return q, dq, tau


def best_time(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time of one call of ``fn`` over ``repeat`` runs (s)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def python_call_time(f: ca.Function, states, repeat: int, dm: bool = False) -> float:
    """Per-call time (s) of ``f(q, dq, tau)`` from Python, a new state every call.

    With ``dm`` the inputs are converted to ``casadi.DM`` beforehand, so only
    the call is timed; otherwise they are 1-D NumPy arrays, converted by each call.
    """
    q, dq, tau = states
    rows: list[tuple[Any, ...]] = list(zip(q, dq, tau, strict=True))
    if dm:
        rows = [tuple(ca.DM(x) for x in row) for row in rows]

    def run():
        for qi, dqi, ti in rows:
            f(qi, dqi, ti)

    return best_time(run, repeat) / len(rows)


def map_time(f: ca.Function, states, repeat: int) -> tuple[float, np.ndarray]:
    """Per-point time (s) of ``f.map(N)`` on DM inputs, and its result (N, 6)."""
    n = states[0].shape[0]
    fmap = f.map(n)
    args = [ca.DM(x.T) for x in states]
    out = fmap(*args)
    return best_time(lambda: fmap(*args), repeat) / n, np.array(out).T


def numpy_time(params: RobotParams, states, repeat: int) -> tuple[float, np.ndarray]:
    """Per-point time (s) of :func:`numpy_forward_dynamics` on the whole batch."""
    out = numpy_forward_dynamics(params, *states)
    t = best_time(lambda: numpy_forward_dynamics(params, *states), repeat)
    return t / states[0].shape[0], out


# --------------------------------------------------------------------------- exported C
DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "sphere.h"
#include "bench_states.h"

static double now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return 1e9 * (double)t.tv_sec + (double)t.tv_nsec;
}

int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000000L, i;
  int reps = argc > 2 ? atoi(argv[2]) : 5, r, k, bad = 0;
  double ddq[6], acc = 0.0, t0, t, t_loop = 1e300, t_eval = 1e300, t_raw = 1e300;
  const casadi_real* arg[SPHERE_FORWARD_DYNAMICS_SZ_ARG];
  casadi_real* res[SPHERE_FORWARD_DYNAMICS_SZ_RES];
  casadi_int iw[SPHERE_FORWARD_DYNAMICS_SZ_IW + 1];
  casadi_real w[SPHERE_FORWARD_DYNAMICS_SZ_W + 1];
  int mem = sphere_forward_dynamics_checkout();
  res[0] = ddq;
  for (r = 0; r < reps; ++r) {
    t0 = now_ns();
    for (i = 0; i < n; ++i) {
      k = (int)(i % NSTATES);
      acc += BQ[k][0] + BDQ[k][3] + BTAU[k][1];
    }
    t = now_ns() - t0; if (t < t_loop) t_loop = t;

    t0 = now_ns();
    for (i = 0; i < n; ++i) {
      k = (int)(i % NSTATES);
      bad |= sphere_forward_dynamics_eval(BQ[k], BDQ[k], BTAU[k], ddq);
      acc += ddq[0] + ddq[1] + ddq[2] + ddq[3] + ddq[4] + ddq[5];
    }
    t = now_ns() - t0; if (t < t_eval) t_eval = t;

    t0 = now_ns();
    for (i = 0; i < n; ++i) {
      k = (int)(i % NSTATES);
      arg[0] = BQ[k]; arg[1] = BDQ[k]; arg[2] = BTAU[k];
      bad |= sphere_forward_dynamics(arg, res, iw, w, mem);
      acc += ddq[0] + ddq[1] + ddq[2] + ddq[3] + ddq[4] + ddq[5];
    }
    t = now_ns() - t0; if (t < t_raw) t_raw = t;
  }
  sphere_forward_dynamics_release(mem);
  printf("loop_ns %.3f\n", t_loop / (double)n);
  printf("eval_ns %.3f\n", t_eval / (double)n);
  printf("raw_ns %.3f\n", t_raw / (double)n);
  printf("bad %d\n", bad);
  printf("checksum %.17g\n", acc);
  for (k = 0; k < NSTATES; ++k) {
    sphere_forward_dynamics_eval(BQ[k], BDQ[k], BTAU[k], ddq);
    printf("ddq %.17g %.17g %.17g %.17g %.17g %.17g\n",
           ddq[0], ddq[1], ddq[2], ddq[3], ddq[4], ddq[5]);
  }
  return 0;
}
"""


def _c_table(name: str, x: np.ndarray) -> str:
    rows = ",\n".join("  {" + ", ".join(f"{v:.17g}" for v in row) + "}" for row in x)
    return f"static const double {name}[NSTATES][{x.shape[1]}] = {{\n{rows}\n}};\n"


def run_c_driver(
    out: Path, cc: list[str], states, n: int, repeat: int
) -> tuple[dict[str, float], np.ndarray, float]:
    """Build the timing driver against ``libsphere.a`` at -O2 and run it.

    Returns the timings (ns per call), the driver's outputs at the table states
    (NSTATES, 6) and the driver's compile time (s).
    """
    q, dq, tau = states
    (out / "bench_states.h").write_text(
        f"#define NSTATES {q.shape[0]}\n"
        + _c_table("BQ", q)
        + _c_table("BDQ", dq)
        + _c_table("BTAU", tau)
    )
    (out / "bench_driver.c").write_text(DRIVER)
    cmd = [*cc, *ex.STRICT_CFLAGS, "-o", "bench_driver", "bench_driver.c", "libsphere.a", "-lm"]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=out, check=True)
    t_build = time.perf_counter() - t0
    text = subprocess.run(
        [str(out / "bench_driver"), str(n), str(repeat)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    vals: dict[str, float] = {}
    outs = []
    for line in text.splitlines():
        key, *rest = line.split()
        if key == "ddq":
            outs.append([float(x) for x in rest])
        else:
            vals[key] = float(rest[0])
    return vals, np.array(outs), t_build


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over max |b|."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> None:
    """Parse arguments, run the five measurements and print figures, ratios and the verdict."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="batch size for map and NumPy")
    ap.add_argument("--n-c", type=int, default=1_000_000, help="calls per C timing loop")
    ap.add_argument("--n-py", type=int, default=2000, help="single Python calls per run")
    ap.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    args = ap.parse_args(argv)

    params = RobotParams.paper()
    robot = SphereRobot(params)
    f = robot.forward_dynamics
    states = random_states(args.n, seed=0)
    print(f"Function: {f}")
    print(
        f"SX instructions: {f.n_instructions()}; batch N = {args.n}; C loop {args.n_c} calls "
        f"over {C_TABLE} states; Python calls {args.n_py}; best of {args.repeat}"
    )

    py_states = tuple(x[: args.n_py] for x in states)
    t_py = python_call_time(f, py_states, args.repeat)
    t_py_dm = python_call_time(f, py_states, args.repeat, dm=True)
    t_vm, out_vm = map_time(f, states, args.repeat)
    t_np, out_np = numpy_time(params, states, args.repeat)

    with tempfile.TemporaryDirectory(prefix="sphere_ocp_bench_eval_") as tmp:
        root = Path(tmp)
        cache = root / "cache"
        before = compile_count()
        t0 = time.perf_counter()
        fc = compile_function(f, cache_dir=cache)
        t_lib_compile = time.perf_counter() - t0
        real_compile = compile_count() == before + 1 and fc.class_name() == "External"
        lib_size = sum(p.stat().st_size for p in cache.glob("*.so"))
        t_lib_single = python_call_time(fc, py_states, args.repeat, dm=True)
        t_lib, out_lib = map_time(fc, states, args.repeat)

        cc = find_compiler()
        c_res = None
        if cc is None:
            print("no C compiler found: the exported C is not measured")
        else:
            out = root / "export"
            t0 = time.perf_counter()
            ex.export_c(out, robot)
            t_export = time.perf_counter() - t0
            b = ex.build_export(out, cc=" ".join(cc), cflags=ex.STRICT_CFLAGS, example=False)
            c_states = tuple(x[:C_TABLE] for x in states)
            c_times, out_c, t_driver = run_c_driver(out, cc, c_states, args.n_c, args.repeat)
            c_res = (t_export, b, c_times, out_c, t_driver)

        us = 1e6
        print()
        print(f"{'way':<38} {'us/eval':>9}")
        print("-" * 48)
        print(f"{'1. python call of f, NumPy inputs':<38} {t_py * us:9.3f}")
        print(f"{'   python call of f, DM inputs':<38} {t_py_dm * us:9.3f}")
        print(f"{'   python call of compiled f, DM':<38} {t_lib_single * us:9.3f}")
        print(f"{'2. VM, f.map(N)':<38} {t_vm * us:9.3f}")
        print(f"{'3. compiled library, map(N)':<38} {t_lib * us:9.3f}")
        if c_res is not None:
            t_export, b, c_times, out_c, t_driver = c_res
            t_c = c_times["eval_ns"] * 1e-9
            print(f"{'4. exported C, _eval, C loop':<38} {t_c * us:9.3f}")
            print(f"{'   exported C, raw CasADi call':<38} {c_times['raw_ns'] * 1e-3:9.3f}")
            print(f"{'   (C loop alone, no call)':<38} {c_times['loop_ns'] * 1e-3:9.3f}")
        print(f"{'5. numpy, batch of N':<38} {t_np * us:9.3f}")

        print()
        print("ratios (time / time):")
        print(f"  VM / compiled          {t_vm / t_lib:8.1f}")
        if c_res is not None:
            print(f"  VM / exported          {t_vm / t_c:8.1f}")
            print(f"  compiled / exported    {t_lib / t_c:8.2f}")
        print(f"  numpy / compiled       {t_np / t_lib:8.1f}")
        print(f"  numpy / VM             {t_np / t_vm:8.2f}")
        print(f"  python call / compiled {t_py / t_lib:8.1f}   (DM inputs: {t_py_dm / t_lib:.1f})")

        print()
        print(
            f"compiled library: compile_function {t_lib_compile:.2f} s "
            f"(C generation + {DEFAULT_OPT_LEVEL} compile; real compile: {real_compile}), "
            f"{lib_size / 1024:.0f} KiB .so (forward_dynamics only)"
        )
        if c_res is not None:
            print(
                f"exported C: export_c {t_export:.2f} s, build_export "
                f"{b.compile_time_s:.2f} s ({' '.join(b.cflags)}), "
                f"libsphere.a {b.static_lib.stat().st_size / 1024:.0f} KiB, "
                f"libsphere.so {b.shared_lib.stat().st_size / 1024:.0f} KiB "
                f"(all {len(ex.MODEL_FUNCTIONS) + 1} functions), driver build {t_driver:.2f} s"
            )

        print()
        print("cross-checks, max |difference| / max |VM|:")
        print(f"  compiled map vs VM     {_rel_err(out_lib, out_vm):.1e}")
        print(f"  numpy vs VM            {_rel_err(out_np, out_vm):.1e}")
        if c_res is not None:
            print(f"  exported C vs VM       {_rel_err(out_c, out_vm[:C_TABLE]):.1e}")
            if c_times["bad"]:
                print("  exported C: some _eval calls returned non-zero")

    print()
    checks = [(f"compiled {t_lib * 1e9:.0f} ns <= {TARGET_NS:.0f}", t_lib * 1e9 <= TARGET_NS)]
    checks.append(
        (f"VM/compiled {t_vm / t_lib:.1f} >= {TARGET_SPEEDUP:.0f}", t_vm / t_lib >= TARGET_SPEEDUP)
    )
    if c_res is not None:
        checks.append((f"exported {t_c * 1e9:.0f} ns <= {TARGET_NS:.0f}", t_c * 1e9 <= TARGET_NS))
        checks.append(
            (f"VM/exported {t_vm / t_c:.1f} >= {TARGET_SPEEDUP:.0f}", t_vm / t_c >= TARGET_SPEEDUP)
        )
    else:
        checks.append(("exported C not measured", False))
    met = all(ok for _, ok in checks)
    detail = "; ".join(f"{text} {'ok' if ok else 'MISSED'}" for text, ok in checks)
    print(f"verdict: {'MEETS' if met else 'MISSES'} the targets ({detail})")


if __name__ == "__main__":
    main()
