"""``sphere-ocp export-c --out DIR``: a standalone C99 library of the model."""

from __future__ import annotations

import argparse

from sphere_ocp.cli.common import (
    EXIT_OK,
    add_no_compile_option,
    add_out_option,
    add_robot_option,
    load_robot,
)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``export-c`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser("export-c", help="standalone C99 library of the model")
    add_out_option(p)
    add_robot_option(p)
    p.add_argument(
        "--with-params",
        action="store_true",
        help="every function takes p_robot (18) as its last input instead of built-in numbers",
    )
    add_no_compile_option(p, "write the sources only")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Write the sources, header, build files and example; build them unless --no-compile.

    The export is written whole (:func:`~sphere_ocp.outputs.staging.staged_output`); a
    build that fails still leaves the sources in ``--out``, marked failed in ``run.json``."""
    from sphere_ocp.export_c import build_export, export_c
    from sphere_ocp.model import SphereRobot
    from sphere_ocp.outputs.staging import staged_output

    params = load_robot(args.robot)
    with staged_output(args.out, "export-c", force=args.force) as stage:
        result = export_c(
            stage.path,
            SphereRobot(params),
            with_params=args.with_params,
            robot_source=args.robot or "paper",
        )
        built = None if args.no_compile else build_export(stage.path, shown_as=args.out)
    print(f"wrote {len(result.files)} files to {args.out}")
    if built is None:
        print("not compiled (--no-compile): build with 'make' or CMake in that directory")
        return EXIT_OK
    made = [p.name for p in (built.static_lib, built.shared_lib, built.example) if p]
    print(f"built with {built.compiler} {' '.join(built.cflags)} in "
          f"{built.compile_time_s:.1f} s: {', '.join(made)}")  # fmt: skip
    return EXIT_OK
