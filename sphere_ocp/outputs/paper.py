"""Files of a paper run: ``paper_s_curve.csv``, ``summary.json`` and the figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp.io import wheel_peaks, write_csv, write_json
from sphere_ocp.plots.paper import paper_figures
from sphere_ocp.sim.paper import PaperRun

CSV_NAME = "paper_s_curve.csv"


def paper_columns(run: PaperRun) -> list[tuple[str, str, np.ndarray]]:
    """The CSV columns of a paper run, in order, with units."""
    cols: list[tuple[str, str, np.ndarray]] = [("t", "s", run.t)]
    cols += [("x", "m", run.q_full[:, 0]), ("y", "m", run.q_full[:, 1])]
    cols += [(f"q{i}", "rad", run.q_full[:, 1 + i]) for i in range(1, 10)]
    dq_names = [("dx", "m/s"), ("dy", "m/s"), ("dq4", "rad/s")]
    dq_names += [(f"dq{j}", "rad/s") for j in (7, 8, 9)]
    cols += [(n, u, run.dq[:, i]) for i, (n, u) in enumerate(dq_names)]
    cols += [(f"ddq{j}", "rad/s^2", run.ddq_a[:, i]) for i, j in enumerate((7, 8, 9))]
    cols += [(f"dq{j}", "rad/s", run.rates[:, i]) for i, j in enumerate((1, 2, 3, 5, 6))]
    cols += [(f"tau{j}", "N m", run.tau[:, i]) for i, j in enumerate((7, 8, 9))]
    cols += [(f"power{j}", "W", run.power[:, i]) for i, j in enumerate((7, 8, 9))]
    cols += [("T", "J", run.T), ("V", "J", run.V), ("work", "J", run.work)]
    return cols


def paper_summary(run: PaperRun, extra: dict | None = None) -> dict:
    """``summary.json`` of a paper run (spec keys plus context)."""
    resid = run.energy_residual
    summary = {
        "success": True,
        "status": "ok",
        **wheel_peaks(run.tau, run.dq[:, 3:6]),
        "energy_residual_J": float(np.max(np.abs(resid))),
        "energy_residual_rel_max_T": float(np.max(np.abs(resid)) / np.max(run.T)),
        "max_T_J": float(np.max(run.T)),
        "duration_s": float(run.t[-1]),
        "samples": int(len(run.t)),
        "cvodes_rtol": run.rtol,
        "wall_time_s": run.wall_time_s,
        "reference": {
            "kind": "s_curve",
            "A1": run.reference.A1,
            "A2": run.reference.A2,
            "sigma": run.reference.sigma,
            "omega": run.reference.omega,
            "phi": run.reference.phi,
        },
        "paper_bounds": {"max_tau_Nm": 20.0, "max_power_W": 500.0, "energy_difference": 1e-2},
    }
    if extra:
        summary.update(extra)
    return summary


def write_paper_outputs(
    run: PaperRun, out_dir: str | Path, *, extra: dict | None = None, figures: bool = True
) -> dict[str, Path]:
    """Write the CSV, the summary and (optionally) the figures into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": write_csv(out / CSV_NAME, paper_columns(run)),
        "summary": write_json(out / "summary.json", paper_summary(run, extra)),
    }
    if figures:
        paths.update(paper_figures(run, out))
    return paths
