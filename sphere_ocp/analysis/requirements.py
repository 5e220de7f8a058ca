"""What a maneuver asks of each wheel drive: load a solution, reduce it to figures.

A solution is read, never built, here. :func:`load_trajectory` accepts

* a RESULT directory (the output of ``sphere-ocp solve``, ``paper`` or ``inverse``):
  the first of ``solution.csv``, ``paper_s_curve.csv`` and ``inverse.csv`` there;
* a CSV file with the project's conventions (header ``name [unit]``, first
  column ``t [s]``), with per-wheel columns ``tau7 [N m]`` .. ``tau9``, the
  wheel speeds ``dq7 [rad/s]`` .. ``dq9`` (``w7`` .. ``w9`` are accepted as
  aliases) and, optionally, the wheel accelerations ``ddq7 [rad/s^2]`` ..
  ``ddq9``;
* an NPZ file holding either the same per-wheel names (``t``, ``tau7``,
  ``dq7``, ...) or stacked arrays: ``t`` (n,), ``tau`` (n, 3) and the wheel
  speeds as ``wheel_speed`` (n, 3) or ``dq`` ((n, 6), wheel rates in columns
  3:6, or (n, 3)); optionally ``wheel_accel`` (n, 3), ``ddq_a`` (n, 3) or
  ``ddq`` ((n, 6) or (n, 3));
* in Python, an object with attributes ``t``, ``tau`` and ``dq`` (or
  ``wheel_speed``), and optionally ``ddq_a``, such as
  :class:`~sphere_ocp.sim.paper.PaperRun`.

A ``track`` result (closed-loop runs of a plan) is read by :func:`load_track_ensemble`
instead: one trajectory per run that did not diverge, from the applied torques and the
true wheel speeds of its CSV.

Columns of the stacked arrays are wheels 7, 8, 9 in that order. Where no
acceleration is given it is ``numpy.gradient(speed, t, edge_order=2)``:
second-order central differences inside (valid on a non-uniform grid too)
and second-order one-sided differences at both ends.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.results import read_json
from sphere_ocp.schema import (
    RESULT_CSVS,
    SUMMARY_FILE,
    TIME_COLUMN,
    TORQUE_COLUMNS,
    TRACK_RUNS_DIR,
    track_run_csv,
    wheel_columns,
)
from sphere_ocp.state import V_WHEELS, WHEELS

log = logging.getLogger(__name__)

#: File names looked for in a RESULT directory, in order of preference.
RESULT_CSV_NAMES: tuple[str, ...] = RESULT_CSVS

# Column prefixes of a wheel's torque, speed and acceleration (``tau7``, ``dq7``, ``ddq7``).
_TORQUE_PREFIXES = ("tau",)
_SPEED_PREFIXES = ("dq", "w")
_ACCEL_PREFIXES = ("ddq", "dw")


def _column(prefix: str, wheel: int) -> str:
    """The column of ``wheel`` (7, 8 or 9) with ``prefix``, e.g. ``tau7``."""
    return wheel_columns(prefix)[WHEELS.index(wheel)]


@dataclass(frozen=True, eq=False)
class WheelTrajectory:
    """Torque and speed of the selected wheels, sampled on ``t``.

    Attributes
    ----------
    t : (n,) ndarray
        Sample times [s], strictly increasing, n >= 2.
    tau : (n, k) ndarray
        Wheel torques [N m] (motor torque about the wheel axis, wheel side).
    speed : (n, k) ndarray
        Wheel angular velocities relative to the platform [rad/s].
    accel : (n, k) ndarray
        Wheel angular accelerations [rad/s^2].
    wheels : tuple of int
        Which wheel (7, 8 or 9) each column is.
    source : str
        Where the data came from (for messages and outputs).
    accel_source : str
        ``"given"`` or ``"central difference"``.
    """

    t: np.ndarray
    tau: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    wheels: tuple[int, ...]
    source: str = "<memory>"
    accel_source: str = "given"

    def __post_init__(self) -> None:
        src = self.source
        t = np.asarray(self.t, dtype=float).ravel()
        if t.size < 2:
            raise ConfigError(f"need at least 2 samples, got {t.size}", file=src, key="t")
        if not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
            raise ConfigError("times must be finite and strictly increasing", file=src, key="t")
        k = len(self.wheels)
        if k == 0:
            raise ConfigError("no wheel selected", file=src)
        arrays = {}
        for name in ("tau", "speed", "accel"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim == 1 and k == 1:
                a = a[:, None]
            if a.shape != (t.size, k):
                raise ConfigError(
                    f"expected shape {(t.size, k)}, got {a.shape}", file=src, key=name
                )
            if not np.all(np.isfinite(a)):
                raise ConfigError("non-finite values", file=src, key=name)
            a = a.copy()
            a.flags.writeable = False
            arrays[name] = a
        t = t.copy()
        t.flags.writeable = False
        object.__setattr__(self, "t", t)
        for name, a in arrays.items():
            object.__setattr__(self, name, a)
        object.__setattr__(self, "wheels", tuple(int(w) for w in self.wheels))

    @property
    def power(self) -> np.ndarray:
        """Mechanical power tau * speed [W], (n, k); positive when driving."""
        return self.tau * self.speed

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class DriveFigures:
    """What one drive (one wheel, wheel side or motor shaft side) has to deliver.

    Attributes
    ----------
    wheel : int
        7, 8 or 9.
    peak_abs_torque : float
        max |tau| [N m].
    rms_torque : float
        sqrt(integral(tau^2 dt) / duration) [N m], the thermal figure
        (trapezoidal rule on the samples).
    peak_abs_speed : float
        max |w| [rad/s].
    peak_power : float
        max P, the largest driving power [W] (P = tau w; 0 if never driving).
    peak_abs_power : float
        max |P| [W].
    positive_work : float
        integral of max(P, 0) dt [J] (>= 0).
    negative_work : float
        integral of min(P, 0) dt [J] (<= 0), the regenerative part.
    duration : float
        [s].
    """

    wheel: int
    peak_abs_torque: float
    rms_torque: float
    peak_abs_speed: float
    peak_power: float
    peak_abs_power: float
    positive_work: float
    negative_work: float
    duration: float

    def to_dict(self) -> dict[str, float | int]:
        """Keys with units, as written to JSON."""
        return {
            "wheel": self.wheel,
            "peak_abs_torque_Nm": self.peak_abs_torque,
            "rms_torque_Nm": self.rms_torque,
            "peak_abs_speed_rad_s": self.peak_abs_speed,
            "peak_power_W": self.peak_power,
            "peak_abs_power_W": self.peak_abs_power,
            "positive_work_J": self.positive_work,
            "negative_work_J": self.negative_work,
            "duration_s": self.duration,
        }


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def rms(t: np.ndarray, y: np.ndarray) -> float:
    """Root mean square of ``y`` over ``t`` (trapezoidal rule, divided by the duration)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    return float(np.sqrt(_trapz(y * y, t) / (t[-1] - t[0])))


def drive_figures(t: np.ndarray, tau: np.ndarray, speed: np.ndarray, wheel: int) -> DriveFigures:
    """The figures of one drive from its torque [N m] and speed [rad/s] samples on ``t`` [s].

    Works on either side of a gear: pass wheel torque and speed, or motor
    torque and motor speed.
    """
    t = np.asarray(t, dtype=float)
    tau = np.asarray(tau, dtype=float)
    speed = np.asarray(speed, dtype=float)
    p = tau * speed
    return DriveFigures(
        wheel=int(wheel),
        peak_abs_torque=float(np.max(np.abs(tau))),
        rms_torque=rms(t, tau),
        peak_abs_speed=float(np.max(np.abs(speed))),
        peak_power=float(max(np.max(p), 0.0)),
        peak_abs_power=float(np.max(np.abs(p))),
        positive_work=_trapz(np.maximum(p, 0.0), t),
        negative_work=_trapz(np.minimum(p, 0.0), t),
        duration=float(t[-1] - t[0]),
    )


def wheel_requirements(traj: WheelTrajectory) -> tuple[DriveFigures, ...]:
    """Wheel-side figures of every wheel in ``traj``, in its order."""
    return tuple(
        drive_figures(traj.t, traj.tau[:, i], traj.speed[:, i], w)
        for i, w in enumerate(traj.wheels)
    )


def central_difference(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """dy/dt by ``numpy.gradient(y, t, axis=0, edge_order=2)``.

    Needs at least 3 samples for the second-order ends; with 2 samples a
    first-order difference is used.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    return np.gradient(y, t, axis=0, edge_order=2 if t.size >= 3 else 1)


def parse_wheels(text: str | Sequence[int]) -> tuple[int, ...]:
    """``"7,8,9"`` (or a sequence of ints) to a tuple of distinct wheel numbers."""
    if isinstance(text, str):
        parts = [p.strip() for p in text.split(",") if p.strip()]
        try:
            wheels = tuple(int(p) for p in parts)
        except ValueError:
            raise ConfigError(f"expected wheel numbers like 7,8,9, got {text!r}") from None
    else:
        wheels = tuple(int(w) for w in text)
    if not wheels:
        raise ConfigError("no wheel selected; expected a subset of 7,8,9")
    bad = [w for w in wheels if w not in WHEELS]
    if bad or len(set(wheels)) != len(wheels):
        raise ConfigError(f"expected distinct wheels among 7,8,9, got {text!r}")
    return wheels


def _from_columns(
    cols: Mapping[str, np.ndarray], wheels: tuple[int, ...], source: str
) -> WheelTrajectory:
    def pick(prefixes: tuple[str, ...], j: int) -> np.ndarray | None:
        for prefix in prefixes:
            if _column(prefix, j) in cols:
                return np.asarray(cols[_column(prefix, j)], dtype=float)
        return None

    taus, speeds, accels = [], [], []
    for j in wheels:
        tau = pick(_TORQUE_PREFIXES, j)
        w = pick(_SPEED_PREFIXES, j)
        if tau is None or w is None:
            named = ((_column("tau", j), tau), (_column("dq", j), w))
            missing = [n for n, v in named if v is None]
            raise ConfigError(
                f"missing column(s) {', '.join(missing)}; found {', '.join(sorted(cols))}",
                file=source,
            )
        taus.append(tau)
        speeds.append(w)
        accels.append(pick(_ACCEL_PREFIXES, j))
    return _build(
        cols[TIME_COLUMN], np.column_stack(taus), np.column_stack(speeds), accels, wheels, source
    )


def _build(t, tau, speed, accels, wheels, source) -> WheelTrajectory:
    t = np.asarray(t, dtype=float).ravel()
    if all(a is not None for a in accels):
        accel = np.column_stack(accels)
        how = "given"
    else:
        if t.size < 2 or np.asarray(speed).shape[0] != t.size:
            accel = np.asarray(speed)  # shape errors are reported by WheelTrajectory
        else:
            accel = central_difference(t, speed)
        how = "central difference"
    return WheelTrajectory(
        t=t, tau=tau, speed=speed, accel=accel, wheels=wheels, source=source, accel_source=how
    )


def _wheel_block(a: Any, name: str, source: str) -> np.ndarray:
    """(n, 3) wheel columns of a stacked array: (n, 3) as is, (n, 6) the speeds' wheel part."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 2 and a.shape[1] == 3:
        return a
    if a.ndim == 2 and a.shape[1] == 6:
        return a[:, V_WHEELS]
    raise ConfigError(f"expected shape (n, 3) or (n, 6), got {a.shape}", file=source, key=name)


def _from_stacked(
    data: Mapping[str, Any] | Any, wheels: tuple[int, ...], source: str
) -> WheelTrajectory:
    def get(name: str):
        if isinstance(data, Mapping):
            return data.get(name)
        return getattr(data, name, None)

    t, tau = get("t"), get("tau")
    speed = get("wheel_speed")
    speed_name = "wheel_speed"
    if speed is None:
        speed, speed_name = get("dq"), "dq"
    if t is None or tau is None or speed is None:
        if isinstance(data, Mapping) and "X" in data and "U" in data:
            raise ConfigError(
                "this is a raw solver result; pass its RESULT directory (solution.csv) instead",
                file=source,
            )
        raise ConfigError(
            "expected t, tau and the wheel speeds (wheel_speed or dq), or per-wheel tau7.., dq7..",
            file=source,
        )
    tau = _wheel_block(tau, "tau", source)
    speed = _wheel_block(speed, speed_name, source)
    accel = None
    for name in ("wheel_accel", "ddq_a", "ddq"):
        if get(name) is not None:
            accel = _wheel_block(get(name), name, source)
            break
    idx = [WHEELS.index(j) for j in wheels]
    accels = [None] * len(idx) if accel is None else [accel[:, i] for i in idx]
    return _build(t, tau[:, idx], speed[:, idx], accels, wheels, source)


def _from_file(path: Path, wheels: tuple[int, ...]) -> WheelTrajectory:
    src = str(path)
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {k: npz[k] for k in npz.files}
        except (OSError, ValueError) as exc:
            raise ConfigError(f"not a readable NPZ file ({exc})", file=src) from None
        if "t" not in data:
            raise ConfigError(f"no array 't'; found {', '.join(sorted(data))}", file=src)
        if any(c in data for c in TORQUE_COLUMNS):
            return _from_columns(data, wheels, src)
        return _from_stacked(data, wheels, src)
    try:
        cols = read_csv(path)
    except (OSError, ValueError, IndexError) as exc:
        why = str(exc).removeprefix(f"{path}: ")
        raise ConfigError(f"not a readable CSV file: {why}", file=src) from None
    if TIME_COLUMN not in cols:
        raise ConfigError("the first column must be 't [s]'", file=src)
    return _from_columns(cols, wheels, src)


def result_csv(result_dir: str | Path) -> Path:
    """The trajectory CSV of a RESULT directory (see :data:`RESULT_CSV_NAMES`)."""
    d = Path(result_dir)
    for name in RESULT_CSV_NAMES:
        if (d / name).is_file():
            return d / name
    raise ConfigError(
        f"not a RESULT directory: none of {', '.join(RESULT_CSV_NAMES)} found", file=str(d)
    )


def result_status(result_dir: str | Path) -> dict[str, Any] | None:
    """``success`` and ``status`` from a RESULT directory's summary.json, if any."""
    p = Path(result_dir) / SUMMARY_FILE
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):
        return None
    return {"success": data.get("success"), "status": data.get("status")}


def load_trajectory(
    source: str | Path | Any, wheels: Sequence[int] | str = WHEELS
) -> WheelTrajectory:
    """Read the wheel torques and speeds of a maneuver (see the module docstring).

    Parameters
    ----------
    source : path-like or object
        A RESULT directory, a CSV or NPZ file, or an object with ``t``,
        ``tau`` and ``dq`` (or ``wheel_speed``) attributes.
    wheels : sequence of int or str
        The wheels to keep, among 7, 8, 9 (``"7,8,9"`` is accepted).

    Returns
    -------
    WheelTrajectory

    Raises
    ------
    ConfigError
        If the source does not exist, misses a column or holds bad data.
    """
    wheels = parse_wheels(wheels)
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            status = result_status(path)
            if status is not None and status.get("success") is False:
                log.warning("%s: the run is marked as failed (%s)", path, status.get("status"))
            path = result_csv(path)
        elif not path.is_file():
            raise ConfigError("no such file or directory", file=str(path))
        log.info("reading the maneuver from %s", path)
        return _from_file(path, wheels)
    return _from_stacked(source, wheels, type(source).__name__)


# ------------------------------------------------------------ closed-loop runs
@dataclass(frozen=True, eq=False)
class TrackEnsemble:
    """The closed-loop runs of a ``track`` result, as wheel trajectories.

    Attributes
    ----------
    runs : tuple of WheelTrajectory
        The runs that did not diverge, in run order: applied (saturated) torques and
        true wheel speeds at the control samples.
    run_ids : tuple of int
        Their run numbers.
    left_out : tuple of int
        The runs that diverged, which count for nothing.
    source : str
        The track result directory.
    feedforward : WheelTrajectory or None
        The plan's own trajectory, from the RESULT its summary names, if readable.
    feedforward_note : str
        Where :attr:`feedforward` came from, or why it is not available.
    """

    runs: tuple[WheelTrajectory, ...]
    run_ids: tuple[int, ...]
    left_out: tuple[int, ...]
    source: str
    feedforward: WheelTrajectory | None
    feedforward_note: str


def _plan_trajectory(summary: Mapping[str, Any], wheels: tuple[int, ...]):
    """The plan's trajectory from the RESULT the track summary names, with a note."""
    plan = summary.get("plan")
    where = plan.get("result") if isinstance(plan, Mapping) else None
    if not isinstance(where, str):
        return None, "not available: the track summary names no plan RESULT"
    if not Path(where).is_dir():
        return None, f"not available: the plan RESULT {where} is gone"
    try:
        return load_trajectory(where, wheels), where
    except ConfigError as exc:
        return None, f"not available: {exc}"


def load_track_ensemble(
    result_dir: str | Path, wheels: Sequence[int] | str = WHEELS
) -> TrackEnsemble:
    """Read a ``track`` result: its ``summary.json`` says which runs diverged
    (``per_run``: ``run``, ``diverged``, ``csv``); every other run's CSV is read as a
    :class:`WheelTrajectory` (``tau7`` .. are the applied torques, ``dq7`` .. the true
    wheel speeds; the accelerations are central differences).

    Raises
    ------
    ConfigError
        Naming the file: no summary or no ``per_run`` in it, every run diverged, a
        run's CSV missing, unreadable or shorter than its ``duration_s``.
    """
    wheels = parse_wheels(wheels)
    root = Path(result_dir)
    spath = root / SUMMARY_FILE
    if not spath.is_file():
        raise ConfigError("a track result without its summary.json", file=str(spath))
    summary = read_json(spath)
    per_run = summary.get("per_run")
    if (
        not isinstance(per_run, list)
        or not per_run
        or not all(isinstance(e, Mapping) and isinstance(e.get("run"), int) for e in per_run)
    ):
        raise ConfigError("expected a list of runs, each with its 'run' number",
                          file=str(spath), key="per_run")  # fmt: skip
    kept = [e for e in per_run if e.get("diverged") is False]
    left_out = tuple(int(e["run"]) for e in per_run if e.get("diverged") is not False)
    if not kept:
        raise ConfigError(f"every run diverged ({len(per_run)} of {len(per_run)}): no "
                          "closed-loop requirement", file=str(spath), key="per_run")  # fmt: skip
    runs = []
    for entry in kept:
        name = entry.get("csv")
        path = root / (name if isinstance(name, str) else
                       f"{TRACK_RUNS_DIR}/{track_run_csv(entry['run'])}")  # fmt: skip
        if not path.is_file():
            raise ConfigError(f"run {entry['run']}'s CSV is missing", file=str(path))
        traj = _from_file(path, wheels)
        want = entry.get("duration_s")
        if isinstance(want, (int, float)) and abs(traj.duration - want) > 1e-6 * max(1.0, want):
            raise ConfigError(f"covers {traj.duration:g} s, but {SUMMARY_FILE} says "
                              f"{want:g} s: the file is cut short", file=str(path))  # fmt: skip
        runs.append(traj)
    if left_out:
        log.info("%s: runs %s diverged and are left out", root, list(left_out))
    ff, note = _plan_trajectory(summary, wheels)
    return TrackEnsemble(
        runs=tuple(runs),
        run_ids=tuple(int(e["run"]) for e in kept),
        left_out=left_out,
        source=str(root),
        feedforward=ff,
        feedforward_note=note,
    )
