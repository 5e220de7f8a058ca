"""Figures of a solve: path, torques, wheel speeds, platform angles, powers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp.plots.annotations import draw_on_plan, from_problem
from sphere_ocp.plots.figures import new_figure, save
from sphere_ocp.state import PLATFORM, WHEEL_RATES, WHEELS, XY


def _limit_lines(ax, value, label):
    if value is not None:
        ax.axhline(value, color="k", ls="--", lw=0.8, label=label)
        ax.axhline(-value, color="k", ls="--", lw=0.8)


def _mesh_rug(ax, result) -> None:
    """The mesh as ticks along the bottom of ``ax`` (its intervals on the time axis)."""
    refined = bool(getattr(result, "mesh_refinement", None))
    label = f"mesh ({result.N} intervals{', refined' if refined else ''})"
    ax.vlines(result.t, 0.0, 0.06, transform=ax.get_xaxis_transform(), colors="0.3",
              lw=0.7, label=label)  # fmt: skip


def solve_figures(samples: dict, problem, result, out_dir: str | Path) -> dict[str, Path]:
    """Write ``path.png``, ``torques.png``, ``wheel_speeds.png``, ``platform.png`` and
    ``power.png``; ``samples`` is :func:`sphere_ocp.ocp.solving.sampling.sampled`."""
    out = Path(out_dir)
    t, X = samples["t"], samples["X"]
    xy, mesh_xy, platform = X[:, XY], result.X[:, XY], X[:, PLATFORM]
    lim = problem.limits
    paths = {}

    fig = new_figure(figsize=(11, 4))
    ax = fig.subplots(1, 2)
    ax[0].plot(xy[:, 0], xy[:, 1], label="plan")
    ax[0].plot(mesh_xy[:, 0], mesh_xy[:, 1], ".", ms=3, label="mesh points")
    if "ref" in samples:
        ax[0].plot(samples["ref"][:, 0], samples["ref"][:, 1], "--", label="reference")
    draw_on_plan(ax[0], from_problem(problem))
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title="Path of the shell centre")
    ax[0].axis("equal")
    ax[1].plot(t, xy[:, 0], label="x")
    ax[1].plot(t, xy[:, 1], label="y")
    if "ref" in samples:
        ax[1].plot(t, samples["ref"][:, 0], "--", label="x_ref")
        ax[1].plot(t, samples["ref"][:, 1], "--", label="y_ref")
    ax[1].set(xlabel="t [s]", ylabel="[m]", title="Position against time")
    for a in ax:
        a.legend()
        a.grid(True)
    paths["path"] = save(fig, out / "path.png")

    fig = new_figure(figsize=(8, 4))
    ax = fig.subplots()
    for i, j in enumerate(WHEELS):
        ax.step(result.t[:-1], result.U[:, i], where="post", label=f"tau{j}")
    _limit_lines(ax, lim.tau_max, "limit")
    _mesh_rug(ax, result)
    ax.set(xlabel="t [s]", ylabel="[N m]", title="Wheel torques (constant per interval)")
    ax.legend()
    ax.grid(True)
    paths["torques"] = save(fig, out / "torques.png")

    fig = new_figure(figsize=(8, 4))
    ax = fig.subplots()
    for i, j in enumerate(WHEELS):
        ax.plot(t, X[:, WHEEL_RATES][:, i], label=f"q{j}'")
    _limit_lines(ax, lim.speed_max, "limit")
    ax.set(xlabel="t [s]", ylabel="[rad/s]", title="Wheel speeds")
    ax.legend()
    ax.grid(True)
    paths["wheel_speeds"] = save(fig, out / "wheel_speeds.png")

    fig = new_figure(figsize=(8, 4))
    ax = fig.subplots()
    for i in range(3):
        ax.plot(t, platform[:, i], label=f"q{i + 1}")
    tilt = np.arccos(np.clip(np.cos(platform[:, 1]) * np.cos(platform[:, 2]), -1, 1))
    ax.plot(t, tilt, "k:", label="tilt")
    if lim.tilt_max_deg is not None:
        ax.axhline(np.radians(lim.tilt_max_deg), color="k", ls="--", lw=0.8, label="tilt limit")
    ax.set(xlabel="t [s]", ylabel="[rad]", title="Platform angles")
    ax.legend()
    ax.grid(True)
    paths["platform"] = save(fig, out / "platform.png")

    fig = new_figure(figsize=(8, 4))
    ax = fig.subplots()
    for i, j in enumerate(WHEELS):
        ax.plot(t, samples["power"][:, i], label=f"power{j}")
    _limit_lines(ax, lim.power_max, "limit")
    ax.set(xlabel="t [s]", ylabel="[W]", title="Wheel powers tau_j q_j'")
    ax.legend()
    ax.grid(True)
    paths["power"] = save(fig, out / "power.png")
    return paths
