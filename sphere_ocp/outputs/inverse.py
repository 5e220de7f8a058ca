"""Files of an inverse run: ``inverse.csv``, ``summary.json`` and the figures.

A run that left its domain is written too, up to where it stopped: its samples are
finite (the run keeps none past the stop), and ``summary.json`` says ``success:
false`` with the time and the reason in ``status``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp import schema
from sphere_ocp.io import Column, wheel_peaks, write_csv, write_json
from sphere_ocp.plots.inverse import inverse_figures
from sphere_ocp.sim.inverse import InverseRun
from sphere_ocp.state import V_WHEELS, WHEEL_RATES

CSV_NAME = schema.INVERSE_CSV


def inverse_columns(run: InverseRun) -> list[Column]:
    """The CSV columns ``(name, unit, values)`` of :data:`sphere_ocp.schema.INVERSE_COLUMNS`."""
    parts = (run.t, run.X, run.dv[:, V_WHEELS], run.tau, run.power)
    table = np.column_stack([*parts, run.T, run.V, run.work])
    return [(n, unit, col) for (n, unit), col in zip(schema.INVERSE_COLUMNS, table.T, strict=True)]


def inverse_summary(run: InverseRun, extra: dict | None = None) -> dict:
    """``summary.json``: :data:`sphere_ocp.schema.INVERSE_SUMMARY_KEYS`, then ``extra``.

    ``energy_residual_J`` is max |(T + V) - (T + V)(0) - W| over the run [J], and
    ``energy_residual_rel_max_T`` the same relative to the largest kinetic energy
    (null for a run that never moves).
    """
    resid = float(np.max(np.abs(run.energy_residual)))
    max_T = float(np.max(run.T))
    values = {
        "success": run.success,
        "status": "ok" if run.success else run.error,
        **wheel_peaks(run.tau, run.X[:, WHEEL_RATES]),
        "energy_residual_J": resid,
        "energy_residual_rel_max_T": resid / max_T if max_T > 0 else None,
        "max_T_J": max_T,
        "max_tilt_deg": run.max_tilt_deg,
        "duration_s": float(run.t[-1]),
        "samples": int(len(run.t)),
    }
    summary = {k: values[k] for k in schema.INVERSE_SUMMARY_KEYS}
    summary["wall_time_s"] = run.wall_time_s
    if extra:
        summary.update(extra)
    return summary


def write_inverse_outputs(
    run: InverseRun,
    out_dir: str | Path,
    *,
    extra: dict | None = None,
    figures: bool = True,
    title: str = "",
) -> dict[str, Path]:
    """Write the CSV, the summary and (optionally) the figures into ``out_dir``; return
    their paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": write_csv(out / CSV_NAME, inverse_columns(run)),
        "summary": write_json(out / schema.SUMMARY_FILE, inverse_summary(run, extra)),
    }
    if figures:
        paths.update(inverse_figures(run, out, title=title))
    return paths
