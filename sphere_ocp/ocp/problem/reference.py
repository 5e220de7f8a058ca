"""The reference motion a tracking problem follows, and its heading term.

:class:`Reference` is the shell centre's reference ``(x_r, y_r)(t)`` (the paper's
S-curve, a table, or a built-in path), :class:`Heading` what the cost does with the
heading; :func:`spec_initial_state` is the spec's initial state at a reference's start.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from sphere_ocp.errors import ConfigError, shown
from sphere_ocp.model import SphereRobot
from sphere_ocp.sim.paper import initial_wheel_rates
from sphere_ocp.sim.paths import Path, TablePath, WaypointPath, clamp_time
from sphere_ocp.sim.reference import SCurve
from sphere_ocp.state import INDEX, STATE_NAMES, W2Z, WHEEL_RATES, XY, XY_RATES
from sphere_ocp.values import number

REFERENCE_KINDS: tuple[str, ...] = ("s_curve", "table", "path")
TABLE_EXTENDS: tuple[str, ...] = ("none", "hold")
"""What a table does outside its rows: ``none``, it must cover the horizon; ``hold``, it
is held at its first row before it and at its last row after it."""
TABLE_MIN_ROWS = 4
"""The fewest rows a table may have: its cubic B-spline needs four."""
_COVER_TOL = 1e-9
"""Relative slack [s per s of horizon] on a table's first and last times (a CSV's
12 significant digits)."""
HEADING_KINDS: tuple[str, ...] = ("spin", "platform_yaw", "shell_q4")
HEADING_COLUMNS: dict[str, tuple[str, str]] = {
    "spin": ("w2z", "rad/s"),
    "platform_yaw": ("q1", "rad"),
    "shell_q4": ("q4", "rad"),
}
"""For each heading kind, the reference column it reads (and its unit): a reference
CSV's ``w2z [rad/s]``, ``q1 [rad]`` or ``q4 [rad]``; a plan's CSV writes it back as
``w2z_ref``, ``q1_ref`` or ``q4_ref``."""
HEADING_KIND_OF_COLUMN = {col: kind for kind, (col, _) in HEADING_COLUMNS.items()}


@dataclass(frozen=True)
class Heading:
    """What a plan holds the robot's heading to (model-spec, "Heading").

    Parameters
    ----------
    kind : {"spin", "platform_yaw", "shell_q4"}
        ``spin``: the shell's angular velocity about the vertical, w2z [rad/s];
        ``platform_yaw``: the platform's heading q1 [rad]; ``shell_q4``: the shell's
        Euler heading q4 [rad], the paper's, defined only while cos q5 != 0.
    weight : float or None
        Cost weight, per (rad/s)^2 (spin) or per rad^2; None: the tracking weight.
    value : float or None
        A constant reference [rad/s or rad]; None: the reference table's column for
        this kind if it has one, else 0.
    """

    kind: str = "spin"
    weight: float | None = None
    value: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in HEADING_KINDS:
            raise ConfigError(
                f"expected one of {', '.join(HEADING_KINDS)}, got {self.kind!r}",
                key="heading.kind",
            )
        if self.weight is not None:
            w = number(self.weight, "heading.weight", nonnegative=True)
            object.__setattr__(self, "weight", w)
        if self.value is not None:
            object.__setattr__(self, "value", number(self.value, "heading.value"))

    @property
    def column(self) -> str:
        """The reference column this kind reads (``w2z``, ``q1`` or ``q4``)."""
        return HEADING_COLUMNS[self.kind][0]

    @property
    def unit(self) -> str:
        """The unit of the heading quantity."""
        return HEADING_COLUMNS[self.kind][1]


@dataclass(frozen=True)
class Reference:
    """A reference motion of the shell centre, ``(x_r, y_r)(t)``, with an optional
    heading column.

    Parameters
    ----------
    kind : {"s_curve", "table", "path"}
        The paper's analytic S-curve, a table (a CSV file), or a built-in path
        (line, circle, figure-eight, lane change, waypoints: :mod:`sphere_ocp.sim.paths`).
    s_curve : SCurve or None
        The analytic curve (``kind == "s_curve"``).
    t, x, y : tuple of float
        Tabulated samples [s, m, m] (``kind == "table"``), at least
        :data:`TABLE_MIN_ROWS`, linearly interpolated (and along a cubic B-spline where
        the acceleration is needed), held constant outside their range.
    heading : tuple of float
        The table's heading column (``heading_column``), or empty.
    heading_column : str
        ``"w2z"``, ``"q1"`` or ``"q4"``: which heading quantity the table gives
        (see :data:`HEADING_COLUMNS`), or "".
    q4 : tuple of float
        Former spelling of a ``q4`` heading column (kept for scripts).
    path : Path, WaypointPath or None
        The built-in path (``kind == "path"``).
    source : str
        Where the table came from (for messages).
    extend : {"none", "hold"}
        A table's behaviour outside its rows (see :data:`TABLE_EXTENDS`); a problem
        checks it against its horizon (:meth:`check_covers`).
    """

    kind: str = "s_curve"
    s_curve: SCurve | None = None
    t: tuple[float, ...] = ()
    x: tuple[float, ...] = ()
    y: tuple[float, ...] = ()
    q4: tuple[float, ...] = ()
    source: str = ""
    heading: tuple[float, ...] = ()
    heading_column: str = ""
    path: Path | WaypointPath | None = None
    extend: str = "none"

    def __post_init__(self) -> None:
        if self.kind not in REFERENCE_KINDS:
            raise ConfigError(
                f"expected one of {', '.join(REFERENCE_KINDS)}, got {self.kind!r}", key="kind"
            )
        if self.kind == "s_curve" and self.s_curve is None:
            object.__setattr__(self, "s_curve", SCurve())
        if self.kind == "path" and self.path is None:
            raise ConfigError("a built-in path reference needs its path", key="kind")
        if self.kind == "table":
            if self.q4 and not self.heading:
                object.__setattr__(self, "heading", tuple(self.q4))
                object.__setattr__(self, "heading_column", "q4")
            t = np.asarray(self.t, dtype=float)
            n = len(t)
            cols = ("x", "y", "heading") if self.heading else ("x", "y")
            if any(len(getattr(self, k)) != n for k in cols):
                raise ConfigError("the table's columns have different lengths", file=self.source)
            if n < TABLE_MIN_ROWS:
                raise ConfigError(
                    f"a table needs at least {TABLE_MIN_ROWS} rows of t, x, y (its cubic "
                    f"B-spline), got {n}",
                    file=self.source,
                )
            if not np.all(np.diff(t) > 0):
                raise ConfigError("the column t must increase strictly", file=self.source)
            if self.heading and self.heading_column not in ("w2z", "q1", "q4"):
                raise ConfigError(
                    f"expected a heading column w2z, q1 or q4, got {self.heading_column!r}",
                    file=self.source,
                )
        if self.extend not in TABLE_EXTENDS:
            raise ConfigError(
                f"expected one of {', '.join(TABLE_EXTENDS)}, got {shown(self.extend)}",
                key="extend",
            )

    def covers(self, end: float) -> bool:
        """Whether the reference is defined over ``[0, end]`` [s] without extension: always
        for an analytic reference or a path, for a table if its rows span it."""
        if self.kind != "table":
            return True
        slack = _COVER_TOL * max(1.0, abs(end))
        return float(self.t[0]) <= slack and float(self.t[-1]) >= end - slack

    def check_covers(self, end: float) -> None:
        """Refuse a table that does not cover ``[0, end]`` [s] unless it is extended
        (``extend="hold"``).

        Raises
        ------
        ConfigError
            Naming the table's source, its first and last times and ``end``.
        """
        if self.extend == "hold" or self.covers(end):
            return
        raise ConfigError(
            f"the table runs from t = {self.t[0]:g} to {self.t[-1]:g} s, but the horizon from "
            f"0 to {end:g} s; cover the horizon, or set reference.extend: hold to hold its "
            "first and last rows",
            file=self.source or None,
        )

    def _table(self, t: np.ndarray, names: tuple[str, ...], derivative: bool = False):
        tt = np.asarray(self.t)
        out = []
        for k in names:
            vals = np.asarray(getattr(self, k)) if getattr(self, k) else 0.0 * tt
            out.append(np.interp(t, tt, np.gradient(vals, tt) if derivative else vals))
        return np.column_stack(out)

    def evaluate(self, t) -> np.ndarray:
        """``(x_r, y_r, h_r)`` at times ``t``: array ``(len(t), 3)``; ``h_r`` is the
        table's heading column, 0 without one (and for the analytic references)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.kind == "table":
            return self._table(t, ("x", "y", "heading"))
        pos, _, _ = self.motion(t)
        return np.column_stack([pos, 0.0 * t])

    def velocity(self, t) -> np.ndarray:
        """``(x_r', y_r', h_r')`` at times ``t`` (finite differences for a table)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.kind == "table":
            return self._table(t, ("x", "y", "heading"), derivative=True)
        _, vel, _ = self.motion(t)
        return np.column_stack([vel, 0.0 * t])

    def acceleration(self, t) -> np.ndarray:
        """``(x_r'', y_r'')`` at times ``t``, (n, 2) [m/s^2] (a table's from its B-spline)."""
        return self.motion(t)[2]

    def motion(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of the shell centre, three (n, 2) arrays."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        f = self._motion_function
        out = f.map(len(t))(t[None, :])
        return tuple(np.array(o).T for o in out)  # type: ignore[return-value]

    @cached_property
    def _motion_function(self) -> ca.Function:
        tsym = ca.MX.sym("t")
        pos, vel, acc = self.symbolic(tsym)
        return ca.Function("reference_motion", [tsym], [pos, vel, acc])

    def symbolic(self, t):
        """``(pos, vel, acc)``: (2,) CasADi columns of the MX symbol ``t``, the exact
        derivatives of the analytic references and of a table's cubic B-spline (the
        under-actuated inverse needs the acceleration)."""
        if self.kind == "s_curve":
            assert self.s_curve is not None  # set in __post_init__
            pos, vel, acc = self.s_curve.symbolic(t)
            return (ca.vertcat(pos[0], pos[1]), ca.vertcat(vel[0], vel[1]),
                    ca.vertcat(acc[0], acc[1]))  # fmt: skip
        if self.kind == "path":
            assert self.path is not None
            return self.path.symbolic(t)
        return TablePath(self.t, self.x, self.y).symbolic(t)

    def heading_symbolic(self, t):
        """``(h, h')`` of the table's heading column as a B-spline of the MX symbol ``t``."""
        if not self.heading:
            return ca.MX(0.0), ca.MX(0.0)
        tt = [float(v) for v in self.t]
        f = ca.interpolant("ref_heading", "bspline", [tt], [float(v) for v in self.heading])
        h = f(clamp_time(t, tt[0], tt[-1]))
        return h, ca.jacobian(h, t)


def spec_initial_state(robot: SphereRobot, reference: Reference) -> np.ndarray:
    """The spec's initial state for a reference: at the reference's start, all angles 0,
    quat = (1, 0, 0, 0), platform not rotating, shell rolling with the reference velocity.

    The shell's spin w2z starts at the reference's: its ``w2z`` column, the rate of its
    ``q4`` column, else 0."""
    X0 = np.zeros(len(STATE_NAMES))
    pos = reference.evaluate(0.0)[0]
    vel = reference.velocity(0.0)[0]
    if reference.heading_column == "w2z":
        w2z = pos[2]
    elif reference.heading_column == "q4":
        w2z = vel[2]
    else:
        w2z = 0.0
    X0[XY] = pos[0], pos[1]
    X0[INDEX["quat_w"]] = 1.0
    X0[XY_RATES] = vel[0], vel[1]
    X0[W2Z] = w2z
    X0[WHEEL_RATES] = initial_wheel_rates(robot, (vel[0], vel[1]), w2z)
    return X0
