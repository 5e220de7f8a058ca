"""Figures of a plan against its motor: envelope margins and copper-loss energy."""

from __future__ import annotations

from typing import Any

import numpy as np

from sphere_ocp.ocp.problem.sections import MotorSpec
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.state import WHEEL_RATES


def state_point_speeds(result: OcpResult) -> np.ndarray:
    """Wheel speeds (q7', q8', q9') [rad/s] at every state point of each interval:
    the mesh point X_k and the scheme's state points, (N, 1 + ns, 3)."""
    return np.concatenate([result.X[:-1, None, WHEEL_RATES], result.Xs[:, :, WHEEL_RATES]], axis=1)


def envelope_margins(result: OcpResult, motor: MotorSpec) -> np.ndarray:
    """``torque_limit(w) - |tau|`` [N m] at every state point, (N, 1 + ns, 3).

    The torque of interval k is held at all its state points, where the planner
    imposes the envelope; >= 0 (to the solver's tolerance) for a feasible plan.
    """
    return motor.geared.torque_margin(state_point_speeds(result), result.U[:, None, :])


def copper_loss_energy(result: OcpResult, motor: MotorSpec) -> float:
    """``int sum_j R_m (tau_j / (G eta k_t))^2 dt`` [J] of the piecewise-constant torques."""
    h = np.diff(result.t)
    return float(motor.geared.copper_coefficient * np.sum(h * np.sum(result.U**2, axis=1)))


def motor_summary(result: OcpResult, motor: MotorSpec) -> dict[str, Any]:
    """The ``motor`` entry of ``solve_info.json``.

    ``min_envelope_margin_Nm`` is the least :func:`envelope_margins` [N m];
    ``min_envelope_margin_rel`` is it over the current-limit torque [-].
    """
    marg = envelope_margins(result, motor)
    return {
        **motor.to_dict(),
        "min_envelope_margin_Nm": float(np.min(marg)),
        "min_envelope_margin_rel": float(np.min(marg) / motor.geared.current_limit_torque),
        "copper_loss_J": copper_loss_energy(result, motor),
    }
