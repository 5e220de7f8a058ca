"""Torque-speed points of a maneuver over each motor's envelope (motor side)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sphere_ocp.analysis.sizing import SizingResult, Verdict
from sphere_ocp.plots.figures import new_figure, save


def _ratios_to_show(rows: list[Verdict], best: Verdict, limit: int) -> list[Verdict]:
    """The motor's best row, then its other rows spread over the ratio range."""
    others = [v for v in rows if v is not best]
    if len(others) > limit - 1:
        idx = np.linspace(0, len(others) - 1, limit - 1).round().astype(int)
        others = [others[i] for i in sorted(set(idx))]
    return [best, *others]


def envelope_figure(result: SizingResult, path: str | Path, *, ratios_per_panel: int = 4) -> Path:
    """One panel per motor: |tau_m| against |w_m| of every sample and wheel.

    Each panel draws the motor's envelope k_t min(I_max, (V - k_e |w|) / R_m),
    its continuous torque (dashed) and maximum speed (dotted), and the points
    of up to ``ratios_per_panel`` gear ratios: the motor's best row (cheapest
    feasible, else the least infeasible) and others spread over the ratios.

    Of a closed-loop sizing each row's points are those of the run that sets its
    envelope margin at the percentile (named in the legend), and the plan's own points
    through the best row's gear are drawn in grey beside them when the plan is known.
    """
    path = Path(path)
    motors = result.catalog.motors
    ncol = min(2, len(motors))
    nrow = math.ceil(len(motors) / ncol)
    fig = new_figure(figsize=(6.0 * ncol, 4.2 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    cheapest = result.cheapest
    cl = result.closed_loop
    plan_rows = {}
    if cl is not None and cl.feedforward is not None:
        plan_rows = {(v.motor.name, v.gearhead.name, v.ratio): v for v in cl.feedforward.verdicts}
    for ax, motor in zip(axes.ravel(), motors, strict=False):
        rows = [v for v in result.verdicts if v.motor.name == motor.name]
        best = result.best_for(motor)
        shown = _ratios_to_show(rows, best, ratios_per_panel)
        w_top = max(motor.no_load_speed, motor.max_speed)
        for v in shown:
            w_top = max(w_top, float(np.max(np.abs(v.profile.speed))))
        w = np.linspace(0.0, w_top * 1.05, 400)
        lim = motor.torque_limit(w)
        ax.plot(w, np.where(lim >= 0, lim, np.nan), "k-", lw=1.8, label="envelope")
        ax.axhline(motor.continuous_torque, color="k", ls="--", lw=1, label="continuous")
        ax.axvline(motor.max_speed, color="k", ls=":", lw=1, label="max speed")
        plan = plan_rows.get((best.motor.name, best.gearhead.name, best.ratio))
        if plan is not None:
            w_plan, tau_plan = np.abs(plan.profile.speed), np.abs(plan.profile.torque)
            ax.plot(w_plan.ravel(), tau_plan.ravel(), ".", ms=2, color="0.3", zorder=3,
                    label=f"plan alone, {best.ratio:g}:1")  # fmt: skip
        for v in shown:
            mark = "ok" if v.feasible else "no: " + ",".join(v.failed)
            star = " *" if v is cheapest else ""
            if v.envelope_run is not None:
                mark += f", run {v.envelope_run}"
            ax.plot(
                np.abs(v.profile.speed).ravel(),
                np.abs(v.profile.torque).ravel(),
                ".",
                ms=2,
                alpha=0.6,
                label=f"{v.gearhead.name} {v.ratio:g}:1 ({mark}){star}",
            )
        ax.set(
            xlabel="|motor speed| [rad/s]",
            ylabel="|motor torque| [N m]",
            title=f"{motor.name}",
            xlim=(0, w_top * 1.05),
            ylim=(0, None),
        )
        ax.grid(True)
        ax.legend(fontsize=7, markerscale=4, loc="upper right")
    for ax in axes.ravel()[len(motors) :]:
        ax.set_visible(False)
    basis = ""
    if cl is not None:
        basis = (f"; closed loop, percentile {cl.percentile:g} of "
                 f"{len(cl.ensemble.runs)} runs")  # fmt: skip
    fig.suptitle(
        f"Motor-side torque-speed points, wheels {','.join(map(str, result.trajectory.wheels))}"
        + basis
        + (f"; cheapest feasible (*): {cheapest.label}" if cheapest else "; nothing feasible"),
        fontsize=10,
    )
    return save(fig, path)
