"""Reading a RESULT directory: its CSV, ``summary.json``, ``solve_info.json`` and problem.

A RESULT directory is the output of ``paper`` (``paper_s_curve.csv``), of
``solve`` (``solution.csv``) or of ``inverse`` (``inverse.csv``); each has a
``summary.json``. :func:`load_result`
reads either; the animation, the report and the sizing read results through it.
The file names come from :mod:`sphere_ocp.schema`.

This is a ground module: it knows files and the result schema, not the model.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.yaml_io import read_yaml_mapping

log = logging.getLogger(__name__)

CSV_NAMES: tuple[str, ...] = schema.RESULT_CSVS
"""Result CSV names, in order of preference."""

TAU_LIMIT_KEYS: tuple[str, ...] = (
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
"""Keys read as symmetric torque limits [N m] (a number or one per wheel), searched in
``summary.json``, ``solve_info.json`` and then the problem YAML, at any depth."""


@dataclass
class ResultFiles:
    """The contents of a RESULT directory.

    Attributes
    ----------
    root : Path
    kind : str
        ``"solve"``, ``"paper"`` or ``"inverse"`` (from the CSV name,
        :data:`sphere_ocp.schema.RESULT_KINDS`).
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
    """Read a RESULT directory of ``paper``, ``solve`` or ``inverse``.

    Raises
    ------
    ConfigError
        If the directory, its CSV or a readable ``summary.json`` is missing or bad; a
        NaN or inf in the CSV is bad (naming its row and column) unless the summary
        marks the run failed (``success: false``); so is a CSV cut short
        (:func:`check_complete`).
    """
    root = Path(result_dir)
    if not root.is_dir():
        raise ConfigError("result directory not found", file=str(root))
    csv_path = _result_csv(root)
    if csv_path is None:
        raise ConfigError(f"no result CSV: expected one of {', '.join(CSV_NAMES)}", file=str(root))
    spath = root / schema.SUMMARY_FILE
    summary = read_json(spath)
    if not spath.is_file():
        log.warning("%s: no %s", root, schema.SUMMARY_FILE)
    columns = _read_columns(csv_path, summary)
    check_complete(csv_path, columns, summary)
    info = read_json(root / schema.SOLVE_INFO_FILE)
    problem_path, problem = _find_problem(root, info)
    kind = schema.RESULT_KINDS[csv_path.name]
    return ResultFiles(root, kind, csv_path, columns, summary, problem_path, problem, info)


def _result_csv(root: Path) -> Path | None:
    return next((root / n for n in CSV_NAMES if (root / n).is_file()), None)


def _read_columns(csv_path: Path, summary: Mapping[str, Any]) -> dict[str, np.ndarray]:
    failed = summary.get("success") is False
    try:
        # A result marked failed may hold NaN by design (a failed solve's last iterate).
        return read_csv(csv_path, allow_nonfinite=failed)
    except (OSError, ValueError) as exc:
        why = str(exc).removeprefix(f"{csv_path}: ")
        raise ConfigError(f"cannot read the CSV: {why}", file=str(csv_path)) from None


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def check_complete(
    csv_path: str | Path, columns: Mapping[str, np.ndarray], summary: Mapping[str, Any]
) -> None:
    """Refuse a result CSV that holds fewer rows than its ``summary.json`` describes.

    A CSV cut at a row boundary (a copy or a write cut short) reads as a shorter run;
    its last time is compared with the summary's ``duration_s`` (a paper or inverse
    run, which also records its ``samples``) or ``final_time_s`` (a solve, whose last
    row is the horizon's end). Without a summary there is nothing to compare.

    Raises
    ------
    ConfigError
        Naming the CSV, its rows and last time, and what the summary says.
    """
    t = columns.get(schema.TIME_COLUMN)
    if t is None:
        return
    samples = summary.get("samples")
    expected_n = samples if isinstance(samples, int) and not isinstance(samples, bool) else None
    end = _number(summary.get("duration_s"))
    if end is None:
        end = _number(summary.get("final_time_s"))
    n = len(t)
    last = float(t[-1]) if n else float("nan")
    short = expected_n is not None and n != expected_n
    if end is not None and not (abs(last - end) <= 1e-6 * max(1.0, abs(end))):
        short = True
    if not short:
        return
    said = [f"{expected_n} rows"] if expected_n is not None else []
    if end is not None:
        said.append(f"an end at t = {end:g} s")
    raise ConfigError(
        f"holds {n} rows up to t = {last:g} s, but {schema.SUMMARY_FILE} says "
        f"{' and '.join(said)}: the file is cut short (or not this result's); "
        "run the command that wrote it again",
        file=str(csv_path),
    )


def check_result_dir(result_dir: str | Path) -> None:
    """Check a RESULT directory's CSV against its ``summary.json`` (:func:`check_complete`),
    for readers that do not go through :func:`load_result` (the motor sizing). A
    directory without a result CSV is left to the caller to refuse.

    Raises
    ------
    ConfigError
        The CSV or the summary is bad, or the CSV is cut short.
    """
    root = Path(result_dir)
    csv_path = _result_csv(root)
    if csv_path is None:
        return
    summary = read_json(root / schema.SUMMARY_FILE)
    check_complete(csv_path, _read_columns(csv_path, summary), summary)


def read_json(path: str | Path) -> dict[str, Any]:
    """A JSON object from ``path``; empty if the file does not exist.

    Raises
    ------
    ConfigError
        If the file is not valid JSON (NaN and Infinity included) or not an object.
    """
    path = Path(path)
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON ({exc})", file=str(path)) from None
    except ValueError as exc:
        raise ConfigError(str(exc), file=str(path)) from None
    if not isinstance(data, dict):
        raise ConfigError("expected a JSON object", file=str(path))
    return data


def _no_constant(name: str) -> Any:
    """``json.loads``'s hook for NaN and Infinity, which this package never writes."""
    raise ValueError(f"holds {name}; expected finite numbers (or null)")


def read_summary(result_dir: str | Path) -> dict[str, Any]:
    """``summary.json`` of a RESULT directory (empty if absent)."""
    return read_json(Path(result_dir) / schema.SUMMARY_FILE)


def _find_problem(root: Path, info: Mapping[str, Any]) -> tuple[Path | None, dict | None]:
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
        log.info("the problem file %s named in %s is gone", named, schema.SOLVE_INFO_FILE)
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


def reference_path(res: ResultFiles) -> np.ndarray | None:
    """The reference (x, y) path of a paper run (its S-curve), sampled on the CSV's grid."""
    ref = res.summary.get("reference")
    if not isinstance(ref, Mapping) or ref.get("kind") != "s_curve":
        return None
    try:
        t = res.columns[schema.TIME_COLUMN]
        a1, a2 = float(ref["A1"]), float(ref["A2"])
        sig, om, phi = float(ref["sigma"]), float(ref["omega"]), float(ref["phi"])
    except (KeyError, TypeError, ValueError):
        return None
    return np.column_stack([a1 * t, a2 * np.exp(-sig * t) * np.sin(om * t + phi)])


def is_track_result(result_dir: str | Path) -> bool:
    """Whether a directory is the output of ``sphere-ocp track``: its ``run.json`` names
    that command, or (without a readable ``run.json``) it holds the runs' folder
    :data:`~sphere_ocp.schema.TRACK_RUNS_DIR` and no result CSV."""
    root = Path(result_dir)
    if not root.is_dir():
        return False
    try:
        record = read_json(root / schema.RUN_FILE)
    except ConfigError:
        record = {}
    if "command" in record:
        return record["command"] == "track"
    return (root / schema.TRACK_RUNS_DIR).is_dir() and _result_csv(root) is None
