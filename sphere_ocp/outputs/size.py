"""Files of a motor sizing (``sphere-ocp size``): the motor x gear ratio verdict table.

Writes into the output directory:

* ``size_verdicts.csv``: one row per motor x gear ratio (header ``name [unit]``
  for the numeric columns);
* ``size_verdicts.json``: the same rows with the reasons as lists, the
  motor-side figures of each wheel, the wheel-side requirements, the cheapest
  feasible row and the definitions of the margins;
* ``size_envelopes.png``: the torque-speed points over each motor's envelope.

Of a ``track`` result (closed loop) the CSV gains the columns ``runs_fit``,
``runs_used``, ``runs_needed``, ``envelope_run`` and ``feedforward_feasible`` (the row
judged on the plan alone; empty when the plan is not available), the JSON a
``requirement`` block, and ``size_requirements.csv`` sets the wheel-side requirement at
the percentile beside the plan's, one row per wheel and basis.
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import Any

from sphere_ocp.analysis.requirements import WheelTrajectory
from sphere_ocp.analysis.sizing import SizingResult, Verdict
from sphere_ocp.io import write_json

log = logging.getLogger(__name__)

CSV_NAME = "size_verdicts.csv"
JSON_NAME = "size_verdicts.json"
PNG_NAME = "size_envelopes.png"
REQUIREMENTS_CSV_NAME = "size_requirements.csv"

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
#: The columns a closed-loop sizing adds to the verdict CSV, as in :data:`_CSV_COLUMNS`.
_CLOSED_LOOP_COLUMNS: tuple[tuple[str, str, str | None], ...] = (
    ("runs_fit", "runs_fit", "-"),
    ("runs_used", "runs_used", "-"),
    ("runs_needed", "runs_needed", "-"),
    ("envelope_run", "envelope_run", "-"),
    ("feedforward_feasible", "feedforward_feasible", None),
)
#: The wheel-side figures of ``size_requirements.csv``: (DriveFigures field, name, unit).
_REQUIREMENT_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("peak_abs_torque", "peak_torque", "N m"),
    ("rms_torque", "rms_torque", "N m"),
    ("peak_abs_speed", "peak_speed", "rad/s"),
    ("peak_power", "peak_power", "W"),
    ("positive_work", "positive_work", "J"),
    ("negative_work", "negative_work", "J"),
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
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_verdict_csv(result: SizingResult, path: str | Path) -> Path:
    """The verdict table as CSV, one row per motor x gear ratio."""
    path = Path(path)
    columns = _CSV_COLUMNS
    ff: dict[tuple[str, str, float], bool] | None = None
    if result.closed_loop is not None:
        columns = (*_CSV_COLUMNS, *_CLOSED_LOOP_COLUMNS)
        ff = _feedforward_verdicts(result)
    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow([name if unit is None else f"{name} [{unit}]" for _, name, unit in columns])
        for v in result.verdicts:
            row = v.to_row()
            if ff is not None:
                row["feedforward_feasible"] = ff.get(_key(v))
            writer.writerow([_csv_value(row[key]) for key, _, _ in columns])
    return path


def _key(v: Verdict) -> tuple[str, str, float]:
    return (v.motor.name, v.gearhead.name, v.ratio)


def _feedforward_verdicts(result: SizingResult) -> dict[tuple[str, str, float], bool]:
    """The plan-alone verdict of every row of a closed-loop sizing (empty without a plan)."""
    cl = result.closed_loop
    if cl is None or cl.feedforward is None:
        return {}
    return {_key(v): v.feasible for v in cl.feedforward.verdicts}


def write_requirements_csv(result: SizingResult, path: str | Path) -> Path:
    """A closed-loop sizing's wheel-side requirement: per wheel, a row of the plan's
    figures (``feedforward``, if available) and one at the percentile (``closed_loop``)."""
    cl = result.closed_loop
    if cl is None:
        raise ValueError("not a closed-loop sizing")
    path = Path(path)
    bases = [("closed_loop", result.wheel_figures)]
    if cl.feedforward is not None:
        bases.insert(0, ("feedforward", cl.feedforward.wheel_figures))
    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh)
        figures_head = [f"{name} [{unit}]" for _, name, unit in _REQUIREMENT_COLUMNS]
        writer.writerow(["wheel", "basis", "percentile [-]", "runs [-]", *figures_head])
        for i, wheel in enumerate(result.trajectory.wheels):
            for basis, figures in bases:
                closed = basis == "closed_loop"
                head = [wheel, basis, _csv_value(cl.percentile if closed else None),
                        len(cl.ensemble.runs) if closed else ""]  # fmt: skip
                f = figures[i]
                writer.writerow(
                    head + [_csv_value(getattr(f, k)) for k, _, _ in _REQUIREMENT_COLUMNS]
                )
    return path


def _requirement_block(result: SizingResult) -> dict[str, Any]:
    """The ``requirement`` entry of a closed-loop sizing's JSON."""
    cl = result.closed_loop
    assert cl is not None
    ens, ff = cl.ensemble, cl.feedforward
    return {
        "basis": "closed_loop",
        "percentile": cl.percentile,
        "definition": "nearest rank: of n runs, the k-th smallest with k = ceil(P n / 100); "
        "a row is feasible when at least k runs fit every check",
        "runs_used": list(ens.run_ids),
        "runs_left_out": list(ens.left_out),
        "runs_needed": cl.runs_needed,
        "feedforward": {
            "source": ens.feedforward_note,
            "available": ff is not None,
            "wheel_side": None if ff is None else [f.to_dict() for f in ff.wheel_figures],
            "n_feasible": None if ff is None else len(ff.feasible),
            "cheapest_feasible": None if ff is None or ff.cheapest is None else ff.cheapest.label,
        },
    }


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
    ff = _feedforward_verdicts(result)
    if result.closed_loop is not None:
        for v, row in zip(result.verdicts, rows, strict=True):
            row["feedforward_feasible"] = ff.get(_key(v))
    doc = {
        "source": traj.source if result.closed_loop is None else result.closed_loop.ensemble.source,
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
    if result.closed_loop is not None:
        doc["requirement"] = _requirement_block(result)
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
    if result.closed_loop is not None:
        paths["requirements"] = write_requirements_csv(result, out / REQUIREMENTS_CSV_NAME)
    if figures:
        from sphere_ocp.plots.size import envelope_figure

        paths["png"] = envelope_figure(result, out / PNG_NAME)
    return paths


def format_table(result: SizingResult) -> str:
    """The verdict table as fixed-width text, then the cheapest feasible row. A
    closed-loop sizing first says what it judged and sets its requirement beside the
    plan's; its table gains the runs that fit (of those needed) and the plan's verdict."""
    cl = result.closed_loop
    ff = _feedforward_verdicts(result)
    head = (
        f"{'motor':<18} {'gearhead':<17} {'G':>6} {'ok':>3} {'env.margin':>10} "
        f"{'rms/cont':>8} {'w/w_max':>8} {'price':>6}  "
        + (f"{'runs':>7} {'plan':>4}  " if cl is not None else "")
        + "why"
    )
    lines = [] if cl is None else _closed_loop_lines(result)
    lines += [head, "-" * len(head)]
    for v in result.verdicts:
        runs = ""
        if cl is not None:
            plan = {True: "yes", False: "no"}.get(ff.get(_key(v)), "n/a")  # type: ignore[arg-type]
            runs = f"{f'{v.runs_fit}/{v.runs_needed}':>7} {plan:>4}  "
        lines.append(
            f"{v.motor.name:<18} {v.gearhead.name:<17} {v.ratio:>6g} "
            f"{'yes' if v.feasible else 'no':>3} {v.envelope_margin:>10.3f} "
            f"{v.rms_ratio:>8.3f} {v.speed_ratio:>8.3f} {v.price:>6g}  "
            + runs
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
    if cl is not None and cl.feedforward is not None:
        plan_best = cl.feedforward.cheapest
        lines.append("cheapest feasible on the plan alone: "
                     + ("none" if plan_best is None else plan_best.label))  # fmt: skip
    return "\n".join(lines)


def _closed_loop_lines(result: SizingResult) -> list[str]:
    """What a closed-loop sizing judged, and its wheel-side requirement beside the plan's."""
    cl = result.closed_loop
    assert cl is not None
    ens = cl.ensemble
    p = f"{cl.percentile:g}"
    left = "none diverged"
    if ens.left_out:
        left = (
            f"{len(ens.left_out)} diverged and left out (run {', '.join(map(str, ens.left_out))})"
        )
    lines = [
        f"closed-loop requirement: percentile {p} (nearest rank) of {len(ens.runs)} run(s), "
        f"{left}; a row is feasible when at least {cl.runs_needed} of them fit",
        f"plan (feedforward): {ens.feedforward_note}",
        f"{'wheel':>5} {'peak |tau| [N m]':>19} {'RMS tau [N m]':>19} {'peak |w| [rad/s]':>19}",
        f"{'':>5}" + f" {'plan':>9} {'p' + p:>9}" * 3,
    ]
    plan = None if cl.feedforward is None else cl.feedforward.wheel_figures
    for i, f in enumerate(result.wheel_figures):
        cells = ""
        for name in ("peak_abs_torque", "rms_torque", "peak_abs_speed"):
            ref = "n/a" if plan is None else f"{getattr(plan[i], name):.4g}"
            cells += f" {ref:>9} {getattr(f, name):>9.4g}"
        lines.append(f"{f.wheel:>5}" + cells)
    return [*lines, ""]
