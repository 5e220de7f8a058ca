"""Command-line interface: ``sphere-ocp COMMAND ...``.

Thin by design: it parses arguments, reads YAML through :mod:`sphere_ocp.config`,
calls the library and sets the exit status:

* 0: success;
* 1: the computation failed (a singular motion, a failed solve); whatever was
  computed is still written, marked as failed;
* 2: bad input (a file, a key, a value), with one message naming them.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from sphere_ocp.errors import ConfigError, SphereOcpError

log = logging.getLogger("sphere_ocp")


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):  # exit 2 with one line, as for every bad input
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _load_robot(path: str | None):
    from sphere_ocp.model import RobotParams

    if path is None:
        return RobotParams.paper()
    return RobotParams.from_yaml(path)


def _positive_float(text: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (val > 0 and math.isfinite(val)):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text!r}")
    return val


def _duration(text: str) -> float:
    """A run length [s]: positive, finite, a whole number of 100 Hz samples."""
    val = _positive_float(text)
    if abs(val * 100 - round(val * 100)) > 1e-6 or round(val * 100) < 1:
        raise argparse.ArgumentTypeError(
            f"expected a multiple of 0.01 s (the CSV's 100 Hz samples), got {text!r}"
        )
    return val


def cmd_paper(args: argparse.Namespace) -> int:
    """The paper's section 4: inverse dynamics along the S-curve."""
    from sphere_ocp.model import SphereRobot
    from sphere_ocp.outputs.paper import write_paper_outputs
    from sphere_ocp.sim import run_paper

    params = _load_robot(args.robot)
    robot = SphereRobot(params)
    extra = {"robot": params.to_dict(), "robot_file": args.robot or "paper (built in)"}
    try:
        run = run_paper(robot, duration=args.duration, compile=not args.no_compile)
    except SphereOcpError as exc:
        partial = getattr(exc, "partial", None)
        if partial is not None and len(partial.t) > 1:
            extra.update({"error": str(exc)})
            paths = write_paper_outputs(partial, args.out, extra=extra)
            summary = paths["summary"]
            _mark_failed(summary, str(exc))
        raise
    paths = write_paper_outputs(run, args.out, extra=extra)
    s = run.energy_residual
    print(
        f"paper S-curve, {run.t[-1]:g} s: max |tau| = "
        f"{', '.join(f'{v:.4f}' for v in abs(run.tau).max(axis=0))} N m, "
        f"max |power| = {', '.join(f'{v:.4f}' for v in abs(run.power).max(axis=0))} W, "
        f"energy residual {abs(s).max():.2e} J ({run.wall_time_s:.2f} s)"
    )
    print(f"wrote {len(paths)} files to {args.out}")
    return 0


def cmd_export_c(args: argparse.Namespace) -> int:
    """Standalone C99 library of the model (sources, header, build files, example)."""
    from sphere_ocp.export_c import build_export, export_c
    from sphere_ocp.model import SphereRobot

    params = _load_robot(args.robot)
    result = export_c(
        args.out,
        SphereRobot(params),
        with_params=args.with_params,
        robot_source=args.robot or "paper",
    )
    print(f"wrote {len(result.files)} files to {args.out}")
    if args.no_compile:
        print("not compiled (--no-compile): build with 'make' or CMake in that directory")
        return 0
    built = build_export(args.out)
    made = [p.name for p in (built.static_lib, built.shared_lib, built.example) if p]
    print(f"built with {built.compiler} {' '.join(built.cflags)} in "
          f"{built.compile_time_s:.1f} s: {', '.join(made)}")  # fmt: skip
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    """Plan a trajectory: ``solve PROBLEM.yaml --out DIR``."""
    import dataclasses

    from sphere_ocp.ocp.problem_yaml import load_problem
    from sphere_ocp.ocp.solver import solve
    from sphere_ocp.outputs.solve import write_solve_outputs

    robot = None if args.robot is None else _load_robot(args.robot)
    problem = load_problem(args.problem, robot=robot)
    names = ("N", "degree", "scheme")
    changes = {k: getattr(args, k) for k in names if getattr(args, k) is not None}
    if changes:
        try:
            problem = problem.with_discretisation(**changes)
        except ConfigError as exc:
            raise ConfigError(exc.reason, key=f"--{exc.key}") from None
    sopt = {}
    if args.no_compile:
        sopt["compile"] = False
    if args.linear_solver:
        sopt["linear_solver"] = args.linear_solver
    if args.nlp_solver:
        sopt["nlp_solver"] = args.nlp_solver
    if sopt:
        try:
            problem = problem.replace(solver=dataclasses.replace(problem.solver, **sopt))
        except ConfigError as exc:
            raise ConfigError(exc.reason, file=args.problem, key=exc.key) from None
    result = solve(problem, verbose=not args.quiet)
    src = Path(args.problem).resolve()
    paths = write_solve_outputs(result, problem, args.out, extra={"problem_file": str(src)})
    # the result directory carries its problem file (and the command line's changes to
    # it), so it stands on its own
    overrides = [f"--{k} {getattr(args, k)}" for k in ("N", "degree", "scheme", "robot")
                 if getattr(args, k, None) is not None]  # fmt: skip
    note = f"# solved with: {' '.join(overrides)}\n" if overrides else ""
    (Path(args.out) / "problem.yaml").write_text(note + src.read_text(encoding="utf-8"))
    if not args.no_report:
        from sphere_ocp.outputs.report import write_report

        paths["report"] = write_report(args.out, args.out)
    if not result.success:
        print(
            f"sphere-ocp: failed: IPOPT returned {result.status} after {result.iterations} "
            f"iterations; the last iterate is written to {args.out}",
            file=sys.stderr,
        )
        return 1
    cert = result.certificate
    print(
        f"{problem.name}: {result.status}, {result.iterations} iterations, objective "
        f"{result.objective:.6g}, t_f = {result.final_time:.4g} s (build {result.t_build_s:.2f} s, "
        f"solve {result.t_solve_s:.2f} s); certificate "
        f"{'passed' if cert.passed else 'NOT passed'}: xy {cert.max_dev_xy_m:.2e} m, "
        f"q4 {cert.max_dev_q4_rad:.2e} rad, platform {cert.max_dev_platform_rad:.2e} rad, "
        f"residual {cert.max_midpoint_residual:.2e}"
    )
    if not cert.passed:
        print("sphere-ocp: warning: the certificate did not pass; refine the mesh "
              "(--N) and see solve_info.json", file=sys.stderr)  # fmt: skip
    print(f"wrote {len(paths)} files to {args.out}")
    return 0


def _mark_failed(summary_path: Path, status: str) -> None:
    import json

    data = json.loads(Path(summary_path).read_text())
    data["success"] = False
    data["status"] = status
    Path(summary_path).write_text(json.dumps(data, indent=2) + "\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="sphere-ocp",
        description="Dynamics, planning and motor sizing for a spherical robot "
        "driven by three omnidirectional wheels.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)

    p = sub.add_parser("paper", help="the paper's section 4: inverse dynamics of the S-curve")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--robot", metavar="FILE", help="robot YAML file (default: the paper's)")
    p.add_argument("--duration", type=_duration, default=10.0, help="length of the run [s] (10)")
    p.add_argument("--no-compile", action="store_true", help="use CasADi's virtual machine")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("export-c", help="standalone C99 library of the model")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--robot", metavar="FILE", help="robot YAML file (default: the paper's)")
    p.add_argument(
        "--with-params",
        action="store_true",
        help="every function takes p_robot (18) as its last input instead of built-in numbers",
    )
    p.add_argument("--no-compile", action="store_true", help="write the sources only")
    p.set_defaults(func=cmd_export_c)

    from sphere_ocp.outputs import animate as animate_cmd
    from sphere_ocp.outputs import report as report_cmd
    from sphere_ocp.outputs import size as size_cmd
    from sphere_ocp.outputs import sweep as sweep_cmd

    size_cmd.add_parser(sub)
    sweep_cmd.add_parser(sub)
    animate_cmd.add_parser(sub)
    report_cmd.add_parser(sub)

    p = sub.add_parser("solve", help="plan a trajectory (direct collocation, IPOPT)")
    p.add_argument("problem", metavar="PROBLEM.yaml", help="problem file (see problems/)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--robot", metavar="FILE", help="robot YAML file (overrides the problem's)")
    p.add_argument("--N", type=int, help="number of mesh intervals")
    p.add_argument("--degree", type=int, help="Radau polynomial degree (1..5)")
    p.add_argument("--scheme", choices=("radau", "trapezoidal", "hermite-simpson"))
    p.add_argument("--linear-solver", choices=("mumps", "spral"), help="IPOPT's linear solver")
    p.add_argument(
        "--nlp-solver", choices=("ipopt", "fatrop"), help="NLP solver (fatrop: fixed horizon)"
    )
    p.add_argument("--no-compile", action="store_true", help="use CasADi's virtual machine")
    p.add_argument("--quiet", action="store_true", help="hide IPOPT's iteration log")
    p.add_argument(
        "--no-report", action="store_true", help="do not write report.html and summary.png"
    )
    p.set_defaults(func=cmd_solve)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sphere-ocp`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * args.verbose
    logging.basicConfig(
        level=max(level, logging.DEBUG), format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"sphere-ocp: error: {exc}", file=sys.stderr)
        return 2
    except SphereOcpError as exc:
        print(f"sphere-ocp: failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
