"""Problem description of the planner: frozen, validated dataclasses.

Units: SI throughout (m, s, rad, N m, W); the tilt limit is in degrees
(``tilt_max_deg``). States are named as in :data:`sphere_ocp.state.STATE_NAMES`.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import yaml

from sphere_ocp.errors import ConfigError
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.params import RobotParams
from sphere_ocp.ocp.guess.obstacles import (
    DEFAULT_MARGIN_M,
    POINT_ALLOWANCE_M,
    Obstacle,
    ViaPoint,
    mesh_with_times,
)
from sphere_ocp.ocp.problem.mapping import in_file_form, problem_to_mapping, set_section
from sphere_ocp.ocp.problem.parser import parse_sections
from sphere_ocp.ocp.problem.path_sections import PathSection
from sphere_ocp.ocp.problem.reference import HEADING_KIND_OF_COLUMN, Heading, Reference
from sphere_ocp.ocp.problem.sections import KEY_ALIASES as _KEY_ALIASES
from sphere_ocp.ocp.problem.sections import (
    CostWeights,
    Discretisation,
    Guess,
    Horizon,
    Limits,
    MotorSpec,
    SolverOptions,
    StateConstraint,
)
from sphere_ocp.values import number
from sphere_ocp.yaml_io import read_yaml_mapping

PathLike = str | os.PathLike[str]
_NO_FILE = "<problem>"
_TUPLE_FIELDS = ("initial", "final", "obstacles", "via")


@dataclass(frozen=True)
class _Source:
    """The mapping a problem was parsed from, its file (or None) and the folder its
    relative file names are relative to."""

    mapping: dict[str, Any]
    file: str | None
    base: PathLike


@dataclass(frozen=True, init=False)
class OcpProblem:
    """One planning problem: its sections, each a typed, validated dataclass.

    Every section may also be given as the problem file's mapping of it (e.g.
    ``horizon={"duration": 10.0}``, ``reference={"kind": "circle", "radius": 0.5,
    "speed": 0.3}``, ``robot="robot.yaml"``); the problem is then parsed whole by the
    problem file's parser, so the same bad input gives the same error. ``base_dir``
    is the folder that relative file names in mappings are relative to (default the
    working directory). :meth:`from_yaml` reads a problem file, :meth:`to_mapping` and
    :meth:`to_yaml` write one, and each ``with_*`` returns a changed copy, validated
    again. :class:`sphere_ocp.Problem` is this class with ``solve()``.

    Parameters
    ----------
    name : str
    robot : RobotParams
        Default the paper's robot.
    horizon : Horizon
    discretisation : Discretisation
    limits : Limits
    cost : CostWeights
    reference : Reference or None
        Needed when ``cost.tracking > 0`` (and then the horizon must be fixed). A
        built-in path may be given typed (:class:`~sphere_ocp.ocp.problem.path_sections.Circle`,
        ``Line``, ``FigureEight``, ``LaneChange``): it is timed over the fixed horizon.
    initial, final : tuple of StateConstraint
        Boundary conditions; states not named are free (a mapping may name a
        ``preset``: ``rest``, ``zero`` or ``reference_start``).
    guess : Guess
    solver : SolverOptions
    motor : MotorSpec or None
        Motor and gear of the wheels: the torque-speed envelope is imposed, and with
        ``rotor_dynamics`` the rotors are part of the model (see :func:`model_of`).
    heading : Heading or None
        The heading term of the cost; None takes the default (:attr:`heading_term`).
    obstacles : tuple of Obstacle
        Circular keep-out zones (:mod:`sphere_ocp.ocp.guess.obstacles`).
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
    #: Where the problem was parsed from (set per instance; not a section).
    _source: ClassVar[_Source | None] = None

    def __init__(
        self,
        *,
        name: str = "problem",
        robot: RobotParams | Mapping[str, Any] | str | None = None,
        horizon: Horizon | Mapping[str, Any] | None = None,
        discretisation: Discretisation | Mapping[str, Any] | None = None,
        limits: Limits | Mapping[str, Any] | None = None,
        cost: CostWeights | Mapping[str, Any] | None = None,
        reference: Reference | PathSection | Mapping[str, Any] | None = None,
        initial: Sequence[StateConstraint] | Mapping[str, Any] = (),
        final: Sequence[StateConstraint] | Mapping[str, Any] = (),
        guess: Guess | Mapping[str, Any] | None = None,
        solver: SolverOptions | Mapping[str, Any] | None = None,
        motor: MotorSpec | Mapping[str, Any] | None = None,
        heading: Heading | Mapping[str, Any] | None = None,
        obstacles: Sequence[Obstacle | Mapping[str, Any]] = (),
        obstacle_margin: float = DEFAULT_MARGIN_M,
        via: Sequence[ViaPoint | Mapping[str, Any]] = (),
        base_dir: PathLike | None = None,
    ) -> None:
        given = {
            "name": name, "robot": robot, "horizon": horizon,
            "discretisation": discretisation, "reference": reference, "cost": cost,
            "limits": limits, "initial": initial, "final": final, "guess": guess,
            "solver": solver, "motor": motor, "heading": heading, "obstacles": obstacles,
            "obstacle_margin": obstacle_margin, "via": via,
        }  # fmt: skip
        if any(in_file_form(k, v) for k, v in given.items()):
            self._parse_sections(given, Path(base_dir) if base_dir is not None else Path.cwd())
            return
        defaults: dict[str, Callable[[], Any]] = {
            "robot": RobotParams.paper, "horizon": Horizon, "limits": Limits,
            "discretisation": Discretisation, "cost": CostWeights, "guess": Guess,
            "solver": SolverOptions,
        }  # fmt: skip
        for key, value in given.items():
            if value is None and key in defaults:
                object.__setattr__(self, key, defaults[key]())
            elif key in _TUPLE_FIELDS:
                object.__setattr__(self, key, tuple(value))  # type: ignore[arg-type]
            else:
                object.__setattr__(self, key, value)
        object.__setattr__(self, "_source", None)
        self._validate()

    def _parse_sections(self, given: dict[str, Any], base: Path) -> None:
        """Build from sections of which some are mappings: all of them as the problem
        file's mapping, through its parser."""
        data: dict[str, Any] = {}
        for key, value in given.items():
            if not (key == "obstacle_margin" and value == DEFAULT_MARGIN_M):
                set_section(data, key, value)
        where = str(base / _NO_FILE)
        try:
            parsed = problem_from_mapping(data, file=where)
        except ConfigError as exc:
            if exc.file == where:
                raise ConfigError(exc.reason, file=_NO_FILE, key=exc.key) from None
            raise
        parsed._adopt_into(self, _Source(data, None, base))

    def _adopt_into(self, other: OcpProblem, source: _Source | None) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(other, f.name, getattr(self, f.name))
        object.__setattr__(other, "_source", source)

    def _validate(self) -> None:
        self._check_obstacles_and_via()
        ref, hd = self.reference, self.heading_term
        if ref is not None and ref.kind == "table" and ref.heading and hd is not None:
            if ref.heading_column != hd.column:
                raise ConfigError(
                    f"the reference gives a {ref.heading_column} column, but the heading "
                    f"kind {hd.kind!r} reads {hd.column} [{hd.unit}]; set heading.kind to "
                    f"{HEADING_KIND_OF_COLUMN[ref.heading_column]!r} or drop the column",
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

    @property
    def tau_bound(self) -> float:
        """The bound on each |tau_j| the transcription imposes [N m]: ``limits.tau_max``,
        or the motor's current-limit torque at the wheel if that is lower."""
        tau_max = self.limits.tau_max
        if self.motor is None:
            return tau_max
        return min(tau_max, self.motor.geared.current_limit_torque)

    def keep_out_radii(self, allowance: bool = False) -> np.ndarray:
        """Each zone's keep-out radius ``radius + R + margin`` [m], (n_obstacles,); with
        ``allowance``, plus the planner's point allowance
        (:mod:`sphere_ocp.ocp.guess.obstacles`)."""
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

    # ------------------------------------------------------------ problem files
    @classmethod
    def from_mapping(
        cls: type[P],
        data: Mapping[str, Any],
        *,
        file: str | None = None,
        base_dir: PathLike | None = None,
        robot: RobotParams | None = None,
    ) -> P:
        """The problem of a problem file's mapping.

        ``file`` names the file in messages, and relative file names in it are
        relative to its folder (else to ``base_dir``, default the working
        directory); ``robot`` replaces the mapping's (the CLI's ``--robot``).
        """
        base = Path(file).parent if file else Path(base_dir or Path.cwd())
        where = file or str(base / _NO_FILE)
        try:
            parsed = problem_from_mapping(data, file=where, robot=robot)
        except ConfigError as exc:
            if file is None and exc.file == where:
                raise ConfigError(exc.reason, file=_NO_FILE, key=exc.key) from None
            raise
        mapping = copy.deepcopy(dict(data))
        if robot is not None:
            mapping["robot"] = robot.to_dict()
        new = cls.__new__(cls)
        parsed._adopt_into(new, _Source(mapping, file, base))
        return new

    @classmethod
    def from_yaml(cls: type[P], path: PathLike, *, robot: RobotParams | None = None) -> P:
        """Read a problem file (relative file names in it are relative to its folder)."""
        return cls.from_mapping(read_yaml_mapping(Path(path)), file=str(path), robot=robot)

    @property
    def file(self) -> str | None:
        """The problem file this problem was read from, unchanged since, or None."""
        return None if self._source is None else self._source.file

    @property
    def base_dir(self) -> Path:
        """The folder that relative file names in its mapping are relative to."""
        return Path.cwd() if self._source is None else Path(self._source.base)

    def to_mapping(self) -> dict[str, Any]:
        """The problem file's mapping of this problem (a copy): the mapping it was
        read from if it is unchanged since, else its sections written out
        (:func:`~sphere_ocp.ocp.problem.mapping.problem_to_mapping`)."""
        if self._source is not None:
            return copy.deepcopy(self._source.mapping)
        return problem_to_mapping(self)

    def to_yaml(self, path: PathLike) -> Path:
        """Write :meth:`to_mapping` as a problem file at ``path``."""
        path = Path(path)
        path.write_text(yaml.safe_dump(self.to_mapping(), sort_keys=False), encoding="utf-8")
        return path

    # ---------------------------------------------------------------- changing
    def replace(self: P, **sections: Any) -> P:
        """A copy with whole sections replaced (typed, or mappings of the file's keys;
        None restores a section's default), validated again."""
        unknown = [k for k in sections if k not in _FIELD_NAMES]
        if unknown:
            raise ConfigError(f"unknown section {unknown[0]!r}; allowed: "
                              f"{', '.join(_FIELD_NAMES)}", file=_NO_FILE,
                              key=unknown[0])  # fmt: skip
        if self._source is not None:
            return self._replaced_in_mapping(sections)
        current = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        for key, value in sections.items():
            current[key] = () if value is None and key in _TUPLE_FIELDS else value
        if not any(in_file_form(k, v) for k, v in sections.items()):
            return type(self)(**current)
        return type(self)(**current, base_dir=self.base_dir)

    def _replaced_in_mapping(self: P, sections: Mapping[str, Any]) -> P:
        """A problem read from a mapping, changed in that mapping and parsed again, so
        that the sections not changed stay as the file wrote them (presets, files)."""
        assert self._source is not None
        data = copy.deepcopy(self._source.mapping)
        for key, value in sections.items():
            set_section(data, key, value)
        base = Path(self._source.base)
        new = type(self).from_mapping(data, file=self._source.file, base_dir=base)
        # changed: no longer the file's problem, but its names stay relative to its folder
        object.__setattr__(new, "_source", _Source(data, None, base))
        return new

    def _merged(self: P, section: str, changes: Mapping[str, Any]) -> P:
        old = getattr(self, section)
        alias = {v: k for k, v in _KEY_ALIASES.get(section, {}).items()}
        names = [f.name for f in dataclasses.fields(old)]
        kw = {alias.get(k, k): v for k, v in changes.items()}
        for key in kw:
            if key not in names:
                allowed = ", ".join(_KEY_ALIASES.get(section, {}).get(n, n) for n in names)
                raise ConfigError(f"unknown key; allowed keys are: {allowed}",
                                  file=self.file or _NO_FILE, key=f"{section}.{key}")  # fmt: skip
        return self.replace(**{section: dataclasses.replace(old, **kw)})

    def with_limits(self: P, **limits: Any) -> P:
        """A copy with some ``limits`` changed (``tau_max``, ``speed_max``,
        ``power_max``, ``tilt_max_deg``; None lifts a limit)."""
        return self._merged("limits", limits)

    def with_cost(self: P, **weights: Any) -> P:
        """A copy with some ``cost`` weights changed."""
        return self._merged("cost", weights)

    def with_solver(self: P, **options: Any) -> P:
        """A copy with some ``solver`` options changed."""
        return self._merged("solver", options)

    def with_horizon(
        self: P,
        duration: float | None = None,
        *,
        min: float | None = None,  # noqa: A002 - the problem file's key
        max: float | None = None,  # noqa: A002
        guess: float | None = None,
    ) -> P:
        """A copy with the horizon given anew: a fixed ``duration`` [s], or a free one
        between ``min`` and ``max`` (``guess``: the first solve's)."""
        return self.replace(horizon=Horizon(duration=duration, t_min=min, t_max=max,
                                            guess=guess))  # fmt: skip

    def with_discretisation(self: P, **changes: Any) -> P:
        """A copy with some ``discretisation`` keys changed (``scheme``, ``N``,
        ``degree``, ``mesh``, ...); a new ``N`` drops a given mesh."""
        new = self._merged("discretisation", changes)
        if "N" in changes and self.discretisation.mesh is not None and "mesh" not in changes:
            disc = dataclasses.replace(new.discretisation, mesh=None)
            return self.replace(discretisation=disc)
        return new

    def with_N(self: P, N: int) -> P:  # noqa: N802 - the problem file's key
        """A copy with ``N`` mesh intervals."""
        return self.with_discretisation(N=N)

    def with_reference(self: P, **reference: Any) -> P:
        """A copy with the ``reference`` section given anew (the file's keys)."""
        return self.replace(reference=reference)

    def with_robot(self: P, robot: RobotParams | Mapping[str, Any] | str) -> P:
        """A copy with another robot (a RobotParams, its parameters or a robot file)."""
        return self.replace(robot=robot)

    def with_initial(self: P, **initial: Any) -> P:
        """A copy with the ``initial`` section given anew (``preset``, states)."""
        return self.replace(initial=initial)

    def with_final(self: P, **final: Any) -> P:
        """A copy with the ``final`` section given anew (``preset``, states)."""
        return self.replace(final=final)

    def with_motor(self: P, **motor: Any) -> P:
        """A copy with the ``motor`` section given anew (the file's keys; none: no motor)."""
        return self.replace(motor=motor or None)


P = TypeVar("P", bound=OcpProblem)
_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(OcpProblem) if f.init)


def problem_from_mapping(
    data: Mapping[str, Any],
    *,
    file: str | None = None,
    robot: RobotParams | None = None,
) -> OcpProblem:
    """Build an :class:`OcpProblem` from a problem file's mapping.

    Parameters
    ----------
    data : mapping
        The problem file's content (keys: see ``docs/problem-files.md``).
    file : str, optional
        Its path: errors name it, and relative paths (``robot``, ``reference.file``,
        ``guess.file``, ``motor.catalog``) are relative to its folder.
    robot : RobotParams, optional
        Overrides the problem's ``robot`` entry (the CLI's ``--robot``).

    Raises
    ------
    ConfigError
        Naming the file, the dotted key and what was expected.
    """
    sections = parse_sections(data, file=file, robot=robot)
    try:
        return OcpProblem(**sections)
    except ConfigError as exc:
        raise ConfigError(exc.reason, file=exc.file or file or _NO_FILE, key=exc.key) from None


def load_problem(path: str | Path, robot: RobotParams | None = None) -> OcpProblem:
    """Read a planning problem file (see :func:`problem_from_mapping`).

    ``robot`` overrides the file's ``robot`` entry (the CLI's ``--robot``).
    """
    return problem_from_mapping(read_yaml_mapping(path), file=str(path), robot=robot)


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
    drive = m.geared.drive() if m is not None and m.rotor_dynamics else None
    if robot is None:
        return SphereRobot(problem.robot, drive=drive)
    if robot.drive is None and drive is not None:
        return SphereRobot(robot.params, drive=drive)
    return robot
