"""Figures of a closed-loop run and of an ensemble of runs, as plain JSON-ready values.

Per run (:func:`run_metrics`): the tracking error (RMS and largest, position and
heading), the final error, the peak and RMS applied torque per wheel, the time at
saturation per wheel, the peak platform tilt and wheel speed, ``diverged`` and its
reason. Errors and speeds are taken at the control samples; torque figures on the
pieces the plant received (exact for piecewise-constant torques).

The heading error follows the plan's heading term: the shell's Euler heading q4 under
``shell_q4`` (the paper's S-curve), else the platform's yaw q1 (``platform_yaw``, and
``spin`` whose reference is a rate, not an angle); wrapped to [-pi, pi].

An ensemble (:func:`ensemble_summary`) counts the runs that diverged and gives the
median, 95th percentile and largest of every figure over the runs that did not (a
diverged run's figures stop at its divergence).

A controller that solves online (NMPC) logs every solve
(:class:`~sphere_ocp.control.base.SolveLog`); :func:`real_time_summary` sets their
wall times against the period, per run (``solves`` in :func:`run_metrics`) and over
every solve of an ensemble (:func:`ensemble_real_time`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sphere_ocp.control.base import Plan, SolveLog
from sphere_ocp.control.loop import RunRecord
from sphere_ocp.ocp.transcriptions.heading import shell_angles
from sphere_ocp.state import INDEX, QUAT, WHEEL_RATES

__all__ = [
    "PER_WHEEL_FIGURES",
    "PERCENTILES",
    "SCALAR_FIGURES",
    "ensemble_real_time",
    "ensemble_summary",
    "heading_error",
    "real_time_summary",
    "run_metrics",
]

SCALAR_FIGURES: tuple[str, ...] = (
    "position_error_rms_m",
    "position_error_max_m",
    "heading_error_rms_rad",
    "heading_error_max_rad",
    "final_position_error_m",
    "final_heading_error_rad",
    "peak_tilt_deg",
    "duration_s",
)
"""The figures of a run that are one number."""

PER_WHEEL_FIGURES: tuple[str, ...] = (
    "peak_tau_Nm",
    "rms_tau_Nm",
    "saturation_time_s",
    "peak_wheel_speed_rad_s",
)
"""The figures of a run that are a list of 3 (wheels 7, 8, 9)."""

PERCENTILES: dict[str, float] = {"median": 50.0, "p95": 95.0, "max": 100.0}
"""The statistics of an ensemble summary, by name: percentiles over the runs."""


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def heading_error(plan: Plan, X: np.ndarray, X_plan: np.ndarray) -> np.ndarray:
    """The heading error of states ``X`` against ``X_plan`` (n, 18) [rad], (n,) (the
    module says which heading)."""
    hd = plan.problem.heading_term
    if hd is not None and hd.kind == "shell_q4":
        return _wrap(shell_angles(X[:, QUAT])[:, 0] - shell_angles(X_plan[:, QUAT])[:, 0])
    q1 = INDEX["q1"]
    return _wrap(X[:, q1] - X_plan[:, q1])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def run_metrics(record: RunRecord, plan: Plan) -> dict[str, Any]:
    """The figures of one run (:data:`SCALAR_FIGURES`, :data:`PER_WHEEL_FIGURES`, and
    ``run``, ``diverged``, ``reason``), plain floats, lists and strings."""
    e = record.position_error
    h = np.abs(heading_error(plan, record.X, record.X_plan))
    seg = record.segments
    total = float(np.sum(seg.dt))
    if total > 0.0:
        peak = np.max(np.abs(seg.tau), axis=0)
        rms = np.sqrt(np.sum(seg.dt[:, None] * seg.tau**2, axis=0) / total)
        sat_time = np.sum(seg.dt[:, None] * seg.saturated, axis=0)
    else:  # a run that failed in its first step: nothing was applied
        peak = rms = sat_time = np.zeros(3)
    speeds = np.max(np.abs(record.X[:, WHEEL_RATES]), axis=0)
    out: dict[str, Any] = {
        "run": int(record.run),
        "diverged": bool(record.diverged),
        "reason": record.reason,
        "position_error_rms_m": _rms(e),
        "position_error_max_m": float(np.max(e)),
        "heading_error_rms_rad": _rms(h),
        "heading_error_max_rad": float(np.max(h)),
        "final_position_error_m": float(e[-1]),
        "final_heading_error_rad": float(h[-1]),
        "peak_tilt_deg": math.degrees(float(np.max(record.tilt))),
        "duration_s": float(record.t[-1] - record.t[0]),
        "peak_tau_Nm": [float(v) for v in peak],
        "rms_tau_Nm": [float(v) for v in rms],
        "saturation_time_s": [float(v) for v in sat_time],
        "peak_wheel_speed_rad_s": [float(v) for v in speeds],
    }
    for key in (*SCALAR_FIGURES, *PER_WHEEL_FIGURES):
        values = np.atleast_1d(out[key])
        if not np.all(np.isfinite(values)):
            raise ValueError(f"run {record.run}: the figure {key} is not finite ({out[key]})")
    if record.solves is not None:
        out["solves"] = real_time_summary([record.solves])
    return out


def real_time_summary(logs: Sequence[SolveLog]) -> dict[str, Any]:
    """The solves of some runs against their period.

    Returns ``solves`` (how many), ``period_s``, the wall time's ``median_s``,
    ``p99_s`` (99th percentile, nearest rank) and ``max_s``, ``real_time`` (True when
    the 99th percentile fits in the period), the iterations' ``iterations_median`` and
    ``iterations_max``, and ``not_converged`` and ``not_used`` (counts). With no solve
    the times are None and ``real_time`` is None.
    """
    period = float(logs[0].period_s) if logs else math.nan
    empty = [np.zeros(0)]
    wall = np.sort(np.concatenate([np.asarray(g.wall_s, dtype=float) for g in logs] or empty))
    its = np.concatenate([np.asarray(g.iterations, dtype=float) for g in logs] or empty)
    n = int(wall.size)
    out: dict[str, Any] = {"solves": n, "period_s": period if logs else None}
    if n == 0:
        none = ("median_s", "p99_s", "max_s", "real_time", "iterations_median", "iterations_max")
        return {**out, **dict.fromkeys(none), "not_converged": 0, "not_used": 0}
    p99 = float(wall[max(0, math.ceil(0.99 * n) - 1)])
    return {
        **out,
        "median_s": float(np.median(wall)),
        "p99_s": p99,
        "max_s": float(wall[-1]),
        "real_time": bool(p99 <= period),
        "iterations_median": float(np.median(its)),
        "iterations_max": int(np.max(its)),
        "not_converged": int(sum(s != "Solve_Succeeded" for g in logs for s in g.status)),
        "not_used": int(sum(not u for g in logs for u in g.used)),
    }


def ensemble_real_time(records: Sequence[RunRecord]) -> dict[str, Any] | None:
    """:func:`real_time_summary` over every solve of the runs, or None when the
    controller solves nothing online."""
    logs = [r.solves for r in records if r.solves is not None]
    return real_time_summary(logs) if logs else None


def ensemble_summary(metrics: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The summary of runs' figures (:func:`run_metrics`).

    Returns ``runs``, ``diverged`` (the count), ``diverged_runs`` (their indices) and,
    for every figure, ``{"median": ..., "p95": ..., "max": ...}`` over the runs that
    did not diverge (lists of 3 for the per-wheel figures). When every run diverged the
    statistics are None and ``error`` says why; otherwise ``error`` is None.
    """
    kept = [m for m in metrics if not m["diverged"]]
    out: dict[str, Any] = {
        "runs": len(metrics),
        "diverged": len(metrics) - len(kept),
        "diverged_runs": [int(m["run"]) for m in metrics if m["diverged"]],
        "error": None,
    }
    if not kept:
        out["error"] = (
            "no runs"
            if not metrics
            else "every run diverged: no statistics over the runs that did not"
        )
    for key in (*SCALAR_FIGURES, *PER_WHEEL_FIGURES):
        if not kept:
            out[key] = dict.fromkeys(PERCENTILES)
            continue
        values = np.array([m[key] for m in kept], dtype=float)
        stats: dict[str, Any] = {}
        for name, q in PERCENTILES.items():
            p = np.percentile(values, q, axis=0)
            stats[name] = p.tolist() if key in PER_WHEEL_FIGURES else float(p)
        out[key] = stats
    return out
