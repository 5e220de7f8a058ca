"""The heading quantities of the cost (CasADi) and the shell's Euler angles (numpy).

A heading kind reads w2z (``spin``), q1 (``platform_yaw``) or the shell's Euler
heading q4 (``shell_q4``, undefined near the gimbal point |q5| = 90 deg).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.schema import CERTIFICATE_Q4_MAX_Q5_DEG
from sphere_ocp.state import (
    INDEX,
    QUAT,
    W2Z,
)


def heading_q4(quat):
    """Shell heading ``q4 = atan2(-R02[0,1], R02[1,1])`` (CasADi symbols), scale-free in quat."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return ca.atan2(-2 * (x * y - w * z), w * w - x * x + y * y - z * z)


def heading_value(kind: str, X):
    """The heading quantity of a heading ``kind`` from the state ``X`` (18, CasADi):
    w2z (``spin``), q1 (``platform_yaw``) or q4 (``shell_q4``)."""
    if kind == "spin":
        return X[W2Z]
    if kind == "platform_yaw":
        return X[INDEX["q1"]]
    if kind == "shell_q4":
        return heading_q4(X[QUAT])
    raise ValueError(f"unknown heading kind {kind!r}")


#: |q5| [deg] beyond which the shell's Euler heading q4 is taken as undefined (the
#: certificate's limit too): the plan is near the gimbal point q5 = +-90 deg, where
#: atan2's arguments both vanish.
GIMBAL_LIMIT_DEG = CERTIFICATE_Q4_MAX_Q5_DEG


def heading_chart_error(problem: OcpProblem, X: np.ndarray) -> str:
    """Why a plan's heading term is ill-posed, or "" (model-spec, "Heading").

    Under ``heading.kind: shell_q4`` a plan whose shell reaches |q5| > 80 deg holds a
    chart coordinate near its singularity; the message names the setting to change.
    """
    hd = problem.heading_term
    if hd is None or hd.kind != "shell_q4" or len(X) == 0:
        return ""
    q5 = np.degrees(np.max(np.abs(shell_angles(X[:, QUAT])[:, 1])))
    if q5 <= GIMBAL_LIMIT_DEG:
        return ""
    return (
        f"the shell reaches |q5| = {q5:.1f} deg, past {GIMBAL_LIMIT_DEG:g} deg, where the "
        "heading kind 'shell_q4' (the shell's Euler heading q4) is undefined; set "
        "heading.kind to 'spin' (or 'platform_yaw') in the problem's heading section"
    )


def shell_angles(quat: np.ndarray) -> np.ndarray:
    """``(q4, q5, q6)`` of R02 = Rz(q4) Rx(q5) Ry(q6) from quaternions ``(n, 4)`` (normalised)."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    r01 = 2 * (x * y - w * z)
    r11 = 1 - 2 * (x * x + z * z)
    r21 = 2 * (y * z + w * x)
    r20 = 2 * (x * z - w * y)
    r22 = 1 - 2 * (x * x + y * y)
    return np.column_stack(
        [np.arctan2(-r01, r11), np.arcsin(np.clip(r21, -1, 1)), np.arctan2(-r20, r22)]
    )
