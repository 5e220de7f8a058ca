"""The figure of each requirement against each design variable near the optimum
(``design_requirements.png``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.plots.figures import new_figure, save

#: The rows of the figure: (key of a scan point, label).
PANELS = (
    ("nlp_objective", "design NLP's objective\n(with the scenarios' own)"),
    ("objective", "design objective"),
    ("peak_torque_Nm", "peak |wheel torque| [N m]"),
    ("rms_shaft_torque_Nm", "largest RMS shaft torque [N m]"),
    ("energy_J", "energy: work + copper loss [J]"),
)


def requirements_figure(scan: dict[str, list[dict[str, Any]]], optimum: dict[str, float],
                        path: str | Path) -> Path:  # fmt: skip
    """One column per variable, one row per requirement: the design NLP re-solved with
    that variable moved about the optimum (the others at theirs); failed solves hollow."""
    names = list(scan)
    fig = new_figure(figsize=(3.6 * max(len(names), 1) + 1, 11))
    axes = np.atleast_2d(fig.subplots(len(PANELS), len(names), squeeze=False))
    for j, name in enumerate(names):
        pts = scan[name]
        x = np.array([p["value"] for p in pts])
        ok = np.array([p["success"] for p in pts], dtype=bool)
        for i, (key, label) in enumerate(PANELS):
            ax = axes[i, j]
            y = np.array([p[key] for p in pts], dtype=float)
            ax.plot(x, y, "-", color="C0")
            ax.plot(x[ok], y[ok], "o", color="C0")
            ax.plot(x[~ok], y[~ok], "o", mfc="none", color="C3")
            ax.axvline(optimum[name], color="k", lw=0.8, ls="--")
            ax.grid(True)
            if j == 0:
                ax.set_ylabel(label)
            if i == len(PANELS) - 1:
                ax.set_xlabel(name)
    fig.suptitle("Requirements near the optimum (dashed); each point a re-solve")
    return save(fig, path)
