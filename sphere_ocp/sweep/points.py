"""The planner as a sweep's point function: apply a grid point, solve, size the motors.

A point is applied to the base problem's *mapping* (its YAML content) and the
problem is rebuilt from it, so every derived value (the initial state from the
reference, the horizon) follows the point. The previous point's plan of the
same chain warm-starts the solve.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.analysis.requirements import load_trajectory, wheel_requirements
from sphere_ocp.analysis.sizing import size_motors
from sphere_ocp.codegen import compile_count, compile_seconds
from sphere_ocp.errors import ConfigError
from sphere_ocp.model.catalog import Catalog
from sphere_ocp.ocp.problem.ocp_problem import problem_from_mapping
from sphere_ocp.state import SPEEDS
from sphere_ocp.sweep.keys import file_digest, flatten
from sphere_ocp.sweep.rows import FAILED_CRITERIA, point_failed, point_verdict
from sphere_ocp.sweep.spec import SweepPoint, SweepSpec
from sphere_ocp.yaml_io import read_yaml_mapping, relative_path


@dataclass(frozen=True)
class SweepPayload:
    """What every point of a sweep shares (picklable, sent to each worker)."""

    problem_file: str
    problem_data: dict
    robot_data: dict | None
    catalog: Catalog | None
    overrides: tuple[tuple[str, Any], ...] = ()
    compile: bool = True


def make_payload(
    problem_file: str | Path,
    catalog: Catalog | None,
    overrides=(),
    *,
    compile: bool = True,
    robot_file: str | Path | None = None,
) -> SweepPayload:
    """Read the base problem (and its robot file, if it names one) once.

    ``robot_file`` replaces the problem's robot (the CLI's ``--robot``).
    """
    path = Path(problem_file)
    data = read_yaml_mapping(path)
    if robot_file is not None:
        data["robot"] = str(Path(robot_file).resolve())
    robot = data.get("robot")
    robot_data = None
    if isinstance(robot, str):
        rpath = Path(robot) if Path(robot).is_absolute() else path.parent / robot
        robot_data = read_yaml_mapping(rpath)
    elif isinstance(robot, dict):
        robot_data = dict(robot)
    # validate the base problem now, so a bad file fails before any worker starts
    problem_from_mapping(data, file=str(path))
    return SweepPayload(str(path), data, robot_data, catalog, tuple(overrides), compile)


def apply_point(payload: SweepPayload, values: dict[str, float]) -> dict:
    """The base problem's mapping with ``values`` applied (see :mod:`sphere_ocp.sweep.spec`)."""
    data = copy.deepcopy(payload.problem_data)
    for key, val in payload.overrides:
        data.setdefault("discretisation", {})[key] = val
    if not payload.compile:
        data.setdefault("solver", {})["compile"] = False
    ref = data.get("reference")
    for name, v in values.items():
        if name.startswith("s_curve."):
            if not isinstance(ref, dict) or ref.get("kind", "s_curve") != "s_curve":
                raise ConfigError(
                    f"{name} needs an s_curve reference in the problem", file=payload.problem_file
                )
            if name == "s_curve.speed":
                scale = v / float(ref.get("A1", 0.2))
                ref["A1"] = v
                ref["omega"] = float(ref.get("omega", 0.4 * math.pi)) * scale
                ref["sigma"] = float(ref.get("sigma", 0.01)) * scale
                hz = data.setdefault("horizon", {})
                hz["duration"] = float(hz.get("duration", 10.0)) / scale
            else:
                ref[name.split(".", 1)[1]] = v
        elif name == "duration":
            data.setdefault("horizon", {})["duration"] = v
        elif name == "distance":
            fin = data.get("final") or {}
            x, y = float(fin.get("x", 0.0)), float(fin.get("y", 0.0))
            d = math.hypot(x, y)
            if d == 0:
                raise ConfigError(
                    "distance needs a final x, y away from the origin", file=payload.problem_file
                )
            fin["x"], fin["y"] = x * v / d, y * v / d
            data["final"] = fin
        elif name.startswith("robot."):
            if payload.robot_data is None:
                raise ConfigError(f"{name} needs a robot in the problem", file=payload.problem_file)
            given = data.get("robot")
            robot = dict(given) if isinstance(given, dict) else None
            robot = robot or dict(payload.robot_data)
            robot[name.split(".", 1)[1]] = v
            if "L2" in robot and name == "robot.l":
                robot["L2"] = v
            data["robot"] = robot
        elif name == "drive.G":
            motor = data.get("motor")
            if not isinstance(motor, dict):
                raise ConfigError("drive.G needs a motor section", file=payload.problem_file)
            motor["ratio"] = v
    return data


#: The problem's entries that name a file, by section: their content is in the settings.
NAMED_FILES = (("reference", "file"), ("motor", "catalog"), ("guess", "file"))


def sweep_settings(spec: SweepSpec, payload: SweepPayload) -> dict[str, str]:
    """Everything besides a point's axis values that determines its result, by name.

    The base problem's content as every point sees it (the sweep's discretisation
    overrides and ``--no-compile`` applied), flattened to dotted names
    (``discretisation.N``, ``solver.max_iter``, ``cost.tracking``, ...); the robot's
    parameters (``robot.m1``, ..., from the problem, its robot file or ``--robot``);
    the digest of every file the problem names (``reference.file``, ``motor.catalog``,
    ``guess.file``) and of the sweep's motor catalog (``motors``). The engine adds the
    package's source hash (:func:`sphere_ocp.sweep.keys.source_hash`).
    """
    data = apply_point(payload, {})
    base = Path(payload.problem_file).parent
    data["robot"] = payload.robot_data  # its content; where it came from does not matter
    for section, key in NAMED_FILES:
        sec = data.get(section)
        if isinstance(sec, dict) and isinstance(sec.get(key), str):
            sec[key] = file_digest(relative_path(sec[key], base))
    settings = flatten(data)
    settings["motors"] = "none" if spec.motors_file is None else file_digest(spec.motors_file)
    return settings


def robot_record(payload: SweepPayload, robot_file: str | Path | None = None) -> dict[str, Any]:
    """The robot of a sweep for its metadata: where it came from and its parameters."""
    given = payload.problem_data.get("robot")
    if robot_file is not None:
        source = f"--robot {robot_file}"
    elif isinstance(given, str):
        source = str(relative_path(given, Path(payload.problem_file).parent))
    else:
        source = "inline in the problem" if given is not None else "the paper's (default)"
    return {"source": source, "parameters": payload.robot_data}


def check_points(spec: SweepSpec, payload: SweepPayload) -> None:
    """Build every point's problem (cheap) so a bad value fails before any solve,
    with a message naming the sweep file and the axis."""
    for p in spec.points():
        try:
            problem_from_mapping(apply_point(payload, p.as_dict()), file=payload.problem_file)
        except ConfigError as exc:
            axis = next((i for i, a in enumerate(spec.axes) if a.name in (exc.key or "")), None)
            where = f"axes[{axis}].values" if axis is not None else "axes"
            raise ConfigError(
                f"point {p.key} gives a bad problem: {exc}", file=spec.source, key=where
            ) from None


def _trajectory(result, problem) -> dict:
    from sphere_ocp.ocp.solving.sampling import sampled

    s = sampled(result, problem)
    X = s["X"]
    return {"t": s["t"], "tau": s["tau"], "dq": X[:, SPEEDS]}


def solve_point(payload: SweepPayload, point: SweepPoint, warm) -> tuple[dict, Any]:
    """Solve one grid point; the row holds success, the certificate, requirements and the
    motor verdict.

    ``success`` is the solver's convergence; ``certificate_passed`` and
    :data:`~sphere_ocp.sweep.rows.FAILED_CRITERIA` the certificate's verdict. A point
    that did not solve or did not certify is failed (:func:`~sphere_ocp.sweep.rows.point_failed`):
    its requirements are still recorded, but no motor is sized for it and
    ``motor_status`` says why.
    """
    from sphere_ocp.ocp.guess.guesses import from_result
    from sphere_ocp.ocp.solving.sampling import tracking_errors
    from sphere_ocp.ocp.solving.solver import solve

    t0 = time.perf_counter()
    c0, s0 = compile_count(), compile_seconds()
    data = apply_point(payload, point.as_dict())
    problem = problem_from_mapping(data, file=payload.problem_file)
    guess = None
    if warm is not None and warm.success:  # a failed neighbour is no guess
        guess = from_result(warm, problem.horizon.duration)
    result = solve(problem, verbose=False, certificate=True, guess=guess)
    rms, worst = tracking_errors(result, problem)
    cert = result.certificate
    row: dict[str, Any] = {
        "success": result.success,
        "status": result.status,
        "iterations": result.iterations,
        "t_solve_s": result.t_solve_s,
        "objective": result.objective,
        "final_time_s": result.final_time,
        "tracking_rms_m": rms,
        "tracking_max_m": worst,
        "certificate_passed": None if cert is None else cert.passed,
        FAILED_CRITERIA: "" if cert is None else " ".join(cert.failed),
        # a plan that failed its certificate is refined by default: say how far
        "mesh_rounds": result.mesh_refinement.get("mesh_rounds"),
        "final_N": result.mesh_refinement.get("final_N"),
    }
    traj_data = _trajectory(result, problem)
    traj = load_trajectory(traj_data)
    figs = wheel_requirements(traj)
    for f in figs:
        row[f"peak_tau{f.wheel}_Nm"] = f.peak_abs_torque
        row[f"rms_tau{f.wheel}_Nm"] = f.rms_torque
        row[f"peak_speed{f.wheel}_rad_s"] = f.peak_abs_speed
        row[f"peak_power{f.wheel}_W"] = f.peak_abs_power
        row[f"work_pos{f.wheel}_J"] = f.positive_work
        row[f"work_neg{f.wheel}_J"] = f.negative_work
    row["peak_tau_Nm"] = max(f.peak_abs_torque for f in figs)
    row["rms_tau_Nm"] = max(f.rms_torque for f in figs)
    row["peak_speed_rad_s"] = max(f.peak_abs_speed for f in figs)
    row["peak_power_W"] = max(f.peak_abs_power for f in figs)
    best = None
    row["n_feasible"] = ""
    row["motor_status"] = "no catalog"
    if point_failed(row):
        row["motor_status"] = f"not sized: {point_verdict(row)}"
    elif payload.catalog is not None:
        sizing = size_motors(traj, payload.catalog)
        best = sizing.cheapest
        row["n_feasible"] = len(sizing.feasible)
        row["motor_status"] = "ok" if best is not None else "none feasible"
    # empty cells, never NaN, where there is no motor; motor_status says why
    row["motor"] = "" if best is None else best.motor.name
    row["gearhead"] = "" if best is None else best.gearhead.name
    row["ratio"] = "" if best is None else best.ratio
    row["price"] = "" if best is None else best.price
    row["compiles"] = compile_count() - c0
    row["compile_s"] = compile_seconds() - s0
    row["point_solve_wall_s"] = time.perf_counter() - t0
    if not np.isfinite(row["objective"]):
        row["status"] = f"{row['status']} (non-finite objective)"
    return row, result
