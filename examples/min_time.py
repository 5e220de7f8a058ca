"""Go from rest at the origin to rest at (2, 1) m in the least time, with the torque,
wheel-speed and tilt limits of problems/point_to_point_min_time.yaml.

    python examples/min_time.py                 # writes examples/figures/min_time.png
    python examples/min_time.py --N 30 --out /tmp/min_time.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sphere_ocp import Problem, solve

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "examples" / "figures"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=80, help="mesh intervals (default 80)")
    ap.add_argument("--out", type=Path, default=FIGURES / "min_time.png")
    args = ap.parse_args(argv)

    problem = Problem.from_yaml(ROOT / "problems" / "point_to_point_min_time.yaml").with_N(args.N)
    r = solve(problem)
    tau_max = problem.limits.tau_max
    print(f"{r.status}, {r.iterations} iterations, t_f = {r.time[-1]:.4f} s, "
          f"certificate {'passed' if r.passed else 'NOT passed'}")  # fmt: skip

    t = np.linspace(0.0, r.time[-1], 801)
    speed = np.hypot(r.state("dx", t), r.state("dy", t))
    fig = Figure(figsize=(11, 3.8), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    ax1.plot(r.state("x", t), r.state("y", t), lw=2)
    ax1.plot([0, 2], [0, 1], "ko")
    ax1.set(xlabel="x [m]", ylabel="y [m]", title=f"path, t_f = {r.time[-1]:.3f} s",
            aspect="equal")  # fmt: skip
    ax2.plot(t, speed)
    ax2.set(xlabel="t [s]", ylabel="speed [m/s]", title="shell centre speed")
    for j, tau in zip((7, 8, 9), r.torque(t).T, strict=True):
        ax3.plot(t, tau, label=f"tau{j}")
    ax3.axhline(tau_max, color="k", ls=":", lw=1)
    ax3.axhline(-tau_max, color="k", ls=":", lw=1)
    ax3.set(xlabel="t [s]", ylabel="wheel torque [N m]", title="torques")
    ax3.legend()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0 if r.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
