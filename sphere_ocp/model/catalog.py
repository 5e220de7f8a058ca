"""Motors, gearheads and their catalog file: the data the planner and the sizing share.

A problem's ``motor`` section may name a catalog entry (read by
:mod:`sphere_ocp.ocp.problem.parser`), and ``sphere-ocp size`` judges every entry
(:mod:`sphere_ocp.analysis.sizing`); so the catalog sits here, below both. The
physics of an entry is :class:`~sphere_ocp.model.motor.DcMotor` (:attr:`Motor.dc`).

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
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.errors import ConfigError, shown
from sphere_ocp.model.motor import DcMotor
from sphere_ocp.values import number
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping


def _text(value: object, key: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"expected a string, got {shown(value)}", key=key)
    return value


@dataclass(frozen=True)
class Motor:
    """A catalog motor: a DC motor with its drive's limits, ratings and price (SI units).

    Its physics (envelope, stall torque, no-load speed) is :attr:`dc`, a
    :class:`~sphere_ocp.model.motor.DcMotor`; the properties below are at the shaft.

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

    @cached_property
    def dc(self) -> DcMotor:
        """The motor's physics at its shaft."""
        return DcMotor(self.k_t, self.R_m, self.V, self.I_max, self.rotor_inertia)

    @property
    def k_e(self) -> float:
        """Back-EMF constant [V s/rad] (= k_t in SI units)."""
        return self.dc.k_e

    @property
    def stall_torque(self) -> float:
        """k_t V / R_m [N m] (ignoring the current limit)."""
        return self.dc.stall_torque

    @property
    def no_load_speed(self) -> float:
        """V / k_e [rad/s]."""
        return self.dc.no_load_speed

    @property
    def peak_torque(self) -> float:
        """The envelope's largest torque, k_t min(I_max, V / R_m) [N m] (at w = 0)."""
        return self.dc.peak_torque

    def torque_limit(self, speed: np.ndarray | float) -> np.ndarray:
        """Envelope k_t min(I_max, (V - k_e |w|) / R_m) [N m] at shaft speed ``w`` [rad/s].

        Negative beyond the no-load speed (no torque is available there).
        """
        return self.dc.torque_limit(speed)

    def torque_margin(self, speed: np.ndarray | float, torque: np.ndarray | float) -> np.ndarray:
        """``torque_limit(w) - |tau|`` [N m] per point: >= 0 inside, < 0 outside."""
        return self.dc.torque_margin(speed, torque)

    def relative_torque_margin(
        self, speed: np.ndarray | float, torque: np.ndarray | float
    ) -> np.ndarray:
        """``torque_margin(w, tau) / peak_torque`` [-] per point: >= 0 inside, at most 1."""
        return self.dc.relative_torque_margin(speed, torque)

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
        """Catalog keys."""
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
            seen: set[str] = set()
            for m in items:
                if m.name in seen:  # e.g. the keys 1 and "1" of one file
                    raise ConfigError("the name is given twice; give each entry once",
                                      file=self.source, key=f"{kind}.{m.name}")  # fmt: skip
                seen.add(m.name)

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


def _entries(data: Mapping[str, Any], kind: str, file: str | None) -> dict[str, Any]:
    section = data[kind]
    if not isinstance(section, Mapping) or not section:
        raise ConfigError(
            f"expected a non-empty mapping of names to entries, got {shown(section)}",
            file=file,
            key=kind,
        )
    return dict(section)


def _entry(kind: str, name: object, entry: object, file: str | None) -> Mapping[str, Any]:
    prefix = f"{kind}.{name}"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"expected a mapping of keys, got {shown(entry)}", file=file, key=prefix)
    return entry


def catalog_from_mapping(data: Mapping[str, Any], *, file: str | None = None) -> Catalog:
    """Build a :class:`Catalog` from a mapping with keys ``motors`` and ``gearheads``.

    Raises
    ------
    ConfigError
        Naming ``file`` and the dotted key (``motors.NAME.k_t``) of the first
        bad entry; unknown keys list the allowed ones.
    """
    check_keys(data, ("motors", "gearheads"), ("motors", "gearheads"), file=file)
    motors: list[Motor] = []
    for name, raw in _entries(data, "motors", file).items():
        entry = _entry("motors", name, raw, file)
        check_keys(entry, MOTOR_KEYS, _MOTOR_REQUIRED, file=file, prefix=f"motors.{name}")
        try:
            motors.append(Motor(name=str(name), **entry))
        except ConfigError as exc:
            raise exc.located(file=file, key_prefix=f"motors.{name}") from None
    gearheads: list[Gearhead] = []
    for name, raw in _entries(data, "gearheads", file).items():
        entry = _entry("gearheads", name, raw, file)
        check_keys(entry, GEARHEAD_KEYS, _GEARHEAD_REQUIRED, file=file, prefix=f"gearheads.{name}")
        try:
            gearheads.append(Gearhead(name=str(name), **entry))
        except ConfigError as exc:
            raise exc.located(file=file, key_prefix=f"gearheads.{name}") from None
    return Catalog(motors=tuple(motors), gearheads=tuple(gearheads), source=file or "<memory>")


def load_catalog(path: str | Path) -> Catalog:
    """Read and validate a motor catalog YAML file (see the module docstring)."""
    data = read_yaml_mapping(path)
    return catalog_from_mapping(data, file=str(path))
