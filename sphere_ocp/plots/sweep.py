"""Figures of a sweep: requirements against the first axis, and the motor chosen."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp.plots.figures import new_figure, save
from sphere_ocp.state import WHEELS
from sphere_ocp.sweep.rows import point_failed, solved


def _col(rows: list[dict], key: str) -> np.ndarray:
    out = []
    for r in rows:
        v = r.get(key, "")
        try:
            out.append(float(v))
        except (TypeError, ValueError):
            out.append(np.nan)
    return np.array(out)


def requirements_figure(rows: list[dict], axis: str, unit: str, path: str | Path) -> Path:
    """Peak and RMS torque, peak speed and power per wheel against ``axis``; the motor chosen.

    Failed points (not solved, or not certified: :func:`sphere_ocp.sweep.rows.point_failed`)
    are drawn hollow, and the motor strip names their failure instead of a motor.
    """
    x = _col(rows, axis)
    order = np.argsort(x)
    rows = [rows[i] for i in order]
    x = x[order]
    ok = np.array([not point_failed(r) for r in rows], dtype=bool)
    fig = new_figure(figsize=(11, 9))
    gs = fig.add_gridspec(3, 2, height_ratios=(1, 1, 0.45))
    axes = np.array([[fig.add_subplot(gs[i, j]) for j in range(2)] for i in range(2)])
    strip = fig.add_subplot(gs[2, :], sharex=axes[1, 0])
    panels = [
        ("peak_tau{}_Nm", "peak |torque| [N m]"),
        ("rms_tau{}_Nm", "RMS torque [N m]"),
        ("peak_speed{}_rad_s", "peak |wheel speed| [rad/s]"),
        ("peak_power{}_W", "peak |power| [W]"),
    ]
    for ax, (fmt, label) in zip(axes.ravel(), panels, strict=True):
        for j in WHEELS:
            y = _col(rows, fmt.format(j))
            (line,) = ax.plot(x, y, "-", label=f"wheel {j}")
            ax.plot(x[ok], y[ok], "o", color=line.get_color())
            ax.plot(x[~ok], y[~ok], "o", mfc="none", color=line.get_color())
        ax.set_ylabel(label)
        ax.grid(True)
    axes[0, 0].legend()
    # the cheapest feasible motor x gear at each point, in a strip of its own
    for xi, r, good in zip(x, rows, ok, strict=True):
        # a failed point's row may still name a motor (rows written before failed points
        # went unsized): its failure is shown instead
        motor = (r.get("motor") or "") if good else ""
        try:
            label = f"{motor}\n{float(r.get('ratio', '')):g}:1" if motor else "none\nfeasible"
        except (TypeError, ValueError):
            label = motor
        if not good:
            label = "not\ncertified" if solved(r) else "not\nsolved"
        strip.text(xi, 0.5, label, ha="center", va="center", fontsize=7, rotation=90,
                   color="black" if motor else "tab:red")  # fmt: skip
    strip.set_yticks([])
    strip.set_ylim(0, 1)
    strip.set_title("cheapest feasible motor and gear ratio", fontsize=9)
    strip.set_xlabel(f"{axis} [{unit}]")
    pad = 0.06 * (np.nanmax(x) - np.nanmin(x) or 1.0)
    strip.set_xlim(np.nanmin(x) - pad, np.nanmax(x) + pad)
    for ax in axes.ravel():
        ax.set_xlim(strip.get_xlim())
    fig.suptitle(
        "Requirements per wheel against the sweep (hollow markers: not solved or not certified)"
    )
    return save(fig, path)
