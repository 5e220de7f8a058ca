"""``sphere-ocp paper --out DIR``: the paper's section 4, inverse dynamics along the S-curve."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sphere_ocp.cli.common import (
    EXIT_OK,
    add_no_compile_option,
    add_robot_option,
    duration,
    load_robot,
)
from sphere_ocp.errors import SphereOcpError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``paper`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser("paper", help="the paper's section 4: inverse dynamics of the S-curve")
    p.add_argument("--out", required=True, help="output directory")
    add_robot_option(p)
    p.add_argument("--duration", type=duration, default=10.0, help="length of the run [s] (10)")
    add_no_compile_option(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the S-curve and write its files; a singular run writes what it has, marked failed."""
    from sphere_ocp.model import SphereRobot
    from sphere_ocp.outputs.paper import write_paper_outputs
    from sphere_ocp.sim import run_paper

    params = load_robot(args.robot)
    robot = SphereRobot(params)
    extra = {"robot": params.to_dict(), "robot_file": args.robot or "paper (built in)"}
    try:
        result = run_paper(robot, duration=args.duration, compile=not args.no_compile)
    except SphereOcpError as exc:
        partial = getattr(exc, "partial", None)
        if partial is not None and len(partial.t) > 1:
            extra.update({"error": str(exc)})
            paths = write_paper_outputs(partial, args.out, extra=extra)
            _mark_failed(paths["summary"], str(exc))
        raise
    paths = write_paper_outputs(result, args.out, extra=extra)
    s = result.energy_residual
    print(
        f"paper S-curve, {result.t[-1]:g} s: max |tau| = "
        f"{', '.join(f'{v:.4f}' for v in abs(result.tau).max(axis=0))} N m, "
        f"max |power| = {', '.join(f'{v:.4f}' for v in abs(result.power).max(axis=0))} W, "
        f"energy residual {abs(s).max():.2e} J ({result.wall_time_s:.2f} s)"
    )
    print(f"wrote {len(paths)} files to {args.out}")
    return EXIT_OK


def _mark_failed(summary_path: Path, status: str) -> None:
    data = json.loads(Path(summary_path).read_text())
    data["success"] = False
    data["status"] = status
    Path(summary_path).write_text(json.dumps(data, indent=2) + "\n")
