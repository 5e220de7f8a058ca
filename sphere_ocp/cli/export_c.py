"""``sphere-ocp export-c --out DIR``: a standalone C99 library of the model; with
``--tracker RESULT``, the TVLQR tracker of that plan beside it."""

from __future__ import annotations

import argparse
import sys
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

from sphere_ocp.cli.common import (
    EXIT_OK,
    add_no_compile_option,
    add_out_option,
    add_robot_option,
    load_robot,
)
from sphere_ocp.errors import ConfigError

if TYPE_CHECKING:
    from sphere_ocp.control import Plan


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``export-c`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser("export-c", help="standalone C99 library of the model")
    add_out_option(p)
    add_robot_option(p, "robot YAML file (default: the paper's; with --tracker, the plan's, "
                        "and a --robot that differs from it is refused)")  # fmt: skip
    p.add_argument(
        "--with-params",
        action="store_true",
        help="every function takes p_robot (18) as its last input instead of built-in numbers",
    )
    p.add_argument(
        "--tracker",
        metavar="RESULT",
        help="also write the TVLQR tracker of the plan in RESULT (a 'solve' output) as C: "
        "sphere_tracker.c, sphere_tracker.h (sphere_tracker_step) and example_tracker.c; "
        "the model exported is then the plan's robot",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help="with --tracker: the scenario file whose rate_hz is the tracker's control rate "
        "(default 100 Hz)",
    )
    add_no_compile_option(
        p, "write the sources only (a tracker's linearisation then runs in CasADi's virtual "
        "machine)"
    )  # fmt: skip
    p.set_defaults(func=run)
    return p


def load_plan(result: str) -> Plan:
    """The plan of a ``solve`` RESULT directory, for ``--tracker``.

    Raises
    ------
    ConfigError
        Naming RESULT (or its file) if it is not a readable ``solve`` result or its plan
        did not converge.
    """
    from sphere_ocp.api import Result
    from sphere_ocp.control import Plan
    from sphere_ocp.schema import SOLUTION_NPZ

    path = Path(result)
    if not path.is_dir():
        raise ConfigError("expected the output directory of 'solve'", file=result,
                          key="--tracker")  # fmt: skip
    try:
        loaded = Result.load(path)
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"cannot read the plan: {exc}", file=str(path / SOLUTION_NPZ),
                          key="--tracker") from None  # fmt: skip
    if not loaded.success:
        raise ConfigError(f"the plan did not converge ({loaded.status}); solve it again "
                          "before tracking it", file=result, key="--tracker")  # fmt: skip
    return Plan(loaded.problem, loaded.raw)


def run(args: argparse.Namespace) -> int:
    """Write the sources, header, build files and example; build them unless --no-compile.

    With ``--tracker RESULT`` the model is the plan's robot (its motor's rotors too,
    when the problem models them and the numbers are built in) and the plan's TVLQR
    tracker is written beside it, at ``--scenario``'s rate.

    The export is written whole (:func:`~sphere_ocp.outputs.staging.staged_output`); a
    build that fails still leaves the sources in ``--out``, marked failed in ``run.json``."""
    from sphere_ocp.export_c import build_export, export_c
    from sphere_ocp.model import SphereRobot
    from sphere_ocp.outputs.staging import staged_output

    plan = None
    rate_hz = 100.0
    if args.tracker is not None:
        source, out = Path(args.tracker).resolve(), Path(args.out).resolve()
        if out == source or out in source.parents:
            raise ConfigError(f"would replace {args.tracker}, which it reads; choose another "
                              "directory", file=args.out, key="--out")  # fmt: skip
        plan = load_plan(args.tracker)
        if args.robot is not None and load_robot(args.robot) != plan.robot_params:
            raise ConfigError("differs from the robot of the plan in "
                              f"{args.tracker}; leave --robot out with --tracker (the plan "
                              "gives the robot)", file=args.robot, key="--robot")  # fmt: skip
        if args.scenario is not None:
            from sphere_ocp.control import load_scenario

            rate_hz = load_scenario(args.scenario).rate_hz
        robot = plan.robot()
        robot_source = str(Path(args.tracker) / "problem.yaml")
        if args.with_params and robot.drive is not None:
            print("note: with --with-params the exported model takes p_robot only; the "
                  "plan's motor rotors are not in it", file=sys.stderr)  # fmt: skip
    else:
        if args.scenario is not None:
            raise ConfigError("sets the tracker's rate: give it with --tracker RESULT",
                              key="--scenario")  # fmt: skip
        robot = SphereRobot(load_robot(args.robot))
        robot_source = args.robot or "paper"
    with staged_output(args.out, "export-c", force=args.force) as stage:
        tracker = None
        if plan is not None:
            from sphere_ocp.control import TVLQR
            from sphere_ocp.export_c import TrackerTables

            tvlqr = TVLQR(plan, rate_hz=rate_hz, compile=not args.no_compile)
            tracker = TrackerTables.from_tvlqr(tvlqr, source=args.tracker,
                                               scenario=args.scenario)  # fmt: skip
        result = export_c(
            stage.path,
            robot,
            with_params=args.with_params,
            robot_source=robot_source,
            tracker=tracker,
        )
        built = (
            None
            if args.no_compile
            else build_export(stage.path, shown_as=args.out, tracker=tracker is not None)
        )
    print(f"wrote {len(result.files)} files to {args.out}")
    if tracker is not None:
        print(f"tracker of {args.tracker}: {tracker.n_samples} samples at "
              f"{tracker.rate_hz:g} Hz, {tracker.n_intervals} mesh intervals")  # fmt: skip
    if built is None:
        print("not compiled (--no-compile): build with 'make' or CMake in that directory")
        return EXIT_OK
    made = [p.name for p in (built.static_lib, built.shared_lib, built.example,
                             built.tracker_example) if p]  # fmt: skip
    print(f"built with {built.compiler} {' '.join(built.cflags)} in "
          f"{built.compile_time_s:.1f} s: {', '.join(made)}")  # fmt: skip
    return EXIT_OK
