"""Figures of a solve: path, torques, wheel speeds, platform angles, powers."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

WHEELS = (7, 8, 9)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _limit_lines(ax, value, label):
    if value is not None:
        ax.axhline(value, color="k", ls="--", lw=0.8, label=label)
        ax.axhline(-value, color="k", ls="--", lw=0.8)


def solve_figures(samples: dict, problem, result, out_dir: str | Path) -> dict[str, Path]:
    """Write ``path.png``, ``torques.png``, ``wheel_speeds.png``, ``platform.png`` and
    ``power.png``; ``samples`` is :func:`sphere_ocp.outputs.solve.sampled`."""
    out = Path(out_dir)
    t, X = samples["t"], samples["X"]
    lim = problem.limits
    paths = {}

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(X[:, 0], X[:, 1], label="plan")
    ax[0].plot(result.X[:, 0], result.X[:, 1], ".", ms=3, label="mesh points")
    if "ref" in samples:
        ax[0].plot(samples["ref"][:, 0], samples["ref"][:, 1], "--", label="reference")
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title="Path of the shell centre")
    ax[0].axis("equal")
    ax[1].plot(t, X[:, 0], label="x")
    ax[1].plot(t, X[:, 1], label="y")
    if "ref" in samples:
        ax[1].plot(t, samples["ref"][:, 0], "--", label="x_ref")
        ax[1].plot(t, samples["ref"][:, 1], "--", label="y_ref")
    ax[1].set(xlabel="t [s]", ylabel="[m]", title="Position against time")
    for a in ax:
        a.legend()
        a.grid(True)
    paths["path"] = _save(fig, out / "path.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, j in enumerate(WHEELS):
        ax.step(result.t[:-1], result.U[:, i], where="post", label=f"tau{j}")
    _limit_lines(ax, lim.tau_max, "limit")
    ax.set(xlabel="t [s]", ylabel="[N m]", title="Wheel torques (constant per interval)")
    ax.legend()
    ax.grid(True)
    paths["torques"] = _save(fig, out / "torques.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, j in enumerate(WHEELS):
        ax.plot(t, X[:, 15 + i], label=f"q{j}'")
    _limit_lines(ax, lim.speed_max, "limit")
    ax.set(xlabel="t [s]", ylabel="[rad/s]", title="Wheel speeds")
    ax.legend()
    ax.grid(True)
    paths["wheel_speeds"] = _save(fig, out / "wheel_speeds.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(3):
        ax.plot(t, X[:, 2 + i], label=f"q{i + 1}")
    tilt = np.arccos(np.clip(np.cos(X[:, 3]) * np.cos(X[:, 4]), -1, 1))
    ax.plot(t, tilt, "k:", label="tilt")
    if lim.tilt_max_deg is not None:
        ax.axhline(np.radians(lim.tilt_max_deg), color="k", ls="--", lw=0.8, label="tilt limit")
    ax.set(xlabel="t [s]", ylabel="[rad]", title="Platform angles")
    ax.legend()
    ax.grid(True)
    paths["platform"] = _save(fig, out / "platform.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, j in enumerate(WHEELS):
        ax.plot(t, samples["power"][:, i], label=f"power{j}")
    _limit_lines(ax, lim.power_max, "limit")
    ax.set(xlabel="t [s]", ylabel="[W]", title="Wheel powers tau_j q_j'")
    ax.legend()
    ax.grid(True)
    paths["power"] = _save(fig, out / "power.png")
    return paths
