"""``sphere-ocp inverse PROBLEM_OR_PATH --out DIR``: what torques would this path take?

The under-actuated inverse dynamics (:mod:`sphere_ocp.sim.inverse`) along a problem's
reference or a path CSV (:mod:`sphere_ocp.ocp.problem.inverse_source` says what is read from
each and which shell spin is held), written as a plan's singularity-free columns.
A run that leaves its domain writes its rows up to there and exits 1.
"""

from __future__ import annotations

import argparse
import sys

from sphere_ocp.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    PROG,
    add_no_compile_option,
    add_out_option,
    add_robot_option,
    duration,
    load_robot,
    positive_float,
)

#: CVODES tolerances of the run (the energy balance closes to about 100 rtol * max T).
RTOL, ATOL = 1e-9, 1e-11
#: The default of ``--tilt-max`` [deg]: past 90 deg the platform's pendulum is above
#: the shell's centre, the robot has tipped over, and the torques are no longer those
#: of a maneuver (a path that does so still exits 1 with its rows written).
TILT_MAX_DEG = 90.0


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``inverse`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "inverse",
        help="inverse dynamics along any path: the torques a problem's reference or a "
        "path CSV takes",
        description="Inverse dynamics along a path. PROBLEM_OR_PATH is a problem YAML (its "
        "reference, robot and horizon; the shell spin w2z held to the heading's reference "
        "under heading 'spin', to 0 under 'platform_yaw' and 'shell_q4') or a path CSV "
        "(t [s], x [m], y [m], optionally w2z [rad/s]; the paper's robot).",
    )
    p.add_argument("source", metavar="PROBLEM_OR_PATH", help="problem YAML or path CSV")
    add_out_option(p)
    add_robot_option(p, "robot YAML file (default: the problem's, or the paper's for a CSV)")
    p.add_argument(
        "--duration", type=duration,
        help="length of the run [s] (default: the problem's horizon or the path's last t)",
    )  # fmt: skip
    p.add_argument(
        "--tilt-max", type=positive_float, metavar="DEG",
        help="stop (exit 1) once the platform tilts further than this from the vertical "
        f"[deg] (default: {TILT_MAX_DEG:g})",
    )  # fmt: skip
    add_no_compile_option(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the inverse and write its files; a run that stops early writes what it has,
    marked failed, and exits 1."""
    from sphere_ocp.ocp.problem.inverse_source import load_inverse_source, run_source
    from sphere_ocp.outputs.staging import staged_output

    robot = None if args.robot is None else load_robot(args.robot)
    source = load_inverse_source(args.source, robot=robot, duration=args.duration)
    tilt_max = TILT_MAX_DEG if args.tilt_max is None else args.tilt_max
    with staged_output(args.out, "inverse", force=args.force) as stage:
        result = run_source(source, tilt_limit_deg=tilt_max, rtol=RTOL, atol=ATOL,
                            compile=not args.no_compile)  # fmt: skip
        paths = _write(args, source, result, tilt_max, stage.path)
        if not result.success:
            stage.error = result.error
    tau = abs(result.tau).max(axis=0)
    power = abs(result.power).max(axis=0)
    print(
        f"inverse along {source.file}, {result.t[-1]:g} of {source.duration:g} s: max |tau| = "
        f"{', '.join(f'{v:.4f}' for v in tau)} N m, max |power| = "
        f"{', '.join(f'{v:.4f}' for v in power)} W, max tilt {result.max_tilt_deg:.2f} deg, "
        f"energy residual {abs(result.energy_residual).max():.2e} J ({result.wall_time_s:.2f} s)"
    )
    print(f"wrote {len(paths)} files to {args.out}")
    lim = source.tilt_limit_deg
    if lim is not None and result.max_tilt_deg > lim:
        print(f"{PROG}: warning: the path tilts the platform {result.max_tilt_deg:.1f} deg, past "
              f"the problem's limits.tilt_max_deg of {lim:g} deg", file=sys.stderr)  # fmt: skip
    if not result.success:
        print(f"{PROG}: failed: {result.error}; the rows up to there are written to {args.out}",
              file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    return EXIT_OK


def _write(args: argparse.Namespace, source, result, tilt_max: float, out) -> dict:
    """The run's files in ``out``, with its settings in the summary."""
    from pathlib import Path

    from sphere_ocp.outputs.inverse import write_inverse_outputs

    params = source.robot.params
    extra = {
        "requested_duration_s": source.duration,
        "tilt_limit_deg": tilt_max,
        "problem_tilt_limit_deg": source.tilt_limit_deg,
        "cvodes_rtol": RTOL,
        "cvodes_atol": ATOL,
        "source": source.describe(),
        "robot": params.to_dict(),
        "robot_file": args.robot or ("the problem's" if source.kind == "problem" else
                                     "paper (built in)"),
    }  # fmt: skip
    return write_inverse_outputs(result, out, extra=extra, title=Path(source.file).name)
