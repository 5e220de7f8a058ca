"""Mesh refinement (``discretisation.tolerance``) against uniform meshes, in one run.

Run from the repository root::

    python benchmarks/bench_mesh.py                 # all three parts
    python benchmarks/bench_mesh.py --part suite    # suite | scurve | mintime
    python benchmarks/bench_mesh.py --part scurve --json out/bench_mesh.json

(a) ``suite``: every case of ``problems/suite/`` on its uniform 0.1 s mesh, then with
    ``tolerance`` 1e-4 from the same mesh; and the cases again with the torque limit
    lowered to 0.35 N m, where the limit binds; and the tight circle sped up from 0.6
    to 0.65 m/s (:data:`FASTER`), whose 0.1 s mesh fails the certificate. Prints the
    certificate of each and whether every refined plan certifies.
(b) ``scurve``: ``problems/s_curve_tracking.yaml`` to an accuracy of 1e-6 (the
    certificate's deviations of the plan from its re-simulation: x, y [m], platform
    angles and shell orientation [rad]). Refinement with ``tolerance`` 1e-6 from N = 20
    (ph, and h only), against the smallest uniform degree-3 mesh reaching the same
    accuracy (searched over N). Points: intervals, collocation points (N times the
    degree) and NLP variables.
(c) ``mintime``: ``problems/point_to_point_min_time.yaml`` refined from N = 20 and
    from its own N = 80, against the finest uniform mesh (N = 160; at N = 240 IPOPT
    stopped at its iteration limit after 744 s, at t_f = 4.555 s, another local
    minimum): t_f and the total wall time of each.

``--figure docs/mesh_refinement.png`` draws docs/planner.md's figure (the tight S-curve,
h refinement from N = 40 to tolerance 1e-5).

Timings are wall times of this machine, each measured in this run; read the ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from sphere_ocp.ocp import model_of, solve
from sphere_ocp.ocp.problem.ocp_problem import load_problem, problem_from_mapping
from sphere_ocp.ocp.solving.mesh import error_estimate, solve_refined
from sphere_ocp.ocp.solving.solver import solve_transcription
from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.ocp.transcriptions.layout import Layout
from sphere_ocp.yaml_io import read_yaml_mapping

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "problems" / "suite"
DEVIATIONS = ("max_dev_xy_m", "max_dev_platform_rad", "max_dev_shell_rad")


def accuracy(r) -> float:
    """The largest of the certificate's configuration deviations [m, rad]."""
    c = r.certificate
    return max(float(c.figure(k) or 0.0) for k in DEVIATIONS)


def record(label: str, r, wall: float, pb) -> dict[str, Any]:
    c = r.certificate
    mr = r.mesh_refinement
    sc = make_scheme(r.scheme, r.degree)
    lay = Layout(N=r.N, ns=sc.ns, nd=sc.nd, work=pb.cost.work > 0, free_time=pb.horizon.free)
    return {
        "label": label,
        "status": r.status,
        "N": r.N,
        "degree": r.degree,
        "points": r.N * sc.nd,
        "nlp_variables": lay.nw,
        "rounds": mr.get("mesh_rounds"),
        "estimate": mr.get("max_error_estimate"),
        "dev_xy_m": c.max_dev_xy_m,
        "accuracy": accuracy(r),
        "residual": c.max_midpoint_residual,
        "certified": bool(r.success and c.passed),
        "failed": list(c.failed),
        "t_f": r.final_time,
        "objective": r.objective,
        "iterations": r.iterations,
        "wall_s": wall,
    }


def run(pb, label: str, **kw) -> dict[str, Any]:
    t0 = time.perf_counter()
    if pb.discretisation.tolerance is not None and "strategy" in kw:
        r = solve_refined(
            pb, None, solve, solve_transcription, verbose=False, strategy=kw["strategy"]
        )
    else:
        r = solve(pb, verbose=False)
    row = record(label, r, time.perf_counter() - t0, pb)
    verdict = "certified" if row["certified"] else "FAILED " + ",".join(row["failed"])
    print(
        f"  {label:34s} {row['status'][:22]:22s} N {row['N']:4d} d {row['degree']} "
        f"pts {row['points']:5d} rounds {row['rounds'] or '-':>2} est "
        f"{row['estimate'] or float('nan'):8.2e} acc {row['accuracy']:8.2e} res "
        f"{row['residual']:8.2e} {verdict} t_f {row['t_f']:.5f} {row['wall_s']:6.1f} s",
        flush=True,
    )
    return row


#: Cases sped up past what their 0.1 s mesh certifies: (name, reference speed [m/s]).
FASTER = (("circle_r025_v06", 0.65),)


def part_suite(tol: float = 1e-4, tau_values=(None, 0.35)) -> dict[str, Any]:
    print(f"(a) the suite, uniform 0.1 s mesh and refined to tolerance {tol:g}")
    rows = []
    for tau in tau_values:
        for f in sorted(SUITE.glob("*.yaml")):
            pb = load_problem(f)
            name = f.stem
            if tau is not None:
                pb = pb.replace(limits=dataclasses.replace(pb.limits, tau_max=tau))
                name += f" tau_max {tau}"
            print(f" {name}")
            u = run(pb, "uniform")
            r = run(pb.with_discretisation(tolerance=tol), f"refined tol {tol:g}")
            rows.append({"case": name, "uniform": u, "refined": r})
    for name, speed in FASTER:
        f = SUITE / f"{name}.yaml"
        data = read_yaml_mapping(f)
        data["reference"]["speed"] = speed
        pb = problem_from_mapping(data, file=str(f))
        print(f" {name} at {speed} m/s")
        u = run(pb, "uniform")
        r = run(pb.with_discretisation(tolerance=tol), f"refined tol {tol:g}")
        rows.append({"case": f"{name} at {speed} m/s", "uniform": u, "refined": r})
    n_fail_uniform = sum(not r["uniform"]["certified"] for r in rows)
    n_ok = sum(r["refined"]["certified"] for r in rows)
    failed = ", ".join(r["case"] for r in rows if not r["uniform"]["certified"])
    print(f"(a) {n_ok} of {len(rows)} refined plans certify; {n_fail_uniform} uniform plans "
          f"did not: {failed}")  # fmt: skip
    return {"rows": rows, "refined_certified": n_ok, "cases": len(rows)}


def part_scurve(target: float = 1e-6) -> dict[str, Any]:
    print(f"(b) S-curve to accuracy {target:g} (m, rad)")
    pb = load_problem(ROOT / "problems" / "s_curve_tracking.yaml")
    ph = run(pb.with_discretisation(N=20, tolerance=target), "refined ph from N 20",
             strategy="ph")  # fmt: skip
    h = run(pb.with_discretisation(N=20, tolerance=target), "refined h from N 20", strategy="h")
    uniform = []
    smallest = None
    for N in (40, 50, 60, 70, 80, 90, 100, 120):
        row = run(pb.with_discretisation(N=N), f"uniform N {N}")
        uniform.append(row)
        if row["accuracy"] <= target:
            smallest = row
            break
    smallest_xy = next((u for u in uniform if u["dev_xy_m"] <= target), None)
    out = {"ph": ph, "h": h, "uniform": uniform, "smallest_uniform": smallest}
    if smallest is not None:
        for k, r in (("ph", ph), ("h", h)):
            print(
                f"(b) {k}: uniform N {smallest['N']} / refined N {r['N']} = "
                f"{smallest['N'] / r['N']:.2f}x intervals, "
                f"{smallest['points'] / r['points']:.2f}x collocation points, "
                f"{smallest['nlp_variables'] / r['nlp_variables']:.2f}x NLP variables; "
                f"accuracy {r['accuracy']:.2e} (uniform {smallest['accuracy']:.2e}); "
                f"wall {r['wall_s']:.1f} s against {smallest['wall_s']:.1f} s"
            )
    if smallest_xy is not None:
        print(f"(b) x, y alone within {target:g}: uniform from N {smallest_xy['N']} "
              f"({smallest_xy['points']} points)")  # fmt: skip
    return out


def part_mintime(tol: float = 1e-4, finest: int = 160) -> dict[str, Any]:
    print(f"(c) minimum time, refined to tolerance {tol:g} against uniform N {finest}")
    pb = load_problem(ROOT / "problems" / "point_to_point_min_time.yaml")
    out: dict[str, Any] = {}
    u = run(pb.with_discretisation(N=finest), f"uniform N {finest}")
    out["uniform"] = u
    for start in (20, 80):
        r = run(
            pb.with_discretisation(N=start, tolerance=tol), f"refined tol {tol:g} from N {start}"
        )
        rel = abs(r["t_f"] - u["t_f"]) / u["t_f"]
        print(f"(c) from N {start}: t_f {r['t_f']:.5f} s refined, {u['t_f']:.5f} s uniform "
              f"N {finest}: {100 * rel:.3f} % apart; wall {r['wall_s']:.1f} s against "
              f"{u['wall_s']:.1f} s ({u['wall_s'] / max(r['wall_s'], 1e-9):.2f}x)")  # fmt: skip
        out[f"refined_from_{start}"] = {**r, "t_f_rel_diff": rel}
    return out


def figure(path: Path, tol: float = 1e-5, start: int = 40) -> None:
    """The refined mesh of the tight S-curve (the torque limit binds), h refinement."""
    from sphere_ocp.plots.figures import new_figure, save

    pb = load_problem(ROOT / "problems" / "s_curve_tracking_tight.yaml")
    first = solve(pb.with_discretisation(N=start), verbose=False)
    pr = pb.with_discretisation(N=start, tolerance=tol)
    ref = solve_refined(pr, None, solve, solve_transcription, verbose=False, strategy="h")
    model = model_of(pb)
    e0, e1 = error_estimate(first, model), error_estimate(ref, model)
    fig = new_figure(figsize=(9, 6))
    ax = fig.subplots(2, 1, sharex=True)
    for i, j in enumerate((7, 8, 9)):
        ax[0].step(ref.t, ref.U[list(range(ref.N)) + [ref.N - 1], i], where="post",
                   label=f"tau{j}")  # fmt: skip
    ax[0].vlines(ref.t, 0.0, 0.08, transform=ax[0].get_xaxis_transform(), colors="0.3",
                 lw=0.7, label=f"refined mesh ({ref.N} intervals)")  # fmt: skip
    ax[0].set(ylabel="[N m]", title=f"{pb.name}: torques on the mesh refined from "
              f"{start} uniform intervals to tolerance {tol:g}")  # fmt: skip
    ax[0].legend(loc="upper right", fontsize=8)
    mid = lambda r: 0.5 * (r.t[:-1] + r.t[1:])  # noqa: E731
    ax[1].semilogy(mid(first), e0.error, ".", label=f"uniform N {start}")
    ax[1].semilogy(mid(ref), e1.error, ".", label=f"refined N {ref.N}")
    ax[1].axhline(tol, color="k", ls="--", lw=0.8, label="tolerance")
    ax[1].set(xlabel="t [s]", ylabel="error estimate per interval [m, rad]")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(True, alpha=0.4)
    save(fig, path)
    c = ref.certificate
    print(f"figure: {path}: N {start} -> {ref.N} in {ref.mesh_refinement['mesh_rounds']} "
          f"rounds, certificate {'passed' if c.passed else 'FAILED'}, deviation "
          f"{accuracy(ref):.2e}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("suite", "scurve", "mintime", "all", "faster"),
                    default="all", help="faster: only the sped-up suite cases of (a)")  # fmt: skip
    ap.add_argument("--json", metavar="FILE", help="write every row to this file")
    ap.add_argument("--figure", metavar="PNG", help="only draw the refined-mesh figure")
    args = ap.parse_args(argv)
    if args.figure:
        figure(Path(args.figure))
        return 0
    parts = {"suite": part_suite, "scurve": part_scurve, "mintime": part_mintime,
             "faster": lambda: part_suite(tau_values=())}  # fmt: skip
    out = {}
    for name, fn in parts.items():
        if args.part == name or (args.part == "all" and name != "faster"):
            out[name] = fn()
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
