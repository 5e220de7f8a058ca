"""The obstacle suite: every layout of ``problems/obstacles/`` in minimum energy and in
minimum time, from its default guess and from the other routes around the zones.

For each case it prints the status, the iterations (both stages of a free horizon),
the objective, ``min_clearance_m`` and the certificate of the default guess
(``guess.route: 0``, the shortest route of the visibility graph), then the objectives
from the next routes (``guess.route: 1, 2, ...``: other side words, i.e. passing other
sides of the zones) and their spread, ``(worst - best) / best`` over the certified
plans, and how far the default is from the best found.

With ``--random K`` it runs K layouts drawn at random instead of the suite's files
(:func:`random_layouts`, ``--seed``): cases nobody tuned the planner on. Each takes
the settings of ``two_zones_<kind>.yaml`` (robot, motor, cost, horizon, mesh, limits)
with its own zones and target, and the summary adds the median and the largest
iteration counts.

With ``--variants`` it solves each file also under small changes nothing was tuned on
(:func:`variants`: 10 and 20 more mesh intervals, the compact robot, tau_max 0.35 N m,
and the horizon, or the guess's horizon of a free one, 25 % shorter and longer), from
the default guess, and prints how the iterations spread: how far one count is from the
planner's typical count on such a case. ``--transcription`` solves everything with
another transcription (``lifted`` or ``condensed``) than the files'.

With ``--from-optimum`` it also solves each case again from its own default plan,
the primal trajectory only (duals and barrier cold, as from any guess): the
iterations then are what a perfect primal guess would still take, a lower bound on
what a better default guess can give.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_obstacles.py [--kind energy|time]
[--routes 4] [--N 60] [--from-optimum] [--random 10 --seed 7] [--variants]
[--transcription condensed]``. It prints figures and
never fails on them.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from sphere_ocp.api import Problem
from sphere_ocp.ocp.guess.guesses import from_result
from sphere_ocp.ocp.guess.routes import route_count
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.solver import solve

SUITE = Path(__file__).resolve().parents[1] / "problems" / "obstacles"


def random_layouts(count: int, seed: int, R: float, margin: float) -> list[dict]:
    """``count`` layouts drawn with ``seed``: from the origin to a target at x in
    [3, 4.5] m, y in [-1, 1] m, among 1-5 zones of radius 0.15-0.35 m whose centres
    lie near the straight line (a fraction 0.25-0.75 along it, then 0.3 m of normal
    noise per axis). Zones may overlap one another; none comes within 0.1 m of the start
    or the target beyond its keep-out radius (radius + ``R`` + ``margin``). Each layout
    is ``{"name", "target": (x, y), "obstacles": [{"x", "y", "radius"}, ...]}``."""
    rng = np.random.default_rng(seed)
    layouts = []
    for i in range(count):
        target = (round(float(rng.uniform(3.0, 4.5)), 3), round(float(rng.uniform(-1.0, 1.0)), 3))
        want = int(rng.integers(1, 6))
        zones: list[dict] = []
        while len(zones) < want:
            f = rng.uniform(0.25, 0.75)
            c = np.array(target) * f + rng.normal(0.0, 0.3, 2)
            r = float(rng.uniform(0.15, 0.35))
            clear = r + R + margin + 0.1
            if np.hypot(*c) < clear or np.hypot(*(c - target)) < clear:
                continue
            zones.append({"x": round(float(c[0]), 3), "y": round(float(c[1]), 3),
                          "radius": round(r, 3)})  # fmt: skip
        layouts.append({"name": f"random{seed}_{i}", "target": target, "obstacles": zones})
    return layouts


def _random_problems(kinds, count: int, seed: int) -> list:
    """The planner problems of :func:`random_layouts`, each kind's settings from
    ``two_zones_<kind>.yaml``."""
    out = []
    for kind in kinds:
        template = Problem.from_yaml(SUITE / f"two_zones_{kind}.yaml")
        ocp = template
        R, margin = ocp.robot.l + ocp.robot.r, ocp.obstacle_margin
        for lay in random_layouts(count, seed, R=R, margin=margin):
            final = dict(template.to_mapping()["final"], x=lay["target"][0], y=lay["target"][1])
            p = template.replace(name=f"{lay['name']}_{kind}", obstacles=lay["obstacles"],
                                 final=final)  # fmt: skip
            out.append(p)
    return out


def variants(path: Path) -> dict[str, object]:
    """The problem of the file ``path`` and its variants, each an :class:`OcpProblem`
    under its label: ``file``; ``N+10`` and ``N+20`` (more mesh intervals); ``compact``
    (``problems/robot_compact.yaml``); ``tau_max 0.35`` [N m]; ``horizon x0.75`` and
    ``horizon x1.25`` (a fixed horizon's duration, or a free one's guess, within its
    bounds)."""
    p = Problem.from_yaml(path)
    ocp = p
    N = ocp.discretisation.N
    h = ocp.horizon

    def timed(f: float) -> Problem:
        if not h.free:
            return p.with_horizon(f * h.duration)
        guess = min(max(f * h.initial, h.t_min), h.t_max)
        return p.with_horizon(min=h.t_min, max=h.t_max, guess=guess)

    out = {
        "file": p,
        "N+10": p.with_N(N + 10),
        "N+20": p.with_N(N + 20),
        "compact": p.with_robot(str(SUITE.parent / "robot_compact.yaml")),
        "tau_max 0.35": p.with_limits(tau_max=0.35),
        "horizon x0.75": timed(0.75),
        "horizon x1.25": timed(1.25),
    }
    return {label: q for label, q in out.items()}


def _with_transcription(problem, transcription: str | None):
    """``problem`` with ``solver.transcription`` set (unchanged for None)."""
    if transcription is None:
        return problem
    return problem.replace(solver=dataclasses.replace(problem.solver, transcription=transcription))


def _variant_table(paths, transcription: str | None) -> None:
    """Solve each file's :func:`variants` from the default guess and print a row per
    case and the spread of the iterations per kind."""
    print(f"{'case':22s} {'variant':14s} {'status':18s} {'iter':>5s} {'objective':>12s} "
          f"{'t_f':>6s} {'cert':>5s}")  # fmt: skip
    counts: dict[str, list[int]] = {}
    for path in paths:
        for label, p in variants(path).items():
            row = _row(_with_transcription(p, transcription), 0)
            ok = row["certified"]
            kind = "time" if p.horizon.free else "energy"
            counts.setdefault(kind, []).append(row["iterations"] if ok else -1)
            print(f"{p.name:22s} {label:14s} {row['status']:18s} {row['iterations']:5d} "
                  f"{row['objective']:12.6g} {row['tf']:6.3f} {'yes' if ok else 'NO':>5s}",
                  flush=True)  # fmt: skip
    for kind, its in counts.items():
        good = np.array([i for i in its if i >= 0])
        if not good.size:
            print(f"  {kind}: {len(its)} cases, none certified")
            continue
        q = np.percentile(good, [25, 50, 75])
        print(f"  {kind}: {len(its)} cases, {good.size} certified; iterations median "
              f"{q[1]:g} (quartiles {q[0]:g}-{q[2]:g}), mean {good.mean():.1f}, "
              f"within 60 {int(np.sum(good <= 60))}, largest {good.max()}")  # fmt: skip


def _row(problem, route: int):
    p = problem.replace(guess=dataclasses.replace(problem.guess, route=route))
    t0 = time.perf_counter()
    r = solve(p, verbose=False)
    cert = r.certificate
    return {
        "route": route,
        "status": r.status,
        "iterations": r.iterations,
        "stages": r.stage_iterations,
        "objective": r.objective,
        "tf": r.final_time,
        "clearance": None if cert is None else cert.min_clearance_m,
        "certified": bool(r.success and cert is not None and cert.passed),
        "wall": time.perf_counter() - t0,
        "result": r,
    }


def _from_optimum(problem, result) -> tuple[int, float, str]:
    """Iterations, objective and status of ``problem`` solved from ``result``'s own
    trajectory, primal only (no source: the duals and the barrier start cold)."""
    guess = dataclasses.replace(from_result(result), source=None)
    r = solve(problem, verbose=False, certificate=False, guess=guess)
    return r.iterations, r.objective, r.status


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", choices=("energy", "time", "all"), default="all")
    ap.add_argument("--routes", type=int, default=4, help="routes per case (default 4)")
    ap.add_argument("--N", type=int, default=None, help="mesh intervals (default: the file's)")
    ap.add_argument("--only", default="", help="run only the cases whose name contains this")
    ap.add_argument(
        "--from-optimum",
        action="store_true",
        help="also re-solve each case from its own plan (primal only)",
    )
    ap.add_argument(
        "--random", type=int, default=0, metavar="K",
        help="K layouts drawn at random instead of the suite's files",
    )  # fmt: skip
    ap.add_argument("--seed", type=int, default=7, help="seed of --random (default 7)")
    ap.add_argument(
        "--variants", action="store_true",
        help="solve each file under small changes and print the iterations' spread",
    )  # fmt: skip
    ap.add_argument("--transcription", choices=("lifted", "condensed"), default=None,
                    help="solve with this transcription instead of the files' own")  # fmt: skip
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    kinds = ("energy", "time") if args.kind == "all" else (args.kind,)
    files = [f for k in kinds for f in sorted(SUITE.glob(f"*_{k}.yaml")) if args.only in f.name]
    if args.variants:
        _variant_table(files, args.transcription)
        return
    if args.random:
        problems = [p for p in _random_problems(kinds, args.random, args.seed)
                    if args.only in p.name]  # fmt: skip
    else:
        problems = [load_problem(f) for f in files]
    print(
        f"{'case':22s} {'zones':>5s} {'routes':>6s} {'status':18s} {'iter':>9s} "
        f"{'objective':>12s} {'t_f':>6s} {'clear_mm':>8s} {'cert':>5s} | other routes: "
        "objective (iterations, certified); spread; default vs best"
    )
    summary = []
    for p in problems:
        if args.N is not None:
            p = p.with_discretisation(N=args.N)
        p = _with_transcription(p, args.transcription)
        n_routes = route_count(p)
        rows = [_row(p, k) for k in range(min(args.routes, n_routes))]
        d = rows[0]
        it = d["iterations"]
        its = f"{it}" if not d["stages"] else "{fixed_time}+{free_horizon}".format(**d["stages"])
        clear = "n/a" if d["clearance"] is None else f"{1e3 * d['clearance']:.2f}"
        others = ", ".join(
            f"{r['objective']:.6g} ({r['iterations']}, {'y' if r['certified'] else 'n'})"
            for r in rows[1:]
        )
        good = [r["objective"] for r in rows if r["certified"]]
        spread = (max(good) - min(good)) / abs(min(good)) if len(good) > 1 else 0.0
        gap = (d["objective"] - min(good)) / abs(min(good)) if good and d["certified"] else None
        gap_s = "n/a" if gap is None else f"{100 * gap:.2f} %"
        print(
            f"{p.name:22s} {len(p.obstacles):5d} {n_routes:6d} {d['status']:18s} {its:>9s} "
            f"{d['objective']:12.6g} {d['tf']:6.3f} {clear:>8s} "
            f"{'yes' if d['certified'] else 'NO':>5s}"
            f" | {others}; spread {100 * spread:.2f} %; default vs best {gap_s}",
            flush=True,
        )
        if args.from_optimum and d["result"].success:
            n, obj, status = _from_optimum(p, d["result"])
            print(
                f"{'':22s} from its own plan (primal only): {status}, {n} iterations, "
                f"objective {obj:.8g}",
                flush=True,
            )
        summary.append((p.name, d["certified"] and it <= 60, d["certified"], it))
    ok = sum(1 for _, a, _, _ in summary if a)
    cert = sum(1 for _, _, c, _ in summary if c)
    print(
        f"{cert}/{len(summary)} cases certified from the default guess; "
        f"{ok}/{len(summary)} within 60 iterations"
    )
    for kind in kinds:
        its = [it for name, _, _, it in summary if name.endswith(kind)]
        if its:
            print(f"  {kind}: iterations median {np.median(its):g}, largest {max(its)}")


if __name__ == "__main__":
    main()
