"""Track a 0.5 m circle at 0.3 m/s: the planned path against the reference, and the
wheel torques.

    python examples/track_circle.py                 # writes examples/figures/track_circle.png
    python examples/track_circle.py --N 40 --out /tmp/circle.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sphere_ocp import Problem, solve

FIGURES = Path(__file__).resolve().parent / "figures"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=120, help="mesh intervals (default 120)")
    ap.add_argument("--out", type=Path, default=FIGURES / "track_circle.png")
    args = ap.parse_args(argv)

    problem = Problem(
        name="circle_r05_v03",
        horizon={"duration": 12.0},
        discretisation={"N": args.N},
        reference={"kind": "circle", "radius": 0.5, "speed": 0.3, "ramp_s": 2.0},
        cost={"tracking": 1000.0, "effort": 0.01},
        limits={"tau_max": 1.0},
        initial={"preset": "reference_start"},
    )
    r = solve(problem)
    s = r.summary
    print(f"{r.status}, {r.iterations} iterations, tracking RMS {s['tracking_rms_m']:.2e} m, "
          f"certificate {'passed' if r.passed else 'NOT passed'}")  # fmt: skip

    t = np.linspace(0.0, r.time[-1], 1201)
    ref = problem.ocp.reference.evaluate(t)  # type: ignore[union-attr]
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    ax1.plot(r.state("x", t), r.state("y", t), lw=2, alpha=0.8, label="plan")
    ax1.set(xlabel="x [m]", ylabel="y [m]", title="shell centre", aspect="equal")
    ax1.legend()
    for j, tau in zip((7, 8, 9), r.torque(t).T, strict=True):
        ax2.plot(t, tau, label=f"tau{j}")
    ax2.set(xlabel="t [s]", ylabel="wheel torque [N m]", title="torques")
    ax2.legend()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0 if r.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
