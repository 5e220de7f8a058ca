"""Files of a motor sizing (``sphere-ocp size``): the motor x gear ratio verdict table.

Writes into the output directory:

* ``size_verdicts.csv``: one row per motor x gear ratio (header ``name [unit]``
  for the numeric columns);
* ``size_verdicts.json``: the same rows with the reasons as lists, the
  motor-side figures of each wheel, the wheel-side requirements, the cheapest
  feasible row and the definitions of the margins;
* ``size_envelopes.png``: the torque-speed points over each motor's envelope.
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import Any

from sphere_ocp.analysis.requirements import WheelTrajectory
from sphere_ocp.analysis.sizing import SizingResult
from sphere_ocp.io import write_json

log = logging.getLogger(__name__)

CSV_NAME = "size_verdicts.csv"
JSON_NAME = "size_verdicts.json"
PNG_NAME = "size_envelopes.png"

# (key of Verdict.to_row, CSV column name, unit or None for a text column)
_CSV_COLUMNS: tuple[tuple[str, str, str | None], ...] = (
    ("motor", "motor", None),
    ("gearhead", "gearhead", None),
    ("ratio", "ratio", "-"),
    ("efficiency", "efficiency", "-"),
    ("feasible", "feasible", None),
    ("envelope_margin", "envelope_margin", "-"),
    ("envelope_wheel", "envelope_wheel", "-"),
    ("envelope_time_s", "envelope_time", "s"),
    ("rms_ratio", "rms_ratio", "-"),
    ("speed_ratio", "speed_ratio", "-"),
    ("peak_torque_ratio", "peak_torque_ratio", "-"),
    ("peak_current_A", "peak_current", "A"),
    ("peak_motor_torque_Nm", "peak_motor_torque", "N m"),
    ("rms_motor_torque_Nm", "rms_motor_torque", "N m"),
    ("peak_motor_speed_rad_s", "peak_motor_speed", "rad/s"),
    ("price", "price", "-"),
    ("failed", "failed", None),
    ("why", "why", None),
)

DEFINITIONS = {
    "envelope_margin": "min over samples and wheels of (k_t min(I_max, (V - k_e |w_m|)/R_m) "
    "- |tau_m|) / (k_t min(I_max, V/R_m)); >= 0 inside the envelope",
    "rms_ratio": "max over wheels of RMS motor torque / continuous torque; feasible below 1",
    "speed_ratio": "max over wheels of peak |motor speed| / maximum speed; feasible below 1",
    "motor_speed": "G * wheel speed",
    "motor_torque": "tau / (G eta) when tau w >= 0, tau eta / G when tau w < 0, "
    "plus J_rotor G dw/dt",
    "price": "motor + gearhead, one drive (illustrative cost proxy)",
}


def _csv_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_verdict_csv(result: SizingResult, path: str | Path) -> Path:
    """The verdict table as CSV, one row per motor x gear ratio."""
    path = Path(path)
    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            [name if unit is None else f"{name} [{unit}]" for _, name, unit in _CSV_COLUMNS]
        )
        for v in result.verdicts:
            row = v.to_row()
            writer.writerow([_csv_value(row[key]) for key, _, _ in _CSV_COLUMNS])
    return path


def sizing_summary(result: SizingResult, extra: dict | None = None) -> dict[str, Any]:
    """The JSON document of a sizing run."""
    traj: WheelTrajectory = result.trajectory
    cheapest = result.cheapest
    rows = []
    for v in result.verdicts:
        row = v.to_row()
        row["failed"] = list(v.failed)
        row["why"] = list(v.reasons)
        row["motor_side"] = [f.to_dict() for f in v.shaft_figures]
        rows.append(row)
    doc = {
        "source": traj.source,
        "wheels": list(traj.wheels),
        "duration_s": traj.duration,
        "samples": int(traj.t.size),
        "acceleration": traj.accel_source,
        "catalog": result.catalog.source,
        "wheel_side": [f.to_dict() for f in result.wheel_figures],
        "n_combinations": len(result.verdicts),
        "n_feasible": len(result.feasible),
        "cheapest_feasible": None
        if cheapest is None
        else {
            "motor": cheapest.motor.name,
            "gearhead": cheapest.gearhead.name,
            "ratio": cheapest.ratio,
            "price": cheapest.price,
        },
        "definitions": DEFINITIONS,
        "motors": [m.to_dict() for m in result.catalog.motors],
        "gearheads": [g.to_dict() for g in result.catalog.gearheads],
        "verdicts": rows,
    }
    if extra:
        doc.update(extra)
    return doc


def write_size_outputs(
    result: SizingResult,
    out_dir: str | Path,
    *,
    extra: dict | None = None,
    figures: bool = True,
) -> dict[str, Path]:
    """Write the CSV, the JSON and (optionally) the envelope figure into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": write_verdict_csv(result, out / CSV_NAME),
        "json": write_json(out / JSON_NAME, sizing_summary(result, extra)),
    }
    if figures:
        from sphere_ocp.plots.size import envelope_figure

        paths["png"] = envelope_figure(result, out / PNG_NAME)
    return paths


def format_table(result: SizingResult) -> str:
    """The verdict table as fixed-width text, then the cheapest feasible row."""
    head = (
        f"{'motor':<18} {'gearhead':<17} {'G':>6} {'ok':>3} {'env.margin':>10} "
        f"{'rms/cont':>8} {'w/w_max':>8} {'price':>6}  why"
    )
    lines = [head, "-" * len(head)]
    for v in result.verdicts:
        lines.append(
            f"{v.motor.name:<18} {v.gearhead.name:<17} {v.ratio:>6g} "
            f"{'yes' if v.feasible else 'no':>3} {v.envelope_margin:>10.3f} "
            f"{v.rms_ratio:>8.3f} {v.speed_ratio:>8.3f} {v.price:>6g}  "
            + ("feasible" if v.feasible else "; ".join(v.reasons))
        )
    best = result.cheapest
    if best is None:
        lines.append("no feasible motor x gear ratio in the catalog")
    else:
        lines.append(
            f"cheapest feasible: {best.label} (price {best.price:g}, envelope margin "
            f"{best.envelope_margin:.3f}, RMS {best.rms_ratio:.3f} of continuous, speed "
            f"{best.speed_ratio:.3f} of maximum)"
        )
    return "\n".join(lines)
