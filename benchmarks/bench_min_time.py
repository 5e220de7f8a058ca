"""Iterations of the minimum-time problem's two stages, against the former start.

For each case (``problems/point_to_point_min_time.yaml`` and variants: other meshes,
targets, robot, torque limit, the fixed-time stage's horizon) it prints, for the current
two-stage start (:func:`sphere_ocp.ocp.solving.solver.solve`, see
:mod:`sphere_ocp.ocp.solving.min_time`)
and for the former one measured in the same run as the baseline (IPOPT's default options in both
stages, the free stage started from the fixed-time plan unstretched): the iterations
of each stage, their total, t_f, the solve time of both stages and whether the plan
certifies; then the ratio of the totals (baseline / current). Nothing is asserted.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_min_time.py [--cases default N40 ...]
        [--no-baseline]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sphere_ocp.model.params import load_robot
from sphere_ocp.ocp.guess.guesses import from_result, make_guess
from sphere_ocp.ocp.problem.ocp_problem import problem_from_mapping
from sphere_ocp.ocp.problem.sections import CostWeights, Horizon
from sphere_ocp.ocp.solving.solver import solve, solve_transcription
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.yaml_io import read_yaml_mapping

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
PROBLEM = PROBLEMS / "point_to_point_min_time.yaml"

#: name -> (N, target (x, y) [m], tau_max [N m], robot file or None, horizon.guess [s])
CASES = {
    "default": (80, (2.0, 1.0), 0.5, None, 8.0),
    "N40": (40, (2.0, 1.0), 0.5, None, 8.0),
    "N160": (160, (2.0, 1.0), 0.5, None, 8.0),
    "to(3,-1)": (80, (3.0, -1.0), 0.5, None, 8.0),
    "to(1,2)": (80, (1.0, 2.0), 0.5, None, 8.0),
    "compact": (80, (2.0, 1.0), 0.5, PROBLEMS / "robot_compact.yaml", 8.0),
    "tau0.3": (80, (2.0, 1.0), 0.3, None, 8.0),
    "guess6": (80, (2.0, 1.0), 0.5, None, 6.0),
    "guess10": (80, (2.0, 1.0), 0.5, None, 10.0),
}


def case_problem(name: str):
    """The problem of one case."""
    N, (x, y), tau_max, robot, guess = CASES[name]
    data = read_yaml_mapping(PROBLEM)
    data["horizon"]["guess"] = guess
    data["discretisation"]["N"] = N
    data["final"]["x"], data["final"]["y"] = x, y
    data["limits"]["tau_max"] = tau_max
    rp = None if robot is None else load_robot(robot)
    return problem_from_mapping(data, file=str(PROBLEM), robot=rp)


def current(problem) -> dict:
    """The library's two-stage solve."""
    t0 = time.perf_counter()
    res = solve(problem, verbose=False)
    wall = time.perf_counter() - t0
    st = res.stage_iterations
    return {
        "it1": st.get("fixed_time", 0), "it2": st.get("free_horizon", res.iterations),
        "total": res.iterations, "tf": res.final_time, "status": res.status,
        "solve": res.stats.get("warm_start_s", 0.0) + res.t_build_s + res.t_solve_s,
        "wall": wall, "cert": bool(res.certificate and res.certificate.passed),
    }  # fmt: skip


def former(problem) -> dict:
    """The former two-stage start: IPOPT's defaults, the fixed-time plan unstretched."""
    from sphere_ocp.ocp.problem.ocp_problem import model_of
    from sphere_ocp.ocp.solving.certificate import certify

    t0 = time.perf_counter()
    robot = model_of(problem, None)
    fixed = problem.replace(
        horizon=Horizon(duration=problem.horizon.initial),
        cost=CostWeights(effort=problem.cost.effort or 1.0),
    )
    first = solve_transcription(
        Transcription(fixed, robot), make_guess(robot, problem), verbose=False, certificate=False
    )
    guess = from_result(first) if first.success else make_guess(robot, problem)
    tr = Transcription(problem, robot)
    res = solve_transcription(tr, guess, verbose=False, certificate=False)
    wall = time.perf_counter() - t0
    cert = certify(res, tr.robot)
    return {
        "it1": first.iterations, "it2": res.iterations,
        "total": first.iterations + res.iterations, "tf": res.final_time, "status": res.status,
        "solve": first.t_build_s + first.t_solve_s + res.t_build_s + res.t_solve_s,
        "wall": wall, "cert": bool(cert.passed),
    }  # fmt: skip


def _row(case: str, which: str, r: dict) -> str:
    return (
        f"{case:10s} {which:8s} {r['it1']:5d} {r['it2']:5d} {r['total']:6d} {r['tf']:9.5f} "
        f"{r['solve']:8.1f} {str(r['cert']):6s} {r['status']}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--no-baseline", action="store_true", help="skip the former start")
    args = ap.parse_args()
    head = f"{'case':10s} {'start':8s} {'fixed':>5s} {'free':>5s} {'total':>6s} {'t_f [s]':>9s}"
    print(f"{head} {'solve[s]':>8s} {'cert':6s} status")
    for case in args.cases:
        pb = case_problem(case)
        now = current(pb)
        print(_row(case, "current", now), flush=True)
        if not args.no_baseline:
            before = former(pb)
            print(_row(case, "former", before), flush=True)
            print(
                f"{case:10s} ratio    total {before['total'] / now['total']:.2f}x, "
                f"time {before['solve'] / now['solve']:.2f}x, "
                f"t_f {now['tf'] / before['tf'] - 1:+.2e} rel",
                flush=True,
            )


if __name__ == "__main__":
    main()
