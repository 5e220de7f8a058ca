"""Track a 0.5 m circle at 0.3 m/s: the plan against its reference, and the torques."""

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sphere_ocp import Circle, CostWeights, Discretisation, Horizon, Problem

ap = argparse.ArgumentParser(description=__doc__)
ap.add_argument("--N", type=int, default=120)
ap.add_argument("--out", type=Path, default=Path(__file__).parent / "figures" / "track_circle.png")
args = ap.parse_args()
r = Problem(horizon=Horizon(duration=12.0), discretisation=Discretisation(N=args.N),
            reference=Circle(radius=0.5, speed=0.3, ramp_s=2.0),
            cost=CostWeights(tracking=1000.0, effort=0.01),
            initial={"preset": "reference_start"}).solve()  # fmt: skip
print(f"{r.status}, {r.iterations} iterations, certified: {r.passed}")
t = np.linspace(0.0, r.final_time, 1201)
fig = Figure(figsize=(10, 4.2), layout="constrained")
ax1, ax2 = fig.subplots(1, 2)
ax1.plot(r.reference("x", t), r.reference("y", t), "k--", label="reference")
ax1.plot(r.state("x", t), r.state("y", t), label="plan")
ax1.set(xlabel="x [m]", ylabel="y [m]", aspect="equal"), ax1.legend()
ax2.plot(t, r.torque(t), label=["tau7", "tau8", "tau9"])
ax2.set(xlabel="t [s]", ylabel="wheel torque [N m]"), ax2.legend()
fig.savefig(args.out, dpi=110)
