"""Speed of the planner: build and solve times of the S-curve tracking problem.

1. N = 100, Radau degree 3 (the problem file): first compile (empty cache),
   build with a warm cache, IPOPT solve time and iterations. Targets: build
   <= 2 s, solve <= 1 s once compiled, first compile <= 60 s.
2. Scaling over N = 50, 100, 200, 400, 800 (compiled, cached).
3. Baseline in the same run: the same NLP as ONE SX expression (the MX NLP
   expanded, every map inlined) with no compilation; its build and solve times
   beside ours, with the ratio.
4. The two transcriptions (``solver.transcription: lifted | condensed``, see
   :mod:`sphere_ocp.ocp.transcriptions.condensed`) side by side at every N: build, solve,
   iterations, time per iteration, the ratio lifted / condensed and the relative
   difference of the objectives; then the exponent of the time per iteration in N
   (least squares on log-log) for each.
5. With ``--suite``: every problem of ``problems/suite/`` (paper robot) with both
   transcriptions, and the median solve time of each.
6. With ``--profile N [N ...]``: where the time goes, from IPOPT's timing statistics
   (wall clock: the whole algorithm, the function evaluations, the linear solver) and,
   for the condensed form, its own split of the evaluations (Newton on the intervals,
   first derivatives, Hessian), for both transcriptions at each N.

Figures are printed, nothing is asserted on time.

    python benchmarks/bench_ocp.py [--Ns 100 200 400 800 1600] [--no-baseline]
                                   [--suite] [--only-transcriptions] [--profile N ...]
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import dataclasses
import io
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess.guesses import make_guess
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.ocp_problem import load_problem as load_suite_problem
from sphere_ocp.ocp.solving.solver import ipopt_options, solve_transcription
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.ocp.transcriptions.registry import make_transcription

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "s_curve_tracking.yaml"
SUITE = PROBLEM.parent / "suite"
TRANSCRIPTIONS = ("lifted", "condensed")


#: Sections 5 (at N <= 400) and 6 time each solve as the median of this many.
REPEATS = 3


def exponent(Ns, per_iter) -> float:
    """Slope of log(time per iteration) against log(N), least squares."""
    return float(np.polyfit(np.log(Ns), np.log(per_iter), 1)[0])


def compare(base, robot, guess, Ns) -> list[dict]:
    """Section 5: both transcriptions at each N."""
    print("\n[5] lifted against condensed (compiled, cached; build after a first warm-up; "
          f"solve: the median of {REPEATS} at N <= 400)")  # fmt: skip
    for t in TRANSCRIPTIONS:  # compile / load each transcription's code once
        ours(base.with_discretisation(N=min(Ns)), robot, guess, t)
    rows = []
    for N in Ns:
        pb = base.with_discretisation(N=N)
        reps = REPEATS if N <= 400 else 1
        d = {t: ours(pb, robot, guess, t, reps) for t in TRANSCRIPTIONS}
        a, b = d["lifted"], d["condensed"]
        for t in TRANSCRIPTIONS:
            print(_row(f"N = {N:4d} {t}", d[t]), flush=True)
        print(f"         ratio lifted/condensed: solve {a['solve'] / b['solve']:.2f}, per it "
              f"{(a['solve'] / a['iters']) / (b['solve'] / b['iters']):.2f}, build "
              f"{a['build'] / b['build']:.2f}; objective rel. diff "
              f"{abs(b['obj'] / a['obj'] - 1):.1e}", flush=True)  # fmt: skip
        rows.append({"N": N, **d})
    print("\n   N | lifted: build  solve  it  ms/it | condensed: build  solve  it  ms/it | ratio")
    for r in rows:
        a, b = r["lifted"], r["condensed"]
        print(f"{r['N']:4d} | {a['build']:13.2f} {a['solve']:6.2f} {a['iters']:3d} "
              f"{1e3 * a['solve'] / a['iters']:6.0f} | {b['build']:16.2f} {b['solve']:6.2f} "
              f"{b['iters']:3d} {1e3 * b['solve'] / b['iters']:6.0f} | "
              f"{a['solve'] / b['solve']:5.2f}")  # fmt: skip
    if len(rows) > 1:
        ns = [r["N"] for r in rows]
        for t in TRANSCRIPTIONS:
            e = exponent(ns, [r[t]["solve"] / r[t]["iters"] for r in rows])
            print(f"time per iteration ~ N^{e:.2f} ({t}, N = {ns[0]}..{ns[-1]})")
    return rows


def suite(robot) -> None:
    """Section 6: the maneuver suite, both transcriptions, median solve time."""
    from sphere_ocp.ocp.solving.solver import solve

    print("\n[6] maneuver suite (problems/suite, paper robot), both transcriptions "
          f"(solve: the median of {REPEATS})")  # fmt: skip
    times: dict[str, list[float]] = {t: [] for t in TRANSCRIPTIONS}
    for path in sorted(SUITE.glob("*.yaml")):
        pb = load_suite_problem(path)
        line = f"{path.stem:<24}"
        objs = {}
        for t in TRANSCRIPTIONS:
            p = pb.replace(solver=dataclasses.replace(pb.solver, transcription=t))
            r = solve(p, verbose=False)
            reps = [r.t_solve_s] + [
                solve(p, verbose=False, certificate=False).t_solve_s for _ in range(REPEATS - 1)
            ]
            times[t].append(float(np.median(reps)))
            objs[t] = r.objective
            cert = "cert ok" if r.certificate and r.certificate.passed else "cert FAILED"
            line += f" | {t} {times[t][-1]:6.2f} s {r.iterations:4d} it {cert}"
        line += f" | obj rel. diff {abs(objs['condensed'] / objs['lifted'] - 1):.1e}"
        print(line, flush=True)
    med = {t: float(np.median(v)) for t, v in times.items()}
    print(f"median solve: lifted {med['lifted']:.2f} s, condensed {med['condensed']:.2f} s, "
          f"ratio {med['lifted'] / med['condensed']:.2f}")  # fmt: skip


def _ipopt_timing(text: str, name: str) -> float:
    """A wall-clock figure of IPOPT's timing statistics (``print_timing_statistics``)."""
    m = re.search(re.escape(name) + r"\.*:.*?wall:\s*([0-9.]+)", text)
    return float(m.group(1)) if m else float("nan")


@contextlib.contextmanager
def c_stdout(into: list[str]):
    """What IPOPT's log prints inside the block, appended to ``into``.

    CasADi sends the log to Python's ``sys.stdout`` (replaced here by a buffer); what
    reaches the C stdout directly is caught at its file descriptor, C's stdio buffer
    flushed on both sides (it is fully buffered when the stdout is not a terminal)."""
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    fd = os.dup(1)
    buf = io.StringIO()
    with tempfile.TemporaryFile(mode="w+") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            with contextlib.redirect_stdout(buf):
                yield
        finally:
            libc.fflush(None)
            os.dup2(fd, 1)
            os.close(fd)
            tmp.seek(0)
            into.append(buf.getvalue() + tmp.read())


class _Spy:
    """``solve_condensed`` that keeps the condensed form's own timing split."""

    def __init__(self, f, into: dict):
        self.f, self.into = f, into

    def __call__(self, *a, **k):
        out = self.f(*a, **k)
        self.into.update(out["stats"])
        return out


def profile(base, robot, guess, Ns) -> None:
    """Section 7: IPOPT's timing statistics of one solve per transcription and N."""
    from sphere_ocp.ocp.transcriptions import registry

    print("\n[7] where the time goes (IPOPT timing statistics, wall clock, s)")
    opts = {"ipopt.print_timing_statistics": "yes", "ipopt.print_level": 5}
    for N in Ns:
        for t in TRANSCRIPTIONS:
            pb = base.with_discretisation(N=N)
            pb = pb.replace(solver=dataclasses.replace(pb.solver, transcription=t))
            tr = make_transcription(pb, robot)
            solve_transcription(tr, guess, verbose=False, certificate=False)  # warm-up
            split: dict = {}
            logs: list[str] = []
            with c_stdout(logs):  # IPOPT prints to the C stdout
                kind = registry.TRANSCRIPTIONS["condensed"]
                spied = dataclasses.replace(kind, run=_Spy(kind.run, split))
                registry.TRANSCRIPTIONS["condensed"] = spied
                try:
                    res = solve_transcription(
                        tr, guess, verbose=False, certificate=False, options=opts
                    )
                finally:
                    registry.TRANSCRIPTIONS["condensed"] = kind
            text = logs[0]
            tot = _ipopt_timing(text, "OverallAlgorithm")
            ev = _ipopt_timing(text, "Function Evaluations")
            lin = _ipopt_timing(text, "PDSystemSolverTotal")
            line = (f"N = {N:4d} {t:<9} {res.iterations:3d} it: total {tot:6.3f}, function "
                    f"evaluations {ev:6.3f}, linear solver {lin:6.3f}, "
                    f"rest {tot - ev - lin:6.3f}")  # fmt: skip
            if split:
                line += (f" | Newton {split['condensed_t_newton']:.3f}, first derivatives "
                         f"{split['condensed_t_derivs']:.3f}, Hessian "
                         f"{split['condensed_t_hess']:.3f}")  # fmt: skip
            print(line, flush=True)


def _w0(tr: Transcription, guess) -> np.ndarray:
    n = tr.layout.N
    tmid = guess.T * 0.5 * (tr.fractions[:-1] + tr.fractions[1:])
    U0 = np.clip(guess.tau_of_t(tmid), -tr.problem.limits.tau_max, tr.problem.limits.tau_max)
    return tr.pack(guess.T, guess.X_of_t, U0.reshape(n, 3))


def ours(problem, robot, guess, transcription: str = "lifted", repeats: int = 1) -> dict:
    """Build and solve; with ``repeats`` the solve's time is the median of that many
    solves of the same transcription (the machine is shared: one solve of 0.1 s can
    be 50 % off)."""
    problem = problem.replace(
        solver=dataclasses.replace(problem.solver, transcription=transcription)
    )
    t0 = time.perf_counter()
    tr = make_transcription(problem, robot)
    res = solve_transcription(tr, guess, verbose=False, certificate=False)
    times = [res.t_solve_s]
    for _ in range(repeats - 1):
        times.append(solve_transcription(tr, guess, verbose=False, certificate=False).t_solve_s)
    return {
        "build": res.t_build_s,
        "solve": float(np.median(times)),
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


def _row(label, d) -> str:
    if "error" in d:
        return f"{label:<28} failed: {d['error']}"
    return (f"{label:<28} build {d['build']:7.2f} s   solve {d['solve']:7.2f} s   "
            f"{d['iters']:4d} it   {d['status']}")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--Ns", type=int, nargs="+", default=[100, 200, 400, 800, 1600])
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--suite", action="store_true", help="also the maneuver suite, both ways")
    ap.add_argument("--only-transcriptions", action="store_true",
                    help="only sections 4 (and 5 with --suite)")  # fmt: skip
    ap.add_argument("--profile", type=int, nargs="*", default=None, metavar="N",
                    help="IPOPT's timing statistics of both transcriptions at these N")  # fmt: skip
    args = ap.parse_args(argv)
    robot = SphereRobot()
    base = load_problem(PROBLEM)
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
          f"{os.cpu_count()} cores")  # fmt: skip

    with tempfile.TemporaryDirectory() as cache:
        if not (args.only_transcriptions and "SPHERE_OCP_CACHE" in os.environ):
            os.environ["SPHERE_OCP_CACHE"] = cache  # [1] measures a first compile
        guess = make_guess(robot, base)
        if args.only_transcriptions:
            compare(base, robot, guess, args.Ns)
            if args.suite:
                suite(robot)
            if args.profile:
                profile(base, robot, guess, args.profile)
            return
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
            rows.append(row)

        print("\n   N   build [s]   solve [s]   iters   | SX build   SX solve")
        for r in rows:
            o = r["ours"]
            sx = r.get("sx", {})
            nan = float("nan")
            print(f"{r['N']:4d}   {o['build']:9.2f}   {o['solve']:9.2f}   {o['iters']:5d}   | "
                  f"{sx.get('build', nan):8.2f}   {sx.get('solve', nan):8.2f}")  # fmt: skip
        compare(base, robot, guess, args.Ns)
        if args.suite:
            suite(robot)
        if args.profile:
            profile(base, robot, guess, args.profile)


if __name__ == "__main__":
    main()
