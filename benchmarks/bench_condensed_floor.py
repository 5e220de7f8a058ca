"""What bounds the condensed transcription's speed: its solve split into kernels.

For the S-curve tracking problem at each N it runs, in one process:

1. the lifted solve (the baseline of issue "solve speed"), with IPOPT's timing
   statistics;
2. the condensed solve, with IPOPT's timing statistics and its own counters (Newton
   steps, Newton-matrix refreshes, derivative and Hessian evaluations, and how many of
   these needed no adjoint: the Gauss-Newton ones of a cold start);
3. each kernel of the condensed evaluations, timed alone at the condensed optimum
   (median of repeats): the compiled Newton step, derivative and Hessian Functions
   mapped over the N intervals, and the evaluator's structured solves with the
   interval's Newton matrix (``dZ/dy``, the adjoint, the inverse of a refresh; see
   ``IntervalLU``) and the Hessian's products; beside them numpy's dense batched
   solves with a 72 x 72 matrix (the interval's Newton matrix as one dense block, as
   the first versions solved it), on random matrices of that size.

From these it prints the floor of the condensed solve: IPOPT's own time (its linear
solver and the rest of the algorithm, measured) plus the kernels' time times the
counts this solve needed, and the same floor with the dense solves. The floor leaves
out Python's overhead around the kernels, so it is below what any implementation of
this condensed NLP with IPOPT can reach; ``best ratio`` is the lifted solve over it.

With ``--suite [NAME ...]`` the same for cases of the maneuver suite at their own mesh.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_condensed_floor.py [--Ns 100 800]
[--suite circle_r05_v04 figure_eight]``.
It prints figures and asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

import sphere_ocp.ocp.transcriptions.condensed_eval as cond_eval
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess.guesses import make_guess
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.solver import solve_transcription
from sphere_ocp.ocp.transcriptions.registry import make_transcription

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ocp import _ipopt_timing, _Spy, c_stdout  # noqa: E402  (the same parsing as bench_ocp)

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "s_curve_tracking.yaml"
SUITE = PROBLEM.parent / "suite"


def _solve_with_timing(tr, guess):
    """One solve with IPOPT's timing statistics (captured from the C stdout), the
    condensed form's own counters and IPOPT's evaluation counts."""
    from sphere_ocp.ocp.transcriptions import registry

    opts = {"ipopt.print_timing_statistics": "yes", "ipopt.print_level": 5}
    spy: dict = {}
    logs: list[str] = []
    kind = registry.TRANSCRIPTIONS["condensed"]
    with c_stdout(logs):
        registry.TRANSCRIPTIONS["condensed"] = dataclasses.replace(kind, run=_Spy(kind.run, spy))
        try:
            res = solve_transcription(tr, guess, verbose=False, certificate=False, options=opts)
        finally:
            registry.TRANSCRIPTIONS["condensed"] = kind
    text = logs[0]
    split = {
        "total": _ipopt_timing(text, "OverallAlgorithm"),
        "evals": _ipopt_timing(text, "Function Evaluations"),
        "linear": _ipopt_timing(text, "PDSystemSolverTotal"),
    }
    calls = {}
    for k in ("objective gradient", "Lagrangian Hessian"):
        m = re.search(rf"Number of {k} evaluations\s+= (\d+)", text)
        if m:
            calls[k] = int(m.group(1))
    return res, split, spy, calls


def _median_time(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def _dense_kernels(A: np.ndarray, B: np.ndarray, H: np.ndarray, repeats: int) -> dict:
    """numpy's dense batched kernels of one derivative and one Hessian evaluation."""
    N, nz, ny = B.shape
    rhs = np.random.default_rng(0).standard_normal((N, nz, 1))
    S = -np.linalg.solve(A, B)
    return {
        "solve dZ/dy": _median_time(lambda: np.linalg.solve(A, B), repeats),
        "solve adjoint": _median_time(lambda: np.linalg.solve(A.transpose(0, 2, 1), rhs), repeats),
        "inverse (refresh)": _median_time(lambda: np.linalg.inv(A), repeats),
        "Hessian products": _median_time(lambda: _hess_products(H, S), repeats),
        "Newton step matvec": _median_time(lambda: A @ rhs, repeats),
    }


def _hess_products(H: np.ndarray, S: np.ndarray) -> np.ndarray:
    ny = S.shape[2]
    Hyy, HyZ, HZZ = H[:, :ny, :ny], H[:, :ny, ny:], H[:, ny:, ny:]
    HS = HyZ @ S
    return Hyy + HS + HS.transpose(0, 2, 1) + S.transpose(0, 2, 1) @ (HZZ @ S)


def _structured_kernels(tr, lu_out: list, H: np.ndarray, repeats: int) -> dict:
    """The evaluator's kernels (``IntervalLU``) of one derivative and one Hessian
    evaluation."""
    lu = tr.lu
    mats = lu_out[: lu.n_mats]
    N = H.shape[0]
    b = np.random.default_rng(0).standard_normal((N, tr.nz))
    S = lu.sens(lu_out)
    Ai = lu.inverse(mats)
    return {
        "solve dZ/dy": _median_time(lambda: lu.sens(lu_out), repeats),
        "solve adjoint": _median_time(lambda: lu.solve_T(mats, b), repeats),
        "inverse (refresh)": _median_time(lambda: lu.inverse(mats), repeats),
        "Hessian products": _median_time(lambda: _hess_products(H, S), repeats),
        "Newton step matvec": _median_time(lambda: Ai @ b[:, :, None], repeats),
    }


def _synthetic(N: int, nz: int, ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    A = rng.standard_normal((N, nz, nz)) + nz * np.eye(nz)
    B = rng.standard_normal((N, nz, ny))
    H = rng.standard_normal((N, ny + nz, ny + nz))
    return A, B, H + H.transpose(0, 2, 1)


def run(path: Path, N: int | None, repeats: int) -> None:
    base = load_problem(path)
    if N is not None:
        base = base.with_discretisation(N=N)
    N = base.discretisation.N
    robot = SphereRobot(base.robot)
    guess = make_guess(robot, base)
    out = {}
    for t in ("lifted", "condensed"):
        pb = base.replace(solver=dataclasses.replace(base.solver, transcription=t))
        tr = make_transcription(pb, robot)
        solve_transcription(tr, guess, verbose=False, certificate=False)  # warm-up
        out[t] = (tr, *_solve_with_timing(tr, guess))
    lres, lsplit = out["lifted"][1], out["lifted"][2]
    tr, cres, csplit, counters, calls = out["condensed"]
    print(f"\nN = {N}: {base.name}, lifted {lres.iterations} it, condensed {cres.iterations} it")
    print(f"  lifted    total {lsplit['total']:.3f} s: evaluations {lsplit['evals']:.3f}, "
          f"linear solver {lsplit['linear']:.3f}, rest "
          f"{lsplit['total'] - lsplit['evals'] - lsplit['linear']:.3f}")  # fmt: skip
    ipopt_own = csplit["linear"] + (csplit["total"] - csplit["evals"] - csplit["linear"])
    print(f"  condensed total {csplit['total']:.3f} s: evaluations {csplit['evals']:.3f}, "
          f"linear solver {csplit['linear']:.3f}, rest "
          f"{csplit['total'] - csplit['evals'] - csplit['linear']:.3f} "
          f"(IPOPT's own {ipopt_own:.3f})")  # fmt: skip

    # the kernels at the condensed optimum
    x, Z = tr.condense(cres.w)
    ev = cond_eval.Evaluator(tr, Z)
    ev.at(x)
    ev.derivs()
    V, XN, Y = tr.split(x)
    lam_co = np.zeros((N, tr.nco))
    mu = np.zeros((N, tr.nz))
    sig = np.ones(N)
    lu_out = [o.copy() for o in ev.fder(ev.Z, Y, ev.R, ev.P)[: tr.lu.n_out]]
    Ainv = tr.lu.inverse(lu_out[: tr.lu.n_mats])
    f_step = _median_time(lambda: ev.fstep(ev.Z, Y, ev.R, ev.P, Ainv), repeats)
    f_der = _median_time(lambda: ev.fder(ev.Z, Y, ev.R, ev.P), repeats)
    f_hes = _median_time(lambda: ev.fhes(ev.Z, Y, ev.R, ev.P, lam_co, sig, mu), repeats)
    (H,) = ev.fhes(ev.Z, Y, ev.R, ev.P, lam_co, sig, mu)
    la = _structured_kernels(tr, lu_out, H.copy(), repeats)
    la72 = _dense_kernels(*_synthetic(N, tr.nz, tr.ny), repeats)

    n_steps = counters.get("condensed_newton_steps", 0)
    n_ref = counters.get("condensed_refresh", 0)
    n_der = calls.get("objective gradient", cres.iterations + 1)
    n_hes = calls.get("Lagrangian Hessian", cres.iterations)
    n_gn = min(n_hes, counters.get("condensed_gauss_newton_hessians", 0))  # no adjoint solve
    us = 1e6 / N
    print(f"  counts: {n_steps} Newton steps, {n_ref} refreshes, {n_der} derivative and "
          f"{n_hes} Hessian evaluations ({n_gn} without the adjoint)")  # fmt: skip
    print(f"  compiled, per interval: Newton step {f_step * us:.1f} us, derivatives "
          f"{f_der * us:.1f} us, Hessian {f_hes * us:.1f} us")  # fmt: skip
    print(f"  numpy, per interval (structured, today | dense {tr.nz} x {tr.nz}):")
    for k in la:
        print(f"    {k:20s} {la[k] * us:7.1f} us | {la72[k] * us:7.1f} us")

    def floor(lk) -> float:
        der = f_der + lk["solve dZ/dy"]
        hes = f_hes + lk["Hessian products"]
        newton = f_step + lk["Newton step matvec"]
        return n_steps * newton + n_ref * (f_der + lk["inverse (refresh)"]) + n_der * der + \
            n_hes * hes + (n_hes - n_gn) * lk["solve adjoint"]  # fmt: skip

    today = floor(la)
    dense = floor(la72)
    lifted = lres.t_solve_s
    print(f"  kernels of this solve: {today:.3f} s (measured evaluations {csplit['evals']:.3f})")
    print(f"  floor = IPOPT's own {ipopt_own:.3f} + kernels {today:.3f} = "
          f"{ipopt_own + today:.3f} s; with dense solves: "
          f"{ipopt_own:.3f} + {dense:.3f} = {ipopt_own + dense:.3f} s")  # fmt: skip
    print(f"  lifted solve {lifted:.3f} s, condensed solve {cres.t_solve_s:.3f} s: ratio "
          f"{lifted / cres.t_solve_s:.2f}; best ratio at the floor "
          f"{lifted / (ipopt_own + today):.2f}, with dense solves "
          f"{lifted / (ipopt_own + dense):.2f}")  # fmt: skip
    print(f"  the lifted solve's own IPOPT work alone: {lsplit['total'] - lsplit['evals']:.3f} s;"
          f" 3x needs {lifted / 3:.3f} s, 5x {lifted / 5:.3f} s")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--Ns",
        type=int,
        nargs="+",
        default=[100, 800],
        help="meshes of the S-curve (default 100 800)",
    )
    ap.add_argument(
        "--suite",
        nargs="*",
        default=None,
        metavar="NAME",
        help="also these cases of problems/suite at their own mesh (no name: all)",
    )
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
          f"{os.cpu_count()} cores")  # fmt: skip
    for N in args.Ns:
        run(PROBLEM, N, args.repeats)
    if args.suite is not None:
        names = args.suite or sorted(f.stem for f in SUITE.glob("*.yaml"))
        for name in names:
            run(SUITE / f"{name}.yaml", None, args.repeats)


if __name__ == "__main__":
    main()
