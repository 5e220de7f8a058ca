"""Planning from Python: :class:`Problem`, :func:`solve` and the :class:`Result`.

A problem's sections are typed dataclasses, or the problem file's mappings of them;
:meth:`Problem.from_yaml` reads a problem file::

    from sphere_ocp import Problem, solve

    p = Problem.from_yaml("problems/s_curve_tracking.yaml").with_limits(tau_max=0.3)
    r = solve(p)                      # quiet; solve(p, verbose=True) shows IPOPT's log
    r.state("q2"), r.torques, r.time
    r.to_csv("plan.csv")              # exactly the solution.csv of ``sphere-ocp solve``

Keep-out zones and via-points are sections too: ``obstacles`` and ``via`` take
:class:`Obstacle` and :class:`ViaPoint` (or mappings of their keys)::

    p = Problem(horizon=Horizon(duration=8.0), cost=CostWeights(work=1.0, effort=1e-3),
                final={"preset": "rest", "x": 3.0}, guess=Guess("straight"),
                obstacles=[Obstacle(x=1.5, y=0.1, radius=0.3)], obstacle_margin=0.01)

Mappings are validated by the one parser of the problem file
(:func:`sphere_ocp.ocp.problem.ocp_problem.problem_from_mapping`), so the same bad input
gives the same error (:class:`~sphere_ocp.errors.ConfigError`, same key and reason).
Every ``with_*`` returns a new problem, validated again. :attr:`Result.raw` is the
planner's :class:`~sphere_ocp.ocp.solving.result.OcpResult`; a result's own attributes
(``success``, ``objective``, ``X``, ``U``, ``t``, ...) are typed properties over it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import write_csv
from sphere_ocp.model.params import RobotParams
from sphere_ocp.ocp.guess.obstacles import Obstacle, ViaPoint
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.problem.path_sections import Circle, FigureEight, LaneChange, Line
from sphere_ocp.ocp.problem.reference import Heading, Reference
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
from sphere_ocp.ocp.solving.result import Certificate, OcpResult
from sphere_ocp.ocp.transcriptions.heading import shell_angles
from sphere_ocp.state import INDEX, QUAT, STATE_NAMES

if TYPE_CHECKING:
    from sphere_ocp.control.scenario import Scenario
    from sphere_ocp.outputs.track import TrackResult

__all__ = [
    "Circle", "CostWeights", "Discretisation", "FigureEight", "Guess", "Heading", "Horizon",
    "LaneChange", "Limits", "Line", "MotorSpec", "Obstacle", "Problem", "Reference", "Result",
    "RobotParams", "SolverOptions", "StateConstraint", "ViaPoint", "solve",
]  # fmt: skip

_SHELL_EULER = tuple(n for n, _ in schema.SHELL_EULER_COLUMNS)


class Problem(OcpProblem):
    """A planning problem: typed sections, validated when built, and :meth:`solve`.

    Each section is a frozen dataclass (:class:`Horizon`, :class:`Discretisation`,
    :class:`Limits`, :class:`CostWeights`, :class:`Reference` or a built-in path
    such as :class:`Circle` (``Circle(radius=0.5, speed=0.3)``), :class:`Guess`,
    :class:`SolverOptions`, :class:`MotorSpec`, :class:`Heading`, tuples of
    :class:`Obstacle` and :class:`ViaPoint`), or the problem file's mapping of it::

        Problem(horizon=Horizon(duration=8.0), cost=CostWeights(work=1.0, effort=1e-3),
                final={"preset": "rest", "x": 3.0}, guess=Guess("straight"),
                obstacles=[Obstacle(x=1.5, y=0.1, radius=0.3)])

    With a mapping among them the problem is parsed whole by the problem file's
    parser, so the same bad input gives the same
    :class:`~sphere_ocp.errors.ConfigError` (same key, same reason). The sections,
    their keys and their defaults are those of ``docs/problem-files.md``; the
    parameters below are inherited from
    :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem`, the planner's view of
    the same data, which every planner function takes.

    Reading and writing: :meth:`from_yaml`, :meth:`from_mapping`, :meth:`to_mapping`,
    :meth:`to_yaml`. Changing: :meth:`replace` (whole sections) and the ``with_*``
    methods, each returning a new problem, validated again.
    """

    def solve(self, *, verbose: bool = False, refine: bool | None = None, **options: Any) -> Result:
        """Plan this problem: :func:`solve` (``sphere_ocp.solve(problem)``)."""
        return solve(self, verbose=verbose, refine=refine, **options)


class Result:
    """One solve, with its problem: states by name, torques, files.

    Attributes
    ----------
    raw : OcpResult
        The planner's result (every array and figure of the solve).
    problem : OcpProblem
        The problem solved (a :class:`Problem` when it was one).
    """

    def __init__(self, raw: OcpResult, problem: OcpProblem):
        self.raw = raw
        self.problem = problem

    def __repr__(self) -> str:
        r = self.raw
        return (f"Result({self.problem.name!r}, {r.status}, {r.iterations} iterations, "
                f"objective {r.objective:.6g})")  # fmt: skip

    @property
    def success(self) -> bool:
        """The solver converged (IPOPT's own success flag)."""
        return bool(self.raw.success)

    @property
    def status(self) -> str:
        """IPOPT's return status (or the planner's reason for stopping)."""
        return str(self.raw.status)

    @property
    def objective(self) -> float:
        """The objective at the plan (the cost of the problem file)."""
        return float(self.raw.objective)

    @property
    def iterations(self) -> int:
        """IPOPT iterations, summed over stages and refinement rounds."""
        return int(self.raw.iterations)

    @property
    def final_time(self) -> float:
        """The plan's horizon t_f [s] (chosen by the solve when the horizon is free)."""
        return float(self.raw.final_time)

    @property
    def N(self) -> int:  # noqa: N802 - the problem file's key
        """The mesh intervals of the plan (after any refinement)."""
        return int(self.raw.N)

    @property
    def mesh_refinement(self) -> dict[str, Any]:
        """What mesh refinement did (``mesh_rounds``, ``final_N``, ``automatic``,
        ``triggers``, ...); empty when the plan was not refined."""
        return dict(self.raw.mesh_refinement)

    @property
    def X(self) -> np.ndarray:  # noqa: N802 - the state matrix's name in the spec
        """The states on the mesh (N + 1, 18), columns in :data:`sphere_ocp.state.STATE_NAMES`."""
        return self.raw.X

    @property
    def U(self) -> np.ndarray:  # noqa: N802 - the torque matrix's name in the spec
        """The torques on each mesh interval (N, 3) [N m] (also :attr:`torques`)."""
        return self.raw.U

    @property
    def t(self) -> np.ndarray:
        """The mesh times (N + 1,) [s] (also :attr:`time`)."""
        return self.raw.t

    @property
    def time(self) -> np.ndarray:
        """The mesh times (N + 1,) [s]."""
        return self.raw.t

    @property
    def torques(self) -> np.ndarray:
        """The wheel torques tau7, tau8, tau9 on each mesh interval (N, 3) [N m]."""
        return self.raw.U

    def torque(self, t) -> np.ndarray:
        """The torques at times ``t`` (right-continuous, as the CSV), (n, 3) [N m]."""
        return self.raw.controls(t)

    def state(self, name: str, t=None) -> np.ndarray:
        """A state by name: on the mesh (N + 1,), or at times ``t`` [s] from the
        collocation polynomial (as ``solution.csv`` samples it).

        ``name`` is one of :data:`sphere_ocp.state.STATE_NAMES` or the shell's Euler
        angles ``q4``, ``q5``, ``q6`` (from its quaternion, as in the CSV).
        """
        X = self.raw.X if t is None else self.raw.sample(t)
        if name in INDEX:
            return np.asarray(X[:, INDEX[name]])
        if name in _SHELL_EULER:
            return np.asarray(shell_angles(X[:, QUAT])[:, _SHELL_EULER.index(name)])
        allowed = ", ".join((*STATE_NAMES, *_SHELL_EULER))
        raise KeyError(f"unknown state {name!r}; allowed: {allowed}")

    def reference(self, name: str, t=None) -> np.ndarray:
        """The reference on the same times as :meth:`state`: ``x`` or ``y`` [m] of the
        shell centre's reference, on the mesh or at times ``t`` [s].

        A problem without a reference (point to point) raises ``ValueError``.
        """
        ref = self.problem.reference
        if ref is None:
            raise ValueError(f"problem {self.problem.name!r} has no reference")
        if name not in ("x", "y"):
            raise KeyError(f"unknown reference coordinate {name!r}; allowed: x, y")
        times = self.raw.t if t is None else np.atleast_1d(np.asarray(t, dtype=float))
        return np.asarray(ref.evaluate(times)[:, ("x", "y").index(name)])

    def states(self, t=None) -> dict[str, np.ndarray]:
        """Every state by name (see :meth:`state`)."""
        return {n: self.state(n, t) for n in (*STATE_NAMES, *_SHELL_EULER)}

    @property
    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json`` (:data:`sphere_ocp.schema.SOLVE_SUMMARY_KEYS`)."""
        from sphere_ocp.outputs.solve import solve_summary

        return solve_summary(self.raw, self.problem)

    @property
    def certificate(self) -> Certificate | None:
        """The a-posteriori check (:class:`~sphere_ocp.ocp.solving.result.Certificate`)."""
        return self.raw.certificate

    @property
    def passed(self) -> bool:
        """The solver converged and the certificate passed."""
        cert = self.raw.certificate
        return bool(self.raw.success) and cert is not None and cert.passed

    def to_csv(self, path: str | Path) -> Path:
        """Write the plan at 100 Hz: exactly the ``solution.csv`` of ``sphere-ocp solve``."""
        from sphere_ocp.outputs.solve import solution_columns

        return write_csv(path, solution_columns(self.raw, self.problem),
                         allow_nonfinite=not self.raw.success)  # fmt: skip

    def track(
        self,
        scenario: str | Path | Scenario,
        controller: str = "tvlqr",
        *,
        runs: int = 1,
        workers: int = 1,
        scheduler: str | None = None,
    ) -> TrackResult:
        """Track this plan in closed loop: runs ``0 .. runs-1`` of ``scenario`` (a
        scenario file or a :class:`~sphere_ocp.control.scenario.Scenario`), each on its
        own plant, as ``sphere-ocp track`` does
        (:func:`~sphere_ocp.control.ensemble.track_ensemble`)::

            tr = sphere_ocp.Result.load("out/s_curve").track("problems/scenarios/bench.yaml",
                                                             runs=20, workers=2)
            tr.position_error_max.p95, tr.peak_tau_p95, tr.feedforward_peak_tau
            tr.save("out/s_curve_bench")

        ``controller`` is ``"tvlqr"`` or ``"open"``
        (:data:`~sphere_ocp.control.ensemble.CONTROLLERS`); ``workers`` local processes
        (1: this one) or a Dask ``scheduler`` run them. The model is compiled as the
        problem's ``solver.compile`` says.

        Raises
        ------
        ConfigError
            A bad scenario file (naming the file and the key), an unknown controller,
            ``runs`` or ``workers`` below 1, or a plan that did not solve.
        """
        from sphere_ocp.control import Plan
        from sphere_ocp.control.ensemble import track_ensemble
        from sphere_ocp.control.scenario import Scenario, load_scenario
        from sphere_ocp.outputs.track import TrackResult

        if not self.success:
            raise ConfigError(
                f"the plan did not solve (status {self.status}); track a plan that solved",
                key="success",
            )
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        plan = Plan(self.problem, self.raw)
        ensemble = track_ensemble(
            plan,
            sc,
            controller,
            runs=runs,
            workers=workers,
            scheduler=scheduler,
            compile=self.problem.solver.compile,
        )
        return TrackResult(ensemble)

    @classmethod
    def load(cls, out_dir: str | Path) -> Result:
        """The result in ``out_dir``, as :meth:`save` or ``sphere-ocp solve`` wrote it: the
        plan from ``solution.npz``, the problem from its self-contained ``problem.yaml``,
        the certificate from ``summary.json``.

        Raises ConfigError naming the file when either is missing.
        """
        out = Path(out_dir)
        for name in (schema.SOLUTION_NPZ, schema.PROBLEM_FILE):
            if not (out / name).is_file():
                raise ConfigError(f"expected a result directory holding {name}", file=str(out))
        problem = Problem.from_yaml(out / schema.PROBLEM_FILE)
        raw = OcpResult.load(out / schema.SOLUTION_NPZ)
        summary = out / schema.SUMMARY_FILE
        if raw.certificate is None and summary.is_file():
            entry = json.loads(summary.read_text(encoding="utf-8")).get("certificate")
            if entry:
                raw = raw.with_certificate(Certificate.from_summary(entry))
        return cls(raw, problem)

    def save(self, out_dir: str | Path, *, report: bool = True) -> dict[str, Path]:
        """Write what ``sphere-ocp solve`` writes into ``out_dir``: the solution
        (npz, CSV), ``summary.json``, ``solve_info.json``, the figures, the
        self-contained ``problem.yaml`` and (``report``) ``report.html``."""
        from sphere_ocp.outputs.solve import write_problem_file, write_solve_outputs

        out = Path(out_dir)
        src = self.problem.file
        paths = write_solve_outputs(self.raw, self.problem, out,
                                    extra={"problem_file": src})  # fmt: skip
        source = src if src is not None else self.problem.to_mapping()
        paths["problem"] = write_problem_file(out, source, self.problem)
        if report:
            from sphere_ocp.outputs.report import write_report

            paths["report"] = write_report(out, out)
        return paths


def solve(
    problem: OcpProblem,
    *,
    verbose: bool = False,
    refine: bool | None = None,
    **options: Any,
) -> Result:
    """Plan ``problem``; quiet unless ``verbose`` (then IPOPT prints its log).

    Parameters
    ----------
    problem : Problem (or the planner's OcpProblem)
    verbose : bool
        Show IPOPT's iteration log (stdout). Default False.
    refine : bool, optional
        Replaces the problem's ``discretisation.refine``: whether a converged plan that
        fails its certificate's deviations or quaternion norm on its mesh is refined
        (:func:`sphere_ocp.ocp.solving.mesh.refine_uncertified`; by default it is). The result's
        ``mesh_refinement`` says what happened.
    **options
        Passed to :func:`sphere_ocp.ocp.solving.solver.solve` (``robot``, ``certificate``,
        ``guess``).

    Returns
    -------
    Result
        Also for a failed solve (``success`` False, the last iterate).
    """
    from sphere_ocp.ocp.solving.solver import solve as _solve

    if refine is not None:
        problem = problem.with_discretisation(refine=bool(refine))
    return Result(_solve(problem, verbose=verbose, **options), problem)
