"""Figures of an ensemble of closed-loop runs (:class:`~sphere_ocp.control.ensemble.Ensemble`).

* :func:`paths_figure`: every run's path of the shell centre around the plan's, and
  each run's deviation from the plan in the plane (millimetres: the paths themselves lie
  within a line width of each other).
* :func:`torques_figure`: per wheel, the envelope over the runs of the applied torque
  (smallest to largest, and the 5th to 95th percentile) with the plan's torques and the
  saturation.
* :func:`errors_figure`: each run's position and heading error against time.
* :func:`solves_figure` (a controller that solves online, NMPC): every solve's wall
  time against the period, along each run and as a histogram.

Runs that diverged are drawn in red; they end where they diverged. The applied torques
are those at the control samples, held over the step (a step that a mesh time splits
switches the plan's part inside it: the run's CSV and its pieces have the detail).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from matplotlib.figure import Figure

from sphere_ocp.control.ensemble import Ensemble
from sphere_ocp.control.loop import RunRecord
from sphere_ocp.control.metrics import heading_error, real_time_summary
from sphere_ocp.plots.figures import new_figure
from sphere_ocp.state import WHEELS, XY

__all__ = ["FIGURES", "errors_figure", "paths_figure", "solves_figure", "torques_figure"]

_RUN = {"color": "tab:blue", "lw": 0.7, "alpha": 0.45}
_DIVERGED = {"color": "tab:red", "lw": 0.9, "alpha": 0.8}
_PLAN = {"color": "k", "lw": 1.6}


def _style(record: RunRecord) -> dict:
    return _DIVERGED if record.diverged else _RUN


def _title(ens: Ensemble) -> str:
    diverged = len(ens.diverged_runs)
    return (
        f"{ens.plan.problem.name}, scenario {ens.scenario.name}, {ens.controller}: "
        f"{ens.runs} run(s), {diverged} diverged"
    )


def _plan_samples(ens: Ensemble) -> tuple[np.ndarray, np.ndarray]:
    plan = ens.plan
    n = max(2, int(np.ceil((plan.t_end - plan.t0) * 200)) + 1)
    t = np.linspace(plan.t0, plan.t_end, n)
    return t, plan.state(t)


def _legend_entries(ax, ens: Ensemble) -> None:
    ax.plot([], [], **_RUN, label="runs")
    if ens.diverged_runs:
        ax.plot([], [], **_DIVERGED, label="diverged runs")


def paths_figure(ens: Ensemble) -> Figure:
    """The runs' paths around the plan's, and their deviation from it in the plane."""
    fig = new_figure(figsize=(12, 4.8))
    ax, dev = fig.subplots(1, 2, gridspec_kw={"width_ratios": (1.6, 1)})
    _, Xp = _plan_samples(ens)
    for rec in ens.records:
        ax.plot(rec.X[:, 0], rec.X[:, 1], **_style(rec))
        d = 1e3 * (rec.X[:, XY] - rec.X_plan[:, XY])
        dev.plot(d[:, 0], d[:, 1], **_style(rec))
        dev.plot(d[-1:, 0], d[-1:, 1], "o", ms=3, color=_style(rec)["color"])
    ax.plot(Xp[:, 0], Xp[:, 1], **_PLAN, label="plan")
    ax.plot(Xp[:1, 0], Xp[:1, 1], "go", ms=5, label="start")
    _legend_entries(ax, ens)
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Paths of the shell centre")
    ax.axis("equal")
    ax.legend(fontsize=8)
    dev.axhline(0.0, color="0.6", lw=0.6)
    dev.axvline(0.0, color="0.6", lw=0.6)
    dev.set(
        xlabel="x - x_plan [mm]",
        ylabel="y - y_plan [mm]",
        title="Deviation from the plan (dot: the run's end)",
    )
    dev.axis("equal")
    for a in (ax, dev):
        a.grid(True, lw=0.4)
    fig.suptitle(_title(ens), fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.11, top=0.86, wspace=0.28)
    return fig


def _padded(records: list[RunRecord], values: Callable[[RunRecord], np.ndarray]) -> np.ndarray:
    """``values(record)`` of every run, (runs, n, ...), NaN past a run's end (for the
    envelope's statistics only)."""
    n = max(len(r.t) for r in records)
    first = values(records[0])
    out = np.full((len(records), n, *first.shape[1:]), np.nan)
    for i, rec in enumerate(records):
        v = values(rec)
        out[i, : len(v)] = v
    return out


def torques_figure(ens: Ensemble) -> Figure:
    """Per wheel: the applied torque's envelope over the runs, the plan's torques and
    the saturation at ``tau_max``."""
    recs = ens.records
    longest = max(recs, key=lambda r: len(r.t))
    t = longest.t
    tau = _padded(recs, lambda r: r.tau_applied)  # (runs, n, 3)
    plan = ens.plan
    fig = new_figure(figsize=(10, 8))
    axes = fig.subplots(3, 1, sharex=True)
    for j, ax in enumerate(axes):
        col = tau[:, :, j]  # the longest run has every sample
        lo, hi = np.nanmin(col, axis=0), np.nanmax(col, axis=0)
        p5, p95 = np.nanpercentile(col, [5.0, 95.0], axis=0)
        ax.fill_between(
            t, lo, hi, step="post", color="tab:blue", alpha=0.2, label="runs: smallest to largest"
        )
        ax.fill_between(
            t,
            p5,
            p95,
            step="post",
            color="tab:blue",
            alpha=0.45,
            label="runs: 5th to 95th percentile",
        )
        U = plan.result.U[:, j]
        ax.step(plan.mesh, np.r_[U, U[-1]], where="post", **_PLAN, label="plan")
        span = max(float(np.max(np.abs(U))), float(np.nanmax(np.abs(col))))
        if plan.tau_max <= 1.5 * span:  # else off the scale, named in the title
            span = max(span, plan.tau_max)
            for s in (-1.0, 1.0):
                ax.axhline(
                    s * plan.tau_max,
                    color="k",
                    ls="--",
                    lw=0.8,
                    label="saturation" if s > 0 else None,
                )
        for rec in recs:
            if rec.diverged:
                ax.step(rec.t, rec.tau_applied[:, j], where="post", **_DIVERGED)
        ax.set_ylim(-1.15 * span, 1.15 * span)
        ax.set(ylabel=f"tau{WHEELS[j]} [N m]")
        ax.grid(True, lw=0.4)
    axes[0].legend(fontsize=7, ncol=2, loc="upper right")
    axes[-1].set(xlabel="t [s]")
    fig.suptitle(
        f"Applied wheel torques (saturation at +-{plan.tau_max:g} N m). {_title(ens)}", fontsize=10
    )
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.06, top=0.94, hspace=0.08)
    return fig


def errors_figure(ens: Ensemble) -> Figure:
    """Each run's distance from the plan's shell centre and its heading error against
    time, with the divergence threshold."""
    fig = new_figure(figsize=(10, 6.5))
    pos, head = fig.subplots(2, 1, sharex=True)
    for rec in ens.records:
        pos.plot(rec.t, 1e3 * rec.position_error, **_style(rec))
        h = np.degrees(np.abs(heading_error(ens.plan, rec.X, rec.X_plan)))
        head.plot(rec.t, h, **_style(rec))
    _legend_entries(pos, ens)
    if ens.diverged_runs:
        pos.axhline(
            1e3 * ens.scenario.divergence_position_m,
            color="tab:red",
            ls="--",
            lw=0.8,
            label="divergence threshold",
        )
    pos.set(ylabel="position error [mm]", title="Distance of the shell centre from the plan's")
    pos.legend(fontsize=8)
    hd = ens.plan.problem.heading_term
    which = "shell heading q4" if hd is not None and hd.kind == "shell_q4" else "platform yaw q1"
    head.set(xlabel="t [s]", ylabel="heading error [deg]", title=f"Error of the {which}")
    for a in (pos, head):
        a.grid(True, lw=0.4)
    fig.suptitle(_title(ens), fontsize=10)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.08, top=0.9, hspace=0.25)
    return fig


def solves_figure(ens: Ensemble) -> Figure:
    """Every online solve's wall time along each run, and their histogram, with the
    period, the median and the 99th percentile (:func:`real_time_summary`)."""
    logs = [rec.solves for rec in ens.records if rec.solves is not None]
    if not logs:
        raise ValueError(f"the controller {ens.controller!r} solves nothing online")
    rt = real_time_summary(logs)
    fig = new_figure(figsize=(10, 6.5))
    along, hist = fig.subplots(2, 1)
    for rec in ens.records:
        if rec.solves is not None:
            along.plot(rec.solves.t, 1e3 * np.asarray(rec.solves.wall_s), **_style(rec))
    wall = 1e3 * np.concatenate([np.asarray(g.wall_s, dtype=float) for g in logs])
    hist.hist(wall, bins=min(60, max(10, wall.size // 20)), color="tab:blue", alpha=0.7)
    lines = (("period", rt["period_s"], "k", "-"), ("median", rt["median_s"], "tab:green", "--"),
             ("99th percentile", rt["p99_s"], "tab:orange", "--"))  # fmt: skip
    for label, value, color, ls in lines:
        if value is None:
            continue
        ms = 1e3 * float(value)
        along.axhline(ms, color=color, ls=ls, lw=1.0, label=f"{label} {ms:.1f} ms")
        hist.axvline(ms, color=color, ls=ls, lw=1.0)
    along.set(xlabel="t [s]", ylabel="solve time [ms]", title="Each solve along the runs")
    along.legend(fontsize=8)
    hist.set(xlabel="solve time [ms]", ylabel="solves", title=f"{rt['solves']} solves")
    for a in (along, hist):
        a.grid(True, lw=0.4)
    verdict = "in real time" if rt["real_time"] else "NOT in real time"
    fig.suptitle(f"Online solves ({verdict} on this machine). {_title(ens)}", fontsize=10)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=0.9, hspace=0.4)
    return fig


FIGURES: dict[str, Callable[[Ensemble], Figure]] = {
    "paths": paths_figure,
    "torques": torques_figure,
    "errors": errors_figure,
}
"""The figures by name (the names of :data:`sphere_ocp.schema.TRACK_FIGURES`)."""
SOLVES_FIGURE = "solves"
"""The name of :func:`solves_figure` (:data:`sphere_ocp.schema.TRACK_SOLVES_FIGURE`),
drawn only for a controller that solves online."""
