"""Problem description of the planner: frozen, validated dataclasses.

Units: SI throughout (m, s, rad, N m, W); the tilt limit is in degrees
(``tilt_max_deg``). States are named as in :data:`sphere_ocp.state.STATE_NAMES`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
from sphere_ocp.ocp.problem.reference import HEADING_KIND_OF_COLUMN, Heading, Reference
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

    def __post_init__(self) -> None:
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
    drive = m.geared.drive() if m is not None and m.rotor_dynamics else None
    if robot is None:
        return SphereRobot(problem.robot, drive=drive)
    if robot.drive is None and drive is not None:
        return SphereRobot(robot.params, drive=drive)
    return robot
