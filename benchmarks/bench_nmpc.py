"""Closed loop with NMPC: the four plans of ``bench_track.py`` tracked by the receding
horizon planner on the same plants, against TVLQR and the open loop on the same draws,
and whether its solves keep to their period on this machine.

The plans, the scenario (``--scenario``, default ``problems/scenarios/bench.yaml``)
and the draws are those of ``benchmarks/bench_track.py`` (a run's draws come from
(seed, run index) alone): ``--runs`` runs per plan (default 10) with
:class:`~sphere_ocp.control.nmpc.NMPC` at its defaults (15 intervals of 0.1 s, the
trapezoidal rule, re-solved at 20 Hz, the torque held between solves), with
:class:`~sphere_ocp.control.tvlqr.TVLQR` and with the plan's torques alone.

Runs go one at a time in this process, so that the solve times are those of one core
with nothing else of this benchmark beside it (another load on the machine shows in
them: run it on an idle machine).

Per plan and controller it prints the figures of ``bench_track.py``; for NMPC also the
solve times over every solve of every run: median, 99th percentile (nearest rank) and
largest against the 50 ms period, the iterations, and the solves that did not converge
or were not used. Then the targets: no NMPC run diverges, its largest error is at most
2 cm and at most a third of the open loop's, and the 99th-percentile solve fits in the
period.

Run::

    python benchmarks/bench_nmpc.py --runs 10
    python benchmarks/bench_nmpc.py --runs 3 --maneuvers s_curve --json nmpc.json

It prints figures and never fails on them.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # before numpy: repeatable figures

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from bench_track import (
    CIRCLES,
    DEFAULT_CIRCLE,
    MANEUVERS,
    SCENARIOS,
    TARGET_MAX_ERROR_M,
    TARGET_RATIO,
    _mm,
    _pf,
    _rel,
    _v,
    group_block,
    group_figures,
    markdown_table,
    plan_line,
    problem_file,
    solve_plan,
)

from sphere_ocp.control import NMPC, TVLQR, OpenLoop, load_scenario, run_closed_loop, run_metrics
from sphere_ocp.control.metrics import real_time_summary

KINDS = ("nmpc", "tvlqr", "open")


def _controller(kind: str, plan, rate_hz: float):
    if kind == "nmpc":
        return NMPC(plan)
    if kind == "tvlqr":
        return TVLQR(plan, rate_hz=rate_hz)
    return OpenLoop(plan)


def run_group(plan, scenario, kind: str, runs: int) -> tuple[list[dict[str, Any]], list]:
    """``runs`` runs of one controller: their rows and (NMPC) their solve logs."""
    t0 = time.perf_counter()
    ctrl = _controller(kind, plan, scenario.rate_hz)
    build = time.perf_counter() - t0
    rows, logs = [], []
    for run in range(runs):
        t1 = time.perf_counter()
        rec = run_closed_loop(plan, ctrl, scenario, run)
        m = run_metrics(rec, plan)
        m["peak_tau_commanded_Nm"] = [float(v) for v in np.max(np.abs(rec.tau_commanded), axis=0)]
        m["controller"] = kind
        m["wall_s"] = time.perf_counter() - t1
        rows.append(m)
        if rec.solves is not None:
            logs.append(rec.solves)
        if rec.diverged:
            print(f"    diverged: {kind} run {run}: {rec.reason}", flush=True)
    print(f"    {kind}: {runs} runs in {time.perf_counter() - t0:.0f} s (build {build:.1f} s)")
    return rows, logs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="runs per plan and controller")
    ap.add_argument("--maneuvers", nargs="+", choices=MANEUVERS, default=list(MANEUVERS))
    ap.add_argument("--circle", choices=CIRCLES, default=DEFAULT_CIRCLE)
    ap.add_argument("--scenario", type=Path, default=SCENARIOS / "bench.yaml")
    ap.add_argument("--json", metavar="PATH", help="write the figures")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    start = time.perf_counter()
    scenario = load_scenario(args.scenario)
    command = " ".join(["python", "benchmarks/bench_nmpc.py", *(argv or sys.argv[1:])])
    print(f"bench_nmpc: {command}")
    print(
        f"scenario {_rel(args.scenario)} ({scenario.name}), runs 0..{args.runs - 1}, one at a time"
    )

    infos: dict[str, dict[str, Any]] = {}
    groups: dict[str, dict[str, dict]] = {}
    timing: dict[str, dict[str, Any]] = {}
    all_logs: list = []
    for name in args.maneuvers:
        plan, infos[name] = solve_plan(name, problem_file(name, args.circle))
        print(plan_line(infos[name]), flush=True)
        groups[name] = {}
        for kind in KINDS:
            rows, logs = run_group(plan, scenario, kind, args.runs)
            groups[name][kind] = group_figures(rows, infos[name])
            if kind == "nmpc":
                timing[name] = real_time_summary(logs)
                all_logs += logs

    print(f"\n== in {time.perf_counter() - start:.0f} s")
    targets: dict[str, dict[str, Any]] = {}
    for name in args.maneuvers:
        print(f"{name} ({infos[name]['file']}, T {infos[name]['duration_s']:.1f} s)")
        for kind in KINDS:
            for line in group_block(name, kind, groups[name][kind]):
                print(line)
        rt = timing[name]
        print(
            f"  NMPC solves: {rt['solves']}, median {1e3 * rt['median_s']:.1f} ms, 99th "
            f"percentile {1e3 * rt['p99_s']:.1f} ms, largest {1e3 * rt['max_s']:.1f} ms "
            f"against {1e3 * rt['period_s']:.0f} ms; iterations median "
            f"{rt['iterations_median']:g}, largest {rt['iterations_max']}; not converged "
            f"{rt['not_converged']}, not used {rt['not_used']}"
        )
        nm, ol = groups[name]["nmpc"], groups[name]["open"]
        nm_max, ol_max = nm["position_error_max_m"]["max"], ol["position_error_max_m"]["max"]
        ratio = None if nm_max is None or not ol_max else nm_max / ol_max
        t = {
            "no_divergence": nm["diverged"] == 0,
            "max_error_2cm": nm_max is not None and nm_max <= TARGET_MAX_ERROR_M,
            "third_of_open": ratio is not None and ratio <= TARGET_RATIO,
            "p99_in_period": bool(rt["real_time"]),
        }
        targets[name] = {**t, "ratio_of_max": ratio}
        print(
            f"  NMPC / open loop, largest error: {_v(ratio, '.4f')}; targets: no divergence "
            f"{_pf(t['no_divergence'])}, max <= 2 cm {_pf(t['max_error_2cm'])}, <= 1/3 of "
            f"open loop {_pf(t['third_of_open'])}, p99 solve <= period {_pf(t['p99_in_period'])}"
        )
    total = real_time_summary(all_logs)
    print(
        f"\nevery NMPC solve: {total['solves']}, median {1e3 * total['median_s']:.1f} ms, "
        f"99th percentile {1e3 * total['p99_s']:.1f} ms, largest {1e3 * total['max_s']:.1f} "
        f"ms against {1e3 * total['period_s']:.0f} ms: real time {_pf(total['real_time'])}"
    )
    print("\nTable (markdown):")
    for line in markdown_table(groups, infos):
        print(line)
    print(
        "\n| maneuver | NMPC diverged | NMPC max [mm] | TVLQR max [mm] | open loop max [mm] "
        "| NMPC / open | solve median / p99 / max [ms] | targets |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in args.maneuvers:
        g, rt, t = groups[name], timing[name], targets[name]
        ok = all(v for k, v in t.items() if k != "ratio_of_max")
        print(
            f"| {name} | {g['nmpc']['diverged']} / {g['nmpc']['runs']} "
            f"| {_mm(g['nmpc']['position_error_max_m']).split(' / ')[2]} "
            f"| {_mm(g['tvlqr']['position_error_max_m']).split(' / ')[2]} "
            f"| {_mm(g['open']['position_error_max_m']).split(' / ')[2]} "
            f"| {_v(t['ratio_of_max'], '.4f')} | {1e3 * rt['median_s']:.1f} / "
            f"{1e3 * rt['p99_s']:.1f} / {1e3 * rt['max_s']:.1f} | {_pf(ok)} |"
        )
    if args.json:
        data = {"infos": infos, "groups": groups, "timing": timing, "targets": targets,
                "all_solves": total}  # fmt: skip
        Path(args.json).write_text(json.dumps(data, indent=1, default=str), encoding="utf-8")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
