"""``sphere-ocp sweep SWEEP.yaml --out DIR [--workers N] [--scheduler ADDRESS]``.

Runs the sweep (:func:`sphere_ocp.sweep.run_sweep`), which writes ``results.csv``
(one row per point, appended as points finish) and ``sweep.json`` (with the robot and
the settings the points' keys cover); then
:mod:`sphere_ocp.outputs.sweep` writes ``results.json`` and ``requirements.png``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any

from sphere_ocp.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    ProgressLine,
    add_no_compile_option,
    add_robot_option,
)
from sphere_ocp.errors import ConfigError

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``sweep`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "sweep", help="a grid of plans over maneuver and robot parameters, with motor verdicts"
    )
    p.add_argument("sweep", metavar="SWEEP.yaml", help="sweep file (see problems/)")
    p.add_argument(
        "--out",
        required=True,
        help="output directory (a rerun with the same settings resumes it; one with other "
        "settings is refused, naming the setting)",
    )
    p.add_argument("--workers", type=int, default=1, help="local worker processes (1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786")
    add_robot_option(p, "robot YAML file replacing the problem's")
    add_no_compile_option(p)
    p.set_defaults(func=run)
    return p


def _warm_cache(spec: Any, payload: Any, out: Path) -> float:
    """Solve the first point once here, so that everything a point compiles (the NLP's
    functions, the guess's and the certificate's ODEs) is in the cache before any
    worker starts: no worker then compiles. Skipped when resuming (the first run
    warmed the cache); a failure here is left to the worker that meets it again."""
    from sphere_ocp.errors import SphereOcpError
    from sphere_ocp.schema import SWEEP_RESULTS_CSV
    from sphere_ocp.sweep.points import solve_point

    if (out / SWEEP_RESULTS_CSV).is_file():
        return 0.0
    t0 = time.perf_counter()
    try:
        solve_point(payload, spec.points()[0], None)
    except SphereOcpError as exc:
        log.warning("warming the compile cache failed (%s); the workers will compile", exc)
    return time.perf_counter() - t0


def _nm(row: dict, key: str) -> str:
    """A torque of the table, or ``n/a`` where the row has none (a point that raised)."""
    try:
        return f"{float(row.get(key) or 'nan'):.3f} N m".replace("nan N m", "n/a")
    except ValueError:
        return "n/a"


def run(args: argparse.Namespace) -> int:
    """Run the sweep and write its files; exit 1 if a point did not solve or certify.

    ``--out`` is checked before any work and locked for the run (a second sweep on it
    is refused, exit 2); a disk error or Ctrl-C keeps the points that finished, and the
    same command resumes."""
    from sphere_ocp.model.catalog import load_catalog
    from sphere_ocp.outputs.staging import check_output_dir, output_lock, write_errors
    from sphere_ocp.outputs.sweep import write_sweep_outputs
    from sphere_ocp.schema import SWEEP_RESULTS_CSV
    from sphere_ocp.sweep import run_sweep
    from sphere_ocp.sweep.points import (
        check_points,
        make_payload,
        robot_record,
        solve_point,
        sweep_settings,
    )
    from sphere_ocp.sweep.rows import point_failed, point_verdict
    from sphere_ocp.sweep.spec import load_sweep

    spec = load_sweep(args.sweep)
    if args.workers < 1:
        raise ConfigError(f"expected at least 1 worker, got {args.workers}", key="--workers")
    catalog = None if spec.motors_file is None else load_catalog(spec.motors_file)
    payload = make_payload(
        spec.problem_file,
        catalog,
        spec.overrides,
        compile=not args.no_compile,
        robot_file=args.robot,
    )
    check_points(spec, payload)
    out = check_output_dir(args.out, force=True)  # written in place: nothing else is deleted
    kept = (f"the finished points are kept in {out / SWEEP_RESULTS_CSV}; the same command "
            "resumes the sweep")  # fmt: skip
    with output_lock(out, "sweep", in_place=True), write_errors(out, kept):
        t_warm = _warm_cache(spec, payload, out) if not args.no_compile else 0.0
        run_ = run_sweep(
            spec, out, solve_point, payload, workers=args.workers, scheduler=args.scheduler,
            progress=ProgressLine("points"), settings=sweep_settings(spec, payload),
            meta={"robot": robot_record(payload, args.robot)},
        )  # fmt: skip
        axis = spec.axes[0]
        rows, paths = write_sweep_outputs(
            run_, axis, out, extra={"scheduler": args.scheduler, "warm_cache_s": t_warm}
        )
    ok = [r for r in rows if not point_failed(r)]
    print(f"{len(rows)} points ({run_.computed} computed, {run_.skipped} already done) in "
          f"{run_.wall_s:.1f} s on {run_.workers} worker(s); "
          f"{len(ok)} solved and certified")  # fmt: skip
    for r in rows:
        if point_failed(r):  # even if an older row names a motor
            motor = f"no motor, FAILED: {point_verdict(r)}"
        elif r.get("motor"):
            motor = f"{r['motor']} {float(r['ratio']):g}:1"
        else:
            motor = "none feasible"
        peak, rms = _nm(r, "peak_tau_Nm"), _nm(r, "rms_tau_Nm")
        print(f"  {axis.name} = {float(r[axis.name]):g} {axis.unit}: "
              f"peak |tau| {peak}, RMS {rms} -> {motor}")  # fmt: skip
    print(f"wrote {paths['csv']}, {paths['json']}, {paths['png']}")
    if run_.failed or len(ok) < len(rows):
        print(f"sphere-ocp: failed: {len(rows) - len(ok)} point(s) did not solve or did not "
              "certify; see the status and motor_status columns of results.csv",
              file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    return EXIT_OK
