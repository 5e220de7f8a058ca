"""Robot parameters: the paper's Table 1 plus the geometry the paper leaves open.

All values are SI: metres, kilograms, kg m^2, m/s^2; angles in degrees in the
dataclass (``alpha_deg``, ``psi0_deg``) and in radians in the parameter vector.
A robot file (or a problem's ``robot`` section) is read by :func:`load_robot`
and :func:`robot_from_mapping`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.values import number
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping

#: Order of the parameter vector ``p_robot`` (input of every ``*_p`` Function).
PARAM_NAMES: tuple[str, ...] = (
    "r",
    "l",
    "L1",
    "m1",
    "m2",
    "m3",
    "J_B1_xx",
    "J_B1_xy",
    "J_B1_xz",
    "J_B1_yy",
    "J_B1_yz",
    "J_B1_zz",
    "J_B2",
    "J_B3_transverse",
    "J_B3_axial",
    "alpha",
    "psi0",
    "g",
)
N_PARAMS = len(PARAM_NAMES)

_SYM_TOL = 1e-12


def _matrix3(value: object, key: str) -> tuple[tuple[float, ...], ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"expected a 3x3 matrix of numbers, got {value!r}", key=key) from None
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise ConfigError(
            f"expected a 3x3 matrix (or its 3 diagonal entries), got shape {arr.shape}", key=key
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError("expected finite entries", key=key)
    return tuple(tuple(float(x) for x in row) for row in arr)


def _shell_inertia(value: object, key: str) -> float:
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        return number(value, key)
    mat = np.array(_matrix3(value, key))
    iso = mat[0, 0]
    if np.max(np.abs(mat - iso * np.eye(3))) > _SYM_TOL * max(1.0, abs(iso)):
        raise ConfigError(
            f"the shell must be isotropic: expected one number (or c*I), got {mat.tolist()}",
            key=key,
        )
    return float(iso)


def _wheel_inertia(value: object, key: str) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"expected (transverse, axial) inertia of the wheel, got {value!r}", key=key
        ) from None
    if arr.shape == (3, 3):
        if np.max(np.abs(arr - np.diag(np.diag(arr)))) > _SYM_TOL:
            raise ConfigError("wheel inertia must be diagonal in the wheel frame", key=key)
        arr = np.diag(arr)
    if arr.shape == (3,):
        if abs(arr[0] - arr[1]) > _SYM_TOL * max(1.0, abs(arr[0])):
            raise ConfigError(
                "the wheels must be axisymmetric about their spin axis (e3): "
                f"expected diag(t, t, a), got diag{tuple(arr.tolist())}",
                key=key,
            )
        arr = arr[1:]
    if arr.shape != (2,):
        raise ConfigError(
            f"expected [transverse, axial] (or diag(t, t, a)), got shape {arr.shape}", key=key
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError("expected finite entries", key=key)
    return float(arr[0]), float(arr[1])


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the robot (SI units).

    Parameters
    ----------
    r : float
        Omnidirectional wheel radius [m].
    l : float
        Distance from the shell centre to each wheel centre (= the paper's L2) [m].
    L1 : float
        Distance from the shell centre down to the platform's centre of gravity [m].
    m1, m2, m3 : float
        Platform, shell and (each) wheel mass [kg].
    J_B1 : 3x3 nested tuple
        Platform inertia about its centre of gravity, platform frame [kg m^2];
        symmetric positive definite.
    J_B2 : float
        Shell inertia about its centre (isotropic) [kg m^2].
    J_B3 : (float, float)
        Wheel inertia (transverse, axial) about its centre [kg m^2].
    alpha_deg : float
        Elevation of the wheel centres above the platform's equator [deg], in (0, 90).
    psi0_deg : float
        Azimuth of wheel 7 (j = 1) in the platform frame [deg].
    g : float
        Gravitational acceleration [m/s^2].

    Notes
    -----
    The shell radius seen by the ground and by the wheels is ``R = l + r``.
    Values are validated when built; a bad value raises
    :class:`~sphere_ocp.errors.ConfigError` naming the field. Besides each value's
    own range, the geometry must make physical sense:

    * ``L1 < l + r``: the platform's centre of gravity lies inside the shell;
    * ``r < l``: a wheel does not reach past the shell's centre;
    * ``sqrt(3) l cos(alpha) > 2 r``: the wheels do not intersect. Their centres
      ``l u_j`` lie 120 deg apart in azimuth at elevation ``alpha``, so two of them
      are ``sqrt(3) l cos(alpha)`` apart; each wheel (a thin disc of radius ``r``
      about its centre, whatever its axis ``a_j``) lies inside the ball of radius
      ``r`` about its centre, and two such balls are disjoint when the centres are
      more than ``2 r`` apart. The condition is sufficient, not necessary: it also
      refuses some discs that, tilted, would just miss each other (key ``alpha_deg``).

    The paper's robot (0.306 m > 0.12 m) and ``problems/robot_compact.yaml``
    (0.354 m > 0.12 m) pass.
    """

    r: float
    l: float
    L1: float
    m1: float
    m2: float
    m3: float
    J_B1: tuple[tuple[float, float, float], ...]
    J_B2: float
    J_B3: tuple[float, float]
    alpha_deg: float = 45.0
    psi0_deg: float = 0.0
    g: float = 9.81

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("r", "l", "L1", "m1", "m2", "m3"):
            val = number(getattr(self, name), name)
            if val <= 0.0:
                raise ConfigError(f"expected a positive value, got {val!r}", key=name)
            set_(self, name, val)
        J1 = _matrix3(self.J_B1, "J_B1")
        arr = np.array(J1)
        if np.max(np.abs(arr - arr.T)) > _SYM_TOL * max(1.0, np.max(np.abs(arr))):
            raise ConfigError(f"expected a symmetric matrix, got {arr.tolist()}", key="J_B1")
        eig = np.linalg.eigvalsh(arr)
        if eig[0] <= 0.0:
            raise ConfigError(
                f"expected a positive definite matrix, eigenvalues are {eig.tolist()}",
                key="J_B1",
            )
        set_(self, "J_B1", J1)
        J2 = _shell_inertia(self.J_B2, "J_B2")
        if J2 <= 0.0:
            raise ConfigError(f"expected a positive value, got {J2!r}", key="J_B2")
        set_(self, "J_B2", J2)
        jt, ja = _wheel_inertia(self.J_B3, "J_B3")
        if jt <= 0.0 or ja <= 0.0:
            raise ConfigError(f"expected positive inertias, got {(jt, ja)!r}", key="J_B3")
        set_(self, "J_B3", (jt, ja))
        alpha = number(self.alpha_deg, "alpha_deg")
        if not 0.0 < alpha < 90.0:
            raise ConfigError(
                "expected a value in (0, 90) degrees: at 0 or 90 the wheel axes "
                f"become dependent; got {alpha!r}",
                key="alpha_deg",
            )
        set_(self, "alpha_deg", alpha)
        set_(self, "psi0_deg", number(self.psi0_deg, "psi0_deg"))
        g = number(self.g, "g")
        if g < 0.0:
            raise ConfigError(f"expected a non-negative value, got {g!r}", key="g")
        set_(self, "g", g)
        self._check_geometry()

    def _check_geometry(self) -> None:
        """The geometry makes physical sense (see the class's Notes); each check names
        its key."""
        r, l, L1 = self.r, self.l, self.L1
        if not L1 < l + r:
            raise ConfigError(
                f"the platform's centre of gravity must lie inside the shell: expected "
                f"L1 < l + r = {l + r:g} m, got {L1:g} m",
                key="L1",
            )
        if not r < l:
            raise ConfigError(
                f"a wheel must not reach past the shell's centre: expected r < l = {l:g} m, "
                f"got {r:g} m",
                key="r",
            )
        gap = math.sqrt(3.0) * l * math.cos(math.radians(self.alpha_deg))
        if not gap > 2.0 * r:
            raise ConfigError(
                f"the wheels intersect: their centres are sqrt(3) l cos(alpha) = {gap:.4g} m "
                f"apart, not more than 2 r = {2.0 * r:.4g} m (each wheel lies within r of "
                "its centre); lower alpha_deg or r",
                key="alpha_deg",
            )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls) -> RobotParams:
        """The paper's Table 1 with the default geometry (alpha = 45 deg, psi0 = 0)."""
        return cls(
            r=0.06,
            l=0.25,
            L1=0.20,
            m1=17.57,
            m2=2.87,
            m3=0.45,
            J_B1=((0.78, 0.0, 0.0), (0.0, 0.78, 0.0), (0.0, 0.0, 0.78)),
            J_B2=0.13,
            J_B3=(0.001, 0.002),
            alpha_deg=45.0,
            psi0_deg=0.0,
            g=9.81,
        )

    @classmethod
    def from_yaml(cls, path: str | Path) -> RobotParams:
        """Read a robot file; errors name the file and the key (see :func:`load_robot`)."""
        return load_robot(path)

    @classmethod
    def from_vector(cls, vec: Sequence[float]) -> RobotParams:
        """Inverse of :meth:`to_vector`."""
        v = np.asarray(vec, dtype=float).ravel()
        if v.shape != (N_PARAMS,):
            raise ValueError(f"expected a parameter vector of {N_PARAMS} numbers, got {v.shape}")
        xx, xy, xz, yy, yz, zz = v[6:12]
        return cls(
            r=v[0],
            l=v[1],
            L1=v[2],
            m1=v[3],
            m2=v[4],
            m3=v[5],
            J_B1=((xx, xy, xz), (xy, yy, yz), (xz, yz, zz)),
            J_B2=v[12],
            J_B3=(v[13], v[14]),
            alpha_deg=math.degrees(v[15]),
            psi0_deg=math.degrees(v[16]),
            g=v[17],
        )

    # ------------------------------------------------------------------ derived values
    @property
    def L2(self) -> float:
        """The paper's L2 (shell centre to wheel COG) [m]; equal to ``l`` by definition."""
        return self.l

    @property
    def R(self) -> float:
        """Shell radius seen by the ground and the wheels, ``l + r`` [m]."""
        return self.l + self.r

    @property
    def alpha(self) -> float:
        """Wheel elevation [rad]."""
        return math.radians(self.alpha_deg)

    @property
    def psi0(self) -> float:
        """Azimuth of the first wheel [rad]."""
        return math.radians(self.psi0_deg)

    def to_vector(self) -> np.ndarray:
        """The 18-entry parameter vector ``p_robot`` in the order of :data:`PARAM_NAMES`."""
        J = self.J_B1
        return np.array(
            [
                self.r,
                self.l,
                self.L1,
                self.m1,
                self.m2,
                self.m3,
                J[0][0],
                J[0][1],
                J[0][2],
                J[1][1],
                J[1][2],
                J[2][2],
                self.J_B2,
                self.J_B3[0],
                self.J_B3[1],
                self.alpha,
                self.psi0,
                self.g,
            ],
            dtype=float,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python mapping with the YAML keys (for JSON/YAML output)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            val = getattr(self, f.name)
            out[f.name] = (
                [list(row) for row in val]
                if f.name == "J_B1"
                else (list(val) if f.name == "J_B3" else val)
            )
        return out


#: Order of the drive vector ``p_drive`` (input of every ``*_drive_p`` Function).
DRIVE_NAMES: tuple[str, ...] = ("G", "J_rotor")
N_DRIVE = len(DRIVE_NAMES)


@dataclass(frozen=True)
class DriveParams:
    """A motor driving each wheel through a gear (the same on the three wheels).

    Parameters
    ----------
    G : float
        Gear ratio, motor speed over wheel speed [-] (> 0).
    J_rotor : float
        Rotor inertia about its axis [kg m^2] (>= 0). The rotor spins about an axis
        parallel to its wheel's axis a_j; its mass and its inertia as if locked are
        part of the platform (m1, J_B1).
    """

    G: float
    J_rotor: float

    def __post_init__(self) -> None:
        G = number(self.G, "G")
        if G <= 0.0:
            raise ConfigError(f"expected a positive gear ratio, got {G!r}", key="G")
        J = number(self.J_rotor, "J_rotor")
        if J < 0.0:
            raise ConfigError(f"expected a non-negative inertia, got {J!r}", key="J_rotor")
        object.__setattr__(self, "G", G)
        object.__setattr__(self, "J_rotor", J)

    def to_vector(self) -> np.ndarray:
        """``p_drive`` = (G, J_rotor)."""
        return np.array([self.G, self.J_rotor], dtype=float)


#: Field names accepted in a robot YAML file (``L2`` also, if equal to ``l``).
ROBOT_KEYS: tuple[str, ...] = tuple(f.name for f in fields(RobotParams))
_REQUIRED_ROBOT_KEYS = ("r", "l", "L1", "m1", "m2", "m3", "J_B1", "J_B2", "J_B3")


def robot_from_mapping(
    data: Mapping[str, Any], *, file: str | None = None, prefix: str | None = None
) -> RobotParams:
    """Build :class:`RobotParams` from a mapping with the YAML keys.

    ``L2`` is accepted only when it equals ``l`` (the paper's L2 is the
    distance from the shell centre to a wheel's centre of gravity).

    Raises
    ------
    ConfigError
        Naming ``file`` and the key (under ``prefix``, e.g. ``robot.m1``).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"expected a mapping of robot parameters, got {type(data).__name__}",
            file=file,
            key=prefix,
        )
    check_keys(data, (*ROBOT_KEYS, "L2"), _REQUIRED_ROBOT_KEYS, file=file, prefix=prefix)
    kwargs = {k: v for k, v in data.items() if k != "L2"}
    try:
        params = RobotParams(**kwargs)
    except ConfigError as exc:
        raise exc.located(file=file, key_prefix=prefix) from None
    if "L2" in data:
        key = f"{prefix}.L2" if prefix else "L2"
        l2 = data["L2"]
        if isinstance(l2, bool) or not isinstance(l2, (int, float)):
            raise ConfigError(f"expected a number, got {l2!r}", file=file, key=key)
        if abs(float(l2) - params.l) > 1e-12 * max(1.0, params.l):
            raise ConfigError(
                f"L2 is the distance to the wheel's centre of gravity and must equal l "
                f"({params.l!r}); got {l2!r}",
                file=file,
                key=key,
            )
    return params


def load_robot(path: str | Path) -> RobotParams:
    """Read a robot file (keys as :class:`RobotParams` fields)."""
    data = read_yaml_mapping(path)
    return robot_from_mapping(data, file=str(path))
