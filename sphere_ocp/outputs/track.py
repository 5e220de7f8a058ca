"""Files of a track result: an ensemble of closed-loop runs written whole.

A track result directory (``sphere-ocp track``, :meth:`TrackResult.save`) holds

* ``runs/run_000.csv`` ...: each run (:meth:`~sphere_ocp.control.loop.RunRecord.to_csv`);
  with a controller that solves online (NMPC) also ``runs/run_000_solves.csv`` ...,
  every solve's wall time and iterations (:func:`~sphere_ocp.schema.track_solves_csv`);
* ``summary.json``: the ensemble's figures (:data:`~sphere_ocp.schema.TRACK_SUMMARY_KEYS`);
* ``scenario.yaml``: the scenario as read, every key given, so that ``--scenario`` with
  it runs the same draws again;
* the figures (:data:`~sphere_ocp.schema.TRACK_FIGURES`; with online solves also
  :data:`~sphere_ocp.schema.TRACK_SOLVES_FIGURE`) and ``report.html``, one
  self-contained page;
* ``run.json`` (:mod:`sphere_ocp.outputs.staging`): ``failed`` when a run diverged.

:class:`TrackResult` is the ensemble seen from Python (``Result.track``): typed figures,
the runs' records, :meth:`~TrackResult.save` and :meth:`~TrackResult.figure`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure

from sphere_ocp import schema
from sphere_ocp.control.base import Plan
from sphere_ocp.control.ensemble import Ensemble
from sphere_ocp.control.loop import RunRecord
from sphere_ocp.control.metrics import PER_WHEEL_FIGURES, SCALAR_FIGURES, ensemble_real_time
from sphere_ocp.control.scenario import Scenario
from sphere_ocp.io import write_csv, write_json
from sphere_ocp.outputs.report import _CSS, _SCRIPT, _esc, _figure, _fmt, _section, _table
from sphere_ocp.outputs.staging import staged_output
from sphere_ocp.plots.figures import save
from sphere_ocp.plots.track import FIGURES, SOLVES_FIGURE, solves_figure
from sphere_ocp.state import WHEEL_RATES, WHEELS

__all__ = [
    "Statistic",
    "TrackResult",
    "scenario_mapping",
    "track_failure",
    "track_summary",
    "write_track_outputs",
]

_FIGURE_CAPTIONS = {
    "paths": "the runs' paths around the plan's, and their deviation from it",
    "torques": "applied torques per wheel: the runs' envelope, the plan's torques, saturation",
    "errors": "position and heading error against time, per run",
}


# ------------------------------------------------------------------ the summary
def scenario_mapping(scenario: Scenario) -> dict[str, Any]:
    """``scenario`` in the scenario file's keys, every one given (angles in rad):
    :func:`~sphere_ocp.control.scenario.scenario_from_mapping` reads it back equal."""
    push = scenario.push
    pushed = None
    if push is not None:
        pushed = {"time": push.time, "duration": push.duration, "force": list(push.force)}
    return {
        "name": scenario.name,
        "parameters": {n: [lo, hi] for n, lo, hi in scenario.parameters},
        "friction": {
            "viscous": list(scenario.viscous),
            "coulomb": list(scenario.coulomb),
            "coulomb_eps": scenario.coulomb_eps,
        },
        "noise": {
            "position": scenario.noise_position,
            "angles": scenario.noise_angles,
            "rates": scenario.noise_rates,
        },
        "delay": scenario.delay,
        "rate_hz": scenario.rate_hz,
        "push": pushed,
        "seed": scenario.seed,
        "divergence": {
            "position": scenario.divergence_position_m,
            "tilt_deg": scenario.divergence_tilt_deg,
        },
    }


def _peak_power(records: list[RunRecord]) -> np.ndarray:
    """The largest ``|tau_j q_{6+j}'|`` over every run at the control samples [W], (3,)."""
    return np.max(
        [np.max(np.abs(r.tau_applied * r.X[:, WHEEL_RATES]), axis=0) for r in records], axis=0
    )


def _statistics(summary: Mapping[str, Any]) -> dict[str, Any]:
    return {k: summary[k] for k in (*SCALAR_FIGURES, *PER_WHEEL_FIGURES)}


def _solves_online(ens: Ensemble) -> bool:
    """Whether the ensemble's controller solved online (its runs carry solve logs)."""
    return any(rec.solves is not None for rec in ens.records)


def _status(ens: Ensemble) -> str:
    bad = ens.diverged_runs
    if not bad:
        return f"complete: none of {ens.runs} run(s) diverged"
    shown = ", ".join(map(str, bad[:10])) + (", ..." if len(bad) > 10 else "")
    return f"{len(bad)} of {ens.runs} run(s) diverged (run {shown})"


def track_summary(ens: Ensemble, plan_result: str | Path | None = None) -> dict[str, Any]:
    """``summary.json`` of a track result: :data:`~sphere_ocp.schema.TRACK_SUMMARY_KEYS`,
    in order (their docstring says what each holds).

    ``plan_result`` is the RESULT directory the plan was read from (None: a plan made in
    Python)."""
    s = ens.summary
    ff = ens.feedforward_peak_tau
    p95 = s["peak_tau_Nm"]["p95"]
    ratio = None
    if p95 is not None:
        ratio = [float(p) / float(f) if f > 0.0 else None for p, f in zip(p95, ff, strict=True)]
    per_run = []
    for rec, m in zip(ens.records, ens.metrics, strict=True):
        csv = f"{schema.TRACK_RUNS_DIR}/{schema.track_run_csv(rec.run)}"
        entry = {**m, "parameter_errors": dict(rec.errors), "wall_s": rec.wall_time_s}
        entry["csv"] = csv
        if rec.solves is not None:
            entry["solves_csv"] = f"{schema.TRACK_RUNS_DIR}/{schema.track_solves_csv(rec.run)}"
        per_run.append(entry)
    plan = ens.plan
    cert = plan.result.certificate
    values = {
        "success": not ens.diverged_runs,
        "status": _status(ens),
        "max_abs_tau_Nm": np.max([m["peak_tau_Nm"] for m in ens.metrics], axis=0).tolist(),
        "max_abs_speed_rad_s": np.max(
            [m["peak_wheel_speed_rad_s"] for m in ens.metrics], axis=0
        ).tolist(),
        "max_abs_power_W": _peak_power(ens.records).tolist(),
        "runs": s["runs"],
        "diverged": s["diverged"],
        "diverged_runs": s["diverged_runs"],
        "error": s["error"],
        "controller": ens.controller,
        "controller_settings": ens.settings,
        "feedforward_peak_tau_Nm": ff.tolist(),
        "peak_tau_p95_Nm": p95,
        "headroom_ratio": ratio,
        "real_time": ensemble_real_time(ens.records),
        "statistics": _statistics(s),
        "per_run": per_run,
        "plan": {
            "result": None if plan_result is None else str(Path(plan_result).resolve()),
            "problem": plan.problem.name,
            "final_time_s": plan.t_end,
            "N": int(plan.result.N),
            "tau_max_Nm": plan.tau_max,
            "certificate_passed": None if cert is None else bool(cert.passed),
        },
        "scenario": scenario_mapping(ens.scenario),
        "scenario_file": ens.scenario.file,
        "workers": ens.workers,
        "scheduler": ens.scheduler,
        "wall_s": ens.wall_s,
    }
    return {k: values[k] for k in schema.TRACK_SUMMARY_KEYS}


def track_failure(ens: Ensemble) -> str | None:
    """Why the result counts as failed (a run diverged: the first one's reason), or None."""
    bad = [r for r in ens.records if r.diverged]
    if not bad:
        return None
    return f"{_status(ens)}; run {bad[0].run}: {bad[0].reason}"


# ------------------------------------------------------------------ the files
def _scenario_text(scenario: Scenario) -> str:
    source = f"read from {scenario.file}" if scenario.file else "built in Python"
    head = (
        f"# The scenario of this track result ({source}), every key given.\n"
        "# sphere-ocp track RESULT --scenario this-file runs the same draws again.\n"
    )
    body = yaml.safe_dump(
        scenario_mapping(scenario), sort_keys=False, default_flow_style=None, width=100
    )
    return head + body


def write_track_outputs(
    ens: Ensemble,
    out_dir: str | Path,
    *,
    plan_result: str | Path | None = None,
    report: bool = True,
    shown_as: str | Path | None = None,
) -> dict[str, Path]:
    """Write every file of a track result into ``out_dir`` (see the module); return
    their paths by kind (``run_000``, ..., ``summary``, ``scenario``, the figure names,
    ``report``).

    ``shown_as``: the directory the page names, when ``out_dir`` is a staging directory
    that moves there (:mod:`sphere_ocp.outputs.staging`)."""
    out = Path(out_dir)
    runs = out / schema.TRACK_RUNS_DIR
    runs.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for rec in ens.records:
        name = schema.track_run_csv(rec.run)
        paths[Path(name).stem] = rec.to_csv(runs / name)
        if rec.solves is not None:
            name = schema.track_solves_csv(rec.run)
            paths[Path(name).stem] = write_csv(runs / name, rec.solves.columns())
    summary = track_summary(ens, plan_result)
    paths["summary"] = write_json(out / schema.SUMMARY_FILE, summary)
    paths["scenario"] = out / schema.TRACK_SCENARIO_FILE
    paths["scenario"].write_text(_scenario_text(ens.scenario), encoding="utf-8")
    for name, file in schema.TRACK_FIGURES.items():
        paths[name] = save(FIGURES[name](ens), out / file, tight=False)  # laid out as drawn
    if _solves_online(ens):
        target = out / schema.TRACK_SOLVES_FIGURE
        paths[SOLVES_FIGURE] = save(solves_figure(ens), target, tight=False)
    if report:
        page = _report_page(ens, summary, paths, Path(shown_as) if shown_as else out)
        paths["report"] = out / schema.REPORT_FILE
        paths["report"].write_text(page, encoding="utf-8")
    return paths


# ------------------------------------------------------------------ the page
def _milli(value: Any) -> Any:
    """``value`` in thousandths (m to mm, s to ms); None stays None."""
    return None if value is None else 1e3 * float(value)


def _stats_table(stats: Mapping[str, Any]) -> str:
    head = "<tr><th>figure</th><th>median</th><th>95th percentile</th><th>largest</th></tr>"
    rows = "".join(
        f"<tr><th>{_esc(k)}</th>"
        + "".join(f"<td>{_esc(_fmt(stats[k][s]))}</td>" for s in ("median", "p95", "max"))
        + "</tr>"
        for k in (*SCALAR_FIGURES, *PER_WHEEL_FIGURES)
    )
    return f'<table id="statistics-table">{head}{rows}</table>'


def _headroom_table(summary: Mapping[str, Any]) -> str:
    stats = summary["statistics"]
    lines = [
        ("plan's feedforward peak |tau| [N m]", summary["feedforward_peak_tau_Nm"]),
        ("runs' peak |tau|, 95th percentile [N m]", summary["peak_tau_p95_Nm"]),
        ("runs' peak |tau|, largest [N m]", stats["peak_tau_Nm"]["max"]),
        ("95th percentile / feedforward", summary["headroom_ratio"]),
        ("runs' RMS tau, 95th percentile [N m]", stats["rms_tau_Nm"]["p95"]),
        ("time at saturation, largest [s]", stats["saturation_time_s"]["max"]),
    ]
    head = "<tr><th></th>" + "".join(f"<th>wheel {j}</th>" for j in WHEELS) + "</tr>"
    rows = "".join(
        f"<tr><th>{_esc(label)}</th>"
        + "".join(f"<td>{_esc(_fmt(v))}</td>" for v in (vals or [None] * 3))
        + "</tr>"
        for label, vals in lines
    )
    return f'<table id="headroom-table">{head}{rows}</table>'


def _real_time_table(rt: Mapping[str, Any]) -> str:
    verdict = "yes" if rt["real_time"] else "no"
    return _table(
        [
            ("solves", rt["solves"]),
            ("period [ms]", _milli(rt["period_s"])),
            ("solve time, median [ms]", _milli(rt["median_s"])),
            ("solve time, 99th percentile [ms]", _milli(rt["p99_s"])),
            ("solve time, largest [ms]", _milli(rt["max_s"])),
            ("real time (99th percentile within the period)", verdict),
            ("iterations, median / largest", f"{rt['iterations_median']} / {rt['iterations_max']}"),
            ("solves that did not converge", rt["not_converged"]),
            ("solves whose result was not used", rt["not_used"]),
        ]
    )


def _runs_table(per_run: list[Mapping[str, Any]]) -> str:
    cols = (
        "run",
        "diverged",
        "max |e_xy| [mm]",
        "RMS e_xy [mm]",
        "final e_xy [mm]",
        "max |e_heading| [rad]",
        "peak |tau| [N m]",
        "saturated [s]",
        "peak tilt [deg]",
        "reason",
    )
    head = "<tr>" + "".join(f"<th>{_esc(c)}</th>" for c in cols) + "</tr>"
    body = ""
    for m in per_run:
        cells = (
            m["run"],
            m["diverged"],
            _milli(m["position_error_max_m"]),
            _milli(m["position_error_rms_m"]),
            _milli(m["final_position_error_m"]),
            m["heading_error_max_rad"],
            m["peak_tau_Nm"],
            m["saturation_time_s"],
            m["peak_tilt_deg"],
            m["reason"] or "",
        )
        cls = ' class="failed"' if m["diverged"] else ""
        body += f"<tr{cls}>" + "".join(f"<td>{_esc(_fmt(c))}</td>" for c in cells) + "</tr>"
    return f'<table id="runs-table">{head}{body}</table>'


def _report_page(
    ens: Ensemble, summary: Mapping[str, Any], paths: Mapping[str, Path], shown: Path
) -> str:
    ok = bool(summary["success"])
    title = f"sphere_ocp track report: {shown.name}"
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    verdict = (
        f'<p>Ensemble: <span class="verdict {"passed" if ok else "failed"}" '
        f'id="track-verdict">{_esc(summary["status"])}</span></p>'
    )
    plan = summary["plan"]
    overview = _table(
        [
            ("plan (RESULT)", plan["result"] or "a plan made in Python"),
            ("problem", plan["problem"]),
            ("plan's horizon [s]", plan["final_time_s"]),
            ("plan certified", plan["certificate_passed"]),
            ("controller", summary["controller"]),
            ("scenario", ens.scenario.name),
            ("scenario file", summary["scenario_file"] or "built in Python"),
            ("runs", summary["runs"]),
            ("diverged", summary["diverged"]),
            ("diverged runs", summary["diverged_runs"] or "none"),
            ("workers", summary["workers"]),
            ("scheduler", summary["scheduler"] or "local"),
            ("wall time [s]", summary["wall_s"]),
        ]
    )
    note = ""
    if summary["error"]:
        note = f'<p class="note" id="statistics-error">{_esc(summary["error"])}</p>'
    stats_body = (
        note + '<p class="note">Over the runs that did not diverge; errors at the '
        "control samples, torques on every piece the plant received.</p>"
        + _stats_table(summary["statistics"])
    )
    settings = _table([(k, v) for k, v in summary["controller_settings"].items()])
    scenario = f"<pre>{_esc(_scenario_text(ens.scenario))}</pre>"
    figures = "".join(
        _figure(paths[name], f"{file}: {_FIGURE_CAPTIONS[name]}")
        for name, file in schema.TRACK_FIGURES.items()
    )
    real_time = ""
    if summary["real_time"] is not None:
        real_time = _real_time_table(summary["real_time"])
        if SOLVES_FIGURE in paths:
            caption = f"{schema.TRACK_SOLVES_FIGURE}: every solve's time against the period"
            real_time += _figure(paths[SOLVES_FIGURE], caption)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_esc(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{_esc(title)}</h1>",
        f"<p>Track result: {_esc(shown)}; written {stamp}.</p>",
        verdict,
        _section("overview", "Overview", overview),
        _section("headroom", "Motor headroom", _headroom_table(summary)),
        *(
            [_section("real-time", "Online solves on this machine", real_time)]
            if summary["real_time"] is not None
            else []
        ),
        _section("statistics", "Statistics over the runs", stats_body),
        _section("figures", "Figures", figures),
        _section("runs", "Runs", _runs_table(summary["per_run"])),
        _section("controller", "Controller", settings),
        _section("scenario", "Scenario", scenario),
        f"<script>{_SCRIPT}</script>",
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"


# ------------------------------------------------------------------ from Python
@dataclass(frozen=True)
class Statistic:
    """A figure over the runs that did not diverge: median, 95th percentile, largest.

    Floats for a figure that is one number, arrays of 3 (wheels 7, 8, 9) for a
    per-wheel one; all None when every run diverged (:attr:`TrackResult.error` says so).
    """

    median: Any
    p95: Any
    max: Any


class TrackResult:
    """An ensemble of closed-loop runs (``Result.track``): its figures, its runs, files.

    Attributes
    ----------
    ensemble : Ensemble
        The runs and what made them.
    plan_result : str or None
        The RESULT directory the plan was read from, if it was.
    """

    def __init__(self, ensemble: Ensemble, plan_result: str | Path | None = None):
        self.ensemble = ensemble
        self.plan_result = None if plan_result is None else str(plan_result)
        self._summary: dict[str, Any] | None = None

    def __repr__(self) -> str:
        e = self.ensemble
        return (
            f"TrackResult({e.plan.problem.name!r}, scenario {e.scenario.name!r}, "
            f"{e.controller}, {e.runs} runs, {self.diverged} diverged)"
        )

    @property
    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json`` (:data:`~sphere_ocp.schema.TRACK_SUMMARY_KEYS`)."""
        if self._summary is None:
            self._summary = track_summary(self.ensemble, self.plan_result)
        return self._summary

    @property
    def plan(self) -> Plan:
        return self.ensemble.plan

    @property
    def scenario(self) -> Scenario:
        return self.ensemble.scenario

    @property
    def controller(self) -> str:
        return self.ensemble.controller

    @property
    def records(self) -> list[RunRecord]:
        """Every run, in run order (time series: true, measured and planned states,
        commanded and applied torques)."""
        return self.ensemble.records

    @property
    def metrics(self) -> list[dict[str, Any]]:
        """Every run's figures (``per_run`` of the summary, without the file names)."""
        return self.ensemble.metrics

    @property
    def runs(self) -> int:
        return self.ensemble.runs

    @property
    def diverged(self) -> int:
        """How many runs diverged."""
        return len(self.ensemble.diverged_runs)

    @property
    def diverged_runs(self) -> list[int]:
        return self.ensemble.diverged_runs

    @property
    def success(self) -> bool:
        """No run diverged."""
        return not self.ensemble.diverged_runs

    @property
    def error(self) -> str | None:
        """Why there are no statistics (every run diverged), else None."""
        return self.ensemble.summary["error"]

    def statistic(self, figure: str) -> Statistic:
        """A run figure (``position_error_max_m``, ``peak_tau_Nm``, ...) over the runs."""
        entry = self.ensemble.summary.get(figure)
        if figure not in (*SCALAR_FIGURES, *PER_WHEEL_FIGURES) or entry is None:
            allowed = ", ".join((*SCALAR_FIGURES, *PER_WHEEL_FIGURES))
            raise KeyError(f"unknown figure {figure!r}; allowed: {allowed}")
        wheels = figure in PER_WHEEL_FIGURES

        def value(v: Any) -> Any:
            if v is None:
                return None
            return np.asarray(v, dtype=float) if wheels else float(v)

        return Statistic(value(entry["median"]), value(entry["p95"]), value(entry["max"]))

    @property
    def position_error_max(self) -> Statistic:
        """Each run's largest distance from the plan's shell centre, over the runs [m]."""
        return self.statistic("position_error_max_m")

    @property
    def peak_tau(self) -> Statistic:
        """Each run's peak |tau_j| per wheel, over the runs [N m]."""
        return self.statistic("peak_tau_Nm")

    @property
    def feedforward_peak_tau(self) -> np.ndarray:
        """The plan's largest |tau_j| per wheel [N m], (3,)."""
        return self.ensemble.feedforward_peak_tau

    @property
    def peak_tau_p95(self) -> np.ndarray | None:
        """The 95th percentile of the runs' peak |tau_j| per wheel [N m], (3,); None when
        every run diverged."""
        return self.peak_tau.p95

    @property
    def headroom_ratio(self) -> np.ndarray | None:
        """:attr:`peak_tau_p95` over :attr:`feedforward_peak_tau` (NaN for a wheel the
        plan does not drive); None when every run diverged."""
        p95 = self.peak_tau_p95
        if p95 is None:
            return None
        ff = self.feedforward_peak_tau
        return np.divide(p95, ff, out=np.full(3, math.nan), where=ff > 0.0)

    def figure(self, name: str) -> Figure:
        """A figure by name (``paths``, ``torques``, ``errors``;
        :data:`~sphere_ocp.schema.TRACK_FIGURES`; and ``solves`` for a controller that
        solves online), a new matplotlib Figure."""
        allowed = [*FIGURES, *([SOLVES_FIGURE] if _solves_online(self.ensemble) else [])]
        if name not in allowed:
            raise KeyError(f"unknown figure {name!r}; allowed: {', '.join(allowed)}")
        if name == SOLVES_FIGURE:
            return solves_figure(self.ensemble)
        return FIGURES[name](self.ensemble)

    def save(
        self, out_dir: str | Path, *, force: bool = False, report: bool = True
    ) -> dict[str, Path]:
        """Write the result to ``out_dir`` as ``sphere-ocp track`` does: checked first,
        written whole (:func:`~sphere_ocp.outputs.staging.staged_output`), ``run.json``
        marking it failed when a run diverged. Returns the files by kind."""
        with staged_output(out_dir, "track", key="out_dir", force=force) as stage:
            paths = write_track_outputs(
                self.ensemble,
                stage.path,
                plan_result=self.plan_result,
                report=report,
                shown_as=stage.target,
            )
            stage.error = track_failure(self.ensemble)
        target = Path(out_dir)
        return {k: target / p.relative_to(stage.path) for k, p in paths.items()}
