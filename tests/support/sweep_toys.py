"""Point functions for the sweep-engine tests (importable by spawned workers)."""

from __future__ import annotations

import time

import numpy as np

from sphere_ocp.sweep.engine import casadi_blas


def toy_point(payload, point, warm):
    """Deterministic in (values, warm); hands on a running sum along the chain."""
    v = point.as_dict()
    x = sum(val * (i + 1) for i, val in enumerate(v.values()))
    acc = (warm or 0.0) + x
    # a little linear algebra, so BLAS threading would show up if it mattered
    a = np.linspace(1.0, 2.0, 64).reshape(8, 8) + np.eye(8) * x
    det = float(np.linalg.det(a))
    time.sleep(payload.get("sleep", 0.0))
    row = {
        "success": True,
        "status": "ok",
        "value": acc,
        "det": det,
        # what CasADi's own OpenBLAS (IPOPT's) actually runs with in this worker
        "blas_threads": str(casadi_blas().openblas_get_num_threads()),
    }
    return row, acc


def failing_point(payload, point, warm):
    if point.index == payload["fail_at"]:
        raise RuntimeError("boom")
    return toy_point(payload, point, warm)


def planner_toy_point(payload, point, warm):
    """A stand-in for :func:`sphere_ocp.sweep.points.solve_point` (no solve): its numbers
    follow the point's problem, so a stale row would show; it names a motor."""
    from sphere_ocp.sweep.points import apply_point

    data = apply_point(payload, point.as_dict())
    n = float(data.get("discretisation", {}).get("N", 100))
    x = sum(point.as_dict().values())
    row = {"success": True, "status": "ok", "certificate_passed": True,
           "peak_tau_Nm": x * n, "rms_tau_Nm": x, "motor": "toy_motor", "ratio": 5.0,
           "motor_status": "ok"}  # fmt: skip
    return row, None
