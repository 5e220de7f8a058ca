"""Plan around obstacles: from rest at the origin to rest at (4, 1) m in 10 s with the
least energy from the battery (positive work and the motor's copper loss), around two
keep-out zones (grey; dotted: where the shell's centre must stay out); write a
figure of the path.

Run: ``python examples/avoid_obstacles.py [--N 60] [--out avoid_obstacles.png]``
(``--N 20`` is a coarse, quick run).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sphere_ocp import Problem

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

    problem = Problem.from_yaml(PROBLEM)
    if args.N is not None:
        problem = problem.with_N(args.N)
    result = problem.solve()
    cert = result.certificate
    clearance = None if cert is None else cert.min_clearance_m

    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot(result.state("x"), result.state("y"), ".-", ms=3, label="plan (mesh points)")
    turn = np.linspace(0.0, 2.0 * np.pi, 181)
    for zone, keep_out in zip(problem.obstacles, problem.keep_out_radii(), strict=True):
        ax.fill(zone.x + zone.radius * np.cos(turn), zone.y + zone.radius * np.sin(turn),
                color="0.7")  # fmt: skip
        ax.plot(zone.x + keep_out * np.cos(turn), zone.y + keep_out * np.sin(turn), "k:", lw=1)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{problem.name}: {result.objective:.4g} J")
    ax.axis("equal")
    ax.grid(True)
    ax.legend(fontsize=7)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(
        f"{result.status} after {result.iterations} iterations; energy "
        f"{result.objective:.4g} J; min clearance {clearance} m; certified "
        f"{result.passed}; wrote {args.out}"
    )
    return 0 if result.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
