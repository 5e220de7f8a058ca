"""``sphere-ocp solve PROBLEM.yaml --out DIR``: plan a trajectory (direct collocation, IPOPT)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from sphere_ocp.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    add_no_compile_option,
    add_out_option,
    add_robot_option,
)
from sphere_ocp.errors import ConfigError

#: The options that change the problem file's discretisation.
_DISCRETISATION = ("N", "degree", "scheme", "tolerance")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``solve`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser("solve", help="plan a trajectory (direct collocation, IPOPT)")
    p.add_argument("problem", metavar="PROBLEM.yaml", help="problem file (see problems/)")
    add_out_option(p)
    add_robot_option(p, "robot YAML file (overrides the problem's)")
    p.add_argument("--N", type=int, help="number of mesh intervals")
    p.add_argument("--degree", type=int, help="Radau polynomial degree (1..5)")
    p.add_argument("--scheme", choices=("radau", "trapezoidal", "hermite-simpson"))
    p.add_argument(
        "--tolerance", type=float,
        help="refine the mesh until its error estimate is at most this [m, rad] "
        "(discretisation.tolerance)",
    )  # fmt: skip
    p.add_argument(
        "--no-refine", action="store_true",
        help="keep the mesh of a plan that fails its certificate, instead of refining it "
        "(discretisation.refine: false)",
    )  # fmt: skip
    p.add_argument("--linear-solver", choices=("mumps", "spral"), help="IPOPT's linear solver")
    add_no_compile_option(p)
    p.add_argument("--quiet", action="store_true",
                   help="hide IPOPT's iteration log and the compile progress")  # fmt: skip
    p.add_argument(
        "--no-report", action="store_true", help="do not write report.html and summary.png"
    )
    p.set_defaults(func=run)
    return p


def _problem(args: argparse.Namespace):
    """The problem file with the command line's changes."""
    from sphere_ocp.cli.common import load_robot
    from sphere_ocp.ocp.problem.ocp_problem import load_problem

    robot = None if args.robot is None else load_robot(args.robot)
    problem = load_problem(args.problem, robot=robot)
    changes = {k: getattr(args, k) for k in _DISCRETISATION if getattr(args, k) is not None}
    if args.no_refine:
        changes["refine"] = False
    if changes:
        try:
            problem = problem.with_discretisation(**changes)
        except ConfigError as exc:
            raise ConfigError(exc.reason, key=f"--{exc.key}") from None
    sopt: dict[str, Any] = {}
    if args.no_compile:
        sopt["compile"] = False
    if args.linear_solver:
        sopt["linear_solver"] = args.linear_solver
    if sopt:
        try:
            problem = problem.replace(solver=dataclasses.replace(problem.solver, **sopt))
        except ConfigError as exc:
            raise ConfigError(exc.reason, file=args.problem, key=exc.key) from None
    return problem


def run(args: argparse.Namespace) -> int:
    """Solve, write every file (also of a failed solve), then report; exit 1 on a failure.

    The output directory is checked before the solve and written whole at the end
    (:func:`~sphere_ocp.outputs.staging.staged_output`)."""
    from sphere_ocp.ocp.solving.solver import solve
    from sphere_ocp.ocp.transcriptions.heading import heading_chart_error
    from sphere_ocp.outputs.solve import write_problem_file, write_solve_outputs
    from sphere_ocp.outputs.staging import staged_output

    problem = _problem(args)
    src = Path(args.problem).resolve()
    overrides = [f"--{k.replace('_', '-')} {getattr(args, k)}"
                 for k in (*_DISCRETISATION, "robot", "linear_solver")
                 if getattr(args, k, None) is not None]  # fmt: skip
    if args.no_refine:
        overrides.append("--no-refine")
    if args.no_compile:
        overrides.append("--no-compile")
    with staged_output(args.out, "solve", force=args.force) as stage:
        result = solve(problem, verbose=not args.quiet)
        out = stage.path
        paths = write_solve_outputs(result, problem, out, extra={"problem_file": str(src)})
        paths["problem"] = write_problem_file(out, src, problem, overrides)
        if not args.no_report:
            from sphere_ocp.outputs.report import write_report

            paths["report"] = write_report(out, out, shown_as=Path(args.out))
        chart = heading_chart_error(problem, result.X)
        cert = result.certificate
        if chart:
            stage.error = chart
        elif not result.success:
            stage.error = f"IPOPT returned {result.status} after {result.iterations} iterations"
        elif cert is not None and not cert.passed:
            stage.error = "the plan did not certify"
    if chart:
        print(f"sphere-ocp: failed: {chart}; the plan is written to {args.out}", file=sys.stderr)
        return EXIT_FAILED
    if not result.success:
        print(
            f"sphere-ocp: failed: IPOPT returned {result.status} after {result.iterations} "
            f"iterations; the last iterate is written to {args.out}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    print(
        f"{problem.name}: {result.status}, {result.iterations} iterations, objective "
        f"{result.objective:.6g}, t_f = {result.final_time:.4g} s (build {result.t_build_s:.2f} s, "
        f"solve {result.t_solve_s:.2f} s); certificate {_certificate_text(cert)}"
    )
    mr = result.mesh_refinement
    automatic = bool(mr.get("automatic"))
    if mr:
        why = (
            f" (the first mesh failed {', '.join(mr.get('triggers', []))}; --no-refine keeps it)"
            if automatic else ""
        )  # fmt: skip
        print(
            f"mesh refined in {mr['mesh_rounds']} rounds{why}: N = {mr['final_N']}, degree "
            f"{result.degree}, largest error estimate {mr['max_error_estimate']:.2e} "
            f"(tolerance {mr['tolerance']:.2e})"
        )
    print(f"wrote {len(paths)} files to {args.out}")
    if cert is not None and not cert.passed:
        for line in cert.failure_messages():
            print(f"sphere-ocp: certificate NOT passed: {line}", file=sys.stderr)
        print("sphere-ocp: failed: the plan did not certify; refine the mesh (--N, or "
              f"--tolerance) and see {args.out}/summary.json", file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    # Under the refinement by default only the certificate sets the exit code.
    if mr and not automatic and not mr.get("tolerance_met", True):
        print(f"sphere-ocp: failed: the mesh refinement stopped after {mr['mesh_rounds']} "
              f"rounds without meeting the tolerance {mr['tolerance']:.2e} (raise "
              f"discretisation.max_rounds or N); see {args.out}/summary.json",
              file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    return EXIT_OK


def _certificate_text(cert) -> str:
    """The verdict and every figure (``n/a`` where it decides nothing; a diagnostic is
    marked so)."""
    from sphere_ocp.schema import (
        CERTIFICATE_DIAGNOSTICS,
        CERTIFICATE_FIGURES,
        CERTIFICATE_Q4_MAX_Q5_DEG,
    )

    if cert is None:
        return "not available"
    why_not = {
        "min_clearance_m": "no obstacles",
        "max_dev_q4_rad": f"|q5| > {CERTIFICATE_Q4_MAX_Q5_DEG:g} deg",
    }
    figures = []
    for k in CERTIFICATE_FIGURES:
        v = cert.figure(k)
        if v is None:
            shown = f"n/a ({why_not[k]})" if k in why_not else "n/a"
        else:
            shown = f"{v:.2e}" + (" (diagnostic)" if k in CERTIFICATE_DIAGNOSTICS else "")
        figures.append(f"{k} {shown}")
    return f"{'passed' if cert.passed else 'NOT passed'}: {', '.join(figures)}"
