"""Files of a sweep, after the sweep engine ran (``sphere-ocp sweep``).

The engine (:func:`sphere_ocp.sweep.run_sweep`) writes ``results.csv`` (one row per
point, appended as points finish) and ``sweep.json`` (the sweep's metadata); this
module adds ``results.json`` (metadata, timings and rows) and ``requirements.png``, each
written whole (a temporary file beside it, renamed into place).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from sphere_ocp import schema
from sphere_ocp.outputs.staging import atomic_path, write_text_atomic
from sphere_ocp.plots.sweep import requirements_figure
from sphere_ocp.sweep import Axis, SweepRun


def read_rows(out_dir: str | Path) -> list[dict[str, str]]:
    """The rows of ``results.csv`` in ``out_dir``, as text, in the file's order."""
    with (Path(out_dir) / schema.SWEEP_RESULTS_CSV).open(newline="") as fh:
        return list(csv.DictReader(fh))


def write_sweep_outputs(
    run: SweepRun,
    axis: Axis,
    out_dir: str | Path,
    *,
    extra: dict[str, Any] | None = None,
) -> tuple[list[dict[str, str]], dict[str, Path]]:
    """Write ``requirements.png`` and ``results.json`` of a finished sweep.

    Parameters
    ----------
    run : SweepRun
        What :func:`sphere_ocp.sweep.run_sweep` returned.
    axis : Axis
        The axis to plot against (name and unit).
    out_dir : path
        The sweep's output directory, holding its ``results.csv``.
    extra : dict, optional
        More entries of ``results.json`` (e.g. the scheduler), before the rows.

    Returns
    -------
    rows : list of dict
        The rows of ``results.csv``.
    paths : dict of str to Path
        ``"csv"``, ``"json"`` and ``"png"``.
    """
    out = Path(out_dir)
    rows = read_rows(out)
    png = out / schema.SWEEP_REQUIREMENTS_PNG
    with atomic_path(png) as tmp:
        requirements_figure(rows, axis.name, axis.unit, tmp)
    meta = {
        **run.meta,
        "wall_s": run.wall_s,
        "computed": run.computed,
        "skipped": run.skipped,
        "failed": run.failed,
        "workers": run.workers,
        **(extra or {}),
        "rows": rows,
    }
    path = write_text_atomic(out / schema.SWEEP_RESULTS_JSON, json.dumps(meta, indent=2) + "\n")
    return rows, {"csv": out / schema.SWEEP_RESULTS_CSV, "json": path, "png": png}
