"""Command-line interface: ``sphere-ocp COMMAND ...``, one module per command.

Thin by design: each command parses its arguments, calls the library and sets the
exit status (:mod:`sphere_ocp.cli.common`):

* 0: success;
* 1: the computation failed (a singular motion, a failed solve); whatever was
  computed is still written, marked as failed;
* 1 also: a result could not be written (a full disk, a file size limit, an I/O
  error), with one line saying what was kept: the previous result, or nothing;
* 2: bad input (a file, a key, a value), with one message naming them; also a
  ``--out`` that another run holds;
* 130: Ctrl-C, with one line saying what was kept.

No command ends in a traceback for any of these.

A new command is a new module here with ``add_parser(sub)`` and ``run(args)``, listed
in :data:`COMMANDS`. The CLI, not the library, picks matplotlib's backend (Agg).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from sphere_ocp.cli import (
    animate,
    design,
    export_c,
    inverse,
    paper,
    report,
    size,
    solve,
    sweep,
    track,
)
from sphere_ocp.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    PROG,
    ArgumentParser,
    add_quiet_option,
    configure_logging,
)
from sphere_ocp.errors import ConfigError, SphereOcpError

log = logging.getLogger("sphere_ocp")

COMMANDS = (paper, inverse, export_c, size, sweep, animate, report, solve, track, design)
"""The command modules, in the order of ``--help``."""

QUIET_COMMANDS = (paper, inverse, solve, sweep, track, design)
"""The commands that compile, and take ``--quiet`` to hide the compile progress."""

__all__ = ["COMMANDS", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``sphere-ocp`` parser with every command of :data:`COMMANDS`."""
    parser = ArgumentParser(
        prog=PROG,
        description="Dynamics, planning and motor sizing for a spherical robot "
        "driven by three omnidirectional wheels.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=ArgumentParser)
    for command in COMMANDS:
        p = command.add_parser(sub)
        if command in QUIET_COMMANDS:
            add_quiet_option(p)
    return parser


def _use_agg() -> None:
    """Figures are files: the non-interactive Agg backend, chosen once, here."""
    import matplotlib

    matplotlib.use("Agg")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sphere-ocp`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose, quiet=bool(getattr(args, "quiet", False)))
    _use_agg()
    from sphere_ocp.errors import OutputWriteError

    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OutputWriteError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except SphereOcpError as exc:
        print(f"{PROG}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt as exc:
        kept = getattr(exc, "kept", None)
        print(f"{PROG}: interrupted" + (f": {kept}" if kept else ""), file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # a disk error outside any result's writing
        print(f"{PROG}: error: {_os_error(exc)}", file=sys.stderr)
        return EXIT_FAILED


def _os_error(exc: OSError) -> str:
    """``exc`` in one line: what failed and on which file."""
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"
