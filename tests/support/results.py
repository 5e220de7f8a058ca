"""Result directories written without a solve, for the tests of the commands that read
them (``animate``, ``report``, ``size``): a short paper run's, and a made-up plan's."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sphere_ocp import RobotParams  # noqa: E402
from sphere_ocp.io import write_csv, write_json  # noqa: E402


def axis_angle_quat(axis, angle):
    """The unit quaternion (w, x, y, z) of a rotation by ``angle`` [rad] about ``axis``."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def make_paper_result(out_dir, duration: float = 1.0, figures: bool = False):
    """A short paper run written as a RESULT directory (robot recorded in summary.json)."""
    from sphere_ocp.outputs.paper import write_paper_outputs
    from sphere_ocp.sim import run_paper

    run = run_paper(duration=duration)
    extra = {"robot": RobotParams.paper().to_dict()}
    write_paper_outputs(run, out_dir, extra=extra, figures=figures)
    return out_dir


def make_solve_result(
    out_dir, *, passed: bool = True, duration: float = 0.5, problem_in_result: bool = False
):
    """A fake ``solve`` RESULT: solution.csv with a shell quaternion, summary with a
    certificate, solve_info.json (limits, robot, problem file) and a plot.

    The problem file sits beside ``out_dir`` (named by solve_info.json), or inside it.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    p = RobotParams.paper()
    t = np.round(np.arange(0.0, duration + 1e-9, 0.01), 10)
    vx, vy = 0.3, 0.2
    x, y = vx * t, vy * t
    w = np.array([-vy / p.R, vx / p.R, 0.0])  # rolling without spin about e3
    quat = np.array([axis_angle_quat(w, np.linalg.norm(w) * tk) for tk in t])
    cols = [("t", "s", t), ("x", "m", x), ("y", "m", y)]
    cols += [(f"q{i}", "rad", 0.05 * np.sin(2 * t + i)) for i in (1, 2, 3)]
    cols += [(f"quat_{c}", "1", quat[:, k]) for k, c in enumerate("wxyz")]
    cols += [(f"q{j}", "rad", (j - 6) * 2.0 * t) for j in (7, 8, 9)]
    cols += [(f"dq{j}", "rad/s", np.full_like(t, (j - 6) * 2.0)) for j in (7, 8, 9)]
    cols += [(f"tau{j}", "N m", 0.3 * np.sin(3 * t + j)) for j in (7, 8, 9)]
    cols += [("x_ref", "m", x + 0.01), ("y_ref", "m", y - 0.01)]
    write_csv(out_dir / "solution.csv", cols)
    summary = {
        "success": True,
        "status": "Solve_Succeeded",
        "max_abs_tau_Nm": [0.3, 0.3, 0.3],
        "max_abs_speed_rad_s": [2.0, 4.0, 6.0],
        "max_abs_power_W": [0.6, 1.2, 1.8],
        "iterations": 42,
        "t_build_s": 1.5,
        "t_solve_s": 0.75,
        "objective": 0.0123,
        "tracking_rms_m": 0.01,
        "tracking_max_m": 0.02,
        "final_time_s": float(t[-1]),
        "certificate": {
            "max_dev_xy_m": 1.2e-4,
            "max_dev_q4_rad": 3e-4,
            "max_dev_platform_rad": 2e-4,
            "max_midpoint_residual": 1e-9,
            "passed": passed,
        },
    }
    write_json(out_dir / "summary.json", summary)
    problem = (out_dir if problem_in_result else out_dir.parent) / "problem.yaml"
    problem.write_text(
        "# fake planning problem\nname: fake\nreference: {kind: line, to: [0.15, 0.1]}\n"
        "limits: {tau_max: 0.5}\n",
        encoding="utf-8",
    )
    info = {"problem": "fake", "scheme": "radau", "N": 10,
            "limits": {"tau_max_Nm": 0.5, "speed_max_rad_s": None},
            "certificate_thresholds": {"max_dev_xy_m": 1e-3},
            "robot": p.to_dict(), "problem_file": str(problem)}  # fmt: skip
    write_json(out_dir / "solve_info.json", info)
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot(t, x)
    fig.savefig(out_dir / "path.png", dpi=40)
    plt.close(fig)
    return out_dir
