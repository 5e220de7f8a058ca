"""What a sweep is: axes over maneuver and robot parameters, and its grid.

The grid is the Cartesian product of the axes. Points that differ only in the
first axis form a *chain*: they are solved in order along it, each warm-started
from the one before, so a point's result depends on its chain alone and never on
the scheduling.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.values import boolean
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping

#: Names an axis may take, with units (``robot.*`` takes any RobotParams length/mass field).
MANEUVER_AXES: dict[str, str] = {
    "s_curve.speed": "m/s",  # A1, keeping the path's shape: omega, sigma ~ A1, duration ~ 1/A1
    "s_curve.A1": "m/s",
    "s_curve.A2": "m",
    "s_curve.omega": "rad/s",
    "s_curve.sigma": "1/s",
    "duration": "s",
    "distance": "m",  # point-to-point: the target scaled to this distance from the start
}
ROBOT_AXES: dict[str, str] = {
    "robot.m1": "kg",
    "robot.m2": "kg",
    "robot.m3": "kg",
    "robot.L1": "m",
    "robot.r": "m",
    "robot.l": "m",
    "robot.alpha_deg": "deg",
    "drive.G": "1",  # gear ratio of the motor catalog's evaluation
}
AXIS_UNITS: dict[str, str] = {**MANEUVER_AXES, **ROBOT_AXES}


@dataclass(frozen=True)
class Axis:
    """One sweep axis: a parameter name and its values."""

    name: str
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.name not in AXIS_UNITS:
            raise ConfigError(
                f"unknown sweep parameter {self.name!r}; allowed: {', '.join(AXIS_UNITS)}",
                key="name",
            )
        vals = tuple(float(v) for v in self.values)
        if not vals or not all(math.isfinite(v) for v in vals):
            raise ConfigError("expected a non-empty list of finite numbers", key="values")
        if len(set(vals)) != len(vals):
            raise ConfigError("values must be distinct", key="values")
        object.__setattr__(self, "values", vals)

    @property
    def unit(self) -> str:
        """The axis's unit."""
        return AXIS_UNITS[self.name]


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: a base problem, axes, and a motor catalog for the verdict.

    Attributes
    ----------
    name : str
    problem_file : Path
        The base planning problem (YAML).
    axes : tuple of Axis
        The first axis is the chain direction (warm starts run along it).
    motors_file : Path or None
        Catalog used to name the cheapest feasible motor at each point.
    overrides : dict
        Discretisation overrides for every point (``N``, ``degree``, ``scheme``).
    source : str
        The sweep file.
    """

    name: str
    problem_file: Path
    axes: tuple[Axis, ...]
    motors_file: Path | None = None
    overrides: tuple[tuple[str, object], ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        if not self.axes:
            raise ConfigError("a sweep needs at least one axis", file=self.source, key="axes")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise ConfigError("each parameter may appear on one axis only", key="axes")

    def points(self) -> list[SweepPoint]:
        """The grid, chain by chain; ``index`` is the point's row in the results."""
        first, rest = self.axes[0], self.axes[1:]
        out: list[SweepPoint] = []
        for chain, combo in enumerate(itertools.product(*(a.values for a in rest))):
            for pos, v0 in enumerate(first.values):
                values = ((first.name, v0),) + tuple(
                    (a.name, v) for a, v in zip(rest, combo, strict=True)
                )
                out.append(SweepPoint(len(out), chain, pos, values))
        return out


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: its row, its chain, its position along the chain, its values."""

    index: int
    chain: int
    position: int
    values: tuple[tuple[str, float], ...]

    @property
    def key(self) -> str:
        """A stable identity of the point's values (for resuming)."""
        return ";".join(f"{n}={v!r}" for n, v in self.values)

    def as_dict(self) -> dict[str, float]:
        """The point's values by axis name."""
        return dict(self.values)


# ------------------------------------------------------------------------ the sweep file
_SWEEP_KEYS = ("name", "problem", "motors", "axes", "discretisation")
_SWEEP_DISC_KEYS = ("N", "degree", "scheme", "refine")


def _axis_values(spec: Any, file: str, key: str) -> tuple[float, ...]:
    """A list of numbers, or ``{from, to, num}`` (inclusive, evenly spaced)."""
    if isinstance(spec, Mapping):
        check_keys(spec, ("from", "to", "num"), ("from", "to", "num"), file=file, prefix=key)
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ConfigError(f"expected a positive integer, got {num!r}", file=file,
                              key=f"{key}.num")  # fmt: skip
        for k in ("from", "to"):
            if isinstance(spec[k], bool) or not isinstance(spec[k], (int, float)):
                raise ConfigError(f"expected a number, got {spec[k]!r}", file=file,
                                  key=f"{key}.{k}")  # fmt: skip
        return tuple(float(f"{v:.12g}") for v in np.linspace(spec["from"], spec["to"], num))
    if not isinstance(spec, list) or not spec:
        raise ConfigError("expected a list of numbers or {from, to, num}", file=file, key=key)
    for i, v in enumerate(spec):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"expected a number, got {v!r}", file=file, key=f"{key}[{i}]")
    return tuple(float(v) for v in spec)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read a sweep file into a :class:`SweepSpec`.

    Keys: ``name``, ``problem`` (the base problem file, relative to this file),
    ``motors`` (optional catalog), ``axes`` (a list of ``{name, values}``; the first
    is the warm-start chain direction) and ``discretisation`` (``N``, ``degree``,
    ``scheme`` and ``refine`` overrides for every point; ``refine: false`` keeps the
    mesh of a point whose plan fails its certificate, which is refined by default).

    Raises
    ------
    ConfigError
        Naming the file, the dotted key (``axes[0].values``) and what was expected.
    """
    path = Path(path)
    fname = str(path)
    data = read_yaml_mapping(path)
    check_keys(data, _SWEEP_KEYS, ("problem", "axes"), file=fname)
    base = path.parent

    def rel(key: str) -> Path:
        val = data[key]
        if not isinstance(val, str):
            raise ConfigError(f"expected a file name, got {val!r}", file=fname, key=key)
        p = Path(val) if Path(val).is_absolute() else base / val
        if not p.is_file():
            raise ConfigError(f"file {p} not found", file=fname, key=key)
        return p

    problem_file = rel("problem")
    motors_file = rel("motors") if data.get("motors") is not None else None
    axes_data = data["axes"]
    if not isinstance(axes_data, list) or not axes_data:
        raise ConfigError("expected a non-empty list of axes", file=fname, key="axes")
    axes = []
    for i, ax in enumerate(axes_data):
        key = f"axes[{i}]"
        if not isinstance(ax, Mapping):
            raise ConfigError("expected a mapping {name, values}", file=fname, key=key)
        check_keys(ax, ("name", "values"), ("name", "values"), file=fname, prefix=key)
        values = _axis_values(ax["values"], fname, f"{key}.values")
        try:
            axes.append(Axis(str(ax["name"]), values))
        except ConfigError as exc:
            raise exc.located(file=fname, key_prefix=key) from None
    disc = data.get("discretisation") or {}
    if not isinstance(disc, Mapping):
        raise ConfigError("expected a mapping", file=fname, key="discretisation")
    check_keys(disc, _SWEEP_DISC_KEYS, file=fname, prefix="discretisation")
    if "refine" in disc:
        try:
            boolean(disc["refine"], "discretisation.refine")
        except ConfigError as exc:
            raise exc.located(file=fname) from None
    try:
        return SweepSpec(
            name=str(data.get("name", path.stem)),
            problem_file=problem_file,
            axes=tuple(axes),
            motors_file=motors_file,
            overrides=tuple(disc.items()),
            source=fname,
        )
    except ConfigError as exc:
        raise exc.located(file=fname) from None
