"""``sphere-ocp animate RESULT --out FILE.(gif|mp4)``, and reading a RESULT directory.

A RESULT directory is the output of ``paper`` (``paper_s_curve.csv``) or of
``solve`` (``solution.csv``); both have a ``summary.json``. :func:`load_result`
reads either and is shared with the report.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.model.params import RobotParams

log = logging.getLogger(__name__)

#: Result CSV names, in order of preference.
CSV_NAMES = ("solution.csv", "paper_s_curve.csv")

#: Keys read as symmetric torque limits [N m] (a number or one per wheel), searched
#: in summary.json, solve_info.json and then the problem YAML, at any depth.
TAU_LIMIT_KEYS = (
    "tau_max_Nm",
    "tau_max",
    "tau_limit_Nm",
    "tau_limit",
    "torque_limit_Nm",
    "torque_limit",
    "max_torque_Nm",
    "max_torque",
    "torque_max",
)


@dataclass
class ResultFiles:
    """The contents of a RESULT directory.

    Attributes
    ----------
    root : Path
    kind : str
        ``"solve"`` or ``"paper"`` (from the CSV name).
    csv_path : Path
    columns : dict of str to ndarray
        The CSV's columns by bare name.
    summary : dict
        ``summary.json`` (empty if absent).
    problem_path : Path or None
        The problem YAML: one in RESULT, else the ``problem_file`` that
        ``solve_info.json`` names, if it still exists.
    problem : dict or None
        Its parsed contents.
    info : dict
        ``solve_info.json`` of a solve (limits, cost, robot, ...); empty if absent.
    """

    root: Path
    kind: str
    csv_path: Path
    columns: dict[str, np.ndarray]
    summary: dict[str, Any] = field(default_factory=dict)
    problem_path: Path | None = None
    problem: dict[str, Any] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def figures(self) -> list[Path]:
        """Every image in RESULT, sorted by name."""
        exts = {".png", ".jpg", ".jpeg", ".gif", ".svg"}
        return sorted(p for p in self.root.iterdir() if p.is_file() and p.suffix.lower() in exts)


def load_result(result_dir: str | Path) -> ResultFiles:
    """Read a RESULT directory of ``paper`` or ``solve``.

    Raises
    ------
    ConfigError
        If the directory, its CSV or a readable ``summary.json`` is missing or bad.
    """
    root = Path(result_dir)
    if not root.is_dir():
        raise ConfigError("result directory not found", file=str(root))
    csv_path = next((root / n for n in CSV_NAMES if (root / n).is_file()), None)
    if csv_path is None:
        raise ConfigError(f"no result CSV: expected one of {', '.join(CSV_NAMES)}", file=str(root))
    try:
        columns = read_csv(csv_path)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the CSV ({exc})", file=str(csv_path)) from None
    spath = root / "summary.json"
    summary = _read_json(spath)
    if not spath.is_file():
        log.warning("%s: no summary.json", root)
    info = _read_json(root / "solve_info.json")
    problem_path, problem = _find_problem(root, info)
    kind = "solve" if csv_path.name == "solution.csv" else "paper"
    return ResultFiles(root, kind, csv_path, columns, summary, problem_path, problem, info)


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON ({exc})", file=str(path)) from None
    if not isinstance(data, dict):
        raise ConfigError("expected a JSON object", file=str(path))
    return data


def _find_problem(root: Path, info: Mapping[str, Any]) -> tuple[Path | None, dict | None]:
    from sphere_ocp.yaml_io import read_yaml_mapping

    yamls = sorted([*root.glob("*.yaml"), *root.glob("*.yml")])
    preferred = [p for p in yamls if "problem" in p.name.lower()] or yamls
    if preferred:
        path = preferred[0]
        return path, read_yaml_mapping(path)
    named = info.get("problem_file")
    if isinstance(named, str):
        path = Path(named)
        if path.is_file():
            return path, read_yaml_mapping(path)
        log.info("the problem file %s named in solve_info.json is gone", named)
    return None, None


def _find_key(data: Any, keys: tuple[str, ...]) -> Any:
    if isinstance(data, Mapping):
        for k in keys:
            if k in data:
                return data[k]
        for v in data.values():
            found = _find_key(v, keys)
            if found is not None:
                return found
    return None


def _as_limits(value: Any) -> np.ndarray | None:
    try:
        arr = np.abs(np.asarray(value, dtype=float).ravel())
    except (TypeError, ValueError):
        return None
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        return None
    return arr


def torque_limits(res: ResultFiles) -> np.ndarray | None:
    """Torque limits [N m] per wheel from summary.json, solve_info.json or the problem.

    The keys searched, at any depth, are :data:`TAU_LIMIT_KEYS` (``limits.tau_max_Nm``
    of ``solve_info.json``, ``limits.tau_max`` of a problem file); a null value
    means no limit.
    """
    for source in (res.summary, res.info, res.problem):
        if source:
            val = _find_key(source, TAU_LIMIT_KEYS)
            lim = _as_limits(val) if val is not None else None
            if lim is not None:
                return lim
    return None


def robot_for_result(res: ResultFiles, robot_file: str | Path | None = None) -> RobotParams:
    """The robot to draw: ``--robot FILE``, else the one recorded in RESULT, else the paper's."""
    from sphere_ocp.model.params import robot_from_mapping

    if robot_file is not None:
        return RobotParams.from_yaml(robot_file)
    for name, doc in (("summary.json", res.summary), ("solve_info.json", res.info)):
        robot = doc.get("robot")
        if isinstance(robot, Mapping):
            return robot_from_mapping(robot, file=str(res.root / name), prefix="robot")
    if res.problem and "robot" in res.problem:
        entry = res.problem["robot"]
        if isinstance(entry, Mapping):
            return robot_from_mapping(entry, file=str(res.problem_path), prefix="robot")
        if isinstance(entry, str):
            cand = res.problem_path.parent / entry
            if cand.is_file():
                return RobotParams.from_yaml(cand)
            log.warning("robot file %r named in %s not found", entry, res.problem_path)
    log.info("%s records no robot: drawing the paper's", res.root)
    return RobotParams.paper()


def reference_path(res: ResultFiles) -> np.ndarray | None:
    """The reference (x, y) path of a paper run (its S-curve), sampled on the CSV's grid."""
    ref = res.summary.get("reference")
    if not isinstance(ref, Mapping) or ref.get("kind") != "s_curve":
        return None
    try:
        t = res.columns["t"]
        a1, a2 = float(ref["A1"]), float(ref["A2"])
        sig, om, phi = float(ref["sigma"]), float(ref["omega"]), float(ref["phi"])
    except (KeyError, TypeError, ValueError):
        return None
    return np.column_stack([a1 * t, a2 * np.exp(-sig * t) * np.sin(om * t + phi)])


def load_trajectory(res: ResultFiles):
    """The :class:`~sphere_ocp.plots.animate.Trajectory` of a RESULT, with limits and reference."""
    from sphere_ocp.plots.animate import trajectory_from_columns

    return trajectory_from_columns(
        res.columns,
        tau_limit=torque_limits(res),
        reference=reference_path(res),
        source=str(res.csv_path),
    )


def animate_result(
    result_dir: str | Path,
    out_path: str | Path,
    *,
    speed: float = 1.0,
    fps: float = 20.0,
    robot_file: str | Path | None = None,
    dpi: float = 100.0,
    figsize: tuple[float, float] = (6.4, 7.2),
    progress=None,
):
    """Render the animation of a RESULT directory; see :func:`render_animation`.

    Returns
    -------
    sphere_ocp.plots.animate.AnimationInfo
    """
    from sphere_ocp.plots.animate import render_animation

    out_path = Path(out_path)
    if out_path.suffix.lower() not in (".gif", ".mp4"):
        raise ConfigError("expected an output file ending in .gif or .mp4", file=str(out_path))
    res = load_result(result_dir)
    params = robot_for_result(res, robot_file)
    traj = load_trajectory(res)
    return render_animation(
        traj, params, out_path, fps=fps, speed=speed, dpi=dpi, figsize=figsize, progress=progress
    )


# ---------------------------------------------------------------------- CLI
def _positive(kind):
    def parse(text: str):
        try:
            val = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (val > 0 and math.isfinite(val)):
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        return val

    return parse


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``animate`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "animate",
        help="3-D animation of a result (GIF, or MP4 with ffmpeg)",
        description="Animate the shell, platform and wheels of a paper or solve RESULT, "
        "with the ground trace and the wheel torques.",
    )
    p.add_argument("result", metavar="RESULT", help="output directory of 'paper' or 'solve'")
    p.add_argument("--out", required=True, metavar="FILE", help="output file, .gif or .mp4")
    p.add_argument(
        "--speed",
        type=_positive(float),
        default=1.0,
        help="simulated seconds per video second (1.0: real time)",
    )
    p.add_argument("--fps", type=_positive(float), default=20.0, help="frames per second (20)")
    p.add_argument(
        "--dpi",
        type=_positive(float),
        default=100.0,
        help="pixels per inch of the 6.4 x 7.2 inch frame (100)",
    )
    p.add_argument(
        "--robot",
        metavar="FILE",
        help="robot YAML file (default: the one recorded in RESULT, else the paper's)",
    )
    p.set_defaults(func=run)
    return p


class _StderrProgress:
    """One progress line on stderr: redrawn in place on a terminal, every 10 % otherwise."""

    def __init__(self, stream=None):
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
    """Run ``sphere-ocp animate``; ConfigError (exit 2) on bad input or MP4 without ffmpeg."""
    import shutil

    out = Path(args.out)
    if out.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError(
            "writing MP4 needs ffmpeg, which was not found on PATH; install it "
            "(e.g. 'apt-get install ffmpeg') or write a .gif instead",
            file=str(out),
        )
    info = animate_result(
        args.result,
        out,
        speed=args.speed,
        fps=args.fps,
        robot_file=args.robot,
        dpi=getattr(args, "dpi", 100.0),
        progress=_StderrProgress(),
    )
    print(
        f"wrote {info.path}: {info.n_frames} frames at {info.fps:g} fps, speed {info.speed:g} "
        f"({info.wall_time_s:.1f} s, {info.frames_per_second_rendered:.1f} frames/s rendered)"
    )
    return 0
