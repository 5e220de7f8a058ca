"""What every command shares: the parser class, the exit codes, argument types and the
robot option."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Callable
from typing import IO, TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from sphere_ocp.model import RobotParams

EXIT_OK = 0
"""Success."""
EXIT_FAILED = 1
"""The computation failed (a singular motion, a failed solve, a failed certificate);
whatever was computed is still written, marked as failed."""
EXIT_BAD_INPUT = 2
"""Bad input (a file, a key, a value), with one message naming them."""
EXIT_INTERRUPTED = 130
"""Ctrl-C (128 + SIGINT, as a shell reports it), with one line saying what was kept."""

PROG = "sphere-ocp"

Handler = Callable[[argparse.Namespace], int]
"""A command: parsed arguments in, exit code out."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, with a usage error as one line and exit code :data:`EXIT_BAD_INPUT`."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def add_robot_option(p: argparse.ArgumentParser, text: str | None = None) -> None:
    """``--robot FILE``: every command that builds a robot takes it."""
    p.add_argument("--robot", metavar="FILE", help=text or "robot YAML file (default: the paper's)")


def add_no_compile_option(p: argparse.ArgumentParser, text: str | None = None) -> None:
    """``--no-compile``: every command that compiles takes it."""
    p.add_argument("--no-compile", action="store_true", help=text or "use CasADi's virtual machine")


PROGRESS_LOGGER = "sphere_ocp.codegen"
"""The logger whose INFO records (a compile starts, a compile ends) the CLI shows by default."""


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    """``--quiet``: hide the compile progress (a command may give it more to hide)."""
    try:
        p.add_argument("--quiet", action="store_true", help="hide the compile progress")
    except argparse.ArgumentError:  # the command has its own --quiet; it hides this too
        pass


def configure_logging(verbose: int = 0, *, quiet: bool = False) -> None:
    """Warnings by default, plus the compile progress unless ``quiet``; ``-v`` shows more.

    Parameters
    ----------
    verbose : int
        Each ``-v`` lowers the threshold of every logger by one level (INFO, DEBUG).
    quiet : bool
        Hide the INFO records of :data:`PROGRESS_LOGGER` (warnings still show).
    """
    level = max(logging.WARNING - 10 * verbose, logging.DEBUG)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    progress = logging.WARNING if quiet else min(level, logging.INFO)
    logging.getLogger(PROGRESS_LOGGER).setLevel(progress)


def load_robot(path: str | None) -> RobotParams:
    """The robot of ``--robot FILE``, or the paper's without one."""
    from sphere_ocp.model import RobotParams

    if path is None:
        return RobotParams.paper()
    return RobotParams.from_yaml(path)


def positive(
    kind: Callable[[str], float] = float, *, what: str = "a positive number"
) -> Callable[[str], float]:
    """An argument type: a finite positive number, read by ``kind``."""

    def parse(text: str) -> float:
        try:
            val = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (val > 0 and math.isfinite(val)):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return val

    return parse


positive_float = positive(float, what="a finite positive number")
"""An argument type: a finite positive number."""


def duration(text: str) -> float:
    """A run length [s]: positive, finite, a whole number of 100 Hz samples."""
    from sphere_ocp.schema import SAMPLE_RATE_HZ

    val = positive_float(text)
    n = val * SAMPLE_RATE_HZ
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise argparse.ArgumentTypeError(
            f"expected a multiple of 0.01 s (the CSV's 100 Hz samples), got {text!r}"
        )
    return val


def add_out_option(p: argparse.ArgumentParser, text: str = "output directory") -> None:
    """``--out DIR`` and ``--force`` of a command whose result is written whole
    (:mod:`sphere_ocp.outputs.staging`): a result directory is replaced, any other
    non-empty directory only with ``--force``."""
    p.add_argument(
        "--out", required=True, metavar="DIR",
        help=f"{text}; written whole at the end: a previous result there is replaced, "
        "a non-empty directory that is not a result is refused (exit 2) unless --force",
    )  # fmt: skip
    p.add_argument(
        "--force", action="store_true",
        help="replace --out even if it is a non-empty directory that is not a result",
    )  # fmt: skip


_BAR = 28


class ProgressLine:
    """A progress bar with an ETA on a terminal; one line per item otherwise (``noun``
    names the items: points of a sweep, runs of a track ensemble)."""

    def __init__(self, noun: str, stream: IO[str] | None = None):
        self.noun = noun
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last = -1

    def __call__(self, done: int, total: int, elapsed: float, eta: float | None) -> None:
        if done == self.last:
            return
        self.last = done
        filled = int(_BAR * done / max(total, 1))
        eta_s = "--" if eta is None else f"{eta:.0f} s"
        text = (f"[{'#' * filled}{'.' * (_BAR - filled)}] {done}/{total} {self.noun}, "
                f"{elapsed:.0f} s elapsed, ETA {eta_s}")  # fmt: skip
        if self.tty:
            self.stream.write("\r" + text + ("\n" if done == total else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
