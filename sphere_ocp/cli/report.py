"""``sphere-ocp report RESULT --out DIR``: one self-contained HTML page and ``summary.png``."""

from __future__ import annotations

import argparse
from pathlib import Path

from sphere_ocp.cli.common import EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``report`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "report",
        help="one self-contained HTML page (and summary.png) of a result",
        description="Write DIR/report.html with the problem, the solver's figures, the "
        "certificate, the sizing verdict and every plot of RESULT, and DIR/summary.png.",
    )
    p.add_argument(
        "result", metavar="RESULT", help="output directory of 'paper', 'solve' or 'inverse'"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--motors", metavar="CATALOG", help="motor catalog for the sizing verdict")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``sphere-ocp report``: its two files are written into ``--out`` in place (it may
    be RESULT itself), after ``--out`` is checked, holding ``--out``'s lock."""
    from sphere_ocp.outputs.lock import output_lock
    from sphere_ocp.outputs.report import SUMMARY_PNG, certificate_verdict, write_report
    from sphere_ocp.outputs.staging import check_output_dir, write_errors
    from sphere_ocp.results import read_summary
    from sphere_ocp.schema import REPORT_FILE

    out = check_output_dir(args.out, force=True)
    kept = f"a previous {REPORT_FILE} in {out} is kept"
    with output_lock(out, "report", in_place=True), write_errors(out, kept):
        path = write_report(args.result, args.out, motors=args.motors)
    print(
        f"wrote {path} and {Path(args.out) / SUMMARY_PNG} "
        f"(certificate: {certificate_verdict(read_summary(args.result))})"
    )
    return EXIT_OK
