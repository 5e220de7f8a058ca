"""Problem description of the planner: frozen, validated dataclasses.

Units: SI throughout (m, s, rad, N m, W); the tilt limit is in degrees
(``tilt_max_deg``). States are named as in :data:`sphere_ocp.state.STATE_NAMES`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.motor import DcMotor, GearedMotor
from sphere_ocp.model.params import DriveParams, RobotParams
from sphere_ocp.ocp.obstacles import (
    DEFAULT_MARGIN_M,
    POINT_ALLOWANCE_M,
    Obstacle,
    ViaPoint,
    mesh_with_times,
)
from sphere_ocp.sim.paper import initial_wheel_rates
from sphere_ocp.sim.paths import Path, TablePath, WaypointPath, clamp_time
from sphere_ocp.sim.reference import SCurve
from sphere_ocp.state import INDEX, STATE_NAMES, W2Z, WHEEL_RATES, XY, XY_RATES
from sphere_ocp.values import number, optional_positive

SCHEMES: tuple[str, ...] = ("radau", "trapezoidal", "hermite-simpson")
GUESS_KINDS: tuple[str, ...] = ("auto", "reference", "file", "straight", "kinematic", "inverse")
LINEAR_SOLVERS: tuple[str, ...] = ("mumps", "spral")
TRANSCRIPTIONS: tuple[str, ...] = ("lifted", "condensed")
#: ``solver.mu_globalization``: ``auto`` or one of IPOPT's ``adaptive_mu_globalization``.
MU_GLOBALIZATIONS: tuple[str, ...] = (
    "auto", "kkt-error", "obj-constr-filter", "never-monotone-mode",
)  # fmt: skip


REFERENCE_KINDS: tuple[str, ...] = ("s_curve", "table", "path")
HEADING_KINDS: tuple[str, ...] = ("spin", "platform_yaw", "shell_q4")
HEADING_COLUMNS: dict[str, tuple[str, str]] = {
    "spin": ("w2z", "rad/s"),
    "platform_yaw": ("q1", "rad"),
    "shell_q4": ("q4", "rad"),
}
"""For each heading kind, the reference column it reads (and its unit): a reference
CSV's ``w2z [rad/s]``, ``q1 [rad]`` or ``q4 [rad]``; a plan's CSV writes it back as
``w2z_ref``, ``q1_ref`` or ``q4_ref``."""
_KIND_OF_COLUMN = {col: kind for kind, (col, _) in HEADING_COLUMNS.items()}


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
        Tabulated samples [s, m, m] (``kind == "table"``), linearly interpolated
        and held constant outside their range.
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
            if n < 2 or any(len(getattr(self, k)) != n for k in cols):
                raise ConfigError("a table needs >= 2 rows of t, x, y", file=self.source)
            if not np.all(np.diff(t) > 0):
                raise ConfigError("the column t must increase strictly", file=self.source)
            if self.heading and self.heading_column not in ("w2z", "q1", "q4"):
                raise ConfigError(
                    f"expected a heading column w2z, q1 or q4, got {self.heading_column!r}",
                    file=self.source,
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


@dataclass(frozen=True)
class Horizon:
    """Fixed horizon (``duration``) or free between ``t_min`` and ``t_max`` [s].

    ``guess`` is the horizon of the initial guess when the horizon is free; without
    it the planner derives one from the route and the robot's limits
    (:func:`sphere_ocp.ocp.routes.guess_horizon`).
    """

    duration: float | None = 10.0
    t_min: float | None = None
    t_max: float | None = None
    guess: float | None = None

    def __post_init__(self) -> None:
        d = optional_positive(self.duration, "horizon.duration")
        lo = optional_positive(self.t_min, "horizon.min")
        hi = optional_positive(self.t_max, "horizon.max")
        gs = optional_positive(self.guess, "horizon.guess")
        if d is None:
            if lo is None or hi is None:
                raise ConfigError("give either duration or both min and max", key="horizon")
            if not lo < hi:
                raise ConfigError(f"expected min < max, got {lo} and {hi}", key="horizon")
            if gs is not None and not lo <= gs <= hi:
                raise ConfigError(f"guess {gs} outside [{lo}, {hi}]", key="horizon.guess")
        elif lo is not None or hi is not None:
            raise ConfigError("duration excludes min and max", key="horizon")
        for name, val in (("duration", d), ("t_min", lo), ("t_max", hi), ("guess", gs)):
            object.__setattr__(self, name, val)

    @property
    def free(self) -> bool:
        """True when the final time is a decision variable."""
        return self.duration is None

    @property
    def initial(self) -> float:
        """The duration, or a free horizon's ``guess`` (the middle of ``[min, max]``
        without one) [s]. The planner's guess horizon, which knows the route and the
        robot, is :func:`sphere_ocp.ocp.routes.guess_horizon`."""
        if self.duration is not None:
            return self.duration
        if self.guess is not None:
            return self.guess
        assert self.t_min is not None and self.t_max is not None  # checked when built
        return 0.5 * (self.t_min + self.t_max)


@dataclass(frozen=True)
class Discretisation:
    """Scheme and mesh.

    Parameters
    ----------
    scheme : {"radau", "trapezoidal", "hermite-simpson"}
    N : int
        Number of mesh intervals (>= 1).
    degree : int
        Degree of the Radau collocation polynomial, 1..5 (ignored by the others).
    mesh : tuple of float or None
        N + 1 strictly increasing fractions of the horizon from 0 to 1; None is uniform.
    tolerance : float or None
        Refine the mesh until the error estimate of every interval is at most this
        (:mod:`sphere_ocp.ocp.mesh`; m and rad); None (the default) solves on the mesh
        as given, and refines it only if the plan fails its certificate (``refine``).
    max_rounds : int
        Largest number of refinements (re-solves) after the first solve, 1..20.
    refine : bool
        Without a ``tolerance``: refine the mesh of a converged plan whose certificate
        fails a deviation or the quaternion's norm
        (:func:`sphere_ocp.ocp.mesh.refine_uncertified`); False keeps the mesh.
    """

    scheme: str = "radau"
    N: int = 100
    degree: int = 3
    mesh: tuple[float, ...] | None = None
    tolerance: float | None = None
    max_rounds: int = 5
    refine: bool = True

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ConfigError(
                f"expected one of {', '.join(SCHEMES)}, got {self.scheme!r}", key="scheme"
            )
        if isinstance(self.N, bool) or not isinstance(self.N, (int, np.integer)) or self.N < 1:
            raise ConfigError(f"expected an integer >= 1, got {self.N!r}", key="N")
        if (
            isinstance(self.degree, bool)
            or not isinstance(self.degree, (int, np.integer))
            or not 1 <= self.degree <= 5
        ):
            raise ConfigError(f"expected an integer in 1..5, got {self.degree!r}", key="degree")
        object.__setattr__(self, "N", int(self.N))
        object.__setattr__(self, "degree", int(self.degree))
        if self.mesh is not None:
            m = np.asarray(self.mesh, dtype=float)
            if m.shape != (self.N + 1,):
                raise ConfigError(
                    f"expected N + 1 = {self.N + 1} numbers, got {m.size}", key="mesh"
                )
            if abs(m[0]) > 1e-12 or abs(m[-1] - 1) > 1e-12 or not np.all(np.diff(m) > 0):
                raise ConfigError("expected increasing fractions from 0 to 1", key="mesh")
            object.__setattr__(self, "mesh", tuple(float(v) for v in m))
        if self.tolerance is not None:
            tol = optional_positive(self.tolerance, "tolerance")
            if tol is None or not tol < 1.0:
                raise ConfigError(
                    f"expected a number in (0, 1) [m, rad], got {self.tolerance!r}",
                    key="tolerance",
                )
            object.__setattr__(self, "tolerance", tol)
        mr = self.max_rounds
        if isinstance(mr, bool) or not isinstance(mr, (int, np.integer)) or not 1 <= mr <= 20:
            raise ConfigError(f"expected an integer in 1..20, got {mr!r}", key="max_rounds")
        object.__setattr__(self, "max_rounds", int(mr))
        if not isinstance(self.refine, (bool, np.bool_)):
            raise ConfigError(f"expected true or false, got {self.refine!r}", key="refine")
        object.__setattr__(self, "refine", bool(self.refine))

    def fractions(self) -> np.ndarray:
        """The mesh as fractions of the horizon, (N + 1,)."""
        if self.mesh is None:
            return np.linspace(0.0, 1.0, self.N + 1)
        return np.asarray(self.mesh)


@dataclass(frozen=True)
class Limits:
    """Path limits; None means no limit.

    Parameters
    ----------
    tau_max : float
        |tau_j| <= tau_max [N m].
    speed_max : float or None
        |q_{6+j}'| <= speed_max [rad/s].
    power_max : float or None
        |tau_j q_{6+j}'| <= power_max [W].
    tilt_max_deg : float or None
        Angle between the platform's e3 and the vertical, cos(tilt) = cos q2 cos q3 [deg].
    """

    tau_max: float = 1.0
    speed_max: float | None = None
    power_max: float | None = None
    tilt_max_deg: float | None = None

    def __post_init__(self) -> None:
        tm = optional_positive(self.tau_max, "limits.tau_max")
        if tm is None:
            raise ConfigError("a torque limit is required", key="limits.tau_max")
        object.__setattr__(self, "tau_max", tm)
        object.__setattr__(self, "speed_max", optional_positive(self.speed_max, "limits.speed_max"))
        object.__setattr__(self, "power_max", optional_positive(self.power_max, "limits.power_max"))
        tilt = optional_positive(self.tilt_max_deg, "limits.tilt_max_deg")
        if tilt is not None and tilt >= 85.0:
            raise ConfigError(
                f"expected a tilt limit < 85 deg, got {tilt}", key="limits.tilt_max_deg"
            )
        object.__setattr__(self, "tilt_max_deg", tilt)


@dataclass(frozen=True)
class CostWeights:
    """Weights of the cost terms (each >= 0).

    ``J = tracking * int((x - x_r)^2 + (y - y_r)^2 + (q4 - q4_r)^2) dt
    + effort * int(sum tau_j^2) dt + work * int(sum max(tau_j q_{6+j}', 0)) dt
    + time * t_f + copper_loss * int(sum R_m (tau_j / (G eta k_t))^2) dt``.

    The copper-loss term [J] needs a motor (:class:`MotorSpec`). The heading term
    ``h`` is w2z, q1 or q4 (:class:`Heading`), weighted by the tracking weight unless
    the heading says otherwise.
    """

    tracking: float = 0.0
    effort: float = 0.0
    work: float = 0.0
    time: float = 0.0
    copper_loss: float = 0.0

    def __post_init__(self) -> None:
        for name in ("tracking", "effort", "work", "time", "copper_loss"):
            v = number(getattr(self, name), f"cost.{name}")
            if v < 0:
                raise ConfigError(f"expected a weight >= 0, got {v}", key=f"cost.{name}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class MotorSpec:
    """The DC motor and gear driving each wheel (the same for the three wheels).

    Wheel torque ``tau`` [N m] and wheel speed ``w`` [rad/s] are limited by the
    motor's envelope through the gear,

        |tau| <= G eta k_t min(I_max, (V - k_e G |w|) / R_m),   k_e = k_t,

    which the planner imposes as the bound ``|tau| <= G eta k_t I_max``
    (:attr:`current_limit_torque`) and ``|tau| + torque_speed_slope |w| <= stall_torque``.
    The physics is the model's (:attr:`geared_motor`, a
    :class:`~sphere_ocp.model.motor.GearedMotor`); this class is the problem file's
    ``motor`` section, with where the motor came from.

    Parameters
    ----------
    name : str
        The motor's name (catalog entry, or "inline").
    k_t : float
        Torque constant [N m/A]; the back-EMF constant k_e [V s/rad] equals it.
    R_m : float
        Terminal resistance [ohm].
    V : float
        Supply voltage [V].
    I_max : float
        Current limit [A].
    rotor_inertia : float
        Rotor's axial inertia [kg m^2] (>= 0).
    ratio : float
        Gear ratio G (motor speed = G * wheel speed).
    efficiency : float
        Gear efficiency eta in (0, 1].
    gearhead : str
        The gearhead's name (catalog entry), or "".
    rotor_dynamics : bool
        Model the rotors (``SphereRobot(params, drive=DriveParams(G, rotor_inertia))``).
    catalog : str
        The catalog file the motor came from, or "".
    """

    name: str = "inline"
    k_t: float = 0.0
    R_m: float = 0.0
    V: float = 0.0
    I_max: float = 0.0
    rotor_inertia: float = 0.0
    ratio: float = 1.0
    efficiency: float = 1.0
    gearhead: str = ""
    rotor_dynamics: bool = True
    catalog: str = ""

    def __post_init__(self) -> None:
        for name in ("k_t", "R_m", "V", "I_max", "ratio", "efficiency"):
            v = optional_positive(getattr(self, name), f"motor.{name}")
            if v is None:
                raise ConfigError("a positive number is required", key=f"motor.{name}")
            object.__setattr__(self, name, v)
        if self.efficiency > 1.0:
            raise ConfigError(
                f"expected an efficiency in (0, 1], got {self.efficiency}", key="motor.efficiency"
            )
        J = number(self.rotor_inertia, "motor.rotor_inertia")
        if J < 0:
            raise ConfigError(f"expected a value >= 0, got {J}", key="motor.rotor_inertia")
        object.__setattr__(self, "rotor_inertia", J)
        if not isinstance(self.rotor_dynamics, bool):
            raise ConfigError(
                f"expected true or false, got {self.rotor_dynamics!r}", key="motor.rotor_dynamics"
            )

    @cached_property
    def geared_motor(self) -> GearedMotor:
        """The motor's physics through the gear, at the wheel (the model's motor)."""
        dc = DcMotor(self.k_t, self.R_m, self.V, self.I_max, self.rotor_inertia)
        return GearedMotor(dc, self.ratio, self.efficiency)

    @property
    def k_e(self) -> float:
        """Back-EMF constant [V s/rad] (= k_t in SI units)."""
        return self.geared_motor.motor.k_e

    @property
    def current_limit_torque(self) -> float:
        """Current-limited wheel torque ``G eta k_t I_max`` [N m]."""
        return self.geared_motor.current_limit_torque

    @property
    def stall_torque(self) -> float:
        """Wheel stall torque of the voltage limit ``G eta k_t V / R_m`` [N m]."""
        return self.geared_motor.stall_torque

    @property
    def torque_speed_slope(self) -> float:
        """Slope ``G eta k_t k_e G / R_m`` of the voltage limit at the wheel [N m s/rad]."""
        return self.geared_motor.torque_speed_slope

    @property
    def no_load_speed(self) -> float:
        """Wheel speed where the voltage limit reaches zero torque, ``V / (k_e G)`` [rad/s]."""
        return self.geared_motor.no_load_speed

    @property
    def peak_torque(self) -> float:
        """The envelope's top at the wheel, ``min(current_limit_torque, stall_torque)`` [N m]."""
        return self.geared_motor.peak_torque

    @property
    def copper_coefficient(self) -> float:
        """``R_m / (G eta k_t)^2`` [W/(N m)^2]: copper loss per wheel torque squared."""
        return self.geared_motor.copper_coefficient

    def drive(self) -> DriveParams:
        """The rotors as the model's drive, ``DriveParams(G, rotor_inertia)``."""
        return self.geared_motor.drive()

    def torque_limit(self, w) -> np.ndarray:
        """Envelope ``G eta k_t min(I_max, (V - k_e G |w|) / R_m)`` [N m] at wheel speeds ``w``."""
        return self.geared_motor.torque_limit(w)

    def torque_margin(self, w, tau) -> np.ndarray:
        """``torque_limit(w) - |tau|`` [N m]: >= 0 inside the envelope."""
        return self.geared_motor.torque_margin(w, tau)

    def to_dict(self) -> dict:
        """Plain numbers for ``solve_info.json``."""
        return {
            "name": self.name, "gearhead": self.gearhead, "ratio": self.ratio,
            "efficiency": self.efficiency, "k_t_Nm_A": self.k_t, "R_m_ohm": self.R_m,
            "V_V": self.V, "I_max_A": self.I_max, "rotor_inertia_kg_m2": self.rotor_inertia,
            "rotor_dynamics": self.rotor_dynamics, "catalog": self.catalog,
            "tau_peak_Nm": self.current_limit_torque, "stall_torque_Nm": self.stall_torque,
            "no_load_wheel_speed_rad_s": self.no_load_speed,
        }  # fmt: skip


@dataclass(frozen=True)
class StateConstraint:
    """``lower <= state <= upper`` at one end of the horizon (equal bounds fix it)."""

    name: str
    lower: float
    upper: float

    def __post_init__(self) -> None:
        if self.name not in STATE_NAMES:
            raise ConfigError(f"unknown state; allowed: {', '.join(STATE_NAMES)}", key=self.name)
        if self.lower > self.upper:
            raise ConfigError(f"lower bound {self.lower} > upper {self.upper}", key=self.name)


@dataclass(frozen=True)
class Guess:
    """Initial guess (:mod:`sphere_ocp.ocp.guess`).

    ``auto`` (the default): ``reference`` with a reference, else ``inverse``
    (:attr:`OcpProblem.guess_kind`).
    ``reference``: the under-actuated inverse dynamics along the reference (the
    paper's for the S-curve under ``shell_q4``), falling back to ``kinematic`` where it
    leaves its domain; ``kinematic``: the shell rolling along the reference with the
    platform upright and zero torque; ``file``: an earlier ``solution.npz``;
    ``straight``: along the reference's path if there is one, else the straight line
    between the boundary positions (or on at the initial velocity without a final
    position). Among obstacles, ``straight`` follows the route around them
    (:func:`sphere_ocp.ocp.guess.around_obstacles`); ``route`` picks the route: 0 the
    shortest, k the (k+1)-th shortest side word (which side of each zone it passes).
    ``inverse``: the under-actuated inverse dynamics along the path ``straight``
    follows (the route among obstacles, the cubic without them; ``reference`` along a
    reference): the platform swings and the torques are those that roll the shell
    along it, where ``straight``'s are zero; over a fixed horizon among obstacles the
    route is timed to slow down in its turns
    (:func:`sphere_ocp.ocp.obstacles.turn_limited_timing`). The measurements behind
    the default are in ``docs/benchmarks.md``."""

    kind: str = "auto"
    file: str | None = None
    route: int = 0

    def __post_init__(self) -> None:
        if self.kind not in GUESS_KINDS:
            raise ConfigError(f"expected one of {', '.join(GUESS_KINDS)}", key="guess.kind")
        if (
            isinstance(self.route, bool)
            or not isinstance(self.route, (int, np.integer))
            or (self.route < 0)
        ):
            raise ConfigError(f"expected an integer >= 0, got {self.route!r}", key="guess.route")
        if self.kind == "file" and not self.file:
            raise ConfigError("guess kind 'file' needs a file", key="guess.file")


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT options and compilation.

    Parameters
    ----------
    linear_solver : {"mumps", "spral"}
        IPOPT's linear solver.
    max_iter : int
    tol : float
        IPOPT ``tol`` (also its ``constr_viol_tol``).
    compile : bool
        Compile the per-interval Functions (when :mod:`sphere_ocp.codegen` provides it).
    warm_start_fixed_time : bool
        With a free horizon, first solve the effort problem at the guessed horizon
        and start the free-time solve from it (the default, False, solves the free
        horizon once, from the guess).
    transcription : {"lifted", "condensed"}
        The NLP of the collocation: every collocation state a variable (lifted,
        :mod:`sphere_ocp.ocp.transcription`) or only the mesh states and torques,
        the interval's inner states solved per interval (condensed,
        :mod:`sphere_ocp.ocp.condensed`; IPOPT only, the default). Same discretisation,
        same optimum.
    mu_globalization : str
        IPOPT's ``adaptive_mu_globalization``. ``auto`` (the default):
        ``never-monotone-mode`` without a reference (minimum time or energy),
        IPOPT's own default, ``obj-constr-filter``, for tracking.
    """

    linear_solver: str = "mumps"
    max_iter: int = 1000
    tol: float = 1e-8
    compile: bool = True
    warm_start_fixed_time: bool = False
    transcription: str = "condensed"
    mu_globalization: str = "auto"

    def __post_init__(self) -> None:
        if self.mu_globalization not in MU_GLOBALIZATIONS:
            raise ConfigError(
                f"expected one of {', '.join(MU_GLOBALIZATIONS)}, got {self.mu_globalization!r}",
                key="solver.mu_globalization",
            )
        if self.transcription not in TRANSCRIPTIONS:
            raise ConfigError(
                f"expected one of {', '.join(TRANSCRIPTIONS)}", key="solver.transcription"
            )
        if self.linear_solver not in LINEAR_SOLVERS:
            raise ConfigError(
                f"expected one of {', '.join(LINEAR_SOLVERS)}", key="solver.linear_solver"
            )
        mi = number(self.max_iter, "solver.max_iter")
        if isinstance(self.max_iter, bool) or int(mi) != mi or mi < 0:
            raise ConfigError(
                f"expected an integer >= 0, got {self.max_iter!r}", key="solver.max_iter"
            )
        object.__setattr__(self, "max_iter", int(self.max_iter))
        tol = optional_positive(self.tol, "solver.tol")
        object.__setattr__(self, "tol", tol)


@dataclass(frozen=True)
class OcpProblem:
    """One planning problem.

    Parameters
    ----------
    name : str
    robot : RobotParams
    horizon : Horizon
    discretisation : Discretisation
    limits : Limits
    cost : CostWeights
    reference : Reference or None
        Needed when ``cost.tracking > 0`` (and then the horizon must be fixed).
    initial, final : tuple of StateConstraint
        Boundary conditions; states not named are free.
    guess : Guess
    solver : SolverOptions
    motor : MotorSpec or None
        Motor and gear of the wheels: the torque-speed envelope is imposed, and with
        ``rotor_dynamics`` the rotors are part of the model (see :func:`model_of`).
    heading : Heading or None
        The heading term of the cost; None takes the default (:attr:`heading_term`).
    obstacles : tuple of Obstacle
        Circular keep-out zones (:mod:`sphere_ocp.ocp.obstacles`).
    obstacle_margin : float
        The margin [m] of a zone that gives none.
    via : tuple of ViaPoint
        Points to pass within a tolerance of; a timed one puts a mesh point at its
        time (the mesh, if not given, is made uniform between those times).
    """

    name: str = "problem"
    robot: RobotParams = field(default_factory=RobotParams.paper)
    horizon: Horizon = field(default_factory=Horizon)
    discretisation: Discretisation = field(default_factory=Discretisation)
    limits: Limits = field(default_factory=Limits)
    cost: CostWeights = field(default_factory=CostWeights)
    reference: Reference | None = None
    initial: tuple[StateConstraint, ...] = ()
    final: tuple[StateConstraint, ...] = ()
    guess: Guess = field(default_factory=Guess)
    solver: SolverOptions = field(default_factory=SolverOptions)
    motor: MotorSpec | None = None
    heading: Heading | None = None
    obstacles: tuple[Obstacle, ...] = ()
    obstacle_margin: float = DEFAULT_MARGIN_M
    via: tuple[ViaPoint, ...] = ()

    def __post_init__(self) -> None:
        self._check_obstacles_and_via()
        ref, hd = self.reference, self.heading_term
        if ref is not None and ref.kind == "table" and ref.heading and hd is not None:
            if ref.heading_column != hd.column:
                raise ConfigError(
                    f"the reference gives a {ref.heading_column} column, but the heading "
                    f"kind {hd.kind!r} reads {hd.column} [{hd.unit}]; set heading.kind to "
                    f"{_KIND_OF_COLUMN[ref.heading_column]!r} or drop the column",
                    file=ref.source or None, key="heading.kind",
                )  # fmt: skip
            if hd.value is not None:
                raise ConfigError(
                    f"give the {hd.column} reference either as the reference's column or as "
                    "heading.value, not both", key="heading.value",
                )  # fmt: skip
        path = None if ref is None else ref.path
        if path is not None and (
            self.horizon.free or abs(path.timing.duration - self.horizon.initial) > 1e-9
        ):
            raise ConfigError("a built-in path needs the fixed horizon it was made for",
                              key="horizon.duration")  # fmt: skip
        if self.cost.copper_loss > 0 and self.motor is None:
            raise ConfigError("a copper-loss cost needs a motor", key="cost.copper_loss")
        if self.cost.tracking > 0 and self.reference is None:
            raise ConfigError("a tracking cost needs a reference", key="reference")
        if self.cost.tracking > 0 and self.horizon.free:
            raise ConfigError("a tracking cost needs a fixed horizon", key="horizon")
        if self.cost.time > 0 and not self.horizon.free:
            raise ConfigError("a time cost needs a free horizon (min and max)", key="cost.time")
        if self.guess.kind in ("reference", "kinematic") and self.reference is None:
            raise ConfigError(f"guess kind {self.guess.kind!r} needs a reference",
                              key="guess.kind")  # fmt: skip
        if all(getattr(self.cost, k) == 0 for k in ("tracking", "effort", "work", "time",
                                                     "copper_loss")):  # fmt: skip
            raise ConfigError("every cost weight is zero", key="cost")
        for where, cons in (("initial", self.initial), ("final", self.final)):
            names = [c.name for c in cons]
            if len(set(names)) != len(names):
                raise ConfigError("a state is constrained twice", key=where)

    def _check_obstacles_and_via(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "via", tuple(self.via))
        m = number(self.obstacle_margin, "obstacle_margin", nonnegative=True)
        object.__setattr__(self, "obstacle_margin", m)
        for i, ob in enumerate(self.obstacles):
            if not isinstance(ob, Obstacle):
                raise ConfigError(f"expected an Obstacle, got {ob!r}", key=f"obstacles[{i}]")
        for i, v in enumerate(self.via):
            if not isinstance(v, ViaPoint):
                raise ConfigError(f"expected a ViaPoint, got {v!r}", key=f"via[{i}]")
        radii = self.keep_out_radii(allowance=True)
        for where, cons in (("initial", self.initial), ("final", self.final)):
            xy = [_fixed_value(cons, n) for n in ("x", "y")]
            if xy[0] is None or xy[1] is None:
                continue
            for i, ob in enumerate(self.obstacles):
                d = float(np.hypot(xy[0] - ob.x, xy[1] - ob.y))
                if d < radii[i]:
                    what = "start" if where == "initial" else "target"
                    raise ConfigError(
                        f"the {what} ({xy[0]:g}, {xy[1]:g}) m is inside obstacles[{i}]: "
                        f"{d:.4g} m from its centre, within its keep-out radius "
                        f"radius + R + margin (+ {POINT_ALLOWANCE_M:g} m allowance) = "
                        f"{radii[i]:.4g} m", key=f"{where}.x",
                    )  # fmt: skip
        for j, v in enumerate(self.via):
            for i, ob in enumerate(self.obstacles):
                d = float(np.hypot(v.x - ob.x, v.y - ob.y))
                if d + v.tolerance < radii[i]:
                    raise ConfigError(
                        f"the via-point ({v.x:g}, {v.y:g}) m and its tolerance lie inside "
                        f"obstacles[{i}]'s keep-out radius {radii[i]:.4g} m", key=f"via[{j}]",
                    )  # fmt: skip
        timed = [v for v in self.via if v.time is not None]
        if timed and self.horizon.free:
            raise ConfigError("a via-point's time needs a fixed horizon (or leave out its "
                              "time)", key="via.time")  # fmt: skip
        if timed:
            T = self.horizon.initial
            for i, v in enumerate(self.via):
                if v.time is not None and not 0.0 < v.time < T:
                    raise ConfigError(f"expected a time inside (0, {T:g}) s, got {v.time:g}",
                                      key=f"via[{i}].time")  # fmt: skip
            disc = self.discretisation
            fr = [float(v.time) / T for v in timed if v.time is not None]
            if disc.mesh is None:
                mesh = mesh_with_times(disc.N, fr)
                object.__setattr__(self, "discretisation", dataclasses.replace(disc, mesh=mesh))
            else:
                f = np.asarray(disc.mesh)
                for i, v in enumerate(self.via):
                    if v.time is not None and np.min(np.abs(f * T - v.time)) > 1e-9 * T:
                        raise ConfigError(f"the mesh has no point at the via-point's time "
                                          f"{v.time:g} s", key=f"via[{i}].time")  # fmt: skip

    def keep_out_radii(self, allowance: bool = False) -> np.ndarray:
        """Each zone's keep-out radius ``radius + R + margin`` [m], (n_obstacles,); with
        ``allowance``, plus the planner's point allowance (:mod:`sphere_ocp.ocp.obstacles`)."""
        R = self.robot.l + self.robot.r
        extra = POINT_ALLOWANCE_M if allowance else 0.0
        return np.array([ob.keep_out(R, self.obstacle_margin) + extra for ob in self.obstacles])

    def obstacle_centres(self) -> np.ndarray:
        """The zones' centres [m], (n_obstacles, 2)."""
        return np.array([(ob.x, ob.y) for ob in self.obstacles], dtype=float).reshape(-1, 2)

    @property
    def guess_kind(self) -> str:
        """The guess in force: ``guess.kind``, where ``auto`` is ``reference`` with a
        reference and ``inverse`` without one."""
        if self.guess.kind != "auto":
            return self.guess.kind
        return "reference" if self.reference is not None else "inverse"

    @property
    def heading_term(self) -> Heading | None:
        """The heading term in force: the ``heading`` section, else the default of the
        spec's section "Heading": ``shell_q4`` for the S-curve, ``spin`` for every
        other reference, and none without a reference."""
        if self.heading is not None:
            return self.heading
        if self.reference is None:
            return None
        return Heading("shell_q4" if self.reference.kind == "s_curve" else "spin")

    @property
    def heading_weight(self) -> float:
        """The heading term's weight (0 without one); by default the tracking weight."""
        hd = self.heading_term
        if hd is None:
            return 0.0
        return self.cost.tracking if hd.weight is None else float(hd.weight)

    def heading_reference(self, t) -> np.ndarray:
        """The heading term's reference at times ``t`` (n,): the reference table's
        column, else ``heading.value``, else 0 [rad/s or rad]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        hd, ref = self.heading_term, self.reference
        if ref is not None and ref.kind == "table" and ref.heading:
            return ref.evaluate(t)[:, 2]
        value = 0.0 if hd is None or hd.value is None else hd.value
        return np.full(t.shape, value)

    def replace(self, **changes: Any) -> OcpProblem:
        """A copy with some fields replaced (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_discretisation(self, **changes: Any) -> OcpProblem:
        """A copy with some discretisation fields replaced."""
        disc = dataclasses.replace(self.discretisation, **changes)
        if "N" in changes and self.discretisation.mesh is not None and "mesh" not in changes:
            disc = dataclasses.replace(disc, mesh=None)
        return self.replace(discretisation=disc)


def _fixed_value(cons: tuple[StateConstraint, ...], name: str) -> float | None:
    """The value a boundary constraint fixes ``name`` to, None if it does not fix it."""
    for c in cons:
        if c.name == name and c.lower == c.upper:
            return float(c.lower)
    return None


def model_of(problem: OcpProblem, robot: SphereRobot | None = None) -> SphereRobot:
    """The model a problem defines: its robot, with the motor's rotors if modelled.

    ``robot`` (a :class:`~sphere_ocp.model.SphereRobot`) replaces ``problem.robot``;
    if it has no drive and the problem's motor models its rotors, they are added.
    """
    m = problem.motor
    drive = m.drive() if m is not None and m.rotor_dynamics else None
    if robot is None:
        return SphereRobot(problem.robot, drive=drive)
    if robot.drive is None and drive is not None:
        return SphereRobot(robot.params, drive=drive)
    return robot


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


def fixed(names_values: Iterable[tuple[str, float]]) -> tuple[StateConstraint, ...]:
    """StateConstraints fixing each ``(name, value)``."""
    return tuple(StateConstraint(n, float(v), float(v)) for n, v in names_values)
