"""Use the C export from a small C program: plan a 0.5 m circle in Python, export the
model as C, and replay the plan's torques open-loop with ``sphere_rk4_step_eval`` in
C at 100 Hz. The figure shows the C rollout against the plan.

The C program is compiled with the package's compiler policy
(:func:`sphere_ocp.codegen.compiler.find_compiler`: ``$CC``, else cc, gcc, clang) and
the export's strict flags.

    python examples/c_export.py                 # writes examples/figures/c_export.png
    python examples/c_export.py --N 40 --out /tmp/c_export.png
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sphere_ocp import Problem, solve
from sphere_ocp.codegen.compiler import find_compiler
from sphere_ocp.export_c import STRICT_CFLAGS, export_c
from sphere_ocp.model import SphereRobot

FIGURES = Path(__file__).resolve().parent / "figures"

#: Reads X0 (18 numbers), then one line "tau7 tau8 tau9" per 10 ms step from stdin;
#: prints the state after each step.
REPLAY_C = r"""
#include <stdio.h>
#include "sphere.h"

int main(void) {
    double X[18], Xn[18], tau[3], h[1] = {0.01};
    int i;
    for (i = 0; i < 18; ++i) {
        if (scanf("%lf", &X[i]) != 1) return 2;
    }
    while (scanf("%lf %lf %lf", &tau[0], &tau[1], &tau[2]) == 3) {
        if (sphere_rk4_step_eval(X, tau, h, Xn) != 0) return 3;
        for (i = 0; i < 18; ++i) {
            X[i] = Xn[i];
            printf(i < 17 ? "%.17g " : "%.17g\n", X[i]);
        }
    }
    return 0;
}
"""


def replay_in_c(robot: SphereRobot, X0: np.ndarray, tau: np.ndarray, work: Path) -> np.ndarray:
    """Export ``robot``, compile REPLAY_C against it and run it: the states after each
    10 ms step under the torques ``tau`` (n, 3)."""
    cc = find_compiler()
    if cc is None:
        raise SystemExit("no C compiler found ($CC, cc, gcc or clang)")
    exp = export_c(work / "export", robot)
    src = work / "replay.c"
    src.write_text(REPLAY_C)
    exe = work / "replay"
    cmd = [*cc, *STRICT_CFLAGS, f"-I{exp.out_dir}", str(src),
           *(str(s) for s in exp.sources), "-lm", "-o", str(exe)]  # fmt: skip
    subprocess.run(cmd, check=True)
    lines = [" ".join(f"{v:.17g}" for v in X0)] + [" ".join(f"{v:.17g}" for v in row)
                                                    for row in tau]  # fmt: skip
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, check=True)  # fmt: skip
    return np.array([[float(v) for v in ln.split()] for ln in out.stdout.splitlines()])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=120, help="mesh intervals (default 120)")
    ap.add_argument("--out", type=Path, default=FIGURES / "c_export.png")
    args = ap.parse_args(argv)

    problem = Problem(
        name="circle_for_c",
        horizon={"duration": 12.0},
        discretisation={"N": args.N},
        reference={"kind": "circle", "radius": 0.5, "speed": 0.3, "ramp_s": 2.0},
        cost={"tracking": 1000.0, "effort": 0.01},
        initial={"preset": "reference_start"},
    )
    r = solve(problem)
    h = 0.01
    t = np.arange(0.0, r.time[-1] - 0.5 * h, h)
    tau = r.torque(t + 0.5 * h)  # the plan's torque over each step
    with tempfile.TemporaryDirectory() as tmp:
        X = replay_in_c(SphereRobot(problem.robot), r.raw.X[0], tau, Path(tmp))
    tc = t + h
    dev = np.hypot(X[:, 0] - r.state("x", tc), X[:, 1] - r.state("y", tc))
    print(f"{r.status}, {r.iterations} iterations; C replay of {len(tau)} steps: largest "
          f"distance from the plan {dev.max():.2e} m")  # fmt: skip

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(r.state("x", tc), r.state("y", tc), lw=3, alpha=0.5, label="plan (Python)")
    ax1.plot(X[:, 0], X[:, 1], "k--", lw=1, label="replay (C, RK4 at 100 Hz)")
    ax1.set(xlabel="x [m]", ylabel="y [m]", title="open-loop replay in C", aspect="equal")
    ax1.legend()
    ax2.semilogy(tc, np.maximum(dev, 1e-12))
    ax2.set(xlabel="t [s]", ylabel="distance [m]", title="C replay against the plan")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0 if r.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
