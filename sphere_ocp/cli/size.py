"""``sphere-ocp size RESULT --motors CATALOG --out DIR``: which motor x gear ratio can drive
the wheels through a maneuver."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sphere_ocp.cli.common import EXIT_OK
from sphere_ocp.state import WHEELS


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``size`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "size",
        help="motor sizing: which motor x gear ratio can drive the wheels through a maneuver",
        description="Judge every motor x gear ratio of a catalog against a maneuver: "
        "torque-speed envelope, RMS torque, shaft speed. RESULT is the output "
        "directory of `paper`, `solve` or `inverse`, or a CSV/NPZ file.",
    )
    p.add_argument("result", metavar="RESULT", help="RESULT directory, or a CSV or NPZ file")
    p.add_argument("--motors", required=True, metavar="FILE", help="motor catalog YAML file")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--wheels",
        default=",".join(map(str, WHEELS)),
        help="wheels to size, comma separated (7,8,9)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Handler of ``sphere-ocp size``: returns 0 (also when nothing is feasible).

    Raises
    ------
    ConfigError
        On a bad RESULT, catalog or wheel list.
    """
    from sphere_ocp.analysis.requirements import load_trajectory, parse_wheels, result_status
    from sphere_ocp.analysis.sizing import size_motors
    from sphere_ocp.model.catalog import load_catalog
    from sphere_ocp.outputs.size import format_table, write_size_outputs

    wheels = parse_wheels(args.wheels)
    catalog = load_catalog(args.motors)
    traj = load_trajectory(args.result, wheels)
    result = size_motors(traj, catalog)
    extra: dict[str, Any] = {}
    if Path(args.result).is_dir():
        status = result_status(args.result)
        if status is not None:
            extra["source_status"] = status
    paths = write_size_outputs(
        result, args.out, extra=extra, figures=not getattr(args, "no_figures", False)
    )
    print(
        f"motor sizing of {traj.source} ({traj.duration:g} s, wheels "
        f"{','.join(map(str, traj.wheels))}) against {catalog.source}:"
    )
    print(format_table(result))
    print(f"wrote {len(paths)} files to {args.out}")
    return EXIT_OK
