"""Files of a paper run: ``paper_s_curve.csv``, ``summary.json`` and the figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp import schema
from sphere_ocp.io import Column, wheel_peaks, write_csv, write_json
from sphere_ocp.plots.paper import paper_figures
from sphere_ocp.sim.paper import PaperRun
from sphere_ocp.state import V_WHEELS

CSV_NAME = schema.PAPER_CSV


def paper_columns(run: PaperRun) -> list[Column]:
    """The CSV columns ``(name, unit, values)`` of :data:`sphere_ocp.schema.PAPER_COLUMNS`."""
    parts = (run.t, run.q_full, run.dq, run.ddq_a, run.rates, run.tau, run.power)
    table = np.column_stack([*parts, run.T, run.V, run.work])
    return [(n, unit, col) for (n, unit), col in zip(schema.PAPER_COLUMNS, table.T, strict=True)]


def paper_summary(run: PaperRun, extra: dict | None = None, failure: str | None = None) -> dict:
    """``summary.json`` of a paper run (spec keys plus context); ``failure`` (why a run
    stopped early, with its time) makes ``success`` false and is the ``status``."""
    resid = run.energy_residual
    max_T = float(np.max(run.T))
    summary = {
        "success": failure is None,
        "status": "ok" if failure is None else failure,
        **wheel_peaks(run.tau, run.dq[:, V_WHEELS]),
        "energy_residual_J": float(np.max(np.abs(resid))),
        "energy_residual_rel_max_T": float(np.max(np.abs(resid))) / max_T if max_T > 0 else None,
        "max_T_J": max_T,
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
    run: PaperRun,
    out_dir: str | Path,
    *,
    extra: dict | None = None,
    figures: bool = True,
    failure: str | None = None,
) -> dict[str, Path]:
    """Write the CSV, the summary and (optionally) the figures into ``out_dir``.

    ``failure`` is why a run stopped early (a singularity, a CVODES failure, with its
    time): ``run`` then holds the samples up to there and the summary says
    ``success: false`` with ``failure`` as its ``status``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": write_csv(out / CSV_NAME, paper_columns(run)),
        "summary": write_json(out / schema.SUMMARY_FILE, paper_summary(run, extra, failure)),
    }
    if figures:
        paths.update(paper_figures(run, out))
    return paths
