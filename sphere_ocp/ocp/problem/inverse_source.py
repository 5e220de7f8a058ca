"""What the ``inverse`` command runs: a path, a shell spin, a robot and a duration, read
from a problem file or from a path CSV.

:func:`load_inverse_source` reads either and checks it; :func:`run_source` runs the
under-actuated inverse (:func:`sphere_ocp.sim.inverse.run_inverse`) on it.

* **A problem YAML.** Its reference (every kind: ``s_curve``, ``csv``, the built-in
  paths); its robot (with the motor's rotors when the problem models them), unless
  one is given; its horizon as the duration. The shell's spin w2z is held to the
  heading's reference under ``heading.kind: spin`` (the reference's ``w2z`` column
  or ``heading.value``), and to 0 under ``platform_yaw`` and ``shell_q4``
  (:func:`sphere_ocp.ocp.guess.guesses.inverse_spin`): the platform's yaw and the shell's
  Euler heading q4 are then whatever the dynamics make them. So on the S-curve this
  is *not* the paper's run (which holds q4 = 0, i.e. w2z = s5 q6'); ``sphere-ocp
  paper`` is.
  A CSV reference must cover the run: the inverse follows the table itself, so a
  ``reference.extend: hold`` (which lets a plan hold the table) does not apply.
* **A path CSV.** Columns ``t [s]``, ``x [m]``, ``y [m]`` and optionally
  ``w2z [rad/s]`` (0 without it); ``t`` starts at 0 and increases strictly, and no
  value is NaN. The path is the cubic B-spline through the rows
  (:class:`sphere_ocp.sim.paths.TablePath`), so the run passes through every row.
  Other columns are ignored (a plan's ``solution.csv`` is a valid path). The
  duration is the last ``t``; the robot is the paper's unless one is given.

Both start as the spec's inverse run does: the platform upright and not rotating, the
shell's quaternion (1, 0, 0, 0), rolling with the path's initial velocity; a
problem's ``initial`` section is not read.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.model import RobotParams, SphereRobot
from sphere_ocp.ocp.guess.guesses import inverse_spin
from sphere_ocp.ocp.problem.ocp_problem import load_problem, model_of
from sphere_ocp.ocp.problem.reference import TABLE_MIN_ROWS, Reference
from sphere_ocp.schema import SAMPLE_RATE_HZ, TIME_COLUMN
from sphere_ocp.sim.inverse import InverseRun, run_inverse
from sphere_ocp.state import STATE_NAMES, W2Z

log = logging.getLogger(__name__)

PROBLEM_SUFFIXES = (".yaml", ".yml")
"""File suffixes read as a problem; ``.csv`` is read as a path."""
PATH_COLUMNS: tuple[str, ...] = (TIME_COLUMN, *STATE_NAMES[0:2])
"""The columns a path CSV needs: ``t``, ``x``, ``y``."""
SPIN_COLUMN: str = STATE_NAMES[W2Z]
"""The optional spin column of a path CSV, ``w2z`` [rad/s]."""


@dataclass(frozen=True)
class InverseSource:
    """An inverse run's input.

    Attributes
    ----------
    kind : {"problem", "path"}
    file : str
        The problem YAML or the path CSV.
    robot : SphereRobot
    reference : Reference
        The path of the shell centre (its ``symbolic`` gives the run's path).
    spin : callable or None
        ``spin(t) -> (w2z, w2z')``; None: no spin.
    spin_source : str
        Where the spin comes from, for the summary (e.g. ``"heading spin, value 0"``).
    duration : float
        Length of the run [s], a whole number of 100 Hz samples.
    tilt_limit_deg : float or None
        The problem's ``limits.tilt_max_deg`` (None for a path, or without one): a
        plan's limit, reported against the run's tilt, not imposed on it.
    """

    kind: str
    file: str
    robot: SphereRobot
    reference: Reference
    spin: Callable[[ca.MX], tuple] | None
    spin_source: str
    duration: float
    tilt_limit_deg: float | None = None

    def describe(self) -> dict:
        """The source for ``summary.json``."""
        ref = self.reference
        what = ref.path.kind if ref.kind == "path" and ref.path is not None else ref.kind
        return {"kind": self.kind, "file": self.file, "reference": what, "spin": self.spin_source}


def _check_duration(value: float, file: str, key: str) -> float:
    n = value * SAMPLE_RATE_HZ
    if not (math.isfinite(value) and value > 0) or abs(n - round(n)) > 1e-6:
        raise ConfigError(
            f"expected a positive multiple of 0.01 s (the CSV's 100 Hz samples), got {value!r}",
            file=file, key=key,
        )  # fmt: skip
    return round(n) / SAMPLE_RATE_HZ


def _from_problem(path: Path, robot: RobotParams | None, duration: float | None):
    file = str(path)
    problem = load_problem(path, robot=robot)
    if problem.reference is None:
        raise ConfigError("the inverse needs a path: this problem has no reference",
                          file=file, key="reference")  # fmt: skip
    horizon = _check_duration(float(problem.horizon.initial), file, "horizon.duration")
    if duration is not None and duration > horizon + 1e-9:
        raise ConfigError(f"--duration {duration:g} s is longer than the problem's horizon of "
                          f"{horizon:g} s", file=file, key="horizon.duration")  # fmt: skip
    run = horizon if duration is None else duration
    ref = problem.reference
    if not ref.covers(run):
        # reference.extend: hold lets a plan hold the table; the inverse follows the
        # table's B-spline itself, so it needs the rows over the whole run.
        raise ConfigError(
            f"reference file {ref.source}: the table runs from t = {ref.t[0]:g} to "
            f"{ref.t[-1]:g} s, but the inverse runs from 0 to {run:g} s; the inverse needs "
            "the table over its whole run (reference.extend: hold is for planning only)",
            file=file, key="reference.file",
        )  # fmt: skip
    hd = problem.heading_term
    spin = inverse_spin(problem)
    if hd is None:
        what = "none (no heading): w2z = 0"
    elif hd.kind == "spin":
        column = ref.kind == "table" and bool(ref.heading)
        what = (
            "heading spin: the reference's w2z column"
            if column
            else (f"heading spin: w2z = {0.0 if hd.value is None else hd.value:g} rad/s")
        )
    else:
        what = f"heading {hd.kind}: w2z = 0 (the shell rolls without spinning)"
    return InverseSource(
        "problem", file, model_of(problem), ref, spin, what,
        horizon if duration is None else duration, problem.limits.tilt_max_deg,
    )  # fmt: skip


def _from_csv(path: Path, robot: RobotParams | None, duration: float | None):
    file = str(path)
    try:
        cols = read_csv(path, allow_nonfinite=True)  # the columns used are checked below
    except (OSError, ValueError) as exc:
        raise ConfigError(f"not a CSV of numbers with a 'name [unit]' header ({exc})",
                          file=file) from None  # fmt: skip
    missing = [c for c in PATH_COLUMNS if c not in cols]
    if missing:
        raise ConfigError(
            f"a path CSV needs the columns {', '.join(PATH_COLUMNS)} ({SPIN_COLUMN} optional); "
            f"missing: {', '.join(missing)}", file=file, key=missing[0],
        )  # fmt: skip
    used = [*PATH_COLUMNS, *([SPIN_COLUMN] if SPIN_COLUMN in cols else [])]
    ignored = [c for c in cols if c not in used]
    if ignored:
        log.info("%s: columns ignored: %s", file, ", ".join(ignored))
    for name in used:
        bad = ~np.isfinite(cols[name])
        if np.any(bad):
            row = int(np.argmax(bad))
            raise ConfigError(f"not a finite number in data row {row + 1}", file=file, key=name)
    t = cols[TIME_COLUMN]
    if len(t) < TABLE_MIN_ROWS:
        raise ConfigError(f"a path needs at least {TABLE_MIN_ROWS} rows (its cubic B-spline), "
                          f"got {len(t)}", file=file, key=TIME_COLUMN)  # fmt: skip
    if abs(t[0]) > 1e-9:
        raise ConfigError(f"the path must start at t = 0, not {t[0]:g} s", file=file,
                          key=TIME_COLUMN)  # fmt: skip
    steps = np.diff(t)
    if not np.all(steps > 0):
        row = int(np.argmax(~(steps > 0))) + 2
        raise ConfigError(f"t must increase strictly; it does not at data row {row} "
                          f"(t = {t[row - 1]:g} s)", file=file, key=TIME_COLUMN)  # fmt: skip
    end = float(t[-1])
    if duration is None:
        duration = _check_duration(end, file, TIME_COLUMN + " (its last value, the duration)")
    elif duration > end + 1e-9:
        raise ConfigError(f"--duration {duration:g} s is longer than the path, which ends at "
                          f"t = {end:g} s", file=file, key=TIME_COLUMN)  # fmt: skip
    has_spin = SPIN_COLUMN in cols
    ref = Reference(
        kind="table", t=tuple(t), x=tuple(cols["x"]), y=tuple(cols["y"]),
        heading=tuple(cols[SPIN_COLUMN]) if has_spin else (),
        heading_column=SPIN_COLUMN if has_spin else "", source=file,
    )  # fmt: skip
    params = RobotParams.paper() if robot is None else robot
    return InverseSource(
        "path", file, SphereRobot(params), ref, ref.heading_symbolic if has_spin else None,
        f"the path's {SPIN_COLUMN} column" if has_spin else "none: w2z = 0", duration,
    )  # fmt: skip


def load_inverse_source(
    path: str | Path, robot: RobotParams | None = None, duration: float | None = None
) -> InverseSource:
    """Read a problem YAML or a path CSV for the inverse (see the module's docstring).

    Parameters
    ----------
    path : path-like
        ``*.yaml``/``*.yml``: a problem; ``*.csv``: a path.
    robot : RobotParams, optional
        Replaces the problem's robot, or the paper's for a path.
    duration : float, optional
        A shorter run [s] (a multiple of 0.01 s, at most the problem's horizon or the
        path's last ``t``).

    Raises
    ------
    ConfigError
        Naming the file and the key or column: a missing file, a problem without a
        reference, a CSV without ``t``/``x``/``y``, a NaN, a ``t`` that does not
        increase, a duration that is not a multiple of 0.01 s.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError("file not found", file=str(p))
    if duration is not None:
        duration = _check_duration(float(duration), str(p), "--duration")
    suffix = p.suffix.lower()
    if suffix in PROBLEM_SUFFIXES:
        return _from_problem(p, robot, duration)
    if suffix == ".csv":
        return _from_csv(p, robot, duration)
    raise ConfigError(f"expected a problem ({', '.join(PROBLEM_SUFFIXES)}) or a path (.csv), "
                      f"got {p.suffix or 'no suffix'!r}", file=str(p))  # fmt: skip


def run_source(
    source: InverseSource,
    *,
    tilt_limit_deg: float | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    compile: bool = True,
) -> InverseRun:
    """The under-actuated inverse along ``source`` (:func:`~sphere_ocp.sim.inverse.run_inverse`).

    A motion that leaves the domain (cos q2 near 0, a CVODES failure, a tilt past
    ``tilt_limit_deg``) returns its samples up to there, with ``error`` set.
    """
    log.info(
        "inverse dynamics along %s for %g s (%s); the first run compiles its ODE (~10 s)",
        source.file, source.duration, "compiled C" if compile else "CasADi's virtual machine",
    )  # fmt: skip
    return run_inverse(
        source.robot, source.reference.symbolic, source.duration, spin=source.spin,
        tilt_limit_deg=tilt_limit_deg, rtol=rtol, atol=atol, compile=compile,
    )  # fmt: skip
