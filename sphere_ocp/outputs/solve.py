"""Files of a solve: ``solution.npz``, ``solution.csv``, ``summary.json``,
``solve_info.json`` and the figures."""

from __future__ import annotations

import copy
import dataclasses
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import Column, wheel_peaks, write_csv, write_json
from sphere_ocp.ocp.problem.mapping import discretisation_mapping
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.energy import wheel_energy
from sphere_ocp.ocp.solving.motor import motor_summary
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.sampling import reference_heading, sampled, tracking_errors
from sphere_ocp.state import STATE_NAMES, WHEEL_RATES
from sphere_ocp.yaml_io import read_yaml_mapping


def solution_columns(result: OcpResult, problem: OcpProblem) -> list[Column]:
    """The CSV columns ``(name, unit, values)`` of :data:`sphere_ocp.schema.SOLUTION_COLUMNS`
    (then :func:`~sphere_ocp.schema.reference_columns` with a reference), angles in rad."""
    s = sampled(result, problem)
    X = s["X"]
    values: dict[str, np.ndarray] = {schema.TIME_COLUMN: s["t"]}
    values.update(zip(STATE_NAMES, X.T, strict=True))
    values.update(zip((n for n, _ in schema.SHELL_EULER_COLUMNS), s["shell"].T, strict=True))
    values.update(zip(schema.TORQUE_COLUMNS, s["tau"].T, strict=True))
    values.update(zip(schema.POWER_COLUMNS, s["power"].T, strict=True))
    cols = [(name, unit, values[name]) for name, unit in schema.SOLUTION_COLUMNS]
    if "ref" in s:
        ref = s["ref"]
        names = schema.reference_columns(reference_heading(problem))
        cols += [(n, unit, ref[:, i]) for i, (n, unit) in enumerate(names)]
    return cols


def solve_summary(result: OcpResult, problem: OcpProblem) -> dict:
    """``summary.json``: exactly :data:`sphere_ocp.schema.SOLVE_SUMMARY_KEYS`, in order
    (model-spec, "Interfaces"); its ``certificate`` has
    :data:`~sphere_ocp.schema.CERTIFICATE_SUMMARY_KEYS` (:meth:`Certificate.summary`;
    without a certificate: null figures, the schema's thresholds (null for the
    diagnostics), ``passed`` false)."""
    s = sampled(result, problem)
    rms, mx = tracking_errors(result, problem)
    cert = result.certificate
    if cert is None:
        certificate: dict = {k: None for k in schema.CERTIFICATE_FIGURES}
        certificate["thresholds"] = {
            k: schema.CERTIFICATE_THRESHOLDS.get(k) for k in schema.CERTIFICATE_FIGURES
        }
        certificate["passed"] = False
    else:
        certificate = cert.summary()
    certificate = {k: certificate[k] for k in schema.CERTIFICATE_SUMMARY_KEYS}
    values = {
        "success": bool(result.success),
        "status": result.status,
        **wheel_peaks(s["tau"], s["X"][:, WHEEL_RATES]),
        "iterations": int(result.iterations),
        "t_build_s": float(result.t_build_s),
        "t_solve_s": float(result.t_solve_s),
        "objective": float(result.objective),
        "tracking_rms_m": rms,
        "tracking_max_m": mx,
        "final_time_s": result.final_time,
        "certificate": certificate,
        "stage_iterations": {k: int(v) for k, v in result.stage_iterations.items()},
        **wheel_energy(result, problem.motor),
        **{k: result.mesh_refinement.get(k) for k in schema.MESH_SUMMARY_KEYS},
    }
    return {k: values[k] for k in schema.SOLVE_SUMMARY_KEYS}


def solve_info(result: OcpResult, problem: OcpProblem, extra: dict | None = None) -> dict:
    """``solve_info.json``: context that is not part of the summary's interface."""
    d = problem.discretisation
    cert = result.certificate
    info = {
        "problem": problem.name,
        "scheme": result.scheme,
        "degree": result.degree,
        "N": result.N,
        "horizon_free": problem.horizon.free,
        "limits": {
            "tau_max_Nm": problem.limits.tau_max,
            "speed_max_rad_s": problem.limits.speed_max,
            "power_max_W": problem.limits.power_max,
            "tilt_max_deg": problem.limits.tilt_max_deg,
        },
        "cost": {
            k: getattr(problem.cost, k)
            for k in ("tracking", "effort", "work", "time", "copper_loss")
        },
        "mesh": "uniform" if d.mesh is None else "user",
        "mesh_refinement": result.mesh_refinement or None,
        "linear_solver": problem.solver.linear_solver,
        "ipopt_stats": result.stats,
        "certificate_thresholds": schema.CERTIFICATE_THRESHOLDS,
        "quat_norm_error": None if cert is None else cert.quat_norm_error,
        "certificate_error": None if cert is None else cert.error,
        "certificate_failed": None if cert is None else list(cert.failed),
        "robot": problem.robot.to_dict(),
        "motor": None if problem.motor is None else motor_summary(result, problem.motor),
    }
    if extra:
        info.update(extra)
    return info


def write_solve_outputs(
    result: OcpResult,
    problem: OcpProblem,
    out_dir: str | Path,
    *,
    extra: dict | None = None,
    figures: bool = True,
) -> dict[str, Path]:
    """Write every file of a solve into ``out_dir``; return their paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "npz": result.save(out / schema.SOLUTION_NPZ),
        "csv": write_csv(
            out / schema.SOLUTION_CSV,
            solution_columns(result, problem),
            allow_nonfinite=not result.success,
        ),  # fmt: skip
        "summary": write_json(out / schema.SUMMARY_FILE, solve_summary(result, problem)),
        "info": write_json(out / schema.SOLVE_INFO_FILE, solve_info(result, problem, extra)),
    }
    if figures:
        from sphere_ocp.plots.solve import solve_figures

        paths.update(solve_figures(sampled(result, problem), problem, result, out))
    return paths


#: Folder of a result that holds copies of the files its ``problem.yaml`` names.
INPUTS_DIR = "inputs"


def _copy_input(src: str | Path, inputs: Path, used: set[str], what: str) -> str:
    """Copy ``src`` into ``inputs`` (a name not yet ``used``); return its path relative
    to the result directory, as the saved problem names it."""
    path = Path(src)
    if not path.is_file():
        raise ConfigError(f"cannot copy it into the result: {path} not found", key=what)
    name = path.name if path.name not in used else f"{what.replace('.', '_')}_{path.name}"
    used.add(name)
    inputs.mkdir(exist_ok=True)
    shutil.copyfile(path, inputs / name)
    return f"{INPUTS_DIR}/{name}"


def problem_mapping(
    source: str | Path | Mapping[str, Any], problem: OcpProblem, out_dir: str | Path | None = None
) -> dict[str, Any]:
    """The problem file ``source`` (or its mapping, for a problem built in Python) made
    self-contained, as solved.

    The robot is inline (``robot``: the numbers of ``problem.robot``), the
    discretisation and the solver options are those of ``problem`` (the command
    line's ``--N``, ``--degree``, ``--scheme``, ``--robot``, ``--linear-solver``,
    ``--no-refine`` and ``--no-compile`` applied), and every file the
    problem names (``reference.file``, ``motor.catalog``, ``guess.file``) is copied into
    ``out_dir/inputs/`` and named relative to ``out_dir`` (with ``out_dir`` None,
    they are named by their absolute paths).
    """
    if isinstance(source, Mapping):
        data = copy.deepcopy(dict(source))
    else:
        data = read_yaml_mapping(source)
    data["robot"] = problem.robot.to_dict()
    data["discretisation"] = discretisation_mapping(problem.discretisation)
    data["solver"] = dataclasses.asdict(problem.solver)
    used: set[str] = set()
    inputs = None if out_dir is None else Path(out_dir) / INPUTS_DIR

    def place(src: str, what: str) -> str:
        if inputs is None:
            return str(Path(src).resolve())
        return _copy_input(src, inputs, used, what)

    ref = data.get("reference")
    if isinstance(ref, Mapping) and problem.reference is not None:
        if problem.reference.kind == "table" and ref.get("file"):
            data["reference"] = {**ref, "file": place(problem.reference.source, "reference.file")}
    motor = data.get("motor")
    if isinstance(motor, Mapping) and problem.motor is not None and motor.get("catalog"):
        data["motor"] = {**motor, "catalog": place(problem.motor.catalog, "motor.catalog")}
    guess = data.get("guess")
    if isinstance(guess, Mapping) and problem.guess.file:
        data["guess"] = {**guess, "file": place(problem.guess.file, "guess.file")}
    return data


def write_problem_file(
    out_dir: str | Path,
    source: str | Path | Mapping[str, Any],
    problem: OcpProblem,
    overrides: list[str] | None = None,
) -> Path:
    """Write ``problem.yaml`` into the result: the problem as solved, self-contained
    (:func:`problem_mapping`), so that ``sphere-ocp solve RESULT/problem.yaml`` solves
    it again; a comment names ``source`` (a file, or a mapping built in Python) and the
    command line's ``overrides``."""
    data = problem_mapping(source, problem, out_dir)
    copied = (Path(out_dir) / INPUTS_DIR).is_dir()
    what = (f"{problem.name}, built in Python" if isinstance(source, Mapping)
            else Path(source).name)  # fmt: skip
    note = (
        f"# The problem as solved: {what}"
        + (f" with {' '.join(overrides)}" if overrides else "")
        + ".\n# Self-contained: the robot is inline"
        + (f", the files it names are copied into {INPUTS_DIR}/" if copied else "")
        + ".\n"
    )
    path = Path(out_dir) / schema.PROBLEM_FILE
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    path.write_text(note + text, encoding="utf-8")
    return path
