"""``sphere-ocp track RESULT --scenario FILE --out DIR``: a plan tracked in closed loop.

K runs of the scenario (:func:`sphere_ocp.control.ensemble.track_ensemble`), each on its
own plant, in this process, on local workers (``--workers``) or on a Dask cluster
(``--scheduler``); then :mod:`sphere_ocp.outputs.track` writes the result whole. Exit
1 when a run diverged (every file is still written, ``summary.json`` says which runs
and why), 2 for bad input (the scenario, RESULT, ``--runs``), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path
from typing import Any

from sphere_ocp.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    ProgressLine,
    add_no_compile_option,
    add_out_option,
)
from sphere_ocp.errors import ConfigError

log = logging.getLogger(__name__)

#: The diverged runs named one by one on stderr; the summary has them all.
_SHOWN_FAILURES = 5


def _at_least_one(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1, got {text!r}")
    return value


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``track`` on the CLI's subparsers; its handler is :func:`run`."""
    from sphere_ocp.control.ensemble import CONTROLLERS

    names = tuple(CONTROLLERS)
    p = sub.add_parser("track", help="track a plan in closed loop on plants that are not the model")
    p.add_argument("result", metavar="RESULT", help="output directory of sphere-ocp solve")
    p.add_argument(
        "--scenario",
        required=True,
        metavar="FILE",
        help="scenario file: the plant's errors, friction, noise, delay, push, seed "
        "(see problems/scenarios/)",
    )
    p.add_argument(
        "--controller",
        choices=names,
        default=names[0],
        help="; ".join(f"{c.name}: {c.help}" for c in CONTROLLERS.values())
        + f" (default {names[0]})",
    )
    p.add_argument(
        "--runs",
        type=_at_least_one,
        default=1,
        metavar="K",
        help="runs 0 .. K-1 of the scenario (1)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, default=1, metavar="N", help="local worker processes (1: this one)"
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786"
    )
    add_out_option(p)
    add_no_compile_option(p)
    p.add_argument(
        "--quiet", action="store_true", help="hide the progress of the runs and of compiling"
    )
    p.set_defaults(func=run)
    return p


def load_plan(result_dir: str | Path) -> Any:
    """The plan in a ``solve`` RESULT directory, as a
    :class:`~sphere_ocp.control.base.Plan`.

    Raises
    ------
    ConfigError
        RESULT is missing, is not a solve's (naming what it is), cannot be read, or holds
        a plan that did not solve.
    """
    import zipfile

    from sphere_ocp import schema
    from sphere_ocp.api import Result
    from sphere_ocp.control import Plan

    root = Path(result_dir)
    if not root.is_dir():
        raise ConfigError("result directory not found", file=str(root), key="RESULT")
    if not (root / schema.SOLUTION_NPZ).is_file():
        kinds = [kind for name, kind in schema.RESULT_KINDS.items() if (root / name).is_file()]
        if kinds:
            what = f"a {kinds[0]} result"
        elif (root / schema.TRACK_SCENARIO_FILE).is_file():
            what = "a track result"
        else:
            what = "not a result of sphere-ocp"
        raise ConfigError(
            f"is {what}: track takes the output directory of sphere-ocp solve (it holds "
            f"{schema.SOLUTION_NPZ})",
            file=str(root),
            key="RESULT",
        )
    try:
        result = Result.load(root)
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise ConfigError(
            f"cannot read the plan ({exc})", file=str(root / schema.SOLUTION_NPZ), key="RESULT"
        ) from None
    if not result.success:
        raise ConfigError(
            f"the plan did not solve (status {result.status}); track a plan that solved",
            file=str(root / schema.SUMMARY_FILE),
            key="success",
        )
    cert = result.certificate
    if cert is not None and not cert.passed:
        log.warning(
            "%s: the plan did not certify (%s); tracking it anyway", root, ", ".join(cert.failed)
        )
    return Plan(result.problem, result.raw)


def _mm(value: Any) -> str:
    return "n/a" if value is None else f"{1e3 * float(value):.3g} mm"


def _row(label: str, values: Any, fmt: str = "{:9.4f}") -> str:
    cells = [
        "      n/a" if v is None or not math.isfinite(v) else fmt.format(v)
        for v in (values if values is not None else [None] * 3)
    ]
    return f"    {label:<26}" + " ".join(cells)


def _print_table(summary: dict[str, Any], ens: Any) -> None:
    stats = summary["statistics"]
    where = summary["scheduler"] or f"{summary['workers']} worker(s)"
    print(
        f"{summary['plan']['problem']}, scenario {ens.scenario.name}: {summary['runs']} "
        f"run(s) of {summary['controller']} on {where} in {summary['wall_s']:.1f} s; "
        f"{summary['diverged']} diverged"
    )
    e = stats["position_error_max_m"]
    note = f" ({summary['error']})" if summary["error"] else ""
    print(
        f"  largest position error per run: median {_mm(e['median'])}, 95th "
        f"{_mm(e['p95'])}, max {_mm(e['max'])}{note}"
    )
    print(f"  peak |tau| [N m]{' ' * 14}" + " ".join(f"{f'wheel {j}':>9}" for j in (7, 8, 9)))
    print(_row("plan (feedforward)", summary["feedforward_peak_tau_Nm"]))
    print(_row("runs, 95th percentile", summary["peak_tau_p95_Nm"]))
    print(_row("runs, largest", stats["peak_tau_Nm"]["max"]))
    print(_row("95th / feedforward", summary["headroom_ratio"], "{:9.3f}"))
    rt = summary["real_time"]
    if rt is not None and rt["solves"]:
        verdict = "in real time" if rt["real_time"] else "NOT in real time"
        print(
            f"  {rt['solves']} online solves: median {1e3 * rt['median_s']:.1f} ms, 99th "
            f"percentile {1e3 * rt['p99_s']:.1f} ms, against the {1e3 * rt['period_s']:.0f} ms "
            f"period: {verdict} on this machine; {rt['not_converged']} not converged"
        )


def run(args: argparse.Namespace) -> int:
    """Run the ensemble and write its files; exit 1 if a run diverged.

    ``--out`` is checked before any run and written whole at the end
    (:func:`~sphere_ocp.outputs.staging.staged_output`)."""
    from sphere_ocp.control import load_scenario
    from sphere_ocp.control.ensemble import track_ensemble
    from sphere_ocp.outputs.staging import staged_output
    from sphere_ocp.outputs.track import track_failure, track_summary, write_track_outputs

    if args.workers < 1:
        raise ConfigError(f"expected at least 1 worker, got {args.workers}", key="--workers")
    scenario = load_scenario(args.scenario)
    plan = load_plan(args.result)
    progress = None if args.quiet or args.runs < 2 else ProgressLine("runs")
    with staged_output(args.out, "track", force=args.force) as stage:
        ens = track_ensemble(
            plan,
            scenario,
            args.controller,
            runs=args.runs,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=progress,
            compile=not args.no_compile,
        )
        paths = write_track_outputs(
            ens, stage.path, plan_result=args.result, shown_as=Path(args.out)
        )
        failure = track_failure(ens)
        stage.error = failure
    summary = track_summary(ens, args.result)
    _print_table(summary, ens)
    print(f"wrote {len(paths)} files to {args.out}")
    if failure:
        for rec in [r for r in ens.records if r.diverged][:_SHOWN_FAILURES]:
            print(f"sphere-ocp: run {rec.run} diverged: {rec.reason}", file=sys.stderr)
        print(
            f"sphere-ocp: failed: {summary['status']}; every file is written to {args.out} "
            "(summary.json says which runs and why)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK
