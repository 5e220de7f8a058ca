"""Plan around obstacles: from rest at the origin to rest at (4, 1) m in 10 s with the
least energy from the battery (positive work and the motor's copper loss), around two
keep-out zones; write a figure of the path.

Run: ``python examples/avoid_obstacles.py [--N 60] [--out avoid_obstacles.png]``
(``--N 20`` is a coarse, quick run).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sphere_ocp.ocp.problem.parser import load_problem
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.plots.annotations import draw_on_plan, from_problem
from sphere_ocp.plots.figures import new_figure, save
from sphere_ocp.state import XY

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "obstacles" / "two_zones_energy.yaml"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=None, help="mesh intervals (default: the file's)")
    ap.add_argument(
        "--out",
        default=str(Path(__file__).resolve().parent / "figures" / "avoid_obstacles.png"),
        help="the figure to write",
    )
    args = ap.parse_args()

    problem = load_problem(PROBLEM)
    if args.N is not None:
        problem = problem.with_discretisation(N=args.N)
    result = solve(problem, verbose=False)
    cert = result.certificate
    clearance = None if cert is None else cert.min_clearance_m

    fig = new_figure(figsize=(7, 4))
    ax = fig.subplots()
    xy = result.X[:, XY]
    ax.plot(xy[:, 0], xy[:, 1], ".-", ms=3, label="plan (mesh points)")
    draw_on_plan(ax, from_problem(problem))
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{problem.name}: {result.objective:.4g} J")
    ax.axis("equal")
    ax.grid(True)
    ax.legend(fontsize=7)
    save(fig, Path(args.out))
    print(
        f"{result.status} after {result.iterations} iterations; energy "
        f"{result.objective:.4g} J; min clearance {clearance} m; certified "
        f"{bool(cert is not None and cert.passed)}; wrote {args.out}"
    )
    return 0 if result.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
