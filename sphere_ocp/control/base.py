"""What every controller shares: the plan it tracks and the call it answers.

A :class:`Plan` is a solved problem seen from the loop: its states on any time (the
collocation polynomial; past the end, the final state held), its torques switched at
the plan's own mesh times, the robot it was planned for and the torque bound it was
planned under. A :class:`Controller` maps a time and a measured state to the torques
it asks for; the loop (:mod:`sphere_ocp.control.loop`) saturates and delays them.
A controller that solves an optimisation online keeps a :class:`SolveLog` of its
solves, which the loop stores with the run (:func:`solve_log`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from sphere_ocp.model import SphereRobot
from sphere_ocp.model.params import RobotParams
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, model_of
from sphere_ocp.ocp.solving.result import OcpResult

__all__ = ["Controller", "Plan", "SolveLog", "plan_feedforward", "solve_log"]


@dataclass(frozen=True)
class Plan:
    """A solved problem as a controller sees it.

    Attributes
    ----------
    problem : OcpProblem
        The problem the plan solves (its robot, limits and motor).
    result : OcpResult
        The plan: mesh times ``t``, states ``X`` and torques ``U`` (constant on each
        mesh interval).
    """

    problem: OcpProblem
    result: OcpResult

    @property
    def robot_params(self) -> RobotParams:
        """The robot the plan was made for (the controller's model)."""
        return self.problem.robot

    def robot(self) -> SphereRobot:
        """The model the plan was made with, as Functions (a new object per call): the
        motor's geared rotors too where the problem models them."""
        return model_of(self.problem)

    @property
    def tau_max(self) -> float:
        """The bound on each |tau_j| the plan was made under [N m]; the loop saturates
        at it."""
        return self.problem.tau_bound

    @property
    def t0(self) -> float:
        return float(self.result.t[0])

    @property
    def t_end(self) -> float:
        return float(self.result.t[-1])

    @property
    def mesh(self) -> np.ndarray:
        """The plan's mesh times [s], (N+1,); its torques switch at them."""
        return self.result.t

    def state(self, t) -> np.ndarray:
        """Planned states at times ``t``, (n, 18); past the end the final state (at rest
        or not, it is held: the reference stops there)."""
        return self.result.sample(t)

    def torque(self, t) -> np.ndarray:
        """Planned torques at times ``t``, (n, 3): the interval's constant torque,
        switched at the mesh times; past the end, zero."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        u = self.result.controls(t)
        return np.where((t > self.t_end)[:, None], 0.0, u)


@runtime_checkable
class Controller(Protocol):
    """A feedback law around a plan.

    The loop calls :meth:`reset` once before a run, then the controller once per
    control sample with the time and the measured state (18, the layout of
    :mod:`sphere_ocp.state`, the quaternion of unit norm). It returns the torques it
    asks for, (3,) [N m]; the loop saturates them at the plan's ``tau_max`` and applies
    them after the scenario's delay.

    A controller may also set ``plan_feedforward = True``: its torques are then the
    plan's torque at the sample time plus a correction, and the loop switches the
    plan's part at the plan's own mesh times inside a control step (see
    :func:`plan_feedforward`). Without the attribute the torques are held over the step.
    """

    name: str

    def reset(self) -> None: ...

    def __call__(self, t: float, x_measured: np.ndarray) -> np.ndarray: ...


def plan_feedforward(controller: object) -> bool:
    """Whether ``controller`` says its torques are ``plan.torque(t) + correction``
    (attribute ``plan_feedforward``, default False).

    The loop (:mod:`sphere_ocp.control.loop`) then holds the correction over a control
    step, and switches the plan's torque at the mesh times that fall inside it, so a
    plan's torques reach the plant as planned whatever the control rate.
    """
    return bool(getattr(controller, "plan_feedforward", False))


#: The status IPOPT reports for a solve that converged.
CONVERGED = "Solve_Succeeded"


@dataclass
class SolveLog:
    """The online solves of one run, one entry per solve.

    Attributes
    ----------
    period_s : float
        The time between solves the controller is meant to keep [s].
    t : list of float
        When each solve was asked for (the control sample's time) [s].
    wall_s : list of float
        Its wall time, everything the controller did for that sample [s].
    iterations : list of int
        The solver's iterations.
    status : list of str
        The solver's status (``Solve_Succeeded`` when it converged).
    used : list of bool
        Whether its solution was applied (False: the controller fell back on the
        previous one).
    """

    period_s: float
    t: list[float] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    used: list[bool] = field(default_factory=list)

    def add(self, t: float, wall_s: float, iterations: int, status: str, used: bool) -> None:
        self.t.append(float(t))
        self.wall_s.append(float(wall_s))
        self.iterations.append(int(iterations))
        self.status.append(str(status))
        self.used.append(bool(used))

    def __len__(self) -> int:
        return len(self.t)

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        """``(name, unit, values)`` of the solves' CSV: the time, the wall time, the
        iterations, 1 where the solver converged, 1 where its solution was applied."""
        return [
            ("t", "s", np.array(self.t, dtype=float)),
            ("solve_s", "s", np.array(self.wall_s, dtype=float)),
            ("iterations", "1", np.array(self.iterations, dtype=float)),
            ("converged", "1", np.array([s == CONVERGED for s in self.status], dtype=float)),
            ("used", "1", np.array(self.used, dtype=float)),
        ]


def solve_log(controller: object) -> SolveLog | None:
    """The :class:`SolveLog` of ``controller``'s last run (its ``solve_log()``), or None
    for a controller that solves nothing online."""
    get = getattr(controller, "solve_log", None)
    return None if get is None else get()
