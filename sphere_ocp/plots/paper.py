"""The paper's figures 3-8 from a paper run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp.plots.figures import new_figure, save
from sphere_ocp.state import V_WHEELS, WHEELS


def paper_figures(run, out_dir: str | Path) -> dict[str, Path]:
    """Write fig3_path.png ... fig8_energy_balance.png into ``out_dir``; return their paths."""
    out = Path(out_dir)
    t = run.t
    wheel_rates = run.dq[:, V_WHEELS]
    paths = {}

    fig = new_figure(figsize=(11, 4))
    ax = fig.subplots(1, 2)
    ax[0].plot(run.q_full[:, 0], run.q_full[:, 1])
    ax[0].set(xlabel="x [m]", ylabel="y [m]", title="Planned path of the shell centre")
    ax[0].axis("equal")
    ax[0].grid(True)
    ax[1].plot(t, run.q_full[:, 0], label="x")
    ax[1].plot(t, run.q_full[:, 1], label="y")
    ax[1].set(xlabel="t [s]", ylabel="[m]", title="x and y against time")
    ax[1].legend()
    ax[1].grid(True)
    paths["fig3"] = save(fig, out / "fig3_path.png")

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    for i, j in enumerate(WHEELS):
        ax[0].plot(t, wheel_rates[:, i], label=f"q{j}'")
        ax[1].plot(t, run.ddq_a[:, i], label=f"q{j}''")
    ax[0].set(ylabel="[rad/s]", title="Wheel angular velocities")
    ax[1].set(xlabel="t [s]", ylabel="[rad/s^2]", title="Wheel angular accelerations")
    for a in ax:
        a.legend()
        a.grid(True)
    paths["fig4"] = save(fig, out / "fig4_wheel_rates.png")

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    for i, j in enumerate((1, 2, 3)):
        ax[0].plot(t, run.rates[:, i], label=f"q{j}'")
    for i, j in enumerate((5, 6)):
        ax[1].plot(t, run.rates[:, 3 + i], label=f"q{j}'")
    ax[0].set(ylabel="[rad/s]", title="Platform rates (constraint solution)")
    ax[1].set(xlabel="t [s]", ylabel="[rad/s]", title="Shell rates (rolling constraint)")
    for a in ax:
        a.legend()
        a.grid(True)
    paths["fig5"] = save(fig, out / "fig5_constraint_rates.png")

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    for i, j in enumerate(WHEELS):
        ax[0].plot(t, run.tau[:, i], label=f"tau{j}")
        ax[1].plot(t, run.power[:, i], label=f"power{j}")
    ax[0].set(ylabel="[N m]", title="(a) Wheel torques")
    ax[1].set(xlabel="t [s]", ylabel="[W]", title="(b) Wheel powers")
    for a in ax:
        a.legend()
        a.grid(True)
    paths["fig6"] = save(fig, out / "fig6_torques_powers.png")

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    T2 = run.T2
    ax[0].plot(t, run.T, label="T1 (from the state)")
    ax[0].plot(t, T2, "--", label="T2 = T1(t-) + dW - dV")
    ax[0].set(ylabel="[J]", title="Kinetic energy computed two ways")
    ax[0].legend()
    ax[1].plot(t, T2 - run.T)
    ax[1].set(xlabel="t [s]", ylabel="T2 - T1 [J]", title="Their difference")
    for a in ax:
        a.grid(True)
    paths["fig7"] = save(fig, out / "fig7_kinetic_energy.png")

    fig = new_figure(figsize=(8, 6))
    ax = fig.subplots(2, 1, sharex=True)
    E = run.T + run.V
    dE = np.diff(E)
    dW = np.diff(run.work)
    ax[0].plot(t[1:], dE, label="energy increment d(T+V)")
    ax[0].plot(t[1:], dW, "--", label="elementary work dW")
    ax[0].set(ylabel="[J]", title="(a) Energy increment and elementary work per 10 ms step")
    ax[0].legend()
    ax[1].plot(t, run.energy_residual)
    ax[1].set(
        xlabel="t [s]",
        ylabel="[J]",
        title=f"(b) (T+V) - (T+V)(0) - W, max |.| = {np.max(np.abs(run.energy_residual)):.2e} J",
    )
    for a in ax:
        a.grid(True)
    paths["fig8"] = save(fig, out / "fig8_energy_balance.png")
    return paths
