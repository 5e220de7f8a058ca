"""An ensemble of closed-loop runs: one plan, one scenario, one controller, K runs.

:func:`track_ensemble` runs the runs ``0 .. K-1`` of a scenario
(:func:`~sphere_ocp.control.loop.run_closed_loop`) and returns them with their figures
(:func:`~sphere_ocp.control.metrics.run_metrics`) and the ensemble's summary
(:func:`~sphere_ocp.control.metrics.ensemble_summary`).

How the runs are spread:

* **Which controller.** :data:`CONTROLLERS` names each controller the command line
  offers, with how to build it around a plan and the settings it is built with; a new
  controller is one more entry.
* **One worker: in this process.** The controller is built once and serves every run.
* **Several workers, or a Dask scheduler:** the sweep engine's backends
  (:class:`~sphere_ocp.sweep.engine.LocalBackend`,
  :class:`~sphere_ocp.sweep.engine.DaskBackend`): spawned processes with BLAS pinned to
  one thread, or a cluster's workers. Every run is one task; its draws come from
  ``(seed, run)`` alone (:meth:`~sphere_ocp.control.scenario.Scenario.draw`), so the
  records do not depend on the number of workers or on which worker ran what.
* **The controller is built once per worker** (per thread, on a Dask worker with
  several): each task carries the ensemble's key, and a worker keeps the controller it
  built for that key until a task of another ensemble arrives.
* **Ctrl-C** reaches the caller as ``KeyboardInterrupt``; local workers ignore SIGINT
  and are ended by this process, so nothing runs on after it. In this process the
  signal is held while CasADi computes (CasADi's own check would turn it into a failed
  integration, which the loop counts as a diverged run) and raised at the next control
  step.

Each run's perturbed robot is checked here, before any run starts: a scenario whose
errors make an invalid robot is bad input (a :class:`~sphere_ocp.errors.ConfigError`
naming the file and the parameter), not a run that failed.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphere_ocp.control.base import Controller, Plan, SolveLog, plan_feedforward, solve_log
from sphere_ocp.control.loop import RunRecord, run_closed_loop
from sphere_ocp.control.metrics import ensemble_summary, run_metrics
from sphere_ocp.control.nmpc import (
    DEFAULT_INTERVAL_S,
    DEFAULT_INTERVALS,
    DEFAULT_MAX_ITER,
    DEFAULT_RATE_HZ,
    DEFAULT_SCHEME,
    DEFAULT_TERMINAL_S,
    NMPC,
)
from sphere_ocp.control.open_loop import OpenLoop
from sphere_ocp.control.scenario import Scenario
from sphere_ocp.control.tvlqr import DEFAULT_TAIL_S, DEFAULT_TOLERANCES, TVLQR
from sphere_ocp.errors import ConfigError, shown
from sphere_ocp.interrupts import sigint_held

__all__ = [
    "CONTROLLERS",
    "ControllerSpec",
    "Ensemble",
    "Progress",
    "track_ensemble",
]

Progress = Callable[[int, int, float, float | None], None]
"""``progress(done, total, elapsed_s, eta_s)``, called before the first run ends and
after each run (the sweep engine's convention)."""


@dataclass(frozen=True)
class ControllerSpec:
    """A controller the ensemble can run.

    Attributes
    ----------
    name : str
        Its name on the command line (``--controller``).
    help : str
        One line for ``--help``.
    build : callable
        ``build(plan, scenario, compile) -> Controller``, the controller around ``plan``
        at the scenario's control rate.
    settings : callable
        ``settings(plan, scenario) -> dict``, what it is built with (JSON-ready), for the
        summary.
    """

    name: str
    help: str
    build: Callable[[Plan, Scenario, bool], Controller]
    settings: Callable[[Plan, Scenario], dict[str, Any]]


def _tvlqr(plan: Plan, scenario: Scenario, compile: bool) -> Controller:
    return TVLQR(plan, rate_hz=scenario.rate_hz, compile=compile)


def _tolerances(plan: Plan) -> dict[str, Any]:
    """Bryson's rule's default tolerances, the torque's the plan's ``tau_max``."""
    tolerances = dict(DEFAULT_TOLERANCES)
    if tolerances["torque"] is None:
        tolerances["torque"] = plan.tau_max
    return tolerances


def _tvlqr_settings(plan: Plan, scenario: Scenario) -> dict[str, Any]:
    return {
        "rate_hz": scenario.rate_hz,
        "weights": "Bryson's rule, 1 / tolerance^2",
        "tolerances": _tolerances(plan),
        "tail_s": DEFAULT_TAIL_S,
        "saturation_Nm": plan.tau_max,
    }


def _nmpc_rate(scenario: Scenario) -> float:
    """NMPC's solve rate: its default, or the loop's rate where that is lower."""
    return min(DEFAULT_RATE_HZ, float(scenario.rate_hz))


def _nmpc(plan: Plan, scenario: Scenario, compile: bool) -> Controller:
    return NMPC(plan, rate_hz=_nmpc_rate(scenario), compile=compile)


def _nmpc_settings(plan: Plan, scenario: Scenario) -> dict[str, Any]:
    return {
        "rate_hz": scenario.rate_hz,
        "solve_rate_hz": _nmpc_rate(scenario),
        "intervals": DEFAULT_INTERVALS,
        "interval_s": DEFAULT_INTERVAL_S,
        "scheme": DEFAULT_SCHEME,
        "weights": "Bryson's rule, 1 / tolerance^2",
        "tolerances": _tolerances(plan),
        "terminal_s": DEFAULT_TERMINAL_S,
        "max_iter": DEFAULT_MAX_ITER,
        "saturation_Nm": plan.tau_max,
    }


def _open(plan: Plan, scenario: Scenario, compile: bool) -> Controller:
    return OpenLoop(plan)


def _open_settings(plan: Plan, scenario: Scenario) -> dict[str, Any]:
    return {"rate_hz": scenario.rate_hz, "saturation_Nm": plan.tau_max}


CONTROLLERS: dict[str, ControllerSpec] = {
    "tvlqr": ControllerSpec(
        "tvlqr", "time-varying LQR around the plan, u = u_plan + K(t) e", _tvlqr, _tvlqr_settings
    ),
    "open": ControllerSpec(
        "open", "the plan's torques alone (the baseline)", _open, _open_settings
    ),
    "nmpc": ControllerSpec(
        "nmpc",
        "nonlinear MPC: the planner on a 1.5 s receding horizon, re-solved at 20 Hz",
        _nmpc,
        _nmpc_settings,
    ),
}
"""The controllers by name, in the order of ``--help``; the first is the default."""


@dataclass
class Ensemble:
    """K closed-loop runs of one plan, scenario and controller.

    Attributes
    ----------
    plan : Plan
    scenario : Scenario
    controller : str
        Its name (a key of :data:`CONTROLLERS`).
    settings : dict
        What the controller was built with (:attr:`ControllerSpec.settings`).
    records : list of RunRecord
        The runs, in run order (``records[k].run == k``).
    metrics : list of dict
        Each run's figures (:func:`~sphere_ocp.control.metrics.run_metrics`).
    summary : dict
        Their summary (:func:`~sphere_ocp.control.metrics.ensemble_summary`).
    workers : int
        How many workers ran them (a Dask cluster's at the start).
    scheduler : str or None
        The Dask scheduler's address, if one ran them.
    wall_s : float
        From starting the workers (or building the controller here) to the last run's
        end [s].
    """

    plan: Plan
    scenario: Scenario
    controller: str
    settings: dict[str, Any]
    records: list[RunRecord]
    metrics: list[dict[str, Any]]
    summary: dict[str, Any]
    workers: int
    scheduler: str | None
    wall_s: float

    @property
    def runs(self) -> int:
        return len(self.records)

    @property
    def diverged_runs(self) -> list[int]:
        """The runs that diverged, in run order."""
        return [r.run for r in self.records if r.diverged]

    @property
    def feedforward_peak_tau(self) -> np.ndarray:
        """The plan's largest |tau_j| per wheel over its intervals [N m], (3,)."""
        return np.max(np.abs(self.plan.result.U), axis=0)


# ------------------------------------------------------------------ a worker's side
@dataclass(frozen=True)
class _Job:
    """What every task of one ensemble carries (pickled to the workers)."""

    key: str
    plan: Plan
    scenario: Scenario
    controller: str
    compile: bool


@dataclass
class _Built:
    key: str = ""
    controller: Any = None


_local = threading.local()


def _controller_for(job: _Job) -> Controller:
    """The controller of ``job``'s ensemble, built on this thread's first task of it."""
    built: _Built = getattr(_local, "built", None) or _Built()
    if built.key != job.key:
        spec = CONTROLLERS[job.controller]
        built = _Built(job.key, spec.build(job.plan, job.scenario, job.compile))
        _local.built = built
    return built.controller


def _run_task(job: _Job, run: int, warm: Any) -> tuple[RunRecord, None]:
    """One run, as the sweep engine's point function ``fn(payload, point, warm)``: the
    run index is the point, nothing is handed on."""
    controller = _controller_for(job)
    return run_closed_loop(job.plan, controller, job.scenario, run, compile=job.compile), None


# ------------------------------------------------------------------ the ensemble
def _checked(controller: str, runs: int, workers: int) -> None:
    if controller not in CONTROLLERS:
        raise ConfigError(
            f"unknown controller {shown(controller)}; allowed: {', '.join(CONTROLLERS)}",
            key="controller",
        )
    for key, value in (("runs", runs), ("workers", workers)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ConfigError(f"expected a whole number of at least 1, got {shown(value)}", key=key)


def track_ensemble(
    plan: Plan,
    scenario: Scenario,
    controller: str = "tvlqr",
    runs: int = 1,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
    *,
    compile: bool = True,
) -> Ensemble:
    """Run the runs ``0 .. runs-1`` of ``scenario`` with ``controller`` around ``plan``.

    Parameters
    ----------
    plan : Plan
    scenario : Scenario
    controller : str
        A key of :data:`CONTROLLERS`.
    runs : int
        How many runs (at least 1).
    workers : int
        Local processes (1: this one); ignored with ``scheduler``.
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``).
    progress : callable, optional
        See :data:`Progress`.
    compile : bool
        Evaluate the model (controller and plant) as compiled C.

    Raises
    ------
    ConfigError
        An unknown controller, ``runs`` or ``workers`` below 1, or a run whose perturbed
        robot is not valid (naming the scenario file and the parameter); before any run.
    """
    _checked(controller, runs, workers)
    runs, workers = int(runs), int(workers)
    for run in range(runs):  # every run's robot is valid, or nothing runs
        scenario.draw(run, plan)
    spec = CONTROLLERS[controller]
    settings = spec.settings(plan, scenario)
    job = _Job(uuid.uuid4().hex, plan, scenario, controller, bool(compile))
    start = time.perf_counter()
    if scheduler is None and (workers == 1 or runs == 1):
        records, used = _in_process(job, runs, progress, start), 1
    else:
        records, used = _on_backend(job, runs, workers, scheduler, progress, start)
    wall = time.perf_counter() - start
    metrics = [run_metrics(rec, plan) for rec in records]
    return Ensemble(
        plan=plan,
        scenario=scenario,
        controller=controller,
        settings=settings,
        records=records,
        metrics=metrics,
        summary=ensemble_summary(metrics),
        workers=used,
        scheduler=scheduler,
        wall_s=wall,
    )


def _report(progress: Progress | None, done: int, total: int, start: float) -> None:
    if progress is None:
        return
    elapsed = time.perf_counter() - start
    eta = elapsed / done * (total - done) if done else None
    progress(done, total, elapsed, eta)


class _Interruptible:
    """A controller that raises a held Ctrl-C when the loop next calls it: between
    control steps, outside CasADi."""

    def __init__(self, inner: Controller, held: list[int]):
        self.inner = inner
        self.held = held
        self.name = str(getattr(inner, "name", type(inner).__name__))
        self.plan_feedforward = plan_feedforward(inner)

    def reset(self) -> None:
        self.inner.reset()

    def solve_log(self) -> SolveLog | None:
        return solve_log(self.inner)

    def __call__(self, t: float, x_measured: np.ndarray) -> np.ndarray:
        if self.held:
            raise KeyboardInterrupt
        return self.inner(t, x_measured)


def _in_process(job: _Job, runs: int, progress: Progress | None, start: float) -> list[RunRecord]:
    records = []
    with sigint_held() as held:
        built = CONTROLLERS[job.controller].build(job.plan, job.scenario, job.compile)
        controller = _Interruptible(built, held)
        _report(progress, 0, runs, start)
        for run in range(runs):
            if held:
                raise KeyboardInterrupt
            rec = run_closed_loop(job.plan, controller, job.scenario, run, compile=job.compile)
            records.append(rec)
            _report(progress, run + 1, runs, start)
    if held:
        raise KeyboardInterrupt
    return records


def _on_backend(
    job: _Job,
    runs: int,
    workers: int,
    scheduler: str | None,
    progress: Progress | None,
    start: float,
) -> tuple[list[RunRecord], int]:
    from sphere_ocp.sweep.engine import DaskBackend, LocalBackend

    backend: LocalBackend | DaskBackend
    if scheduler:
        try:
            backend = DaskBackend(scheduler)
        except OSError as exc:  # not reachable: the address is the input at fault
            raise ConfigError(
                f"cannot reach the Dask scheduler {scheduler} ({exc})", key="--scheduler"
            ) from None
    else:
        backend = LocalBackend(min(workers, runs))
    found: dict[int, RunRecord] = {}
    finished = False
    try:
        busy = {backend.submit(_run_task, job, run, None): run for run in range(runs)}
        _report(progress, 0, runs, start)
        while busy:
            fut = backend.next_done()
            run = busy.pop(fut)
            record, _, _ = fut.result()
            found[run] = record
            _report(progress, len(found), runs, start)
        finished = True
    finally:
        backend.close(abort=not finished)
    return [found[run] for run in range(runs)], backend.workers
