"""Motors, gearheads and their catalog; the motor's torque-speed envelope.

A DC motor (brushed, or brushless driven as one) with torque constant
``k_t`` [N m/A], terminal resistance ``R_m`` [ohm], supply ``V`` [V] and
current limit ``I_max`` [A] can give, at shaft speed ``w`` [rad/s],

    |tau| <= k_t * min(I_max, (V - k_e |w|) / R_m),   k_e = k_t [V s/rad] (SI).

The voltage bound is the one of the driving quadrants; it is applied to
every point (in the braking quadrants the real bound is looser, so the check
is conservative there). Stall torque ``k_t V / R_m`` and no-load speed
``V / k_t`` follow from the data and are not given.

The catalog (YAML)::

    motors:
      NAME: {k_t, R_m, V, I_max, continuous_torque, max_speed, rotor_inertia,
             price, description (optional)}
    gearheads:
      NAME: {ratios: [G, ...], efficiency, price, description (optional)}
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.config import check_keys, read_yaml_mapping
from sphere_ocp.errors import ConfigError
from sphere_ocp.values import number


def _text(value: object, key: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"expected a string, got {value!r}", key=key)
    return value


@dataclass(frozen=True)
class Motor:
    """A DC motor with its drive's limits (SI units).

    Attributes
    ----------
    name : str
    k_t : float
        Torque constant [N m/A]; the back-EMF constant k_e [V s/rad] equals it.
    R_m : float
        Terminal resistance [ohm].
    V : float
        Supply voltage [V].
    I_max : float
        Current limit of the drive (or the motor's peak current) [A].
    continuous_torque : float
        Largest RMS torque the motor can carry without overheating [N m].
    max_speed : float
        Largest permissible shaft speed [rad/s].
    rotor_inertia : float
        [kg m^2].
    price : float
        Cost proxy (illustrative units), >= 0.
    description : str
    """

    name: str
    k_t: float
    R_m: float
    V: float
    I_max: float
    continuous_torque: float
    max_speed: float
    rotor_inertia: float
    price: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("name", "description"):
                object.__setattr__(self, f.name, _text(getattr(self, f.name), f.name))
            else:
                val = number(
                    getattr(self, f.name),
                    f.name,
                    positive=f.name != "price",
                    nonnegative=f.name == "price",
                )
                object.__setattr__(self, f.name, val)

    @property
    def k_e(self) -> float:
        """Back-EMF constant [V s/rad] (= k_t in SI units)."""
        return self.k_t

    @property
    def stall_torque(self) -> float:
        """k_t V / R_m [N m] (ignoring the current limit)."""
        return self.k_t * self.V / self.R_m

    @property
    def no_load_speed(self) -> float:
        """V / k_e [rad/s]."""
        return self.V / self.k_e

    @property
    def peak_torque(self) -> float:
        """The envelope's largest torque, k_t min(I_max, V / R_m) [N m] (at w = 0)."""
        return self.k_t * min(self.I_max, self.V / self.R_m)

    def torque_limit(self, speed: np.ndarray | float) -> np.ndarray:
        """Envelope k_t min(I_max, (V - k_e |w|) / R_m) [N m] at shaft speed ``w`` [rad/s].

        Negative beyond the no-load speed (no torque is available there).
        """
        w = np.abs(np.asarray(speed, dtype=float))
        return self.k_t * np.minimum(self.I_max, (self.V - self.k_e * w) / self.R_m)

    def envelope_margin(self, speed: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """(torque_limit(w) - |tau|) / peak_torque per point: >= 0 inside, < 0 outside."""
        return (self.torque_limit(speed) - np.abs(np.asarray(torque, dtype=float))) / (
            self.peak_torque
        )

    def to_dict(self) -> dict[str, Any]:
        """Catalog keys, plus the derived figures with units."""
        return {
            "name": self.name,
            "k_t_Nm_A": self.k_t,
            "R_m_ohm": self.R_m,
            "V_V": self.V,
            "I_max_A": self.I_max,
            "continuous_torque_Nm": self.continuous_torque,
            "max_speed_rad_s": self.max_speed,
            "rotor_inertia_kg_m2": self.rotor_inertia,
            "price": self.price,
            "stall_torque_Nm": self.stall_torque,
            "no_load_speed_rad_s": self.no_load_speed,
            "peak_torque_Nm": self.peak_torque,
        }


@dataclass(frozen=True)
class Gearhead:
    """A gearhead family: the ratios it comes in and one efficiency.

    Attributes
    ----------
    name : str
    ratios : tuple of float
        Reduction ratios G (> 0): motor speed = G * wheel speed.
    efficiency : float
        eta in (0, 1].
    price : float
        Cost proxy (illustrative units), >= 0.
    description : str
    """

    name: str
    ratios: tuple[float, ...]
    efficiency: float
    price: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _text(self.name, "name"))
        object.__setattr__(self, "description", _text(self.description, "description"))
        if isinstance(self.ratios, (str, bytes, Mapping)) or not hasattr(self.ratios, "__iter__"):
            raise ConfigError(f"expected a list of ratios, got {self.ratios!r}", key="ratios")
        ratios = tuple(self.ratios)
        if not ratios:
            raise ConfigError("expected at least one ratio", key="ratios")
        ratios = tuple(number(g, f"ratios[{i}]", positive=True) for i, g in enumerate(ratios))
        if len(set(ratios)) != len(ratios):
            raise ConfigError(f"repeated ratio in {list(ratios)}", key="ratios")
        object.__setattr__(self, "ratios", ratios)
        eta = number(self.efficiency, "efficiency", positive=True)
        if eta > 1:
            raise ConfigError(f"expected an efficiency in (0, 1], got {eta!r}", key="efficiency")
        object.__setattr__(self, "efficiency", eta)
        object.__setattr__(self, "price", number(self.price, "price", nonnegative=True))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "ratios": list(self.ratios),
            "efficiency": self.efficiency,
            "price": self.price,
        }


@dataclass(frozen=True)
class Catalog:
    """Motors and gearheads, in the order of the file.

    Attributes
    ----------
    motors : tuple of Motor
    gearheads : tuple of Gearhead
    source : str
        The file read (or ``"<memory>"``).
    """

    motors: tuple[Motor, ...]
    gearheads: tuple[Gearhead, ...]
    source: str = "<memory>"

    def __post_init__(self) -> None:
        object.__setattr__(self, "motors", tuple(self.motors))
        object.__setattr__(self, "gearheads", tuple(self.gearheads))
        if not self.motors:
            raise ConfigError("the catalog has no motor", file=self.source, key="motors")
        if not self.gearheads:
            raise ConfigError("the catalog has no gearhead", file=self.source, key="gearheads")
        for kind, items in (("motors", self.motors), ("gearheads", self.gearheads)):
            names = [m.name for m in items]
            if len(set(names)) != len(names):
                raise ConfigError("repeated name", file=self.source, key=kind)

    def motor(self, name: str) -> Motor:
        """The motor called ``name``."""
        for m in self.motors:
            if m.name == name:
                return m
        raise KeyError(name)

    @classmethod
    def from_yaml(cls, path: str | Path) -> Catalog:
        """Read a catalog file; see :func:`load_catalog`."""
        return load_catalog(path)


MOTOR_KEYS = tuple(f.name for f in fields(Motor) if f.name != "name")
GEARHEAD_KEYS = tuple(f.name for f in fields(Gearhead) if f.name != "name")
_MOTOR_REQUIRED = tuple(k for k in MOTOR_KEYS if k != "description")
_GEARHEAD_REQUIRED = ("ratios", "efficiency", "price")


def _section(data: Mapping[str, Any], kind: str, file: str | None) -> dict[str, Any]:
    section = data[kind]
    if not isinstance(section, Mapping) or not section:
        raise ConfigError(
            f"expected a non-empty mapping of names to entries, got {section!r}",
            file=file,
            key=kind,
        )
    return dict(section)


def catalog_from_mapping(data: Mapping[str, Any], *, file: str | None = None) -> Catalog:
    """Build a :class:`Catalog` from a mapping with keys ``motors`` and ``gearheads``.

    Raises
    ------
    ConfigError
        Naming ``file`` and the dotted key (``motors.NAME.k_t``) of the first
        bad entry; unknown keys list the allowed ones.
    """
    check_keys(data, ("motors", "gearheads"), ("motors", "gearheads"), file=file)
    built: dict[str, list] = {"motors": [], "gearheads": []}
    for kind, cls, allowed, required in (
        ("motors", Motor, MOTOR_KEYS, _MOTOR_REQUIRED),
        ("gearheads", Gearhead, GEARHEAD_KEYS, _GEARHEAD_REQUIRED),
    ):
        for name, entry in _section(data, kind, file).items():
            prefix = f"{kind}.{name}"
            if not isinstance(entry, Mapping):
                raise ConfigError(
                    f"expected a mapping of keys, got {entry!r}", file=file, key=prefix
                )
            check_keys(entry, allowed, required, file=file, prefix=prefix)
            try:
                built[kind].append(cls(name=str(name), **entry))
            except ConfigError as exc:
                raise exc.located(file=file, key_prefix=prefix) from None
    return Catalog(motors=built["motors"], gearheads=built["gearheads"], source=file or "<memory>")


def load_catalog(path: str | Path) -> Catalog:
    """Read and validate a motor catalog YAML file (see the module docstring)."""
    data = read_yaml_mapping(path)
    return catalog_from_mapping(data, file=str(path))
