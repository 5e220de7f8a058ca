"""The maneuver suite: every problem of ``problems/suite/`` on two robots.

Run from the repository root::

    python benchmarks/bench_suite.py                  # both robots, today's planner
    python benchmarks/bench_suite.py --baseline       # and the planner as it was
    python benchmarks/bench_suite.py --robot paper --cases lane_change,spiral

For each case it prints the solver's status, iterations, build and solve time,
tracking RMS, peak torque, peak shell spin |w2z| and the certificate (with the
criteria that failed), then the median and the worst of each column.

The second robot is ``problems/robot_compact.yaml`` (alpha 35.26 deg, psi0 30 deg,
L1 0.1 m): its pendulum is shorter, so it gets a tilt limit of 30 deg and only the
cases whose reference stays within 1.0 m/s^2 (the paper's robot takes them all, up
to 1.5 m/s^2).

``--baseline`` also solves each case as the planner did before headings were
defined everywhere: the shell's Euler heading q4 held at 0 (``heading.kind:
shell_q4``) and a kinematic guess (platform upright, zero torque), with
``max_iter`` 300. Both columns come from the same run on the same machine, so
their ratio is what to read, not the absolute times.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
from pathlib import Path

import numpy as np

from sphere_ocp.model.params import RobotParams, load_robot
from sphere_ocp.ocp import solve
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.reference import Heading
from sphere_ocp.ocp.problem.sections import Guess
from sphere_ocp.ocp.solving.sampling import tracking_errors
from sphere_ocp.state import W2Z

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "problems" / "suite"
ROBOTS = {
    "paper": (ROOT / "problems" / "robot_paper.yaml", None, 1.5),
    "compact": (ROOT / "problems" / "robot_compact.yaml", 30.0, 1.0),
}
"""Robot file, tilt limit [deg] and the largest reference acceleration [m/s^2] it takes."""


def peak_reference_acceleration(problem) -> float:
    """Largest |acceleration| of the reference over the horizon [m/s^2]."""
    t = np.linspace(0.0, problem.horizon.duration, 2001)
    return float(np.max(np.hypot(*problem.reference.acceleration(t)[:, :2].T)))


def run_case(path: Path, robot: RobotParams, tilt: float | None, baseline: bool) -> dict:
    pb = load_problem(path, robot=robot)
    if tilt is not None:
        pb = pb.replace(limits=dataclasses.replace(pb.limits, tilt_max_deg=tilt))
    pb = pb.replace(solver=dataclasses.replace(pb.solver, max_iter=300))
    if baseline:
        pb = pb.replace(heading=Heading(kind="shell_q4"), guess=Guess(kind="kinematic"))
    r = solve(pb, verbose=False)
    rms, _ = tracking_errors(r, pb)
    cert = r.certificate
    return {
        "case": path.stem,
        "status": r.status,
        "iterations": r.iterations,
        "t_build_s": r.t_build_s,
        "t_solve_s": r.t_solve_s,
        "tracking_rms_m": rms,
        "peak_tau_Nm": float(np.max(np.abs(r.U))),
        "peak_spin_rad_s": float(np.max(np.abs(r.X[:, W2Z]))),
        "certified": bool(cert is not None and cert.passed),
        "failed_criteria": [] if cert is None else list(cert.failed),
        "success": bool(r.success),
    }


def table(rows: list[dict], title: str) -> str:
    head = (f"{'case':24s} {'status':28s} {'it':>4s} {'build':>6s} {'solve':>6s} "
            f"{'rms [m]':>9s} {'tau':>6s} {'spin':>8s}  certificate")  # fmt: skip
    lines = [title, head, "-" * len(head)]
    for r in rows:
        cert = "passed" if r["certified"] else "FAILED " + ",".join(r["failed_criteria"])
        lines.append(
            f"{r['case']:24s} {r['status'][:28]:28s} {r['iterations']:4d} {r['t_build_s']:6.2f} "
            f"{r['t_solve_s']:6.2f} {r['tracking_rms_m']:9.2e} {r['peak_tau_Nm']:6.3f} "
            f"{r['peak_spin_rad_s']:8.2e}  {cert}"
        )
    for name, fn in (("median", statistics.median), ("worst", max)):
        v = {k: fn(r[k] for r in rows) for k in ("iterations", "t_build_s", "t_solve_s",
                                                 "tracking_rms_m", "peak_tau_Nm",
                                                 "peak_spin_rad_s")}  # fmt: skip
        lines.append(
            f"{name:24s} {'':28s} {v['iterations']:4.0f} {v['t_build_s']:6.2f} "
            f"{v['t_solve_s']:6.2f} {v['tracking_rms_m']:9.2e} {v['peak_tau_Nm']:6.3f} "
            f"{v['peak_spin_rad_s']:8.2e}"
        )
    ok = sum(r["success"] and r["certified"] for r in rows)
    lines.append(f"{ok} of {len(rows)} succeed and certify")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=(*ROBOTS, "both"), default="both")
    ap.add_argument("--cases", help="comma-separated case names (default: all)")
    ap.add_argument("--baseline", action="store_true", help="also run the former planner")
    ap.add_argument("--json", metavar="FILE", help="write every row to this file")
    args = ap.parse_args(argv)
    files = sorted(SUITE.glob("*.yaml"))
    if args.cases:
        wanted = set(args.cases.split(","))
        files = [f for f in files if f.stem in wanted]
    robots = list(ROBOTS) if args.robot == "both" else [args.robot]
    out: dict[str, list[dict]] = {}
    for name in robots:
        rfile, tilt, acc_max = ROBOTS[name]
        robot = load_robot(rfile)
        cases = []
        for f in files:
            acc = peak_reference_acceleration(load_problem(f, robot=robot))
            if acc > acc_max + 1e-9:
                print(f"[{name}] {f.stem}: skipped (reference reaches {acc:.2f} m/s^2 "
                      f"> {acc_max} m/s^2 for this robot)", file=sys.stderr)  # fmt: skip
                continue
            cases.append(f)
        for label, base in (("today", False), ("baseline", True)):
            if base and not args.baseline:
                continue
            rows = []
            for f in cases:
                rows.append(run_case(f, robot, tilt, base))
                print(f"[{name}/{label}] {f.stem}: {rows[-1]['status']}, "
                      f"{rows[-1]['iterations']} it", file=sys.stderr, flush=True)  # fmt: skip
            out[f"{name}/{label}"] = rows
            print(table(rows, f"\n== robot {name}, {label} planner"
                              f"{'' if tilt is None else f', tilt <= {tilt:g} deg'}"))  # fmt: skip
    if args.baseline:
        for name in robots:
            a, b = out.get(f"{name}/today"), out.get(f"{name}/baseline")
            if a and b:
                ra = statistics.median(r["t_solve_s"] for r in b) / max(
                    statistics.median(r["t_solve_s"] for r in a), 1e-9)  # fmt: skip
                print(f"robot {name}: median solve, baseline / today = {ra:.1f}x")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
