"""A plan sampled at the CSV rate: states, torques, powers and tracking errors."""

from __future__ import annotations

import numpy as np

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.transcriptions.heading import shell_angles
from sphere_ocp.schema import SAMPLE_RATE_HZ
from sphere_ocp.state import QUAT, WHEEL_RATES, XY


def sample_times(result: OcpResult) -> np.ndarray:
    """100 Hz samples from the start, both ends included [s].

    With a horizon that is not a multiple of 0.01 s (a free final time) the rows
    stay on the 100 Hz grid and the last row is the horizon's end itself.
    """
    t0, T = float(result.t[0]), result.final_time
    n = int(np.floor((T - t0) * SAMPLE_RATE_HZ + 1e-4))
    t = t0 + np.arange(n + 1) / SAMPLE_RATE_HZ
    if T - t[-1] > 1e-6:
        t = np.append(t, T)
    else:  # within a microsecond of the grid: the grid's last point is the end
        t[-1] = T
    return t


def sampled(result: OcpResult, problem: OcpProblem) -> dict[str, np.ndarray]:
    """The plan on :func:`sample_times`: states, shell angles, torques, powers, and the
    reference ``(x_r, y_r, h_r)`` with the heading term's reference (:func:`reference_heading`)."""
    t = sample_times(result)
    X = result.sample(t)
    tau = result.controls(t)
    out = {
        "t": t,
        "X": X,
        "shell": shell_angles(X[:, QUAT]),
        "tau": tau,
        "power": tau * X[:, WHEEL_RATES],
    }
    if problem.reference is not None:
        ref = problem.reference.evaluate(t)
        ref[:, 2] = problem.heading_reference(t)
        out["ref"] = ref
    return out


def reference_heading(problem: OcpProblem) -> str:
    """The heading quantity of a plan's reference columns: w2z, q1 or q4."""
    hd = problem.heading_term
    return "q4" if hd is None else hd.column


def tracking_errors(result: OcpResult, problem: OcpProblem) -> tuple[float | None, float | None]:
    """RMS and largest distance [m] of (x, y) from the reference on the 100 Hz samples."""
    if problem.reference is None:
        return None, None
    s = sampled(result, problem)
    xy = s["X"][:, XY]
    e = np.hypot(xy[:, 0] - s["ref"][:, 0], xy[:, 1] - s["ref"][:, 1])
    return float(np.sqrt(np.mean(e**2))), float(np.max(e))
