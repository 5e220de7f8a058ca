"""``sphere-ocp size RESULT --motors CATALOG --out DIR``: which motor x gear ratio can drive
the wheels through a maneuver.

RESULT may be a ``track`` result (closed-loop runs of a plan): the requirement is then
the ``--percentile`` (default 95) of the runs that did not diverge, judged as
:func:`~sphere_ocp.analysis.sizing.size_ensemble` says, beside the plan's own."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sphere_ocp.cli.common import EXIT_OK, add_out_option
from sphere_ocp.errors import ConfigError
from sphere_ocp.state import WHEELS


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``size`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "size",
        help="motor sizing: which motor x gear ratio can drive the wheels through a maneuver",
        description="Judge every motor x gear ratio of a catalog against a maneuver: "
        "torque-speed envelope, RMS torque, shaft speed. RESULT is the output "
        "directory of `paper`, `solve` or `inverse`, or a CSV/NPZ file; or of `track`, "
        "whose closed-loop runs set the requirement at a percentile.",
    )
    p.add_argument("result", metavar="RESULT", help="RESULT directory, or a CSV or NPZ file")
    p.add_argument("--motors", required=True, metavar="FILE", help="motor catalog YAML file")
    add_out_option(p)
    p.add_argument(
        "--wheels",
        default=",".join(map(str, WHEELS)),
        help="wheels to size, comma separated (7,8,9)",
    )
    p.add_argument(
        "--percentile",
        type=float,
        default=None,
        metavar="P",
        help="of a track RESULT: a row is feasible when at least P%% of the runs that did "
        "not diverge fit (nearest rank; 0 < P <= 100, default 95)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Handler of ``sphere-ocp size``: returns 0 (also when nothing is feasible).

    The verdicts are written whole (:func:`~sphere_ocp.outputs.staging.staged_output`),
    like a result: ``--out`` is checked before any work and replaced at the end.

    Raises
    ------
    ConfigError
        On a bad RESULT, catalog, wheel list, ``--percentile`` (outside (0, 100], or
        given for a RESULT that is not a track result) or ``--out`` (also one that would
        replace RESULT), a RESULT whose CSV is cut short, or a track result whose runs
        are missing or all diverged.
    """
    from sphere_ocp.analysis.requirements import (
        load_track_ensemble,
        load_trajectory,
        parse_wheels,
        result_status,
    )
    from sphere_ocp.analysis.sizing import check_percentile, size_ensemble, size_motors
    from sphere_ocp.model.catalog import load_catalog
    from sphere_ocp.outputs.size import format_table, write_size_outputs
    from sphere_ocp.outputs.staging import check_output_dir, staged_output
    from sphere_ocp.results import check_result_dir, is_track_result

    percentile = None if args.percentile is None else check_percentile(args.percentile)
    wheels = parse_wheels(args.wheels)
    catalog = load_catalog(args.motors)
    source, out = Path(args.result), Path(args.out)
    check_output_dir(out, force=args.force)
    if out.resolve() == source.resolve() or out.resolve() in source.resolve().parents:
        raise ConfigError(f"would replace {source}, which it reads; choose another directory",
                          file=str(out), key="--out")  # fmt: skip
    track = is_track_result(source)
    if track:
        ens = load_track_ensemble(source, wheels)
        result = size_ensemble(ens, catalog, 95.0 if percentile is None else percentile)
        traj = result.trajectory
    else:
        if percentile is not None:
            raise ConfigError("--percentile applies to a track result only",
                              file=str(source), key="--percentile")  # fmt: skip
        if source.is_dir():
            check_result_dir(source)
        traj = load_trajectory(source, wheels)
        result = size_motors(traj, catalog)
    extra: dict[str, Any] = {}
    if source.is_dir():
        status = result_status(source)
        if status is not None:
            extra["source_status"] = status
    with staged_output(out, "size", force=args.force) as stage:
        written = write_size_outputs(
            result, stage.path, extra=extra, figures=not getattr(args, "no_figures", False)
        )
    paths = {k: out / p.name for k, p in written.items()}
    what = f"the closed-loop runs of {source}" if track else traj.source
    print(
        f"motor sizing of {what} ({traj.duration:g} s, wheels "
        f"{','.join(map(str, traj.wheels))}) against {catalog.source}:"
    )
    print(format_table(result))
    print(f"wrote {len(paths)} files to {args.out}")
    return EXIT_OK
