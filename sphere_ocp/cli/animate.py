"""``sphere-ocp animate RESULT --out FILE.(gif|mp4)``: a 3-D animation of a result."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path
from typing import IO

from sphere_ocp.cli.common import EXIT_OK, add_robot_option, positive
from sphere_ocp.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``animate`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "animate",
        help="3-D animation of a result (GIF, or MP4 with ffmpeg)",
        description="Animate the shell, platform and wheels of a paper, solve or inverse RESULT, "
        "with the ground trace and the wheel torques.",
    )
    p.add_argument(
        "result", metavar="RESULT", help="output directory of 'paper', 'solve' or 'inverse'"
    )
    p.add_argument("--out", required=True, metavar="FILE", help="output file, .gif or .mp4")
    p.add_argument(
        "--speed",
        type=positive(float),
        default=1.0,
        help="simulated seconds per video second (1.0: real time)",
    )
    p.add_argument("--fps", type=positive(float), default=20.0, help="frames per second (20)")
    p.add_argument(
        "--dpi",
        type=positive(float),
        default=100.0,
        help="pixels per inch of the 6.4 x 7.2 inch frame (100)",
    )
    add_robot_option(p, "robot YAML file (default: the one recorded in RESULT, else the paper's)")
    p.set_defaults(func=run)
    return p


class StderrProgress:
    """One progress line on stderr: redrawn in place on a terminal, every 10 % otherwise."""

    def __init__(self, stream: IO[str] | None = None):
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1

    def __call__(self, k: int, n: int) -> None:
        if self.tty:
            end = "\n" if k == n else ""
            self.stream.write(f"\rrendering frame {k}/{n}{end}")
            self.stream.flush()
            return
        decile = (10 * k) // n
        if decile != self._last or k == n:
            self._last = decile
            self.stream.write(f"rendering frame {k}/{n}\n")


def run(args: argparse.Namespace) -> int:
    """Run ``sphere-ocp animate``; ConfigError (exit 2) on bad input or MP4 without ffmpeg.

    ``--out`` is checked before rendering and written whole: the frames go to a
    temporary file beside it, renamed to ``--out`` at the end (a failed write or Ctrl-C
    leaves a previous file there as it was)."""
    from sphere_ocp.outputs.animate import OUTPUT_SUFFIXES, animate_result
    from sphere_ocp.outputs.staging import check_output_file, write_errors

    out = Path(args.out)
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise ConfigError("expected an output file ending in .gif or .mp4", file=str(out),
                          key="--out")  # fmt: skip
    check_output_file(out)
    if out.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError(
            "writing MP4 needs ffmpeg, which was not found on PATH; install it "
            "(e.g. 'apt-get install ffmpeg') or write a .gif instead",
            file=str(out),
        )
    kept = f"the previous file {out} is kept" if out.exists() else f"nothing was written to {out}"
    with write_errors(out, kept):
        info = animate_result(
            args.result,
            out,
            speed=args.speed,
            fps=args.fps,
            robot_file=args.robot,
            dpi=getattr(args, "dpi", 100.0),
            progress=StderrProgress(),
        )
    print(
        f"wrote {info.path}: {info.n_frames} frames at {info.fps:g} fps, speed {info.speed:g} "
        f"({info.wall_time_s:.1f} s, {info.frames_per_second_rendered:.1f} frames/s rendered)"
    )
    return EXIT_OK
