"""What a closed-loop run faces: a plant that is not the model, noisy sensors, a delay.

A scenario file (YAML, every key optional; without any it is a perfect plant)::

    name: bench
    parameters:                 # relative errors of the plant's robot against the plan's
      all: [-0.1, 0.1]          # every one of m1 m2 m3 J_B1 J_B2 J_B3 L1, drawn per run
      L1: 0.05                  # a number is a fixed error (+5 %); a name overrides `all`
    friction:                   # plant-only torques at each wheel, opposing its rate
      viscous: 0.002            # [N m s/rad], one number or a list of 3 (wheels 7, 8, 9)
      coulomb: 0.0              # [N m], likewise
      coulomb_eps: 0.01         # [rad/s], the width of the smooth sign tanh(q'/eps)
    noise:                      # standard deviations of the measured state
      position: 0.001           # [m] on x and y
      angles_deg: 0.5           # [deg] (or `angles` [rad]): platform angles, shell rotation
      rates: 0.01               # a fraction of each speed's largest |value| along the plan
    delay: 1                    # whole control samples
    rate_hz: 100                # control rate [Hz]
    push: {time: 5.0, duration: 0.1, force: [0.0, 5.0]}   # [s], [s], [N] at the shell centre
    seed: 0
    divergence: {position: 0.5, tilt_deg: 60}             # [m], [deg] (or `tilt` [rad])

A mass error scales the mass, an inertia error the whole inertia (``J_B1``'s matrix,
``J_B3``'s transverse and axial values alike) by ``1 + e``. The torques saturate at the
plan's ``tau_max`` (:attr:`~sphere_ocp.control.base.Plan.tau_max`), always.

Each run's draws come from ``(seed, run)`` alone (:meth:`Scenario.draw`): the parameter
errors from one stream, the sensor noise from another, so they depend neither on the
other runs nor on how the runs are spread over workers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.control.base import Plan
from sphere_ocp.errors import ConfigError, shown
from sphere_ocp.model.params import RobotParams
from sphere_ocp.state import PLATFORM, QUAT, SPEEDS, XY
from sphere_ocp.values import number
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping

__all__ = [
    "COULOMB_EPS",
    "PARAMETER_KEYS",
    "Push",
    "RunDraw",
    "Scenario",
    "load_scenario",
    "scenario_from_mapping",
]

PARAMETER_KEYS: tuple[str, ...] = ("m1", "m2", "m3", "J_B1", "J_B2", "J_B3", "L1")
"""The robot parameters a scenario may perturb, in the order their errors are drawn."""

COULOMB_EPS = 1e-2
"""The default width of the Coulomb friction's smooth sign, ``tanh(q'/eps)`` [rad/s]:
a hundredth of a rad/s, far below the wheel rates of a maneuver (several rad/s), so the
friction is nearly the full ``coulomb`` once a wheel turns, and smooth enough at rest
for CVODES's Newton steps."""

DIVERGENCE_POSITION_M = 0.5
"""A run diverges once its shell centre is this far from the plan's [m]."""
DIVERGENCE_TILT_DEG = 60.0
"""A run diverges once its platform tilts this far from the vertical [deg]."""

_TOP_KEYS = ("name", "parameters", "friction", "noise", "delay", "rate_hz", "push", "seed",
             "divergence")  # fmt: skip
_FRICTION_KEYS = ("viscous", "coulomb", "coulomb_eps")
_NOISE_KEYS = ("position", "angles", "angles_deg", "rates")
_PUSH_KEYS = ("time", "duration", "force")
_DIVERGENCE_KEYS = ("position", "tilt", "tilt_deg")

# Streams of a run's SeedSequence(seed, spawn_key=(run, stream)).
_PARAMETER_STREAM = 0
_NOISE_STREAM = 1
# Normal draws per measurement: x, y; q1, q2, q3; the shell's rotation vector; 6 speeds.
_NOISE_DRAWS = 2 + 3 + 3 + 6


@dataclass(frozen=True)
class Push:
    """A horizontal force on the shell centre over a time window.

    Attributes
    ----------
    time : float
        When it starts [s].
    duration : float
        How long it lasts [s] (> 0).
    force : (float, float)
        ``(Fx, Fy)`` in the world frame [N].
    """

    time: float
    duration: float
    force: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", number(self.time, "push.time"))
        object.__setattr__(self, "duration", number(self.duration, "push.duration",
                                                    positive=True))  # fmt: skip
        force = tuple(self.force)
        if len(force) != 2:
            raise ConfigError(f"expected [Fx, Fy] in N, got {shown(self.force)}",
                              key="push.force")  # fmt: skip
        fx, fy = (number(f, f"push.force[{i}]") for i, f in enumerate(force))
        object.__setattr__(self, "force", (fx, fy))

    @property
    def t_end(self) -> float:
        """When it stops [s]."""
        return self.time + self.duration

    @property
    def impulse(self) -> np.ndarray:
        """``force * duration`` [N s], (2,)."""
        return np.array(self.force) * self.duration

    def force_at(self, t: float) -> np.ndarray:
        """The force acting at time ``t`` (on ``[time, t_end)``), else zero [N], (2,)."""
        return np.array(self.force) if self.time <= t < self.t_end else np.zeros(2)


@dataclass(frozen=True)
class Scenario:
    """A plant, its sensors and its actuators, and when a run counts as diverged.

    Attributes
    ----------
    name : str
    parameters : tuple of (name, lo, hi)
        Relative errors of :data:`PARAMETER_KEYS`, each drawn uniformly from ``[lo,
        hi]`` per run (``lo == hi``: fixed); every name once, in that order (missing
        names are added with ``(0, 0)``).
    viscous, coulomb : (3,) floats
        Wheel friction [N m s/rad], [N m] (wheels 7, 8, 9).
    coulomb_eps : float
        Width of the Coulomb friction's smooth sign [rad/s].
    noise_position, noise_angles : float
        Standard deviations [m], [rad].
    noise_rates : float
        Standard deviation of each speed as a fraction of its largest |value| on the plan.
    delay : int
        Control samples between a measurement and its torque being applied.
    rate_hz : float
        Control rate [Hz].
    push : Push or None
    seed : int
    divergence_position_m, divergence_tilt_deg : float
        The thresholds of divergence [m], [deg].
    file : str or None
        The file it was read from (named by errors found later, in :meth:`draw`).
    """

    name: str = "scenario"
    parameters: tuple[tuple[str, float, float], ...] = ()
    viscous: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb_eps: float = COULOMB_EPS
    noise_position: float = 0.0
    noise_angles: float = 0.0
    noise_rates: float = 0.0
    delay: int = 0
    rate_hz: float = 100.0
    push: Push | None = None
    seed: int = 0
    divergence_position_m: float = DIVERGENCE_POSITION_M
    divergence_tilt_deg: float = DIVERGENCE_TILT_DEG
    file: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        given: dict[str, tuple[float, float]] = {}
        for entry in self.parameters:
            name, lo, hi = entry
            if name not in PARAMETER_KEYS:
                raise ConfigError(f"unknown parameter; allowed: {', '.join(PARAMETER_KEYS)}",
                                  key=f"parameters.{name}")  # fmt: skip
            given[name] = _error_range(lo, hi, f"parameters.{name}")
        set_(self, "parameters",
             tuple((n, *given.get(n, (0.0, 0.0))) for n in PARAMETER_KEYS))  # fmt: skip
        for name in ("viscous", "coulomb"):
            set_(self, name, _per_wheel(getattr(self, name), f"friction.{name}"))
        set_(self, "coulomb_eps", number(self.coulomb_eps, "friction.coulomb_eps",
                                         positive=True))  # fmt: skip
        for name, key in (("noise_position", "noise.position"), ("noise_angles", "noise.angles"),
                          ("noise_rates", "noise.rates")):  # fmt: skip
            set_(self, name, number(getattr(self, name), key, nonnegative=True))
        set_(self, "delay", _whole(self.delay, "delay"))
        set_(self, "rate_hz", number(self.rate_hz, "rate_hz", positive=True))
        set_(self, "seed", _whole(self.seed, "seed"))
        if self.push is not None and not isinstance(self.push, Push):
            raise ConfigError(f"expected a Push, got {shown(self.push)}", key="push")
        set_(
            self,
            "divergence_position_m",
            number(self.divergence_position_m, "divergence.position", positive=True),
        )
        tilt = number(self.divergence_tilt_deg, "divergence.tilt_deg", positive=True)
        if tilt > 180.0:
            raise ConfigError(f"expected a tilt of at most 180 deg, got {tilt:g}",
                              key="divergence.tilt_deg")  # fmt: skip
        set_(self, "divergence_tilt_deg", tilt)
        set_(self, "name", str(self.name))

    # ------------------------------------------------------------------ views
    def relative_error(self, name: str) -> tuple[float, float]:
        """The range ``(lo, hi)`` of parameter ``name``'s relative error."""
        for n, lo, hi in self.parameters:
            if n == name:
                return lo, hi
        raise KeyError(f"unknown parameter {name!r}; allowed: {', '.join(PARAMETER_KEYS)}")

    @property
    def perfect(self) -> bool:
        """No mismatch, no friction, no noise, no delay, no push."""
        return (all(lo == hi == 0.0 for _, lo, hi in self.parameters)
                and not any(self.viscous) and not any(self.coulomb)
                and self.noise_position == self.noise_angles == self.noise_rates == 0.0
                and self.delay == 0 and self.push is None)  # fmt: skip

    def with_changes(self, **changes: Any) -> Scenario:
        """A copy with fields replaced (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ a run's draws
    def draw(self, run: int, plan: Plan) -> RunDraw:
        """Run ``run``'s plant and sensors around ``plan``: from ``(seed, run)`` only.

        Raises
        ------
        ConfigError
            If the perturbed robot fails :class:`RobotParams`' checks (naming the file
            and the parameter), or ``run`` is negative.
        """
        run = _whole(run, "run")
        params_rng = _stream(self.seed, run, _PARAMETER_STREAM)
        u = params_rng.uniform(size=len(PARAMETER_KEYS))  # one draw per name, always
        errors = {n: lo + (hi - lo) * float(ui)
                  for (n, lo, hi), ui in zip(self.parameters, u, strict=True)}  # fmt: skip
        robot = self._perturbed(plan.robot_params, errors, run)
        scale = _largest_speeds(plan, self.rate_hz)
        return RunDraw(
            run=run,
            robot=robot,
            errors=errors,
            viscous=np.array(self.viscous),
            coulomb=np.array(self.coulomb),
            coulomb_eps=self.coulomb_eps,
            noise_position=self.noise_position,
            noise_angles=self.noise_angles,
            noise_rates=self.noise_rates * scale,
            delay=self.delay,
            rate_hz=self.rate_hz,
            push=self.push,
            rng=_stream(self.seed, run, _NOISE_STREAM),
        )

    def _perturbed(self, base: RobotParams, errors: Mapping[str, float], run: int) -> RobotParams:
        f = {n: 1.0 + e for n, e in errors.items()}
        J1 = tuple((f["J_B1"] * a, f["J_B1"] * b, f["J_B1"] * c) for a, b, c in base.J_B1)
        try:
            return dataclasses.replace(
                base,
                m1=base.m1 * f["m1"], m2=base.m2 * f["m2"], m3=base.m3 * f["m3"],
                J_B1=J1, J_B2=base.J_B2 * f["J_B2"],
                J_B3=(base.J_B3[0] * f["J_B3"], base.J_B3[1] * f["J_B3"]),
                L1=base.L1 * f["L1"],
            )  # fmt: skip
        except ConfigError as exc:
            key = exc.key if exc.key in PARAMETER_KEYS else None
            changed = [n for n, e in errors.items() if e != 0.0]
            raise ConfigError(
                f"run {run}: the plant's robot (relative errors "
                f"{', '.join(f'{n} {errors[n]:+.4g}' for n in changed) or 'none'}) is not a "
                f"valid robot: {exc.reason}",
                file=self.file,
                key=f"parameters.{key}" if key else "parameters",
            ) from None


@dataclass(frozen=True, eq=False)
class RunDraw:
    """One run's plant and sensors, drawn by :meth:`Scenario.draw`.

    Attributes
    ----------
    run : int
    robot : RobotParams
        The plant's robot.
    errors : dict
        The relative error drawn for each of :data:`PARAMETER_KEYS`.
    viscous, coulomb : (3,) arrays
        Wheel friction [N m s/rad], [N m].
    coulomb_eps : float
        [rad/s]
    noise_position, noise_angles : float
        Standard deviations [m], [rad].
    noise_rates : (6,) array
        Standard deviation of each speed ``X[SPEEDS]`` [m/s, rad/s].
    delay : int
    rate_hz : float
    push : Push or None
    rng : numpy.random.Generator
        The sensor noise's stream (:meth:`measure` draws from it).
    """

    run: int
    robot: RobotParams
    errors: dict[str, float]
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_eps: float
    noise_position: float
    noise_angles: float
    noise_rates: np.ndarray
    delay: int
    rate_hz: float
    push: Push | None
    rng: np.random.Generator

    def measure(self, X: np.ndarray) -> np.ndarray:
        """The measured state of the true state ``X`` (18,): noise on x, y, the platform
        angles and the speeds, the shell's orientation turned by a small random rotation
        (a rotation vector in the world frame), the quaternion of unit norm. The wheel
        angles are measured exactly (encoders; cyclic, no controller needs them).

        Every call draws the same number of normals, whatever the deviations, so two
        scenarios that differ only in their noise levels see the same draws.
        """
        z = self.rng.standard_normal(_NOISE_DRAWS)
        out = np.array(X, dtype=float).copy()
        out[XY] += self.noise_position * z[0:2]
        out[PLATFORM] += self.noise_angles * z[2:5]
        out[QUAT] = _rotated(out[QUAT], self.noise_angles * z[5:8])
        out[SPEEDS] += self.noise_rates * z[8:14]
        return out


# ------------------------------------------------------------------------ helpers
def _stream(seed: int, run: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run, stream)))


def _rotated(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """``exp(rotvec) * quat`` (a world-frame rotation applied), of unit norm."""
    qw, qx, qy, qz = (float(c) for c in quat)
    rx, ry, rz = (float(c) for c in rotvec)
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle > 0.0:  # the Hamilton product (w, v) * q, written out (small vectors)
        w, k = math.cos(angle / 2.0), math.sin(angle / 2.0) / angle
        vx, vy, vz = k * rx, k * ry, k * rz
        qw, qx, qy, qz = (
            w * qw - vx * qx - vy * qy - vz * qz,
            w * qx + qw * vx + vy * qz - vz * qy,
            w * qy + qw * vy + vz * qx - vx * qz,
            w * qz + qw * vz + vx * qy - vy * qx,
        )
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return np.array([qw, qx, qy, qz]) / norm


def _largest_speeds(plan: Plan, rate_hz: float) -> np.ndarray:
    """Each speed's largest |value| along the plan [m/s, rad/s], (6,): on its mesh
    points and on a grid at the control rate."""
    n = max(2, math.ceil((plan.t_end - plan.t0) * rate_hz) + 1)
    X = np.vstack([plan.result.X, plan.state(np.linspace(plan.t0, plan.t_end, n))])
    return np.max(np.abs(X[:, SPEEDS]), axis=0)


def _error_range(lo: object, hi: object, key: str) -> tuple[float, float]:
    a, b = number(lo, key), number(hi, key)
    if a > b:
        raise ConfigError(f"expected [lo, hi] with lo <= hi, got [{a:g}, {b:g}]", key=key)
    if a <= -1.0:
        raise ConfigError(f"a relative error must be above -1 (the value stays positive), "
                          f"got {a:g}", key=key)  # fmt: skip
    return a, b


def _per_wheel(value: object, key: str) -> tuple[float, float, float]:
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(value)
        if len(items) != 3:
            raise ConfigError(f"expected one number or a list of 3 (wheels 7, 8, 9), got "
                              f"{shown(value)}", key=key)  # fmt: skip
        vals = [number(v, f"{key}[{i}]", nonnegative=True) for i, v in enumerate(items)]
        return vals[0], vals[1], vals[2]
    v = number(value, key, nonnegative=True)
    return v, v, v


def _whole(value: object, key: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"expected a whole number, got {shown(value)}", key=key)
    if value < 0:
        raise ConfigError(f"expected a non-negative whole number, got {value}", key=key)
    return int(value)


def _mapping(value: object, key: str, allowed: tuple[str, ...], file: str | None) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"expected a mapping, got {shown(value)}", file=file, key=key)
    check_keys(value, allowed, file=file, prefix=key)
    return dict(value)


def _parameter_spec(value: object, key: str) -> tuple[float, float]:
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ConfigError(f"expected a number or a range [lo, hi], got {shown(value)}",
                              key=key)  # fmt: skip
        return _error_range(value[0], value[1], key)
    v = number(value, key)
    return _error_range(v, v, key)


# ------------------------------------------------------------------------ the file
def scenario_from_mapping(mapping: Mapping[str, Any], file: str | None = None) -> Scenario:
    """Build a :class:`Scenario` from a scenario file's mapping (see the module).

    Raises
    ------
    ConfigError
        Naming ``file``, the dotted key (``noise.rates``, ``push.force``) and what was
        expected.
    """
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"expected a mapping of keys, got {type(mapping).__name__}", file=file)
    check_keys(mapping, _TOP_KEYS, file=file)
    try:
        return _parse(mapping, file)
    except ConfigError as exc:
        raise exc.located(file=file) from None


def _parse(data: Mapping[str, Any], file: str | None) -> Scenario:
    kwargs: dict[str, Any] = {"file": file}
    if "name" in data:
        kwargs["name"] = str(data["name"])
    params = _mapping(data.get("parameters"), "parameters", ("all", *PARAMETER_KEYS), file)
    ranges: dict[str, tuple[float, float]] = {}
    if "all" in params:
        spec = _parameter_spec(params["all"], "parameters.all")
        ranges = dict.fromkeys(PARAMETER_KEYS, spec)
    for name in PARAMETER_KEYS:
        if name in params:
            ranges[name] = _parameter_spec(params[name], f"parameters.{name}")
    kwargs["parameters"] = tuple((n, lo, hi) for n, (lo, hi) in ranges.items())
    friction = _mapping(data.get("friction"), "friction", _FRICTION_KEYS, file)
    for name in _FRICTION_KEYS:
        if name in friction:
            kwargs[name] = friction[name]
    noise = _mapping(data.get("noise"), "noise", _NOISE_KEYS, file)
    if "position" in noise:
        kwargs["noise_position"] = noise["position"]
    angles = _angle(noise, "angles", "noise", degrees=False, nonnegative=True)
    if angles is not None:
        kwargs["noise_angles"] = angles
    if "rates" in noise:
        kwargs["noise_rates"] = noise["rates"]
    for name in ("delay", "rate_hz", "seed"):
        if name in data:
            kwargs[name] = data[name]
    if data.get("push") is not None:
        push = _mapping(data["push"], "push", _PUSH_KEYS, file)
        check_keys(push, _PUSH_KEYS, _PUSH_KEYS, file=file, prefix="push")
        force = push["force"]
        if not isinstance(force, (list, tuple)):
            raise ConfigError(f"expected [Fx, Fy] in N, got {shown(force)}", key="push.force")
        kwargs["push"] = Push(push["time"], push["duration"], tuple(force))  # type: ignore[arg-type]
    div = _mapping(data.get("divergence"), "divergence", _DIVERGENCE_KEYS, file)
    if "position" in div:
        kwargs["divergence_position_m"] = div["position"]
    tilt = _angle(div, "tilt", "divergence", degrees=True, positive=True)
    if tilt is not None:
        kwargs["divergence_tilt_deg"] = tilt
    return Scenario(**kwargs)


def _angle(section: dict, name: str, prefix: str, *, degrees: bool, **sign: bool) -> float | None:
    """An angle given as ``name`` [rad] or ``name_deg`` [deg] (not both), in degrees or
    radians as asked (a value in the unit asked for is returned as written); None if
    neither is given."""
    key_rad, key_deg = f"{prefix}.{name}", f"{prefix}.{name}_deg"
    if name in section and f"{name}_deg" in section:
        raise ConfigError(f"give {name} [rad] or {name}_deg, not both", key=key_deg)
    if name in section:
        rad = number(section[name], key_rad, **sign)
        return math.degrees(rad) if degrees else rad
    if f"{name}_deg" in section:
        deg = number(section[f"{name}_deg"], key_deg, **sign)
        return deg if degrees else math.radians(deg)
    return None


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file (see the module); errors name the file and the key."""
    return scenario_from_mapping(read_yaml_mapping(path), file=str(path))
