"""A sizing question: up to what speed can the 24 V brushed motor of
problems/motors.yaml, through its 5.2:1 gearhead, drive the robot round a 0.5 m
circle, keeping within 5 mm of it?

Each speed is planned with the motor's torque-speed envelope as a constraint; the
answer is the fastest speed whose plan tracks within the tolerance (the script says
whether each plan certifies: on a coarse --N some do not).

A plan fits the motor by construction, but a real robot needs feedback on top of it.
The closed-loop column tracks each plan on the bench scenario (masses, friction, noise
and delay off the model; a short ensemble, 10 runs by default, to stay quick) and asks
again: does the motor fit at least 95% of the runs, as ``sphere-ocp size`` of a track
result judges it?

    python examples/sizing_question.py              # writes examples/figures/sizing_question.png
    python examples/sizing_question.py --N 40 --speeds 0.2,0.4 --runs 5 --out /tmp/sizing.png
"""

from __future__ import annotations

import argparse
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

from matplotlib.figure import Figure

from sphere_ocp import Problem, Result, solve
from sphere_ocp.analysis import judge, load_catalog, load_trajectory, wheel_requirements
from sphere_ocp.analysis.sizing import Verdict, judge_runs, percentile_figures
from sphere_ocp.state import WHEEL_RATES

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "examples" / "figures"
TOLERANCE_M = 0.005
MOTOR: dict[str, Any] = {"catalog": "motors.yaml", "name": "brushed_24v_20w",
         "gearhead": "planetary_1stage", "ratio": 5.2}  # fmt: skip
SCENARIO = ROOT / "problems" / "scenarios" / "bench.yaml"
PERCENTILE = 95.0


def circle(speed: float, N: int | None) -> Problem:
    """The 0.5 m circle at ``speed`` [m/s], one lap and a ramp at each end; ``N``
    intervals, by default a 0.1 s mesh."""
    duration = round(2 * 3.141592653589793 * 0.5 / speed + 2.0, 1)
    N = N or round(10 * duration)
    return Problem(
        name=f"circle_{speed:g}",
        base_dir=ROOT / "problems",  # the motor catalog's folder
        horizon={"duration": duration},
        discretisation={"N": N},
        reference={"kind": "circle", "radius": 0.5, "speed": speed, "ramp_s": 2.0},
        cost={"tracking": 1000.0, "effort": 0.01},
        limits={"tau_max": 1.0},
        motor=MOTOR,
        initial={"preset": "reference_start"},
    )


def motor_verdicts(r: Result, runs: int) -> tuple[Verdict, Verdict | None, float | None]:
    """The motor's verdict on the plan alone and on ``runs`` closed-loop runs of the
    bench scenario (None if every run diverged), and the runs' peak |tau| at the
    percentile [N m]. The runs are judged on the torques the plant received."""
    catalog = load_catalog(ROOT / "problems" / MOTOR["catalog"])
    motor = catalog.motor(MOTOR["name"])
    gear = next(g for g in catalog.gearheads if g.name == MOTOR["gearhead"])
    with TemporaryDirectory() as tmp:
        plan = load_trajectory(r.to_csv(Path(tmp) / "solution.csv"))
    feedforward = judge(plan, motor, gear, MOTOR["ratio"])
    kept = [rec for rec in r.track(SCENARIO, runs=runs).records if not rec.diverged]
    if not kept:
        return feedforward, None, None
    closed = [load_trajectory({"t": rec.t, "tau": rec.tau_applied,
                               "wheel_speed": rec.X[:, WHEEL_RATES]}) for rec in kept]  # fmt: skip
    verdict = judge_runs(closed, [rec.run for rec in kept], motor, gear, MOTOR["ratio"],
                         PERCENTILE)  # fmt: skip
    figures = percentile_figures([wheel_requirements(c) for c in closed], PERCENTILE)
    return feedforward, verdict, max(f.peak_abs_torque for f in figures)


def says(v: Verdict) -> str:
    """``fits``, or ``no`` and the checks that failed."""
    return "fits" if v.feasible else f"no ({', '.join(v.failed)})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, help="mesh intervals per plan (default: a 0.1 s mesh)")
    ap.add_argument("--speeds", default="0.2,0.3,0.4,0.5,0.6", help="speeds [m/s], comma-separated")
    ap.add_argument("--runs", type=int, default=10, help="closed-loop runs per plan (10)")
    ap.add_argument("--out", type=Path, default=FIGURES / "sizing_question.png")
    args = ap.parse_args(argv)

    speeds = [float(v) for v in args.speeds.split(",")]
    rows, closed_rows = [], []
    for v in speeds:
        r = solve(circle(v, args.N))
        s = r.summary
        ok = r.success and r.passed and s["tracking_max_m"] <= TOLERANCE_M
        rows.append((v, s["tracking_max_m"], max(s["max_abs_tau_Nm"]), ok))
        cert = "certified" if r.passed else "NOT certified (refine --N)"
        print(f"{v:.2f} m/s: {r.status}, {cert}, max tracking error "
              f"{s['tracking_max_m']:.2e} m, peak torque {rows[-1][2]:.3f} N m -> "
              f"{'yes' if ok else 'no'}")  # fmt: skip
        if not r.success:
            continue
        plan_fit, closed_fit, closed_peak = motor_verdicts(r, args.runs)
        fits = closed_fit is not None and closed_fit.feasible
        closed_rows.append((v, closed_peak, ok and fits))
        closed = "every run diverged" if closed_fit is None else (
            f"{says(closed_fit)}, {closed_fit.runs_fit}/{closed_fit.runs_used} runs fit, "
            f"peak |tau| {closed_peak:.3f} N m at the {PERCENTILE:g}th percentile")  # fmt: skip
        print(f"      sizing (envelope, RMS, speed) on the plan alone: {says(plan_fit)}; "
              f"closed loop ({args.runs} runs, bench scenario): {closed}")  # fmt: skip
    good = [v for v, *_, ok in rows if ok]
    answer = f"up to {max(good):g} m/s" if good else "not even the slowest speed tried"
    good_closed = [v for v, _, ok in closed_rows if ok]
    closed_answer = (f"up to {max(good_closed):g} m/s" if good_closed
                     else "not even the slowest speed tried")  # fmt: skip
    print(f"answer: {answer} (plan alone); with feedback on the bench scenario: {closed_answer}")

    peak = circle(speeds[0], args.N).motor.geared.peak_torque  # type: ignore[union-attr]
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ax1.semilogy([r[0] for r in rows], [r[1] for r in rows], "o-")
    ax1.axhline(TOLERANCE_M, color="r", ls="--", lw=1, label="5 mm")
    ax1.set(xlabel="speed [m/s]", ylabel="max tracking error [m]", title=f"answer: {answer}")
    ax1.legend()
    ax2.plot([r[0] for r in rows], [r[2] for r in rows], "o-", label="plan's peak |tau|")
    shown = [(v, p) for v, p, _ in closed_rows if p is not None]
    ax2.plot([v for v, _ in shown], [p for _, p in shown], "s--",
             label=f"closed loop, {PERCENTILE:g}th percentile of {args.runs} runs")  # fmt: skip
    ax2.axhline(peak, color="k", ls=":", lw=1, label="motor's peak torque at the wheel")
    ax2.set(xlabel="speed [m/s]", ylabel="torque [N m]", title="24 V brushed, 5.2:1")
    ax2.legend()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
