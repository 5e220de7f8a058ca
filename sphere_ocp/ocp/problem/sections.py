"""The sections of a planning problem, each a frozen, validated dataclass.

Units: SI throughout (m, s, rad, N m, W); the tilt limit is in degrees
(``tilt_max_deg``). States are named as in :data:`sphere_ocp.state.STATE_NAMES`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.model.motor import DcMotor, GearedMotor
from sphere_ocp.state import STATE_NAMES
from sphere_ocp.values import number, optional_positive

SCHEMES: tuple[str, ...] = ("radau", "trapezoidal", "hermite-simpson")
GUESS_KINDS: tuple[str, ...] = ("auto", "reference", "file", "straight", "kinematic", "inverse")
LINEAR_SOLVERS: tuple[str, ...] = ("mumps", "spral")
TRANSCRIPTIONS: tuple[str, ...] = ("lifted", "condensed")
#: ``solver.mu_globalization``: ``auto`` or one of IPOPT's ``adaptive_mu_globalization``.
MU_GLOBALIZATIONS: tuple[str, ...] = (
    "auto", "kkt-error", "obj-constr-filter", "never-monotone-mode",
)  # fmt: skip


#: A section's problem-file key where it differs from its dataclass field:
#: ``{section: {field: key}}``.
KEY_ALIASES: dict[str, dict[str, str]] = {"horizon": {"t_min": "min", "t_max": "max"}}


@dataclass(frozen=True)
class Horizon:
    """Fixed horizon (``duration``) or free between ``t_min`` and ``t_max`` [s].

    ``guess`` is the horizon of the initial guess when the horizon is free; without
    it the planner derives one from the route and the robot's limits
    (:func:`sphere_ocp.ocp.guess.routes.guess_horizon`).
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
        robot, is :func:`sphere_ocp.ocp.guess.routes.guess_horizon`."""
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
        (:mod:`sphere_ocp.ocp.solving.mesh`; m and rad); None (the default) solves on the mesh
        as given, and refines it only if the plan fails its certificate (``refine``).
    max_rounds : int
        Largest number of refinements (re-solves) after the first solve, 1..20.
    refine : bool
        Without a ``tolerance``: refine the mesh of a converged plan whose certificate
        fails a deviation or the quaternion's norm
        (:func:`sphere_ocp.ocp.solving.mesh.refine_uncertified`); False keeps the mesh.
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
    """The problem file's ``motor`` section: the DC motor and gear driving each wheel
    (the same for the three wheels), with where they came from.

    The physics is :attr:`geared`, the model's
    :class:`~sphere_ocp.model.motor.GearedMotor`: wheel torque ``tau`` [N m] and
    wheel speed ``w`` [rad/s] are limited by the motor's envelope through the gear,

        |tau| <= G eta k_t min(I_max, (V - k_e G |w|) / R_m),   k_e = k_t,

    which the planner imposes as ``|tau| <= geared.current_limit_torque`` and
    ``|tau| + geared.torque_speed_slope |w| <= geared.stall_torque``.

    Parameters
    ----------
    geared : GearedMotor
        The motor through its gear, at the wheel.
    name : str
        The motor's name (catalog entry, or "inline").
    gearhead : str
        The gearhead's name (catalog entry), or "".
    catalog : str
        The catalog file the motor came from, or "".
    rotor_dynamics : bool
        Model the rotors (``SphereRobot(params, drive=geared.drive())``).
    """

    geared: GearedMotor
    name: str = "inline"
    gearhead: str = ""
    catalog: str = ""
    rotor_dynamics: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.geared, GearedMotor):
            raise ConfigError(
                f"expected a GearedMotor, got {type(self.geared).__name__}", key="motor"
            )
        if not isinstance(self.rotor_dynamics, bool):
            raise ConfigError(
                f"expected true or false, got {self.rotor_dynamics!r}", key="motor.rotor_dynamics"
            )

    @classmethod
    def from_numbers(
        cls,
        *,
        k_t: float,
        R_m: float,  # noqa: N803 - the problem file's key
        V: float,  # noqa: N803
        I_max: float,  # noqa: N803
        rotor_inertia: float,
        ratio: float,
        efficiency: float,
        **provenance: Any,
    ) -> MotorSpec:
        """The section from the motor's numbers (the problem file's inline keys, SI
        units) and ``provenance`` (``name``, ``gearhead``, ``catalog``,
        ``rotor_dynamics``); a bad number names its key under ``motor``."""
        try:
            dc = DcMotor(k_t, R_m, V, I_max, rotor_inertia)
            geared = GearedMotor(dc, ratio, efficiency)
        except ConfigError as exc:
            raise ConfigError(exc.reason, key=f"motor.{exc.key}" if exc.key else "motor") from None
        return cls(geared, **provenance)

    def to_dict(self) -> dict:
        """Plain numbers for ``solve_info.json``."""
        g = self.geared
        m = g.motor
        return {
            "name": self.name, "gearhead": self.gearhead, "ratio": g.ratio,
            "efficiency": g.efficiency, "k_t_Nm_A": m.k_t, "R_m_ohm": m.R_m,
            "V_V": m.V, "I_max_A": m.I_max, "rotor_inertia_kg_m2": m.rotor_inertia,
            "rotor_dynamics": self.rotor_dynamics, "catalog": self.catalog,
            "tau_peak_Nm": g.current_limit_torque, "stall_torque_Nm": g.stall_torque,
            "no_load_wheel_speed_rad_s": g.no_load_speed,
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
    """Initial guess (:mod:`sphere_ocp.ocp.guess.guesses`).

    ``auto`` (the default): ``reference`` with a reference, else ``inverse``
    (:attr:`OcpProblem.guess_kind`).
    ``reference``: the under-actuated inverse dynamics along the reference (the
    paper's for the S-curve under ``shell_q4``), falling back to ``kinematic`` where it
    leaves its domain; ``kinematic``: the shell rolling along the reference with the
    platform upright and zero torque; ``file``: an earlier ``solution.npz``;
    ``straight``: along the reference's path if there is one, else the straight line
    between the boundary positions (or on at the initial velocity without a final
    position). Among obstacles, ``straight`` follows the route around them
    (:func:`sphere_ocp.ocp.guess.guesses.around_obstacles`); ``route`` picks the route: 0 the
    shortest, k the (k+1)-th shortest side word (which side of each zone it passes).
    ``inverse``: the under-actuated inverse dynamics along the path ``straight``
    follows (the route among obstacles, the cubic without them; ``reference`` along a
    reference): the platform swings and the torques are those that roll the shell
    along it, where ``straight``'s are zero; over a fixed horizon among obstacles the
    route is timed to slow down in its turns
    (:func:`sphere_ocp.ocp.guess.obstacles.turn_limited_timing`). The measurements behind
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
        :mod:`sphere_ocp.ocp.transcriptions.lifted`) or only the mesh states and torques,
        the interval's inner states solved per interval (condensed,
        :mod:`sphere_ocp.ocp.transcriptions.condensed`; IPOPT only, the default). Same
        discretisation, same optimum.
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
        for name in ("compile", "warm_start_fixed_time"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(f"expected true or false, got {getattr(self, name)!r:.80}",
                                  key=f"solver.{name}")  # fmt: skip
            object.__setattr__(self, name, bool(getattr(self, name)))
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


def fixed(names_values: Iterable[tuple[str, float]]) -> tuple[StateConstraint, ...]:
    """StateConstraints fixing each ``(name, value)``."""
    return tuple(StateConstraint(n, float(v), float(v)) for n, v in names_values)
