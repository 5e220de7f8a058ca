"""Closed loop: four plans tracked by TVLQR on a plant that is not the model, against
the plans' torques alone (open loop) on the same draws, and a push mid S-curve.

Plans, each solved once from the planner's defaults
(:func:`sphere_ocp.ocp.solving.solver.solve`, certificate on), on the paper's robot:

* ``s_curve``: ``problems/s_curve_tracking.yaml``;
* ``circle``: ``problems/suite/circle_r1_v025.yaml`` by default (``--circle``), a 1 m
  circle at 0.25 m/s. Its plan follows the reference to 0.2 mm RMS and peaks at about
  0.42 N m of the 1 N m bound, so feedback has room. The tighter circles do not leave
  it: the plans of ``circle_r025_v06`` and ``circle_r04_v06`` ride the torque bound
  (1.0 N m) through the turn, so any correction saturates and the closed loop would
  measure the bound rather than the controller;
* ``lane_change``: ``problems/suite/lane_change.yaml``;
* ``figure_eight``: ``problems/suite/figure_eight.yaml``.

The ensemble (``--scenario``, default ``problems/scenarios/bench.yaml``, the scenario
of the closed-loop targets): every mass, inertia and L1 drawn within +-10 %, viscous wheel
friction 0.002 N m s/rad, sensor noise of 1 mm, 0.5 deg and 1 % of each rate's largest
magnitude along the plan, one sample of delay at 100 Hz. ``--runs`` runs per plan
(run indices 0 .. runs-1) with :class:`~sphere_ocp.control.tvlqr.TVLQR` (its default
weights) and, as the baseline, with :class:`~sphere_ocp.control.open_loop.OpenLoop`
on the same draws: a run's draws come from (seed, run index) alone, so both
controllers meet the same plants and the same noise whatever ``--workers``. A run
diverges when its position error passes 0.5 m, its tilt passes 60 deg or the plant
fails (:func:`~sphere_ocp.control.loop.run_closed_loop` stops it and says why).

Per plan and controller it prints: runs and diverged runs; the largest position error
of a run, its final error and its largest heading error (median / 95th percentile /
largest over the runs); the 95th percentile over the runs of a run's peak applied
torque (the largest of its three wheels) against the plan's feedforward peak (the
headroom ratio), and the commanded one before saturation; the RMS torque (the largest
wheel's); the time at saturation (the largest wheel's). Statistics are over all runs:
a diverged run counts with the figures it reached when it stopped (its largest error
is then at least the threshold). Then the ratio TVLQR / open loop of the largest
error, of the ensembles' largest and run by run on the same draw, and the targets
(no TVLQR run diverges, its largest error at most 2 cm and at most a third
of the open loop's).

The push test (on the S-curve, ``--push-scenario``, default
``problems/scenarios/push.yaml``: 5 N along +y for 0.1 s at t = 5 s): TVLQR on a
perfect plant with the push and nothing else (run 0: the target), the open loop on it
as the baseline, and TVLQR on the bench scenario with the same push added, over
``--push-runs`` runs. For each: the peak error from the push on, the time from the
push's start until the error first gets back under 1 cm after that peak, and the time
after which it stays under 1 cm up to the plan's end (the target: at most 3 s), and
the error 3 s after the push.

Run (``OPENBLAS_NUM_THREADS`` is set to 1 here, before numpy is imported, and the
workers inherit it)::

    python benchmarks/bench_track.py --runs 5
    python benchmarks/bench_track.py --runs 100 --workers 1 --json track.json
    python benchmarks/bench_track.py --runs 20 --maneuvers s_curve circle --no-push

``--workers W`` runs W closed-loop runs at a time in a process pool (spawn). It prints
figures and never fails on them.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # before numpy: repeatable figures

import argparse
import json
import logging
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp.control import (
    TVLQR,
    OpenLoop,
    Plan,
    Scenario,
    ensemble_summary,
    load_scenario,
    run_closed_loop,
    run_metrics,
)
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.sampling import tracking_errors
from sphere_ocp.ocp.solving.solver import solve

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
SUITE = PROBLEMS / "suite"
SCENARIOS = PROBLEMS / "scenarios"
CIRCLES = ("circle_r1_v025", "circle_r05_v04", "circle_r04_v06", "circle_r025_v06")
DEFAULT_CIRCLE = "circle_r1_v025"
MANEUVERS = ("s_curve", "circle", "lane_change", "figure_eight")
CONTROLLERS = ("tvlqr", "open")

#: The closed-loop targets.
TARGET_MAX_ERROR_M = 0.02
TARGET_RATIO = 1.0 / 3.0
PUSH_BAND_M = 0.01
PUSH_RECOVERY_S = 3.0

#: The certificate's figures a plan prints.
CERTIFICATE_SHOWN = (
    "max_dev_xy_m",
    "max_dense_dev_xy_m",
    "max_dev_platform_rad",
    "max_dense_dev_platform_rad",
    "max_dev_shell_rad",
    "quat_norm_error",
)


def _rel(path: Path) -> str:
    """``path`` relative to the repository where it is inside it."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def problem_file(name: str, circle: str) -> Path:
    """The problem file of maneuver ``name``."""
    if name == "s_curve":
        return PROBLEMS / "s_curve_tracking.yaml"
    if name == "circle":
        return SUITE / f"{circle}.yaml"
    return SUITE / f"{name}.yaml"


# ------------------------------------------------------------------ the plans
def solve_plan(name: str, path: Path) -> tuple[Plan, dict[str, Any]]:
    """Solve ``path`` from the defaults; the plan and what to print about it."""
    t0 = time.perf_counter()
    problem = load_problem(path)
    result = solve(problem, verbose=False)
    wall = time.perf_counter() - t0
    plan = Plan(problem, result)
    U = result.U
    dt = np.diff(result.t)
    ff_rms = np.sqrt(np.sum(dt[:, None] * U**2, axis=0) / float(np.sum(dt)))
    cert = result.certificate
    rms, largest = tracking_errors(result, problem)
    info: dict[str, Any] = {
        "name": name,
        "file": _rel(path),
        "status": result.status,
        "success": bool(result.success),
        "iterations": int(result.iterations),
        "t_solve_s": float(result.t_solve_s),
        "wall_s": wall,
        "N": int(result.N),
        "refined": bool(result.mesh_refinement),
        "duration_s": plan.t_end - plan.t0,
        "tau_max_Nm": plan.tau_max,
        "ff_peak_Nm": [float(v) for v in np.max(np.abs(U), axis=0)],
        "ff_rms_Nm": [float(v) for v in ff_rms],
        "reference_rms_m": rms,
        "reference_max_m": largest,
        "certified": None if cert is None else bool(cert.passed),
        "certificate_failed": [] if cert is None else list(cert.failed),
        "certificate": {} if cert is None else {k: cert.figure(k) for k in CERTIFICATE_SHOWN},
    }
    return plan, info


def plan_line(info: dict[str, Any]) -> str:
    """What a solved plan prints: the solve, the feedforward and the certificate."""
    c = info["certificate"]

    def f(key: str) -> str:
        v = c.get(key)
        return "n/a" if v is None else f"{v:.1e}"

    cert = "n/a" if info["certified"] is None else ("yes" if info["certified"] else "NO")
    if info["certificate_failed"]:
        cert += f" (failed: {', '.join(info['certificate_failed'])})"
    ref = (
        ""
        if info["reference_rms_m"] is None
        else (f", reference RMS {info['reference_rms_m'] * 1e3:.2f} mm")
    )
    return (
        f"plan {info['name']} ({info['file']}): {info['status']}, {info['iterations']} it, "
        f"solve {info['t_solve_s']:.1f} s (wall {info['wall_s']:.1f} s), N {info['N']}"
        f"{' (refined)' if info['refined'] else ''}, T {info['duration_s']:.1f} s{ref}\n"
        f"  feedforward peak {max(info['ff_peak_Nm']):.3f} N m (wheels "
        f"{', '.join(f'{v:.3f}' for v in info['ff_peak_Nm'])}; tau_max "
        f"{info['tau_max_Nm']:g}), RMS {max(info['ff_rms_Nm']):.3f} N m\n"
        f"  certificate {cert}: dev xy {f('max_dev_xy_m')} m (dense {f('max_dense_dev_xy_m')}),"
        f" platform {f('max_dev_platform_rad')} rad (dense "
        f"{f('max_dense_dev_platform_rad')}), shell {f('max_dev_shell_rad')} rad, "
        f"|quat| - 1 {f('quat_norm_error')}"
    )


# ------------------------------------------------------------------ the runs
# Per process: the plans and scenarios of the jobs, and the controllers built from them.
_PLANS: dict[str, Plan] = {}
_SCENARIOS: dict[str, Scenario] = {}
_CONTROLLERS: dict[tuple[str, str, float], Any] = {}


def _init(plans: dict[str, Plan], scenarios: dict[str, Scenario]) -> None:
    logging.basicConfig(level=logging.WARNING)
    _PLANS.clear()
    _PLANS.update(plans)
    _SCENARIOS.clear()
    _SCENARIOS.update(scenarios)
    _CONTROLLERS.clear()


def _controller(maneuver: str, kind: str, rate_hz: float) -> Any:
    key = (maneuver, kind, rate_hz)
    if key not in _CONTROLLERS:
        plan = _PLANS[maneuver]
        _CONTROLLERS[key] = TVLQR(plan, rate_hz=rate_hz) if kind == "tvlqr" else OpenLoop(plan)
    return _CONTROLLERS[key]


def push_figures(t: np.ndarray, e: np.ndarray, push_time: float) -> dict[str, Any]:
    """How a run recovers from a push at ``push_time`` (errors ``e`` at times ``t``).

    ``peak_m`` and ``t_peak_s``: the largest error from the push on and when, from the
    push's start; ``t_under_s``: from the push's start until the error is first back
    under 1 cm after that peak (0 if the peak stays under it); ``t_settled_s``: from the
    push's start until the error stays under 1 cm to the run's end (0 if it never
    leaves the band, None if it is not back by the end); ``e_3s_m``: the error 3 s after
    the push's start (None past the run's end).
    """
    after = t >= push_time - 1e-9
    ta, ea = t[after], e[after]
    if ta.size == 0:
        return {
            "peak_m": None,
            "t_peak_s": None,
            "t_under_s": None,
            "t_settled_s": None,
            "e_3s_m": None,
        }
    k = int(np.argmax(ea))
    if ea[k] < PUSH_BAND_M:
        t_under: float | None = 0.0
    else:
        below = np.nonzero(ea[k:] < PUSH_BAND_M)[0]
        t_under = None if below.size == 0 else float(ta[k + below[0]] - push_time)
    outside = np.nonzero(ea >= PUSH_BAND_M)[0]
    if outside.size == 0:
        t_settled: float | None = 0.0
    elif outside[-1] == ea.size - 1:
        t_settled = None
    else:
        t_settled = float(ta[outside[-1] + 1] - push_time)
    t3 = push_time + PUSH_RECOVERY_S
    e3 = float(np.interp(t3, ta, ea)) if ta[-1] >= t3 - 1e-9 else None
    return {
        "peak_m": float(ea[k]),
        "t_peak_s": float(ta[k] - push_time),
        "t_under_s": t_under,
        "t_settled_s": t_settled,
        "e_3s_m": e3,
    }


def _task(job: tuple[str, str, str, int]) -> dict[str, Any]:
    """One closed-loop run: ``(maneuver, controller, scenario key, run)``."""
    maneuver, kind, skey, run = job
    out: dict[str, Any] = {"maneuver": maneuver, "controller": kind, "scenario": skey, "run": run}
    t0 = time.perf_counter()
    try:
        plan = _PLANS[maneuver]
        scenario = _SCENARIOS[skey]
        ctrl = _controller(maneuver, kind, scenario.rate_hz)
        rec = run_closed_loop(plan, ctrl, scenario, run)
        m = run_metrics(rec, plan)
        m["peak_tau_commanded_Nm"] = [float(v) for v in np.max(np.abs(rec.tau_commanded), axis=0)]
        m["errors"] = dict(rec.errors)
        if scenario.push is not None:
            m["push"] = push_figures(rec.t, rec.position_error, scenario.push.time)
        out.update(m)
    except Exception as exc:  # reported as a diverged run, with why
        out.update({"diverged": True, "reason": f"error: {type(exc).__name__}: {exc}"})
    out["wall_s"] = time.perf_counter() - t0
    return out


def run_jobs(
    jobs: list[tuple[str, str, str, int]],
    plans: dict[str, Plan],
    scenarios: dict[str, Scenario],
    workers: int,
) -> list[dict[str, Any]]:
    """Every job's row, in the jobs' order; progress and diverged runs printed."""
    rows: dict[int, dict[str, Any]] = {}
    start = time.perf_counter()
    step = max(1, len(jobs) // 20)

    def done(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        if row.get("diverged"):
            print(
                f"  diverged: {row['maneuver']} {row['controller']} {row['scenario']} "
                f"run {row['run']}: {row['reason']}",
                flush=True,
            )
        if len(rows) % step == 0 or len(rows) == len(jobs):
            print(f"  [{len(rows)}/{len(jobs)}] {time.perf_counter() - start:.0f} s", flush=True)

    if workers <= 1:
        _init(plans, scenarios)
        for i, job in enumerate(jobs):
            done(i, _task(job))
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init, initargs=(plans, scenarios)
        ) as pool:
            futures = {pool.submit(_task, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return [rows[i] for i in range(len(jobs))]


# ------------------------------------------------------------------ figures
def _values(rows: list[dict[str, Any]], key: str, reduce=None) -> np.ndarray:
    """``key`` of each row that has it (``reduce``: of a per-wheel list, e.g. max)."""
    out = []
    for r in rows:
        v = r.get(key)
        if v is None:
            continue
        out.append(float(reduce(v)) if reduce is not None else float(v))
    return np.array(out)


def _stats(v: np.ndarray) -> dict[str, float | None]:
    if v.size == 0:
        return {"median": None, "p95": None, "max": None}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(np.max(v)),
    }


def group_figures(rows: list[dict[str, Any]], plan_info: dict[str, Any]) -> dict[str, Any]:
    """The figures of one plan and controller over its runs (see the module)."""
    ff_peak = max(plan_info["ff_peak_Nm"])
    peak = _values(rows, "peak_tau_Nm", max)
    sat = _values(rows, "saturation_time_s", max)
    out = {
        "runs": len(rows),
        "diverged": sum(bool(r.get("diverged")) for r in rows),
        "diverged_runs": [r["run"] for r in rows if r.get("diverged")],
        "reasons": {str(r["run"]): r["reason"] for r in rows if r.get("diverged")},
        "position_error_max_m": _stats(_values(rows, "position_error_max_m")),
        "position_error_rms_m": _stats(_values(rows, "position_error_rms_m")),
        "final_position_error_m": _stats(_values(rows, "final_position_error_m")),
        "heading_error_max_deg": _stats(np.degrees(_values(rows, "heading_error_max_rad"))),
        "peak_tilt_deg": _stats(_values(rows, "peak_tilt_deg")),
        "peak_tau_Nm": _stats(peak),
        "peak_tau_commanded_Nm": _stats(_values(rows, "peak_tau_commanded_Nm", max)),
        "rms_tau_Nm": _stats(_values(rows, "rms_tau_Nm", max)),
        "saturation_time_s": _stats(sat),
        "runs_saturating": int(np.sum(sat > 0.0)),
        "ff_peak_Nm": ff_peak,
        "headroom_p95": None if peak.size == 0 else float(np.percentile(peak, 95)) / ff_peak,
        "wall_s_per_run": _stats(_values(rows, "wall_s")),
        # the library's summary: statistics over the runs that did not diverge
        "summary": ensemble_summary([r for r in rows if "position_error_max_m" in r]),
    }
    return out


def comparison(
    tv: list[dict[str, Any]], ol: list[dict[str, Any]], g_tv: dict, g_ol: dict
) -> dict[str, Any]:
    """TVLQR against the open loop on the same draws, and the targets."""
    by_run = {r["run"]: r.get("position_error_max_m") for r in ol}
    per_run = [
        r["position_error_max_m"] / by_run[r["run"]]
        for r in tv
        if r.get("position_error_max_m") is not None and by_run.get(r["run"]) not in (None, 0.0)
    ]
    tv_max = g_tv["position_error_max_m"]["max"]
    ol_max = g_ol["position_error_max_m"]["max"]
    ratio = None if tv_max is None or not ol_max else tv_max / ol_max
    targets = {
        "no_divergence": g_tv["diverged"] == 0,
        "max_error_2cm": tv_max is not None and tv_max <= TARGET_MAX_ERROR_M,
        "third_of_open": ratio is not None and ratio <= TARGET_RATIO,
    }
    targets["all"] = all(targets.values())
    return {"ratio_of_max": ratio, "per_run_ratio": _stats(np.array(per_run)), "targets": targets}


# ------------------------------------------------------------------ printing
def _mm(s: dict[str, float | None], scale: float = 1e3, spec: str = ".2f") -> str:
    return " / ".join(
        "n/a" if s[k] is None else format(s[k] * scale, spec) for k in ("median", "p95", "max")
    )


def _mm1(v: float | None) -> float | None:
    """A length in mm (None stays None)."""
    return None if v is None else v * 1e3


def _v(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def group_block(name: str, kind: str, g: dict[str, Any]) -> list[str]:
    """The lines of one plan and controller."""
    p = g["peak_tau_Nm"]
    return [
        f"  {kind:6s} runs {g['runs']}, diverged {g['diverged']}"
        f"{' ' + str(g['diverged_runs']) if g['diverged'] else ''}",
        f"         largest position error median / p95 / max [mm]: "
        f"{_mm(g['position_error_max_m'])}; RMS {_mm(g['position_error_rms_m'])}",
        f"         final position error [mm]: {_mm(g['final_position_error_m'])}; largest "
        f"heading error [deg]: {_mm(g['heading_error_max_deg'], 1.0)}; peak tilt [deg]: "
        f"{_mm(g['peak_tilt_deg'], 1.0, '.1f')}",
        f"         peak torque [N m]: {_mm(p, 1.0, '.3f')} (p95 {_v(p['p95'], '.3f')} = "
        f"{_v(g['headroom_p95'], '.2f')} x feedforward {g['ff_peak_Nm']:.3f}); commanded "
        f"{_mm(g['peak_tau_commanded_Nm'], 1.0, '.3f')}",
        f"         RMS torque [N m]: {_mm(g['rms_tau_Nm'], 1.0, '.3f')}; time at saturation "
        f"[s]: {_mm(g['saturation_time_s'], 1.0, '.2f')} ({g['runs_saturating']} runs "
        f"saturating); wall per run {_mm(g['wall_s_per_run'], 1.0, '.1f')} s",
    ]


def _pf(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def markdown_table(groups: dict[str, dict[str, dict]], infos: dict[str, dict]) -> list[str]:
    """One row per plan and controller."""
    lines = [
        "| maneuver | controller | runs | diverged | largest error median / p95 / max [mm] "
        "| final error median / p95 / max [mm] | heading error max: median / p95 / max [deg] "
        "| peak torque p95 [N m] (x feedforward peak) | commanded peak p95 [N m] "
        "| RMS torque median / p95 [N m] "
        "| time at saturation max [s] (runs) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, by_ctrl in groups.items():
        for kind, g in by_ctrl.items():
            rms = g["rms_tau_Nm"]
            sat = g["saturation_time_s"]
            lines.append(
                f"| {name} (ff peak {max(infos[name]['ff_peak_Nm']):.3f}) "
                f"| {kind} | {g['runs']} | {g['diverged']} | {_mm(g['position_error_max_m'])} "
                f"| {_mm(g['final_position_error_m'])} "
                f"| {_mm(g['heading_error_max_deg'], 1.0)} "
                f"| {_v(g['peak_tau_Nm']['p95'], '.3f')} ({_v(g['headroom_p95'], '.2f')}x) "
                f"| {_v(g['peak_tau_commanded_Nm']['p95'], '.3f')} "
                f"| {_v(rms['median'], '.3f')} / {_v(rms['p95'], '.3f')} "
                f"| {_v(sat['max'], '.2f')} ({g['runs_saturating']}) |"
            )
    return lines


def targets_table(comps: dict[str, dict], groups: dict[str, dict[str, dict]]) -> list[str]:
    lines = [
        "| maneuver | TVLQR diverged | TVLQR max [mm] | open loop max [mm] | ratio of max "
        "(per run: median / max) | no divergence | max <= 20 mm | ratio <= 1/3 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, c in comps.items():
        tv, ol = groups[name]["tvlqr"], groups[name]["open"]
        t, pr = c["targets"], c["per_run_ratio"]
        tv_max, ol_max = tv["position_error_max_m"]["max"], ol["position_error_max_m"]["max"]
        lines.append(
            f"| {name} | {tv['diverged']} / {tv['runs']} "
            f"| {_v(None if tv_max is None else tv_max * 1e3, '.2f')} "
            f"| {_v(None if ol_max is None else ol_max * 1e3, '.1f')} "
            f"| {_v(c['ratio_of_max'], '.4f')} ({_v(pr['median'], '.4f')} / "
            f"{_v(pr['max'], '.4f')}) | {_pf(t['no_divergence'])} | {_pf(t['max_error_2cm'])} "
            f"| {_pf(t['third_of_open'])} |"
        )
    return lines


def push_summary(
    rows: list[dict[str, Any]], without: list[dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The push figures of runs, and whether each recovered within 3 s; ``without``:
    the same runs (draws) without the push, for their largest error."""
    figs = [r.get("push") or {} for r in rows]
    ok = [
        not r.get("diverged")
        and f.get("t_settled_s") is not None
        and f["t_settled_s"] <= PUSH_RECOVERY_S
        for r, f in zip(rows, figs, strict=True)
    ]

    def figure(key: str) -> dict[str, float | None]:
        return _stats(np.array([f[key] for f in figs if f.get(key) is not None]))

    runs = {r["run"] for r in rows}
    base = [r for r in without or [] if r["run"] in runs]
    return {
        "runs": len(rows),
        "diverged": sum(bool(r.get("diverged")) for r in rows),
        "recovered": int(sum(ok)),
        "peak_m": figure("peak_m"),
        "t_peak_s": figure("t_peak_s"),
        "t_under_s": figure("t_under_s"),
        "t_settled_s": figure("t_settled_s"),
        "e_3s_m": figure("e_3s_m"),
        "not_back": sum(f.get("t_settled_s") is None for f in figs),
        "position_error_max_m": _stats(_values(rows, "position_error_max_m")),
        "without_push_position_error_max_m": _stats(_values(base, "position_error_max_m")),
        "peak_tau_Nm": _stats(_values(rows, "peak_tau_Nm", max)),
        "saturation_time_s": _stats(_values(rows, "saturation_time_s", max)),
        "pass": bool(rows) and all(ok),
    }


def push_table(pushes: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "| push test (S-curve) | runs | peak error from the push, median / max [mm] "
        "| time to < 1 cm after the peak, max [s] | stays < 1 cm from, max [s] "
        "| error 3 s after the push, max [mm] | same draws without the push: largest "
        "error, max [mm] | peak torque max [N m] | recovered within 3 s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, s in pushes.items():
        settled = _v(s["t_settled_s"]["max"], ".2f")
        if s["not_back"]:
            settled += f" ({s['not_back']} not back by the end)"
        pk, e3 = s["peak_m"], s["e_3s_m"]["max"]
        wo = s["without_push_position_error_max_m"]["max"]
        lines.append(
            f"| {label} | {s['runs']} | {_v(_mm1(pk['median']), '.2f')} / "
            f"{_v(_mm1(pk['max']), '.2f')} | {_v(s['t_under_s']['max'], '.2f')} "
            f"| {settled} | {_v(_mm1(e3), '.2f')} | {_v(_mm1(wo), '.2f')} "
            f"| {_v(s['peak_tau_Nm']['max'], '.3f')} "
            f"| {s['recovered']} / {s['runs']} ({_pf(s['pass'])}) |"
        )
    return lines


# ------------------------------------------------------------------ main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="runs per plan and controller")
    ap.add_argument("--workers", type=int, default=1, help="runs at a time (default 1)")
    ap.add_argument(
        "--maneuvers",
        nargs="+",
        choices=MANEUVERS,
        default=list(MANEUVERS),
        help="a subset of the plans (default all)",
    )
    ap.add_argument(
        "--circle",
        choices=CIRCLES,
        default=DEFAULT_CIRCLE,
        help=f"the suite's circle to track (default {DEFAULT_CIRCLE})",
    )
    ap.add_argument("--scenario", type=Path, default=SCENARIOS / "bench.yaml")
    ap.add_argument("--push-scenario", type=Path, default=SCENARIOS / "push.yaml")
    ap.add_argument(
        "--push-runs",
        type=int,
        default=20,
        help="runs of the bench scenario with the push added (default 20, at most --runs)",
    )
    ap.add_argument("--no-push", action="store_true", help="leave out the push test")
    ap.add_argument("--seed", type=int, default=None, help="replace the scenario's seed")
    ap.add_argument("--json", metavar="PATH", help="write the table and every run's figures")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    start = time.perf_counter()

    bench = load_scenario(args.scenario)
    if args.seed is not None:
        bench = bench.with_changes(seed=args.seed)
    scenarios = {"bench": bench}
    do_push = not args.no_push and "s_curve" in args.maneuvers
    push_runs = min(args.push_runs, args.runs)
    if do_push:
        push = load_scenario(args.push_scenario)
        if push.push is None:
            ap.error(f"{args.push_scenario} has no push")
        scenarios["push"] = push
        scenarios["bench+push"] = bench.with_changes(name=f"{bench.name}+push", push=push.push)
    command = " ".join(["python", "benchmarks/bench_track.py", *(argv or sys.argv[1:])])
    print(f"bench_track: {command}")
    print(
        f"scenario {_rel(args.scenario)} ({bench.name}): seed {bench.seed}, parameters "
        f"{[(n, lo, hi) for n, lo, hi in bench.parameters]}, viscous {bench.viscous[0]:g} "
        f"N m s/rad, coulomb {bench.coulomb[0]:g} N m, noise {bench.noise_position:g} m / "
        f"{math.degrees(bench.noise_angles):g} deg / {bench.noise_rates:g} of each rate's "
        f"largest, delay {bench.delay} at {bench.rate_hz:g} Hz, divergence "
        f"{bench.divergence_position_m:g} m / {bench.divergence_tilt_deg:g} deg"
    )
    print(
        f"runs {args.runs} per plan and controller (indices 0..{args.runs - 1}), workers "
        f"{args.workers}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )

    plans: dict[str, Plan] = {}
    infos: dict[str, dict[str, Any]] = {}
    for name in args.maneuvers:
        plans[name], infos[name] = solve_plan(name, problem_file(name, args.circle))
        print(plan_line(infos[name]), flush=True)
    t_plans = time.perf_counter() - start

    jobs = [
        (name, kind, "bench", run)
        for name in args.maneuvers
        for kind in CONTROLLERS
        for run in range(args.runs)
    ]
    if do_push:
        jobs += [("s_curve", "tvlqr", "push", 0), ("s_curve", "open", "push", 0)]
        jobs += [("s_curve", "tvlqr", "bench+push", run) for run in range(push_runs)]
    print(f"{len(jobs)} closed-loop runs", flush=True)
    rows = run_jobs(jobs, plans, scenarios, args.workers)
    t_runs = time.perf_counter() - start - t_plans

    groups: dict[str, dict[str, dict]] = {}
    comps: dict[str, dict] = {}
    for name in args.maneuvers:
        by_ctrl = {
            kind: [
                r
                for r in rows
                if r["maneuver"] == name and r["controller"] == kind and r["scenario"] == "bench"
            ]
            for kind in CONTROLLERS
        }
        groups[name] = {kind: group_figures(by_ctrl[kind], infos[name]) for kind in CONTROLLERS}
        comps[name] = comparison(
            by_ctrl["tvlqr"], by_ctrl["open"], groups[name]["tvlqr"], groups[name]["open"]
        )
    pushes: dict[str, dict[str, Any]] = {}
    if do_push:
        for label, skey, kind in (
            ("TVLQR, push alone", "push", "tvlqr"),
            ("open loop, push alone", "push", "open"),
            ("TVLQR, bench scenario + push", "bench+push", "tvlqr"),
        ):
            sel = [r for r in rows if r["scenario"] == skey and r["controller"] == kind]
            same = (
                [
                    r
                    for r in rows
                    if r["scenario"] == "bench"
                    and r["maneuver"] == "s_curve"
                    and r["controller"] == "tvlqr"
                ]
                if skey == "bench+push"
                else None
            )
            pushes[label] = push_summary(sel, same)

    print(
        f"\n== {len(rows)} runs in {t_runs:.0f} s (plans {t_plans:.0f} s); statistics over "
        "all runs, a diverged run with the figures it reached when it stopped"
    )
    for name in args.maneuvers:
        info = infos[name]
        print(
            f"{name} ({info['file']}, T {info['duration_s']:.1f} s, feedforward peak "
            f"{max(info['ff_peak_Nm']):.3f} N m, tau_max {info['tau_max_Nm']:g} N m)"
        )
        for kind in CONTROLLERS:
            for line in group_block(name, kind, groups[name][kind]):
                print(line)
            for run, why in list(groups[name][kind]["reasons"].items())[:5]:
                print(f"         run {run}: {why}")
        c = comps[name]
        t = c["targets"]
        print(
            f"  TVLQR / open loop, largest error: {_v(c['ratio_of_max'], '.4f')} of the "
            f"ensembles' largest (per run: {_mm(c['per_run_ratio'], 1.0, '.4f')}); targets: "
            f"no divergence {_pf(t['no_divergence'])}, max <= 2 cm "
            f"{_pf(t['max_error_2cm'])}, <= 1/3 of open loop {_pf(t['third_of_open'])}"
        )
    print("\nTable (markdown):")
    for line in markdown_table(groups, infos):
        print(line)
    print("\nTargets (TVLQR):")
    for line in targets_table(comps, groups):
        print(line)
    if do_push:
        sc = scenarios["push"]
        assert sc.push is not None
        print(
            f"\nPush test ({_rel(args.push_scenario)}: {sc.push.force} N for "
            f"{sc.push.duration:g} s "
            f"at t = {sc.push.time:g} s; target: under 1 cm within {PUSH_RECOVERY_S:g} s, "
            f"to the plan's end; bench + push on runs 0..{push_runs - 1}):"
        )
        for line in push_table(pushes):
            print(line)
    all_pass = all(c["targets"]["all"] for c in comps.values())
    if do_push:
        all_pass = all_pass and pushes["TVLQR, push alone"]["pass"]
    print(f"\nall targets: {_pf(all_pass)}; wall time {time.perf_counter() - start:.0f} s")

    if args.json:
        out = {
            "command": command,
            "scenario": _rel(args.scenario),
            "seed": bench.seed,
            "runs": args.runs,
            "workers": args.workers,
            "wall_s": time.perf_counter() - start,
            "plans": infos,
            "groups": groups,
            "comparison": comps,
            "push": pushes,
            "rows": rows,
        }
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"table written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
