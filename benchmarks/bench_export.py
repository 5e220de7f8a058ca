"""Speed of the standalone C export: ns per evaluation, compile time, library sizes.

Times ``sphere_forward_dynamics`` (and ``sphere_rk4_step``) in a C loop at
inputs that change every iteration, so the compiler cannot fold anything,
with the library built at -O2 and at -O3; each figure is the best of 5 loops
(other processes share the cores). Baseline in the same run: the same
Function evaluated by CasADi's SX virtual machine, batched with ``map`` so
that Python's call overhead is spread over the batch. Target: <= 1000 ns per
forward-dynamics evaluation.

    python benchmarks/bench_export.py [--n 1000000] [--keep DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from sphere_ocp import export_c as ex
from sphere_ocp.codegen import find_compiler
from sphere_ocp.model import SphereRobot

TARGET_NS = 1000.0

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "sphere.h"

static double now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return 1e9 * (double)t.tv_sec + (double)t.tv_nsec;
}

int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000000L, i;
  int r, reps = argc > 2 ? atoi(argv[2]) : 5;
  double q[5], dq[6], tau[3], ddq[6], X[18], Xn[18], h[1] = {0.01};
  double acc = 0.0, t0, t, t_raw = 1e300, t_eval = 1e300, t_loop = 1e300, t_rk4 = 1e300;
  const casadi_real* arg[SPHERE_FORWARD_DYNAMICS_SZ_ARG];
  casadi_real* res[SPHERE_FORWARD_DYNAMICS_SZ_RES];
  casadi_int iw[SPHERE_FORWARD_DYNAMICS_SZ_IW + 1];
  casadi_real w[SPHERE_FORWARD_DYNAMICS_SZ_W + 1];
  int k, mem = sphere_forward_dynamics_checkout();
  arg[0] = q; arg[1] = dq; arg[2] = tau; res[0] = ddq;
#if SPHERE_WITH_PARAMS
  arg[3] = sphere_p_robot_default();
#define P_ARG , sphere_p_robot_default()
#else
#define P_ARG
#endif
  for (k = 0; k < 18; ++k) X[k] = 0.01 * k;
  X[5] = 1.0; X[6] = X[7] = X[8] = 0.0;

#define SET_INPUTS(i) do { \
    double s = 1e-6 * (double)((i) % 1024); \
    q[0] = 0.05 + s; q[1] = -0.1 + 0.5 * s; q[2] = 0.15 - s; q[3] = 0.3 + 2 * s; \
    q[4] = -0.2 + s; dq[0] = 0.12 + s; dq[1] = -0.05 - s; dq[2] = 0.1 + s; \
    dq[3] = 1.5 + 3 * s; dq[4] = -0.7 + s; dq[5] = 0.4 - s; \
    tau[0] = 0.2 + s; tau[1] = -0.1 + s; tau[2] = 0.05 - s; \
  } while (0)

  for (r = 0; r < reps; ++r) {
    t0 = now_ns();
    for (i = 0; i < n; ++i) { SET_INPUTS(i); acc += q[0] + dq[3] + tau[1]; }
    t = now_ns() - t0; if (t < t_loop) t_loop = t;

    t0 = now_ns();
    for (i = 0; i < n; ++i) {
      SET_INPUTS(i);
      sphere_forward_dynamics(arg, res, iw, w, mem);
      acc += ddq[0] + ddq[5];
    }
    t = now_ns() - t0; if (t < t_raw) t_raw = t;

    t0 = now_ns();
    for (i = 0; i < n; ++i) {
      SET_INPUTS(i);
      sphere_forward_dynamics_eval(q, dq, tau P_ARG, ddq);
      acc += ddq[1] + ddq[4];
    }
    t = now_ns() - t0; if (t < t_eval) t_eval = t;

    t0 = now_ns();
    for (i = 0; i < n / 4; ++i) {
      SET_INPUTS(i);
      X[12] = dq[0]; X[15] = dq[3];
      sphere_rk4_step_eval(X, tau, h P_ARG, Xn);
      acc += Xn[0] + Xn[17];
    }
    t = now_ns() - t0; if (t < t_rk4) t_rk4 = t;
  }
  sphere_forward_dynamics_release(mem);

  printf("loop_ns %.3f\n", t_loop / (double)n);
  printf("raw_ns %.3f\n", t_raw / (double)n);
  printf("eval_ns %.3f\n", t_eval / (double)n);
  printf("rk4_ns %.3f\n", t_rk4 / (double)(n / 4));
  printf("checksum %.17g\n", acc);
  return 0;
}
"""


def _vm_ns_per_eval(robot: SphereRobot, n: int = 20000, repeats: int = 5) -> float:
    """CasADi SX VM, batched: best of ``repeats`` over ``n`` evaluations."""
    f = robot.forward_dynamics
    fm = f.map(n)
    rng = np.random.default_rng(0)
    q = 0.1 * rng.standard_normal((5, n))
    dq = 0.1 * rng.standard_normal((6, n))
    tau = 0.1 * rng.standard_normal((3, n))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fm(q, dq, tau)
        best = min(best, time.perf_counter() - t0)
    return 1e9 * best / n


def _run_driver(out: Path, cc: list[str], opt: str, n: int, reps: int = 5) -> dict[str, float]:
    """Compile and run the timing driver: best of ``reps`` loops of ``n / reps`` calls."""
    (out / "bench_driver.c").write_text(DRIVER)
    exe = out / f"bench_{opt.lstrip('-')}"
    subprocess.run(
        [
            *cc,
            "-std=c99",
            opt,
            "-Wall",
            "-Wextra",
            "-Werror",
            "-o",
            str(exe),
            "bench_driver.c",
            "libsphere.a",
            "-lm",
        ],
        cwd=out,
        check=True,
    )
    text = subprocess.run(
        [str(exe), str(n // reps), str(reps)], check=True, capture_output=True, text=True
    ).stdout
    vals = {}
    for line in text.splitlines():
        key, val = line.split()
        vals[key] = float(val)
    return vals


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="evaluations per timing loop")
    ap.add_argument("--keep", type=Path, default=None, help="directory to keep the exports in")
    args = ap.parse_args(argv)
    cc = find_compiler()
    if cc is None:
        raise SystemExit("no C compiler found")
    robot = SphereRobot()
    vm = _vm_ns_per_eval(robot)
    print(f"baseline, CasADi SX VM (map of 20000): {vm:8.1f} ns/eval of forward_dynamics")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        for with_params, opts in ((False, ("-O2", "-O3")), (True, ("-O2",))):
            label = "p_robot as input" if with_params else "numbers built in"
            out = root / ("export_params" if with_params else "export_fixed")
            t0 = time.perf_counter()
            res = ex.export_c(out, robot, with_params=with_params)
            t_export = time.perf_counter() - t0
            ef = res.functions["sphere_forward_dynamics"]
            print(f"\n[{label}] export (Python + CasADi codegen): {t_export:.2f} s, into {out}")
            for name in (*ex.SOURCES, ex.HEADER_NAME):
                print(f"  {name:<16} {(out / name).stat().st_size / 1024:8.1f} KiB")
            print(
                f"  sphere_forward_dynamics: {ef.function.n_instructions()} SX instructions, "
                f"sz_w = {ef.work[3]}"
            )
            for opt in opts:
                flags = ("-std=c99", opt, "-Wall", "-Wextra", "-Werror")
                b = ex.build_export(out, cc=" ".join(cc), cflags=flags, example=False)
                sizes = ", ".join(
                    f"{p.name} {p.stat().st_size / 1024:.0f} KiB"
                    for p in (b.static_lib, b.shared_lib)
                )
                print(f"  {opt}: compile {b.compile_time_s:.2f} s (2 sources in parallel); {sizes}")
                t = _run_driver(out, cc, opt, args.n)
                raw = t["raw_ns"] - t["loop_ns"]
                ok = "meets" if t["raw_ns"] <= TARGET_NS else "MISSES"
                print(
                    f"    sphere_forward_dynamics      {t['raw_ns']:7.1f} ns/eval "
                    f"({raw:.1f} without the input updates; {ok} the {TARGET_NS:.0f} ns "
                    f"target; {vm / t['raw_ns']:.1f}x faster than the VM)"
                )
                print(f"    sphere_forward_dynamics_eval {t['eval_ns']:7.1f} ns/eval")
                print(f"    sphere_rk4_step_eval         {t['rk4_ns']:7.1f} ns/step")


if __name__ == "__main__":
    main()
