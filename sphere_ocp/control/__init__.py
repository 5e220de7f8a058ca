"""Closed loop: a plan tracked on a plant that is not the model, with feedback.

* :mod:`~sphere_ocp.control.base`: the plan a controller tracks (:class:`Plan`) and
  what a controller is (:class:`Controller`).
* :mod:`~sphere_ocp.control.scenario`: the plant's mismatch, friction, noise, delay and
  push, read from a scenario file (:func:`load_scenario`), drawn per run.
* :mod:`~sphere_ocp.control.plant`: the plant's CVODES simulation (:class:`Plant`).
* :mod:`~sphere_ocp.control.loop`: one closed-loop run (:func:`run_closed_loop`).
* :mod:`~sphere_ocp.control.open_loop`: the plan's torques alone (:class:`OpenLoop`).
* :mod:`~sphere_ocp.control.metrics`: a run's figures and an ensemble's summary.
* :mod:`~sphere_ocp.control.linearise`: the model at the control rate, its linearisation
  along a plan and the 12-entry error state.
* :mod:`~sphere_ocp.control.tvlqr`: the time-varying LQR around a plan (:class:`TVLQR`).
* :mod:`~sphere_ocp.control.nmpc`: the planner on a receding horizon (:class:`NMPC`),
  every solve logged (:class:`SolveLog`).
* :mod:`~sphere_ocp.control.ensemble`: K runs of a scenario, here or on workers
  (:func:`track_ensemble`), and the controllers by name (:data:`CONTROLLERS`).
"""

from sphere_ocp.control.base import Controller, Plan, SolveLog, plan_feedforward, solve_log
from sphere_ocp.control.ensemble import CONTROLLERS, ControllerSpec, Ensemble, track_ensemble
from sphere_ocp.control.loop import RunRecord, Segments, control_grid, run_closed_loop
from sphere_ocp.control.metrics import ensemble_summary, real_time_summary, run_metrics
from sphere_ocp.control.nmpc import NMPC
from sphere_ocp.control.open_loop import OpenLoop
from sphere_ocp.control.plant import Plant
from sphere_ocp.control.scenario import (
    Push,
    RunDraw,
    Scenario,
    load_scenario,
    scenario_from_mapping,
)
from sphere_ocp.control.tvlqr import TVLQR

__all__ = [
    "CONTROLLERS",
    "NMPC",
    "TVLQR",
    "Controller",
    "ControllerSpec",
    "Ensemble",
    "OpenLoop",
    "Plan",
    "Plant",
    "Push",
    "RunDraw",
    "RunRecord",
    "Scenario",
    "Segments",
    "SolveLog",
    "control_grid",
    "ensemble_summary",
    "load_scenario",
    "plan_feedforward",
    "real_time_summary",
    "run_closed_loop",
    "run_metrics",
    "scenario_from_mapping",
    "solve_log",
    "track_ensemble",
]
