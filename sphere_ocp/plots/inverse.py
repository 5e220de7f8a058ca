"""Figures of an inverse run: path, torques and powers, platform angles, wheel rates and
the energy balance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp.plots.figures import new_figure, save
from sphere_ocp.sim.inverse import InverseRun
from sphere_ocp.state import PLATFORM, STATE_NAMES, V_WHEELS, WHEEL_RATES, WHEELS, XY

FIGURE_FILES: dict[str, str] = {
    "path": "inverse_path.png",
    "torques": "inverse_torques_powers.png",
    "platform": "inverse_platform.png",
    "wheels": "inverse_wheel_rates.png",
    "energy": "inverse_energy_balance.png",
}
"""The figures :func:`inverse_figures` writes, by key."""


def _finish(axes) -> None:
    for a in np.atleast_1d(axes):
        a.grid(True)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)


def inverse_figures(run: InverseRun, out_dir: str | Path, title: str = "") -> dict[str, Path]:
    """Write the files of :data:`FIGURE_FILES` into ``out_dir``; return their paths.

    ``title`` heads each figure (e.g. the source's name); a run that stopped early
    says where.
    """
    out = Path(out_dir)
    t, X = run.t, run.X
    head = title + (f" (stopped: {run.error})" if run.error else "")
    paths: dict[str, Path] = {}

    fig = new_figure(figsize=(11, 4))
    ax = fig.subplots(1, 2)
    xy = X[:, XY]
    ax[0].plot(xy[:, 0], xy[:, 1])
    ax[0].plot(xy[:1, 0], xy[:1, 1], "go", ms=4, label="start")
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title="Path of the shell centre")
    ax[0].axis("equal")
    for i, name in enumerate(STATE_NAMES[XY]):
        ax[1].plot(t, xy[:, i], label=name)
    ax[1].set(xlabel="t [s]", ylabel="[m]", title="x and y against time")
    _finish(ax)
    fig.suptitle(head, fontsize=9)
    paths["path"] = save(fig, out / FIGURE_FILES["path"])

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    for i, j in enumerate(WHEELS):
        ax[0].plot(t, run.tau[:, i], label=f"tau{j}")
        ax[1].plot(t, run.power[:, i], label=f"power{j}")
    ax[0].set(ylabel="[N m]", title="Wheel torques")
    ax[1].set(xlabel="t [s]", ylabel="[W]", title="Wheel powers")
    _finish(ax)
    fig.suptitle(head, fontsize=9)
    paths["torques"] = save(fig, out / FIGURE_FILES["torques"])

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    p = X[:, PLATFORM]
    for i, name in enumerate(STATE_NAMES[PLATFORM]):
        ax[0].plot(t, p[:, i], label=name)
    tilt = np.degrees(np.arccos(np.clip(np.cos(p[:, 1]) * np.cos(p[:, 2]), -1.0, 1.0)))
    ax[1].plot(t, tilt)
    ax[0].set(ylabel="[rad]", title="Platform angles (R01 = Rz(q1) Rx(q2) Ry(q3))")
    ax[1].set(xlabel="t [s]", ylabel="[deg]",
              title=f"Platform tilt from the vertical, max {run.max_tilt_deg:.2f} deg")  # fmt: skip
    _finish(ax)
    fig.suptitle(head, fontsize=9)
    paths["platform"] = save(fig, out / FIGURE_FILES["platform"])

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    rates, acc = X[:, WHEEL_RATES], run.dv[:, V_WHEELS]
    for i, j in enumerate(WHEELS):
        ax[0].plot(t, rates[:, i], label=f"q{j}'")
        ax[1].plot(t, acc[:, i], label=f"q{j}''")
    ax[0].set(ylabel="[rad/s]", title="Wheel angular velocities")
    ax[1].set(xlabel="t [s]", ylabel="[rad/s^2]", title="Wheel angular accelerations")
    _finish(ax)
    fig.suptitle(head, fontsize=9)
    paths["wheels"] = save(fig, out / FIGURE_FILES["wheels"])

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    E = run.T + run.V
    ax[0].plot(t, E - E[0], label="(T + V) - (T + V)(0)")
    ax[0].plot(t, run.work, "--", label="motor work W")
    ax[0].plot(t, run.T, ":", label="kinetic energy T")
    ax[0].set(ylabel="[J]", title="Energy balance")
    resid = run.energy_residual
    ax[1].plot(t, resid)
    ax[1].set(xlabel="t [s]", ylabel="[J]",
              title=f"(T+V) - (T+V)(0) - W, max |.| = {np.max(np.abs(resid)):.2e} J")  # fmt: skip
    _finish(ax)
    fig.suptitle(head, fontsize=9)
    paths["energy"] = save(fig, out / FIGURE_FILES["energy"])
    return paths
