"""Animating a RESULT directory: ``animate_result`` (used by ``sphere-ocp animate``).

Reading a RESULT directory lives in :mod:`sphere_ocp.results`; its names
(:func:`load_result`, :class:`ResultFiles`, :func:`torque_limits`,
:func:`reference_path`, :data:`CSV_NAMES`, :data:`TAU_LIMIT_KEYS`) are re-exported
here for the scripts that import them from this module.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from pathlib import Path

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import RobotParams
from sphere_ocp.outputs.staging import atomic_path
from sphere_ocp.plots.animate import (
    AnimationInfo,
    ProgressCallback,
    Trajectory,
    render_animation,
    trajectory_from_columns,
)
from sphere_ocp.plots.annotations import from_problem_mapping
from sphere_ocp.results import (
    CSV_NAMES,
    TAU_LIMIT_KEYS,
    ResultFiles,
    load_result,
    reference_path,
    torque_limits,
)

__all__ = [
    "CSV_NAMES",
    "TAU_LIMIT_KEYS",
    "ResultFiles",
    "animate_result",
    "load_result",
    "load_trajectory",
    "reference_path",
    "robot_for_result",
    "torque_limits",
]

log = logging.getLogger(__name__)

OUTPUT_SUFFIXES: tuple[str, ...] = (".gif", ".mp4")
"""What an animation can be written as."""


def robot_for_result(res: ResultFiles, robot_file: str | Path | None = None) -> RobotParams:
    """The robot to draw: ``--robot FILE``, else the one recorded in RESULT, else the paper's."""
    from sphere_ocp.model.params import robot_from_mapping

    if robot_file is not None:
        return RobotParams.from_yaml(robot_file)
    for name, doc in ((schema.SUMMARY_FILE, res.summary), (schema.SOLVE_INFO_FILE, res.info)):
        robot = doc.get("robot")
        if isinstance(robot, Mapping):
            return robot_from_mapping(robot, file=str(res.root / name), prefix="robot")
    if res.problem and "robot" in res.problem:
        entry = res.problem["robot"]
        if isinstance(entry, Mapping):
            return robot_from_mapping(entry, file=str(res.problem_path), prefix="robot")
        if isinstance(entry, str) and res.problem_path is not None:
            cand = res.problem_path.parent / entry
            if cand.is_file():
                return RobotParams.from_yaml(cand)
            log.warning("robot file %r named in %s not found", entry, res.problem_path)
    log.info("%s records no robot: drawing the paper's", res.root)
    return RobotParams.paper()


def load_trajectory(res: ResultFiles) -> Trajectory:
    """The :class:`~sphere_ocp.plots.animate.Trajectory` of a RESULT, with limits and reference."""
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
    progress: ProgressCallback | None = None,
) -> AnimationInfo:
    """Render the animation of a RESULT directory; see
    :func:`~sphere_ocp.plots.animate.render_animation`.

    The file is written whole: the frames go to a temporary file beside ``out_path``,
    renamed to it at the end (on any exception, a previous file there is as it was).

    Raises
    ------
    ConfigError
        On an output name other than ``.gif`` or ``.mp4``, or a bad RESULT.
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise ConfigError("expected an output file ending in .gif or .mp4", file=str(out_path))
    res = load_result(result_dir)
    params = robot_for_result(res, robot_file)
    traj = load_trajectory(res)
    marks = from_problem_mapping(res.problem, params.R)
    with atomic_path(out_path) as tmp:
        info = render_animation(
            traj, params, tmp, fps=fps, speed=speed, dpi=dpi, figsize=figsize,
            progress=progress, annotations=marks,
        )  # fmt: skip
    return dataclasses.replace(info, path=out_path)
