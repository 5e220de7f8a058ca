"""The design file: which of the robot's numbers to choose, over which scenarios, for
which objective (its keys, below).

::

    name: design_paper
    robot: robot_paper.yaml            # the base robot (relative to this file)
    motor:                             # the motor whose gear ratio is designed
      catalog: motors.yaml
      name: bldc_24v_30w
      gearhead: planetary_2stage       # its efficiency; the ratio is continuous
      rotor_dynamics: true
    variables:                         # any of L1, alpha_deg, psi0_deg, r, ratio
      L1: {lower: 0.06, upper: 0.16, start: 0.10}
      ratio: {lower: 5, upper: 40, start: 14}
    scenarios:                         # problem files, each with a weight (default 1)
      - {file: s_curve_tracking.yaml, weight: 1.0}
    objective: rms_torque              # or a mapping of term weights
    constraints:
      tilt_max_deg: 30                 # added to every scenario's limits

:func:`load_design` reads and checks it whole; a bad value raises
:class:`~sphere_ocp.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sphere_ocp.errors import ConfigError
from sphere_ocp.model.catalog import Catalog, Gearhead, Motor, load_catalog
from sphere_ocp.model.motor import GearedMotor
from sphere_ocp.model.params import RobotParams, load_robot, robot_from_mapping
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.problem.sections import MotorSpec
from sphere_ocp.values import number
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping, relative_path

from .transcription import VARIABLES

#: The objective's terms (each a weight in ``objective``).
OBJECTIVES = ("peak_torque", "rms_torque", "energy", "time")
OBJECTIVE_TEXT = {
    "peak_torque": "the largest wheel torque over the scenarios [N m]",
    "rms_torque": "the motor's required continuous torque: the largest RMS shaft torque "
    "over wheels and scenarios [N m]",
    "energy": "the total energy, positive work plus copper loss, weighted sum over "
    "the scenarios [J]",
    "time": "the total time of the free-horizon scenarios, weighted sum [s]",
}
_KEYS = ("name", "robot", "motor", "variables", "scenarios", "objective", "constraints")
_MOTOR_KEYS = ("catalog", "name", "gearhead", "rotor_dynamics")
_VAR_KEYS = ("lower", "upper", "start")
_SCENARIO_KEYS = ("file", "weight")
_CONSTRAINT_KEYS = ("tilt_max_deg",)


@dataclass(frozen=True)
class Variable:
    """One design variable: its name (:data:`VARIABLES`), bounds and start."""

    name: str
    lower: float
    upper: float
    start: float

    def scaled(self, value: Any) -> Any:
        """``value`` on [0, 1] over the bounds."""
        return (value - self.lower) / (self.upper - self.lower)

    def unscaled(self, u: Any) -> Any:
        """The value at ``u`` on [0, 1] over the bounds."""
        return self.lower + u * (self.upper - self.lower)


@dataclass(frozen=True)
class Scenario:
    """A scenario: its problem (robot and motor set to the design's start) and weight."""

    file: str
    weight: float
    problem: OcpProblem


@dataclass(frozen=True)
class DesignMotor:
    """The design's motor: the catalog entry, its gearhead and the catalog."""

    motor: Motor
    gearhead: Gearhead
    catalog: Catalog
    rotor_dynamics: bool = True

    def geared(self, ratio: float) -> GearedMotor:
        """The motor through a gear of ``ratio`` at the gearhead's efficiency."""
        return GearedMotor(self.motor.dc, ratio, self.gearhead.efficiency)

    def spec(self, ratio: float) -> MotorSpec:
        """The problem file's motor section at ``ratio``, inline (a continuous ratio is
        not one the catalog lists)."""
        return MotorSpec(self.geared(ratio), name=self.motor.name,
                         rotor_dynamics=self.rotor_dynamics)  # fmt: skip


@dataclass(frozen=True)
class DesignSpec:
    """A design file, checked.

    Attributes
    ----------
    name : str
    robot : RobotParams
        The base robot, with the variables at their starts.
    motor : DesignMotor or None
    variables : tuple of Variable
    scenarios : tuple of Scenario
    objective : dict
        Term weights by :data:`OBJECTIVES` name (the non-zero ones).
    tilt_max_deg : float or None
    file : str
    """

    name: str
    robot: RobotParams
    motor: DesignMotor | None
    variables: tuple[Variable, ...]
    scenarios: tuple[Scenario, ...]
    objective: dict[str, float]
    tilt_max_deg: float | None = None
    file: str = "<memory>"

    @property
    def names(self) -> tuple[str, ...]:
        """The variables' names, in order."""
        return tuple(v.name for v in self.variables)

    @property
    def start(self) -> dict[str, float]:
        """The variables' starts by name."""
        return {v.name: v.start for v in self.variables}

    def robot_at(self, values: Mapping[str, float]) -> RobotParams:
        """The base robot with the geometry of ``values`` (``ratio`` is the motor's)."""
        geo = {k: float(v) for k, v in values.items() if k != "ratio"}
        return dataclasses.replace(self.robot, **geo)  # type: ignore[arg-type]

    def problems_at(self, values: Mapping[str, float]) -> list[OcpProblem]:
        """Each scenario's problem with the design ``values`` (robot and motor)."""
        robot = self.robot_at(values)
        out = []
        for sc in self.scenarios:
            pb = sc.problem.replace(robot=robot)
            if self.motor is not None:
                ratio = float(values.get("ratio", self.motor_ratio))
                pb = pb.replace(motor=self.motor.spec(ratio))
            out.append(pb)
        return out

    @property
    def motor_ratio(self) -> float:
        """The ratio when it is not a variable: the gearhead's listed ratio nearest the
        middle of its range (geometric)."""
        assert self.motor is not None
        rs = self.motor.gearhead.ratios
        mid = math.sqrt(min(rs) * max(rs))
        return min(rs, key=lambda g: abs(math.log(g / mid)))


def _fail(msg: str, file: str, key: str) -> ConfigError:
    return ConfigError(msg, file=file, key=key)


def _variables(sec: Any, file: str, has_motor: bool) -> tuple[Variable, ...]:
    if not isinstance(sec, Mapping) or not sec:
        raise _fail("expected a mapping of design variables (any of "
                    f"{', '.join(VARIABLES)})", file, "variables")  # fmt: skip
    out = []
    for name, body in sec.items():
        key = f"variables.{name}"
        if name not in VARIABLES:
            raise _fail(f"unknown design variable {name!r}; allowed: {', '.join(VARIABLES)}",
                        file, key)  # fmt: skip
        if name == "ratio" and not has_motor:
            raise _fail("the gear ratio needs the design's motor section", file, key)
        if not isinstance(body, Mapping):
            raise _fail("expected a mapping with lower, upper and start", file, key)
        check_keys(body, _VAR_KEYS, _VAR_KEYS, file=file, prefix=key)
        try:
            lo, hi, x0 = (number(body[k], f"{key}.{k}") for k in _VAR_KEYS)
        except ConfigError as exc:
            raise _fail(exc.reason, file, exc.key or key) from None
        if not lo < hi:
            raise _fail(f"expected lower < upper, got lower {lo:g} and upper {hi:g}",
                        file, f"{key}.upper")  # fmt: skip
        if not lo <= x0 <= hi:
            raise _fail(f"expected a start within [{lo:g}, {hi:g}], got {x0:g}", file,
                        f"{key}.start")  # fmt: skip
        if name == "ratio" and lo <= 0:
            raise _fail(f"expected a positive lower bound, got {lo:g}", file, f"{key}.lower")
        out.append(Variable(str(name), lo, hi, x0))
    return tuple(out)


def _motor(sec: Any, file: str, base: Path) -> DesignMotor | None:
    if sec is None:
        return None
    if not isinstance(sec, Mapping):
        raise _fail("expected a mapping (catalog, name, gearhead)", file, "motor")
    check_keys(sec, _MOTOR_KEYS, ("catalog", "name", "gearhead"), file=file, prefix="motor")
    cpath = relative_path(sec["catalog"], base)
    if not cpath.is_file():
        raise _fail(f"catalog file {cpath} not found", file, "motor.catalog")
    try:
        cat = load_catalog(cpath)
    except ConfigError as exc:
        raise _fail(f"bad catalog: {exc}", file, "motor.catalog") from None
    motors = {m.name: m for m in cat.motors}
    gears = {g.name: g for g in cat.gearheads}
    if sec["name"] not in motors:
        raise _fail(f"unknown motor {sec['name']!r}; allowed: {', '.join(motors)}", file,
                    "motor.name")  # fmt: skip
    if sec["gearhead"] not in gears:
        raise _fail(f"unknown gearhead {sec['gearhead']!r}; allowed: {', '.join(gears)}",
                    file, "motor.gearhead")  # fmt: skip
    rd = sec.get("rotor_dynamics", True)
    if not isinstance(rd, bool):
        raise _fail(f"expected true or false, got {rd!r}", file, "motor.rotor_dynamics")
    return DesignMotor(motors[sec["name"]], gears[sec["gearhead"]], cat, rd)


def _objective(sec: Any, file: str) -> dict[str, float]:
    if isinstance(sec, str):
        sec = {sec: 1.0}
    if not isinstance(sec, Mapping) or not sec:
        raise _fail(f"expected one of {', '.join(OBJECTIVES)}, or a mapping of their "
                    "weights", file, "objective")  # fmt: skip
    out = {}
    for name, weight in sec.items():
        key = f"objective.{name}"
        if name not in OBJECTIVES:
            raise _fail(f"unknown objective {name!r}; allowed: {', '.join(OBJECTIVES)}",
                        file, key)  # fmt: skip
        try:
            wv = number(weight, key, nonnegative=True)
        except ConfigError as exc:
            raise _fail(exc.reason, file, key) from None
        if wv > 0:
            out[str(name)] = wv
    if not out:
        raise _fail("expected at least one positive weight", file, "objective")
    return out


def _scenarios(sec: Any, file: str, base: Path) -> tuple[Scenario, ...]:
    if not isinstance(sec, list) or not sec:
        raise _fail("expected a list of scenarios (file, weight)", file, "scenarios")
    out = []
    for i, item in enumerate(sec):
        key = f"scenarios[{i}]"
        if isinstance(item, str):
            item = {"file": item}
        if not isinstance(item, Mapping):
            raise _fail("expected a mapping with file (and weight)", file, key)
        check_keys(item, _SCENARIO_KEYS, ("file",), file=file, prefix=key)
        path = relative_path(item["file"], base)
        if not path.is_file():
            raise _fail(f"problem file {path} not found", file, f"{key}.file")
        try:
            weight = number(item.get("weight", 1.0), f"{key}.weight", positive=True)
        except ConfigError as exc:
            raise _fail(exc.reason, file, f"{key}.weight") from None
        try:
            pb = OcpProblem.from_yaml(path)
        except ConfigError as exc:
            raise _fail(f"bad scenario: {exc}", file, f"{key}.file") from None
        out.append(Scenario(str(path), weight, pb))
    return tuple(out)


def design_from_mapping(data: Mapping[str, Any], *, file: str = "<memory>") -> DesignSpec:
    """Build a :class:`DesignSpec` from a design file's mapping (relative paths are
    relative to ``file``'s folder)."""
    base = Path(file).parent if file != "<memory>" else Path.cwd()
    check_keys(data, _KEYS, ("variables", "scenarios", "objective"), file=file)
    name = str(data.get("name", Path(file).stem if file != "<memory>" else "design"))
    rsec = data.get("robot", "robot_paper.yaml")
    if isinstance(rsec, Mapping):
        robot = robot_from_mapping(rsec, file=file, prefix="robot")
    else:
        rpath = relative_path(rsec, base)
        if not rpath.is_file():
            raise _fail(f"robot file {rpath} not found", file, "robot")
        robot = load_robot(rpath)
    motor = _motor(data.get("motor"), file, base)
    variables = _variables(data["variables"], file, motor is not None)
    geo = {v.name: v.start for v in variables if v.name != "ratio"}
    try:
        robot = dataclasses.replace(robot, **geo)  # type: ignore[arg-type]
    except ConfigError as exc:
        raise _fail(
            f"the start is not a valid robot: {exc.reason}",
            file,
            f"variables.{exc.key}.start" if exc.key in geo else "variables",
        ) from None
    objective = _objective(data["objective"], file)
    scenarios = _scenarios(data["scenarios"], file, base)
    tilt = None
    csec = data.get("constraints")
    if csec is not None:
        if not isinstance(csec, Mapping):
            raise _fail("expected a mapping", file, "constraints")
        check_keys(csec, _CONSTRAINT_KEYS, file=file, prefix="constraints")
        if "tilt_max_deg" in csec:
            try:
                tilt = number(csec["tilt_max_deg"], "constraints.tilt_max_deg", positive=True)
            except ConfigError as exc:
                raise _fail(exc.reason, file, "constraints.tilt_max_deg") from None
    if "time" in objective and not any(s.problem.horizon.free for s in scenarios):
        raise _fail("the time objective needs a scenario with a free horizon", file,
                    "objective.time")  # fmt: skip
    if tilt is not None:
        scenarios = tuple(
            dataclasses.replace(s, problem=s.problem.replace(
                limits=dataclasses.replace(s.problem.limits, tilt_max_deg=tilt)))
            for s in scenarios
        )  # fmt: skip
    spec = DesignSpec(name, robot, motor, variables, scenarios, objective, tilt, file)
    return spec


def load_design(path: str | Path) -> DesignSpec:
    """Read and check a design file."""
    data = read_yaml_mapping(path)
    return design_from_mapping(data, file=str(path))
