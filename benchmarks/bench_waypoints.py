"""A waypoint reference against the same path given as a CSV table.

Run from the repository root::

    python benchmarks/bench_waypoints.py             # problems/suite/waypoints.yaml
    python benchmarks/bench_waypoints.py --N 100

It solves ``problems/suite/waypoints.yaml`` (six points) and the same problem with
the waypoint path sampled into a CSV, twice:

* ``csv@planner``: sampled at the times where the planner reads the reference (the
  mesh and the collocation points), where a table's linear interpolation returns
  the samples themselves: the NLP is the waypoint problem's, and only the guess
  differs (the inverse dynamics along the table's B-spline);
* ``csv@100Hz``: sampled at 100 Hz, as a user would export it; linear interpolation
  between the rows then moves the reference by up to h^2 |a| / 8 (about 1e-6 m).

The initial state is the waypoint problem's (the spec's, from the exact path), given
as numbers to all three, since a table's ``reference_start`` takes its velocity from
finite differences. It prints iterations, objectives and their relative difference.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from sphere_ocp.api import Problem, solve
from sphere_ocp.io import write_csv
from sphere_ocp.ocp.transcriptions.lifted import Transcription

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "problems" / "suite" / "waypoints.yaml"


def _csv(path: Path, problem: Problem, t: np.ndarray) -> Path:
    ref = problem.reference
    assert ref is not None
    xy = ref.evaluate(t)
    return write_csv(path, [("t", "s", t), ("x", "m", xy[:, 0]), ("y", "m", xy[:, 1])])


def run(N: int | None) -> list[dict]:
    wp = Problem.from_yaml(CASE)
    if N is not None:
        wp = wp.with_N(N)
    ocp = wp
    initial = {c.name: c.lower for c in ocp.initial}
    wp = wp.replace(initial=initial)
    T = ocp.horizon.initial
    tt = Transcription(ocp).times(T)
    # rounded as the CSV writes them (12 digits), so that no two rows collide
    at_planner = np.unique(np.round(np.concatenate([tt["mesh"], tt["dyn"].ravel()]), 9))
    at_100hz = np.append(np.arange(0.0, T, 0.01), T)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("waypoints", wp)]
        for label, t in (("csv@planner", at_planner), ("csv@100Hz", at_100hz)):
            f = _csv(Path(tmp) / f"{label}.csv", wp, t)
            cases.append((label, wp.replace(reference={"kind": "csv", "file": str(f)},
                                            horizon={"duration": T})))  # fmt: skip
        for label, p in cases:
            r = solve(p)
            rows.append({"case": label, "success": r.success, "iterations": r.iterations,
                         "objective": r.objective,
                         "certified": bool(r.certificate and r.certificate.passed)})  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, help="mesh intervals (default: the file's)")
    args = ap.parse_args(argv)
    rows = run(args.N)
    J0 = rows[0]["objective"]
    print(
        f"{'case':12s} {'ok':>3s} {'cert':>4s} {'iter':>4s} {'objective':>20s} {'rel. diff':>10s}"
    )
    for r in rows:
        rel = abs(r["objective"] - J0) / abs(J0)
        print(f"{r['case']:12s} {'yes' if r['success'] else 'NO':>3s} "
              f"{'yes' if r['certified'] else 'NO':>4s} {r['iterations']:4d} "
              f"{r['objective']:20.14g} {rel:10.2e}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
