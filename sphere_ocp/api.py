"""Planning from Python: :class:`Problem`, :func:`solve` and the :class:`Result`.

A problem is its problem file's mapping: :meth:`Problem.from_yaml` reads one, and
the constructor takes the same sections as keyword arguments, so that a script reads
like the YAML::

    from sphere_ocp import Problem, solve

    p = Problem.from_yaml("problems/s_curve_tracking.yaml").with_limits(tau_max=0.3)
    r = solve(p)                      # quiet; solve(p, verbose=True) shows IPOPT's log
    r.state("q2"), r.torques, r.time
    r.to_csv("plan.csv")              # exactly the solution.csv of ``sphere-ocp solve``

Keep-out zones and via-points are sections too: ``obstacles`` and ``via`` take a list
of mappings (the file's keys) or of :class:`Obstacle` and :class:`ViaPoint`, and
``obstacle_margin`` the default margin [m]::

    p = Problem(horizon={"duration": 8.0}, cost={"work": 1.0, "effort": 1e-3},
                final={"preset": "rest", "x": 3.0}, guess={"kind": "straight"},
                obstacles=[Obstacle(x=1.5, y=0.1, radius=0.3)], obstacle_margin=0.01)

Both ways are validated by the one parser of the problem file
(:func:`sphere_ocp.ocp.problem.parser.problem_from_mapping`), so the same bad input
gives the same error (:class:`~sphere_ocp.errors.ConfigError`, same key and reason).
Every ``with_*`` returns a new problem, parsed again. :attr:`Problem.ocp` is the
planner's :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem` and :attr:`Result.raw`
its :class:`~sphere_ocp.ocp.solving.result.OcpResult`; a result's own attributes
(``success``, ``objective``, ``X``, ``U``, ``t``, ...) are typed properties over it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import write_csv
from sphere_ocp.model.params import RobotParams
from sphere_ocp.ocp.guess.obstacles import Obstacle, ViaPoint
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.problem.parser import PROBLEM_KEYS, problem_from_mapping
from sphere_ocp.ocp.solving.result import Certificate, OcpResult
from sphere_ocp.ocp.transcriptions.heading import shell_angles
from sphere_ocp.state import INDEX, QUAT, STATE_NAMES
from sphere_ocp.yaml_io import read_yaml_mapping

__all__ = ["Obstacle", "Problem", "Result", "ViaPoint", "solve"]

#: The sections of a problem file, in its order (each a keyword of :class:`Problem`).
SECTIONS: tuple[str, ...] = PROBLEM_KEYS
_SHELL_EULER = tuple(n for n, _ in schema.SHELL_EULER_COLUMNS)


def _plain(value: Any) -> Any:
    """A section value as the YAML would hold it (a RobotParams becomes its mapping, an
    Obstacle or a ViaPoint its keys, the unset ``margin`` or ``time`` left out)."""
    if isinstance(value, RobotParams):
        return value.to_dict()
    if isinstance(value, (Obstacle, ViaPoint)):
        return {k: v for k, v in dataclasses.asdict(value).items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return copy.deepcopy(value)


class Problem:
    """A planning problem, as its problem file says it.

    Parameters
    ----------
    name : str, optional
    robot : str, mapping or RobotParams, optional
        A robot file, the parameters (the file's keys), or a
        :class:`~sphere_ocp.model.params.RobotParams`; default the paper's robot.
    horizon, discretisation, reference, cost, limits : mapping, optional
    initial, final, guess, solver, motor, heading : mapping, optional
        The sections of ``problems/*.yaml``, with their keys (e.g.
        ``horizon={"duration": 10.0}``, ``reference={"kind": "circle", "radius": 0.5,
        "speed": 0.3}``, ``final={"preset": "rest", "x": 2.0}``).
    obstacles : sequence of mapping or Obstacle, optional
        Keep-out zones (keys ``x``, ``y``, ``radius``, ``margin``).
    obstacle_margin : float, optional
        The zones' default margin [m].
    via : sequence of mapping or ViaPoint, optional
        Via-points (keys ``x``, ``y``, ``tolerance``, ``time``).
    base_dir : str or Path, optional
        Folder that relative file names (robot, reference.file, motor.catalog,
        guess.file) are relative to; default the working directory.

    Raises
    ------
    ConfigError
        As the problem file's parser raises it, naming the key and what was expected.
    """

    def __init__(self, *, base_dir: str | Path | None = None, **sections: Any) -> None:
        unknown = [k for k in sections if k not in SECTIONS]
        if unknown:
            raise ConfigError(
                f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(SECTIONS)}",
                file="<problem>",
                key=unknown[0],
            )
        data = {k: _plain(sections[k]) for k in SECTIONS if sections.get(k) is not None}
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        self._init(data, file=None, base=base)

    def _init(self, data: dict[str, Any], file: str | None, base: Path) -> None:
        self._data = data
        self._file = file
        self._base = base
        # Without a file the parser takes relative paths from the working directory:
        # name a file in ``base`` (never read) so that they are relative to it.
        where = file if file is not None else str(base / "<problem>")
        try:
            self._ocp = problem_from_mapping(data, file=where)
        except ConfigError as exc:
            if file is None and exc.file == where:
                raise ConfigError(exc.reason, file="<problem>", key=exc.key) from None
            raise

    @classmethod
    def _of(cls, data: dict[str, Any], file: str | None, base: Path) -> Problem:
        new = cls.__new__(cls)
        new._init(data, file, base)
        return new

    @classmethod
    def from_yaml(cls, path: str | Path) -> Problem:
        """Read a problem file (relative paths in it are relative to its folder)."""
        data = read_yaml_mapping(path)
        return cls._of(dict(data), str(path), Path(path).parent)

    @classmethod
    def from_ocp(cls, problem: OcpProblem) -> Problem:
        """Wrap an :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem` (its mapping is rebuilt
        only for :meth:`Result.save`'s ``problem.yaml``; ``with_*`` need a mapping)."""
        new = cls.__new__(cls)
        new._data, new._file, new._base, new._ocp = {}, None, Path.cwd(), problem
        return new

    # ----------------------------------------------------------------- reading
    @property
    def ocp(self) -> OcpProblem:
        """The validated planner problem."""
        return self._ocp

    @property
    def name(self) -> str:
        """The problem's name."""
        return self._ocp.name

    @property
    def file(self) -> str | None:
        """The problem file it was read from, or None."""
        return self._file

    def to_mapping(self) -> dict[str, Any]:
        """The problem's mapping, as a problem file would hold it (a copy)."""
        return copy.deepcopy(self._data)

    def to_yaml(self, path: str | Path) -> Path:
        """Write the problem file of this problem (its mapping; the files it names keep
        the paths given, relative to where the problem was read or built) to ``path``."""
        path = Path(path)
        path.write_text(yaml.safe_dump(self.to_mapping(), sort_keys=False), encoding="utf-8")
        return path

    def __repr__(self) -> str:
        return f"Problem({self.name!r}, {self._file or 'from Python'})"

    # ---------------------------------------------------------------- changing
    def _changed(self, section: str, values: Mapping[str, Any] | Any, merge: bool) -> Problem:
        return self._with({section: values}, merge=merge)

    def _with(self, sections: Mapping[str, Any], merge: bool) -> Problem:
        """A new problem with ``sections`` changed at once, parsed again as a whole."""
        if not self._data and self._file is None:
            raise ConfigError("a problem wrapped from an OcpProblem has no mapping to change")
        data = copy.deepcopy(self._data)
        for section, values in sections.items():
            if section not in SECTIONS:
                raise ConfigError(
                    f"unknown section {section!r}; allowed: {', '.join(SECTIONS)}",
                    file="<problem>",
                    key=section,
                )
            if merge and isinstance(values, Mapping):
                old = data.get(section)
                merged = dict(old) if isinstance(old, Mapping) else {}
                merged.update(copy.deepcopy(dict(values)))
                data[section] = merged
            elif values is None:
                data.pop(section, None)
            else:
                data[section] = _plain(values)
        return Problem._of(data, self._file, self._base)

    def replace(self, **sections: Any) -> Problem:
        """A new problem with whole sections replaced at once (None removes a section),
        e.g. ``replace(horizon={"duration": 6.0}, cost={"effort": 1.0})``; each
        ``with_*`` changes one section, and the problem must be valid after it."""
        return self._with(sections, merge=False)

    def with_limits(self, **limits: Any) -> Problem:
        """A new problem with some ``limits`` changed (``tau_max``, ``speed_max``,
        ``power_max``, ``tilt_max_deg``; None lifts a limit)."""
        return self._changed("limits", limits, merge=True)

    def with_cost(self, **weights: Any) -> Problem:
        """A new problem with some ``cost`` weights changed."""
        return self._changed("cost", weights, merge=True)

    def with_solver(self, **options: Any) -> Problem:
        """A new problem with some ``solver`` options changed."""
        return self._changed("solver", options, merge=True)

    def with_horizon(
        self,
        duration: float | None = None,
        *,
        min: float | None = None,  # noqa: A002 - the problem file's key
        max: float | None = None,  # noqa: A002
        guess: float | None = None,
    ) -> Problem:
        """A new problem with the horizon given anew: a fixed ``duration`` [s], or a
        free one between ``min`` and ``max`` (``guess``: the first solve's)."""
        given = {"duration": duration, "min": min, "max": max, "guess": guess}
        return self._changed("horizon", {k: v for k, v in given.items() if v is not None},
                             merge=False)  # fmt: skip

    def with_discretisation(self, **changes: Any) -> Problem:
        """A new problem with some ``discretisation`` keys changed (``scheme``, ``N``,
        ``degree``, ``mesh``); a new ``N`` drops a user mesh."""
        disc = dict(self._data.get("discretisation") or {})
        if "N" in changes and "mesh" not in changes:
            disc.pop("mesh", None)
        disc.update(changes)
        return self._changed("discretisation", disc, merge=False)

    def with_N(self, N: int) -> Problem:  # noqa: N802 - the problem file's key
        """A new problem with ``N`` mesh intervals."""
        return self.with_discretisation(N=N)

    def with_reference(self, **reference: Any) -> Problem:
        """A new problem with the ``reference`` section given anew."""
        return self._changed("reference", reference, merge=False)

    def with_robot(self, robot: str | Mapping[str, Any] | RobotParams) -> Problem:
        """A new problem with another robot (a file, the parameters or a RobotParams)."""
        return self._changed("robot", robot, merge=False)

    def with_initial(self, **initial: Any) -> Problem:
        """A new problem with the ``initial`` section given anew (``preset``, states)."""
        return self._changed("initial", initial, merge=False)

    def with_final(self, **final: Any) -> Problem:
        """A new problem with the ``final`` section given anew (``preset``, states)."""
        return self._changed("final", final, merge=False)

    def with_motor(self, **motor: Any) -> Problem:
        """A new problem with the ``motor`` section given anew (no keys: no motor)."""
        return self._changed("motor", motor or None, merge=False)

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
        The problem solved.
    """

    def __init__(self, raw: OcpResult, problem: OcpProblem, source: Problem | None = None):
        self.raw = raw
        self.problem = problem
        self._source = source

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
        source = Problem.from_yaml(out / schema.PROBLEM_FILE)
        raw = OcpResult.load(out / schema.SOLUTION_NPZ)
        summary = out / schema.SUMMARY_FILE
        if raw.certificate is None and summary.is_file():
            entry = json.loads(summary.read_text(encoding="utf-8")).get("certificate")
            if entry:
                raw = raw.with_certificate(Certificate.from_summary(entry))
        return cls(raw, source.ocp, source)

    def save(self, out_dir: str | Path, *, report: bool = True) -> dict[str, Path]:
        """Write what ``sphere-ocp solve`` writes into ``out_dir``: the solution
        (npz, CSV), ``summary.json``, ``solve_info.json``, the figures, the
        self-contained ``problem.yaml`` and (``report``) ``report.html``."""
        from sphere_ocp.outputs.solve import write_problem_file, write_solve_outputs

        out = Path(out_dir)
        src = self._source.file if self._source is not None else None
        paths = write_solve_outputs(self.raw, self.problem, out,
                                    extra={"problem_file": src})  # fmt: skip
        if src is not None:
            paths["problem"] = write_problem_file(out, src, self.problem)
        elif self._source is not None and self._source.to_mapping():
            paths["problem"] = write_problem_file(out, self._source.to_mapping(), self.problem)
        if report:
            from sphere_ocp.outputs.report import write_report

            paths["report"] = write_report(out, out)
        return paths


def solve(
    problem: Problem | OcpProblem,
    *,
    verbose: bool = False,
    refine: bool | None = None,
    **options: Any,
) -> Result:
    """Plan ``problem``; quiet unless ``verbose`` (then IPOPT prints its log).

    Parameters
    ----------
    problem : Problem or OcpProblem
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

    src = problem if isinstance(problem, Problem) else None
    ocp = problem.ocp if isinstance(problem, Problem) else problem
    if refine is not None:
        ocp = ocp.with_discretisation(refine=bool(refine))
    raw = _solve(ocp, verbose=verbose, **options)
    return Result(raw, ocp, src)
