"""Structure design by optimisation against a grid, and its sensitivities against
finite differences.

For a design file (default ``problems/design_paper.yaml``) it runs, in the same run:

* **the co-design**: :class:`~sphere_ocp.design.nlp.DesignNlp` built (the scenarios'
  start plans included) and solved once from the file's start;
* **the grid**: every variable at ``--points`` values over its bounds (the ratio
  continuous, as in the design), the same NLP solved with the design fixed at each
  grid point, split over ``--workers`` processes (each builds its own NLP). The points
  are walked so that each is next to the one before, and each solve starts from its
  neighbour's optimum (the fastest grid we know how to run; ``--independent`` starts
  each from the start design's plans instead, as separate runs would);
* **sensitivities**: at the optimum and at two other designs (each variable a quarter
  of its range below and above the optimum, clipped to its bounds), each scenario's
  KKT sensitivities (:mod:`sphere_ocp.design.sensitivity`) of its objective, the
  energy and each wheel's RMS torque against central differences of full re-solves
  (steps ``--steps`` relative, and half the active set's reach where that is shorter,
  :attr:`~sphere_ocp.design.sensitivity.Sensitivity.radius`; each derivative judged
  at the step where it agrees best; every solve to IPOPT ``--tol``, each re-solve
  warm started from the scenario's optimum, primal and dual), for every parameter. An
  objective with a kink (:attr:`~sphere_ocp.design.sensitivity.Sensitivity.one_sided`)
  is compared side by side with one-sided differences.

It prints the co-design's optimum and objective against the grid's best, both wall
times and their ratio, and the sensitivities' largest relative error per quantity
(the peak values only where no kink lies at the optimum or within the step). It never
fails on them.

Run::

    python benchmarks/bench_design.py
    python benchmarks/bench_design.py --points 3 --workers 2 --no-sensitivities
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # before numpy: repeatable figures

import argparse
import dataclasses
import json
import logging
import multiprocessing as mp
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sphere_ocp.design.nlp import DesignNlp  # noqa: E402
from sphere_ocp.design.sensitivity import ScenarioSensitivity, one_sided_differ  # noqa: E402
from sphere_ocp.design.spec import load_design  # noqa: E402
from sphere_ocp.state import WHEELS  # noqa: E402

#: The size a relative step is taken of where a parameter's value is smaller (psi0 is 0
#: on the paper's robot: a step relative to it would be lost in the solves' tolerance).
STEP_FLOOR = {"psi0_deg": 10.0, "alpha_deg": 10.0}
#: A derivative that changes its value by less than this share over the parameter's
#: whole size (its value, or STEP_FLOOR) counts as zero.
ZERO_DERIVATIVE = 1e-8
#: The smallest relative step: below it the solves' tolerance takes over.
MIN_STEP = 1e-7
SMOOTH = ("objective", "energy", *(f"rms_torque_{j}" for j in WHEELS))
#: Maxima: compared where no other interval or wheel reaches them, at the optimum and
#: at both re-solves.
PEAKS = tuple(f"{k}_{j}" for k in ("peak_torque", "peak_speed") for j in WHEELS)


def _grid_worker(args: tuple[str, list[dict[str, float]], bool]) -> list[tuple]:
    file, points, chain = args
    spec = load_design(file)
    nlp = DesignNlp(spec)
    solver = nlp.solver()
    start_duals = nlp.start_duals()
    out = []
    prev = None  # the last optimum: x, lam_g, lam_x
    for values in points:
        lbx, ubx = nlp.bounds(values)
        if chain and prev is not None:  # from the neighbouring grid point's optimum
            x0, lg, lx = prev
        else:
            x0, (lg, lx) = nlp.start_vector(values), start_duals
        t0 = time.perf_counter()
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg, lam_g0=lg, lam_x0=lx)
        st = solver.stats()
        ok = bool(st["success"])
        if ok:
            prev = tuple(np.array(sol[k]).ravel() for k in ("x", "lam_g", "lam_x"))
        it, f = int(st["iter_count"]), float(sol["f"])
        dt = time.perf_counter() - t0
        status = "solved" if ok else "FAILED"
        print(f"    {values}: {status} in {it} iterations, {dt:.1f} s; objective {f:.8g}",
              flush=True)  # fmt: skip
        out.append((values, f, ok, it))
    return out


def snake(axes: list[np.ndarray]) -> list[tuple[float, ...]]:
    """Every grid point, ordered so that consecutive points are neighbours (a
    boustrophedon path: the inner axes reverse on every step of the outer ones)."""
    if len(axes) == 1:
        return [(float(a),) for a in axes[0]]
    inner = snake(axes[1:])
    out = []
    for i, a in enumerate(axes[0]):
        for p in inner if i % 2 == 0 else inner[::-1]:
            out.append((float(a), *p))
    return out


def co_design(file: str) -> dict:
    t0 = time.perf_counter()
    spec = load_design(file)
    nlp = DesignNlp(spec)
    solver = nlp.solver()
    lbx, ubx = nlp.bounds()
    lam_g0, lam_x0 = nlp.start_duals()
    sol = solver(x0=nlp.start_vector(), lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg,
                 lam_g0=lam_g0, lam_x0=lam_x0)  # fmt: skip
    st = solver.stats()
    x = np.array(sol["x"]).ravel()
    return {"values": nlp.values(x), "f": float(sol["f"]), "success": bool(st["success"]),
            "iterations": int(st["iter_count"]), "wall_s": time.perf_counter() - t0,
            "t_build_s": nlp.t_build_s, "spec": spec}  # fmt: skip


def grid(file: str, points: int, workers: int, chain: bool) -> dict:
    spec = load_design(file)
    axes = [np.linspace(v.lower, v.upper, points) for v in spec.variables]
    pts = [dict(zip(spec.names, p, strict=True)) for p in snake(axes)]
    size = -(-len(pts) // workers)
    chunks = [pts[i : i + size] for i in range(0, len(pts), size)]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(workers) as pool:
        rows = [r for part in pool.map(_grid_worker, [(file, c, chain) for c in chunks])
                for r in part]  # fmt: skip
    wall = time.perf_counter() - t0
    ok = [r for r in rows if r[2]]
    best = min(ok, key=lambda r: r[1]) if ok else None
    its = [r[3] for r in rows]
    return {"wall_s": wall, "points": len(rows), "solved": len(ok), "chain": chain,
            "median_iterations": float(np.median(its)),
            "best": None if best is None else {"values": best[0], "f": best[1]}}  # fmt: skip


def _values(ss: ScenarioSensitivity, sol: dict) -> tuple[dict[str, float], dict[str, int]]:
    vals, active, _ = ss.reduce(np.array(ss.R(sol["x"], sol["p"])).ravel())
    return {"objective": sol["f"], **vals}, active


def _steps(steps: tuple, reach: float | None, scale: float) -> list[float]:
    """The relative steps for one parameter: ``steps``, and half the active set's reach
    where that is shorter than all of them (a difference across a change of the active
    set is a secant of two pieces), down to MIN_STEP."""
    out = sorted(steps, reverse=True)
    if reach is not None and 0.5 * reach / scale < out[-1]:
        out.append(max(0.5 * reach / scale, MIN_STEP))
    return out


def _sensitivity_worker(args: tuple[str, str, dict[str, float], str, tuple, float]) -> dict:
    try:
        return _sensitivity_task(*args)
    except Exception as exc:  # one scenario's failure must not lose the others'
        print(f"  at {args[1]}, {args[3]}: FAILED: {exc}", flush=True)
        return {"design": args[1], "values": args[2], "scenario": args[3], "error": str(exc),
                "worst_rel_error": {}}  # fmt: skip


def _sensitivity_task(file: str, label: str, values: dict[str, float], name: str,
                      steps: tuple, tol: float) -> dict:  # fmt: skip
    t0 = time.perf_counter()
    spec = load_design(file)
    pb = next(p for p in spec.problems_at(values) if p.name == name)
    pb = pb.replace(solver=dataclasses.replace(pb.solver, tol=tol))
    ss = ScenarioSensitivity(pb)
    s = ss.sensitivity()
    nominal = ss.solve(s.theta)
    active = _values(ss, nominal)[1]
    kinked = s.one_sided.get("objective", {})
    compared: set[str] = set()
    worst: dict[str, tuple[float, str, float]] = {}  # error, parameter, step
    pair: dict[str, tuple[float, float, float]] = {}  # analytic, difference, value / scale
    failed = []
    used: dict[str, list[float]] = {}
    trail: dict[str, list[tuple[float, float]]] = {}  # the worst parameter's errors by step
    spread: dict[str, float] = {}  # the worst parameter's derivative's spread (singular K)
    for par in ss.names:
        scale = max(abs(s.theta[par]), STEP_FLOOR.get(par, 1e-3))
        best: dict[str, tuple[float, float, float]] = {}  # q -> error, step, difference
        errors: dict[str, list[tuple[float, float]]] = {}  # q -> (step, error) per step
        used[par] = _steps(steps, s.radius[par], scale)
        for step in used[par]:
            h = step * scale
            up = ss.solve({**s.theta, par: s.theta[par] + h}, near=nominal)
            dn = ss.solve({**s.theta, par: s.theta[par] - h}, near=nominal)
            if not (up["success"] and dn["success"]):
                failed.append((par, step))
                continue
            (vu, au), (vd, ad) = _values(ss, up), _values(ss, dn)
            for q in SMOOTH + PEAKS:
                if q in PEAKS and (s.kinks.get(q) or not au[q] == ad[q] == active[q]):
                    continue  # a kink at the optimum or within the step
                cases = [((vu[q] - vd[q]) / (2 * h), s.gradients[q][par])]
                if q == "objective" and par in kinked and one_sided_differ(*kinked[par]):
                    # a kink in the objective: each side against its own difference
                    bw, fw = kinked[par]
                    v0 = s.values[q]
                    cases = [((vu[q] - v0) / h, fw), ((v0 - vd[q]) / h, bw)]
                # A derivative below ZERO_DERIVATIVE (the value's relative change over
                # the parameter's whole size) is zero for a designer: judged so.
                floor = ZERO_DERIVATIVE * abs(s.values[q]) / scale
                err, fd = max((abs(an - fd) / max(abs(fd), abs(an), floor, 1e-300), fd)
                              for fd, an in cases)  # fmt: skip
                errors.setdefault(q, []).append((step, err))
                if q not in best or err < best[q][0]:
                    best[q] = (err, step, fd)
        for q, (err, step, fd) in best.items():
            compared.add(q)
            if err >= worst.get(q, (-1.0, "", 0.0))[0]:
                worst[q] = (err, par, step)
                pair[q] = (s.gradients[q][par], fd, s.values[q] / scale)
                spread[q] = s.spread.get(q, {}).get(par, 0.0)
                trail[q] = errors[q]
    row = {"design": label, "values": values, "scenario": name, "success": s.success,
           "kkt_residual": s.kkt_residual, "radius": s.radius, "steps": used,
           "objective_kinks": sorted(p for p, v in kinked.items() if one_sided_differ(*v)),
           "failed_differences": failed,
           "worst_rel_error": {q: w[0] for q, w in worst.items()},
           "worst_parameter": {q: w[1] for q, w in worst.items()},
           "worst_step": {q: w[2] for q, w in worst.items()},
           "worst_analytic_difference_valuescale": pair, "worst_errors_by_step": trail,
           "worst_spread": spread,
           "peaks_not_compared": sorted(set(PEAKS) - compared)}  # fmt: skip
    inside = sum(len(v) > len(steps) for v in used.values())
    print(f"  at {label}, {name} ({time.perf_counter() - t0:.0f} s, KKT residual "
          f"{s.kkt_residual:.1e}, {inside} parameters with a step inside a shorter reach"
          f"{', objective kinks: ' + str(row['objective_kinks']) if row['objective_kinks'] else ''}"
          f"{', re-solves failed: ' + str(failed) if failed else ''}): "
          + ", ".join(f"{k} {v[0]:.1e} ({v[1]}, step {v[2]:.0e})" for k, v in worst.items()),
          flush=True)  # fmt: skip
    return row


def sensitivities(file: str, spec, optimum: dict[str, float], steps: tuple, tol: float,
                  workers: int, only: list[str] | None = None) -> list[dict]:  # fmt: skip
    designs = [("optimum", optimum)]
    for sign, label in ((-1, "below"), (1, "above")):
        d = {v.name: float(np.clip(optimum[v.name] + sign * 0.25 * (v.upper - v.lower),
                                   v.lower, v.upper)) for v in spec.variables}  # fmt: skip
        designs.append((label, d))
    tasks = [(file, label, values, pb.name, steps, tol)
             for label, values in designs for pb in spec.problems_at(values)
             if not only or pb.name in only]  # fmt: skip
    with mp.get_context("spawn").Pool(workers) as pool:
        return pool.map(_sensitivity_worker, tasks, chunksize=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("design", nargs="?", default=str(ROOT / "problems" / "design_paper.yaml"))
    ap.add_argument("--points", type=int, default=6, help="grid points per variable")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-3, 1e-4, 1e-5, 1e-6],
                    help="relative difference steps: each derivative is judged at the one "
                         "of them where the difference agrees best (a central difference's "
                         "error falls as the step squared where the plan curves strongly, "
                         "until the solves' tolerance takes over)")  # fmt: skip
    ap.add_argument("--tol", type=float, default=1e-12,
                    help="IPOPT tol of the sensitivity solves and their re-solves (a "
                         "difference's error is about tol / step)")  # fmt: skip
    ap.add_argument("--no-grid", action="store_true")
    ap.add_argument("--independent", action="store_true",
                    help="start every grid point from the start design's plans, not from "
                         "its neighbour's optimum")  # fmt: skip
    ap.add_argument("--no-sensitivities", action="store_true")
    ap.add_argument("--scenario", action="append", metavar="NAME",
                    help="the sensitivities of this scenario only (repeatable)")  # fmt: skip
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--optimum", metavar="JSON",
                    help="take the co-design from this earlier --json output instead of "
                         "solving it again (with --no-grid)")  # fmt: skip
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    print(f"co-design of {args.design}", flush=True)
    if args.optimum:
        cd = json.loads(Path(args.optimum).read_text())["co_design"]
        spec = load_design(args.design)
    else:
        cd = co_design(args.design)
        spec = cd.pop("spec")
    vals = ", ".join(f"{k} {v:.6g}" for k, v in cd["values"].items())
    print(f"  {'converged' if cd['success'] else 'FAILED'} in {cd['iterations']} iterations, "
          f"{cd['wall_s']:.1f} s wall ({cd['t_build_s']:.1f} s of it building): {vals}; "
          f"objective {cd['f']:.8g}", flush=True)  # fmt: skip
    out: dict[str, Any] = {"co_design": cd}
    if not args.no_grid:
        print(f"grid of {args.points}^{len(spec.variables)} on {args.workers} workers", flush=True)
        gr = grid(args.design, args.points, args.workers, chain=not args.independent)
        out["grid"] = gr
        best = gr["best"]
        print(f"  {gr['solved']} of {gr['points']} solved in {gr['wall_s']:.1f} s wall, median "
              f"{gr['median_iterations']:.0f} iterations", flush=True)  # fmt: skip
        if best is not None:
            bvals = ", ".join(f"{k} {v:.6g}" for k, v in best["values"].items())
            rel = (cd["f"] - best["f"]) / abs(best["f"])
            print(f"  best point: {bvals}; objective {best['f']:.8g}")
            print(
                f"  co-design against the grid's best: {rel:+.2e} relative "
                f"({'at least as good' if rel <= 1e-6 else 'WORSE'}); wall time ratio "
                f"{cd['wall_s'] / gr['wall_s']:.3f} (target at most 0.1)"
            )
    if not args.no_sensitivities:
        print("sensitivities against central differences of re-solves", flush=True)
        out["sensitivities"] = sensitivities(
            args.design, spec, cd["values"], tuple(args.steps), args.tol, args.workers,
            args.scenario,
        )  # fmt: skip
        rows = out["sensitivities"]
        for label, names in (("objective, energy and RMS torques", SMOOTH), ("peaks", PEAKS)):
            errs = [e for r in rows for q, e in r["worst_rel_error"].items() if q in names]
            over = sum(e > 1e-4 for e in errs)
            top = max(errs, default=float("nan"))
            # an entry over 1e-4 whose miss lies within its derivative's spread between
            # two regularisations of a singular KKT system: the system does not say more
            spread = sum(
                r["worst_rel_error"][q] > 1e-4
                and abs(r["worst_analytic_difference_valuescale"][q][0]
                        - r["worst_analytic_difference_valuescale"][q][1])
                <= r["worst_spread"][q]
                for r in rows for q in r["worst_rel_error"] if q in names
            )  # fmt: skip
            print(f"  {label}: largest relative error {top:.2e} over every parameter, design "
                  f"and scenario; {over} of {len(errs)} above 1e-4, {spread} of them within "
                  f"their derivative's spread")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
