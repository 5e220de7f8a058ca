"""Speed of the planner: build and solve times of the S-curve tracking problem.

1. N = 100, Radau degree 3 (the problem file): first compile (empty cache),
   build with a warm cache, IPOPT solve time and iterations. Targets: build
   <= 2 s, solve <= 1 s once compiled, first compile <= 60 s.
2. Scaling over N = 50, 100, 200, 400, 800 (compiled, cached).
3. Baseline in the same run: the same NLP as ONE SX expression (the MX NLP
   expanded, every map inlined) with no compilation; its build and solve times
   beside ours, with the ratio.
4. fatrop (bundled with CasADi) on the same transcription, whose variables and
   constraints are ordered stage-wise (see :mod:`sphere_ocp.ocp.transcription`).

Figures are printed, nothing is asserted on time.

    python benchmarks/bench_ocp.py [--Ns 50 100 200 400 800] [--no-fatrop] [--no-baseline]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from sphere_ocp.config import load_problem
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess import make_guess
from sphere_ocp.ocp.solver import _status, ipopt_options, solve_transcription
from sphere_ocp.ocp.transcription import Transcription

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "s_curve_tracking.yaml"


def _w0(tr: Transcription, guess) -> np.ndarray:
    n = tr.layout.N
    tmid = guess.T * 0.5 * (tr.fractions[:-1] + tr.fractions[1:])
    U0 = np.clip(guess.tau_of_t(tmid), -tr.problem.limits.tau_max, tr.problem.limits.tau_max)
    return tr.pack(guess.T, guess.X_of_t, U0.reshape(n, 3))


def ours(problem, robot, guess) -> dict:
    t0 = time.perf_counter()
    tr = Transcription(problem, robot)
    res = solve_transcription(tr, guess, verbose=False, certificate=False)
    return {
        "build": res.t_build_s,
        "solve": res.t_solve_s,
        "iters": res.iterations,
        "status": res.status,
        "obj": res.objective,
        "wall": time.perf_counter() - t0,
        "tr": tr,
    }


def sx_baseline(tr: Transcription, guess) -> dict:
    """The whole NLP as one SX expression (no map, no compilation)."""
    t0 = time.perf_counter()
    F = ca.Function("nlp", [tr.nlp["x"]], [tr.nlp["f"], tr.nlp["g"]]).expand()
    w = ca.SX.sym("w", tr.layout.nw)
    f, g = F(w)
    opts = ipopt_options(tr.problem, verbose=False)
    solver = ca.nlpsol("sx_baseline", "ipopt", {"x": w, "f": f, "g": g}, opts)
    build = time.perf_counter() - t0
    solver(x0=_w0(tr, guess), lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
    st = solver.stats()
    return {"build": build, "solve": st["t_wall_total"], "iters": st["iter_count"],
            "status": st["return_status"]}  # fmt: skip


def fatrop(tr: Transcription, guess) -> dict:
    """fatrop with structure detection on the stage-wise transcription."""
    t0 = time.perf_counter()
    eq = list(np.asarray(tr.lbg == tr.ubg, dtype=bool))
    opts = {
        "structure_detection": "auto",
        "equality": eq,
        "expand": True,
        "print_time": False,
        "record_time": True,
        "fatrop.print_level": 0,
    }
    try:
        solver = ca.nlpsol("fatrop_solver", "fatrop", tr.nlp, opts)
    except RuntimeError as exc:
        return {"error": str(exc).splitlines()[-1][:200]}
    build = time.perf_counter() - t0
    try:
        sol = solver(x0=_w0(tr, guess), lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
    except RuntimeError as exc:
        return {"build": build, "error": str(exc).splitlines()[-1][:200]}
    st = solver.stats()
    return {"build": build, "solve": st.get("t_wall_total", float("nan")),
            "iters": st.get("iter_count", -1), "status": _status(st),
            "obj": float(sol["f"])}  # fmt: skip


def _row(label, d) -> str:
    if "error" in d:
        return f"{label:<28} failed: {d['error']}"
    return (f"{label:<28} build {d['build']:7.2f} s   solve {d['solve']:7.2f} s   "
            f"{d['iters']:4d} it   {d['status']}")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--Ns", type=int, nargs="+", default=[50, 100, 200, 400, 800])
    ap.add_argument("--no-fatrop", action="store_true")
    ap.add_argument("--no-baseline", action="store_true")
    args = ap.parse_args(argv)
    robot = SphereRobot()
    base = load_problem(PROBLEM)
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
          f"{os.cpu_count()} cores")  # fmt: skip

    with tempfile.TemporaryDirectory() as cache:
        os.environ["SPHERE_OCP_CACHE"] = cache
        guess = make_guess(robot, base)
        t0 = time.perf_counter()
        first = ours(base, robot, guess)
        print("\n[1] S-curve tracking, N = 100, Radau 3 (MUMPS)")
        print(f"first build, empty cache (compiles): {first['build']:.2f} s   (target <= 60 s)")
        again = ours(base, robot, guess)
        print(f"build, warm cache:                   {again['build']:.2f} s   (target <= 2 s)")
        print(f"solve:                               {again['solve']:.2f} s, {again['iters']} "
              f"iterations, {again['status']}   (target <= 1 s)")  # fmt: skip
        vm = ours(
            base.replace(solver=dataclasses.replace(base.solver, compile=False)), robot, guess
        )
        print(_row("same, VM (no compilation)", vm))
        spral = ours(
            base.replace(solver=dataclasses.replace(base.solver, linear_solver="spral")),
            robot, guess,
        )  # fmt: skip
        print(_row("same, SPRAL", spral))
        del t0

        print("\n[2] scaling (compiled, cached), with the baselines")
        rows = []
        for N in args.Ns:
            pb = base.with_discretisation(N=N)
            d = ours(pb, robot, guess)
            print(_row(f"N = {N:4d} ours (MX map)", d), flush=True)
            row = {"N": N, "ours": d}
            if not args.no_baseline and N <= 400:
                b = sx_baseline(d["tr"], guess)
                row["sx"] = b
                print(_row(f"N = {N:4d} one SX, no compile", b) + (
                    f"   ratio build {b['build'] / d['build']:.2f}, "
                    f"solve {b['solve'] / d['solve']:.2f}"), flush=True)  # fmt: skip
            if not args.no_fatrop and N <= 400:
                fr = fatrop(d["tr"], guess)
                row["fatrop"] = fr
                extra = ""
                if "obj" in fr:
                    extra = f"   objective rel. diff {abs(fr['obj'] / d['obj'] - 1):.1e}"
                print(_row(f"N = {N:4d} fatrop", fr) + extra, flush=True)
            rows.append(row)

        print("\n   N   build [s]   solve [s]   iters   | SX build   SX solve | fatrop solve")
        for r in rows:
            o = r["ours"]
            sx = r.get("sx", {})
            fr = r.get("fatrop", {})
            print(f"{r['N']:4d}   {o['build']:9.2f}   {o['solve']:9.2f}   {o['iters']:5d}   | "
                  f"{sx.get('build', float('nan')):8.2f}   {sx.get('solve', float('nan')):8.2f} | "
                  f"{fr.get('solve', float('nan')):8.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
