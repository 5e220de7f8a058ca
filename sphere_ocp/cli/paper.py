"""``sphere-ocp paper --out DIR``: the paper's section 4, inverse dynamics along the S-curve."""

from __future__ import annotations

import argparse

from sphere_ocp.cli.common import (
    EXIT_OK,
    add_no_compile_option,
    add_out_option,
    add_robot_option,
    duration,
    load_robot,
)
from sphere_ocp.errors import SphereOcpError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``paper`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser("paper", help="the paper's section 4: inverse dynamics of the S-curve")
    add_out_option(p)
    add_robot_option(p)
    p.add_argument("--duration", type=duration, default=10.0, help="length of the run [s] (10)")
    add_no_compile_option(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the S-curve and write its files; a singular run writes the rows up to the
    failure, marked failed (``success: false``, the time and the singularity in
    ``status``), and exits 1."""
    from sphere_ocp.model import SphereRobot
    from sphere_ocp.outputs.paper import write_paper_outputs
    from sphere_ocp.outputs.staging import staged_output
    from sphere_ocp.sim import run_paper

    params = load_robot(args.robot)
    robot = SphereRobot(params)
    extra = {"robot": params.to_dict(), "robot_file": args.robot or "paper (built in)"}
    with staged_output(args.out, "paper", force=args.force) as stage:
        try:
            result = run_paper(robot, duration=args.duration, compile=not args.no_compile)
        except SphereOcpError as exc:
            partial = getattr(exc, "partial", None)
            if partial is not None and len(partial.t) > 0:
                write_paper_outputs(partial, stage.path, extra=extra, failure=str(exc))
                raise SphereOcpError(
                    f"{exc}; the rows up to there are written to {args.out}"
                ) from None
            raise
        paths = write_paper_outputs(result, stage.path, extra=extra)
    s = result.energy_residual
    print(
        f"paper S-curve, {result.t[-1]:g} s: max |tau| = "
        f"{', '.join(f'{v:.4f}' for v in abs(result.tau).max(axis=0))} N m, "
        f"max |power| = {', '.join(f'{v:.4f}' for v in abs(result.power).max(axis=0))} W, "
        f"energy residual {abs(s).max():.2e} J ({result.wall_time_s:.2f} s)"
    )
    print(f"wrote {len(paths)} files to {args.out}")
    return EXIT_OK
