"""Files of a solve: ``solution.npz``, ``solution.csv``, ``summary.json``,
``solve_info.json`` and the figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphere_ocp.io import wheel_peaks, write_csv, write_json
from sphere_ocp.ocp.certificate import THRESHOLDS
from sphere_ocp.ocp.motor import motor_summary
from sphere_ocp.ocp.problem import OcpProblem
from sphere_ocp.ocp.result import OcpResult
from sphere_ocp.ocp.sampling import sampled, tracking_errors

WHEELS = (7, 8, 9)


def solution_columns(result: OcpResult, problem: OcpProblem) -> list[tuple[str, str, np.ndarray]]:
    """The CSV columns, in order, with units (angles in rad)."""
    s = sampled(result, problem)
    X, sh = s["X"], s["shell"]
    cols = [("t", "s", s["t"]), ("x", "m", X[:, 0]), ("y", "m", X[:, 1])]
    cols += [(f"q{i + 1}", "rad", X[:, 2 + i]) for i in range(3)]
    cols += [(f"q{4 + i}", "rad", sh[:, i]) for i in range(3)]
    cols += [(n, "1", X[:, 5 + i]) for i, n in enumerate(("quat_w", "quat_x", "quat_y", "quat_z"))]
    cols += [(f"q{j}", "rad", X[:, 9 + i]) for i, j in enumerate(WHEELS)]
    cols += [("dx", "m/s", X[:, 12]), ("dy", "m/s", X[:, 13]), ("w2z", "rad/s", X[:, 14])]
    cols += [(f"dq{j}", "rad/s", X[:, 15 + i]) for i, j in enumerate(WHEELS)]
    cols += [(f"tau{j}", "N m", s["tau"][:, i]) for i, j in enumerate(WHEELS)]
    cols += [(f"power{j}", "W", s["power"][:, i]) for i, j in enumerate(WHEELS)]
    if "ref" in s:
        cols += [("x_ref", "m", s["ref"][:, 0]), ("y_ref", "m", s["ref"][:, 1]),
                 ("q4_ref", "rad", s["ref"][:, 2])]  # fmt: skip
    return cols


def solve_summary(result: OcpResult, problem: OcpProblem) -> dict:
    """``summary.json``: exactly the keys of the interface (model-spec, "Interfaces")."""
    s = sampled(result, problem)
    rms, mx = tracking_errors(result, problem)
    cert = result.certificate
    nan = float("nan")
    return {
        "success": bool(result.success),
        "status": result.status,
        **wheel_peaks(s["tau"], s["X"][:, 15:18]),
        "iterations": int(result.iterations),
        "t_build_s": float(result.t_build_s),
        "t_solve_s": float(result.t_solve_s),
        "objective": float(result.objective),
        "tracking_rms_m": rms,
        "tracking_max_m": mx,
        "final_time_s": result.final_time,
        "certificate": cert.summary()
        if cert is not None
        else {
            "max_dev_xy_m": nan,
            "max_dev_q4_rad": nan,
            "max_dev_platform_rad": nan,
            "max_midpoint_residual": nan,
            "passed": False,
        },  # fmt: skip
    }


def solve_info(result: OcpResult, problem: OcpProblem, extra: dict | None = None) -> dict:
    """``solve_info.json``: context that is not part of the summary's interface."""
    d = problem.discretisation
    cert = result.certificate
    info = {
        "problem": problem.name,
        "scheme": result.scheme,
        "degree": result.degree,
        "N": result.N,
        "horizon_free": problem.horizon.free,
        "limits": {
            "tau_max_Nm": problem.limits.tau_max,
            "speed_max_rad_s": problem.limits.speed_max,
            "power_max_W": problem.limits.power_max,
            "tilt_max_deg": problem.limits.tilt_max_deg,
        },
        "cost": {
            k: getattr(problem.cost, k)
            for k in ("tracking", "effort", "work", "time", "copper_loss")
        },
        "mesh": "uniform" if d.mesh is None else "user",
        "linear_solver": problem.solver.linear_solver,
        "ipopt_stats": result.stats,
        "certificate_thresholds": THRESHOLDS,
        "quat_norm_error": None if cert is None else cert.quat_norm_error,
        "certificate_error": None if cert is None else cert.error,
        "robot": problem.robot.to_dict(),
        "motor": None if problem.motor is None else motor_summary(result, problem.motor),
    }
    if extra:
        info.update(extra)
    return info


def write_solve_outputs(
    result: OcpResult,
    problem: OcpProblem,
    out_dir: str | Path,
    *,
    extra: dict | None = None,
    figures: bool = True,
) -> dict[str, Path]:
    """Write every file of a solve into ``out_dir``; return their paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "npz": result.save(out / "solution.npz"),
        "csv": write_csv(
            out / "solution.csv",
            solution_columns(result, problem),
            allow_nonfinite=not result.success,
        ),  # fmt: skip
        "summary": write_json(out / "summary.json", solve_summary(result, problem)),
        "info": write_json(out / "solve_info.json", solve_info(result, problem, extra)),
    }
    if figures:
        from sphere_ocp.plots.solve import solve_figures

        paths.update(solve_figures(sampled(result, problem), problem, result, out))
    return paths
