"""The energy a plan takes, per wheel 7, 8, 9: positive work, net work, copper loss.

The integrals are exact on the plan itself, not sampled. On mesh interval k the
torque ``tau_j`` is constant and the wheel rate ``q_{6+j}'`` is a state, so on the
collocation polynomial it is the polynomial ``w(s) = X_k + h sum_l F_l I_l(s)`` of
the interval's fraction ``s`` (:meth:`sphere_ocp.ocp.solving.result.OcpResult.sample`). Then

* ``net_work_J``: ``tau_j h int_0^1 w(s) ds``, the polynomial's integral;
* ``positive_work_J``: the same integral over the parts of [0, 1] where
  ``tau_j w(s) > 0``, split at the real roots of ``w`` (``numpy`` companion-matrix
  roots), so the kink of ``max(0, .)`` costs no accuracy;
* ``copper_loss_J``: ``R_m (tau_j / (G eta k_t))^2 h``, exact for a constant torque.

A quadrature on the 100 Hz samples would be off by the kinks of ``max(0, .)`` and by
the torque's steps between samples (first order in the sample spacing); these are
exact up to rounding, so the figures agree with the planner's own cost terms.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly

from sphere_ocp.ocp.problem.sections import MotorSpec
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.schema import ENERGY_SUMMARY_KEYS
from sphere_ocp.state import WHEEL_RATES

ENERGY_KEYS = ENERGY_SUMMARY_KEYS
"""The per-wheel energy keys (:data:`sphere_ocp.schema.ENERGY_SUMMARY_KEYS`)."""


def wheel_rate_polynomials(result: OcpResult) -> np.ndarray:
    """Coefficients (ascending, in the interval fraction s in [0, 1]) of the wheel
    rates ``q7', q8', q9'`` [rad/s] on each mesh interval: (N, 3, degree + 1)."""
    ib = make_scheme(result.scheme, result.degree).integrated_basis()
    deg = max(len(c) for c in ib)
    h = np.diff(result.t)
    coef = np.zeros((result.N, 3, deg))
    coef[:, :, 0] = result.X[:-1, WHEEL_RATES]
    for l, c in enumerate(ib):
        Fl = result.F[:, l, WHEEL_RATES]  # (N, 3)
        coef[:, :, : len(c)] += h[:, None, None] * Fl[:, :, None] * np.asarray(c)[None, None, :]
    return coef


def _positive_part_integral(c: np.ndarray, sign: float) -> float:
    """``int_0^1 max(0, sign * w(s)) ds`` of the polynomial ``w`` (coefficients ``c``)."""
    if not sign != 0.0:  # zero torque (or NaN: left to the caller's product)
        return 0.0 if sign == 0.0 else float("nan")
    if not np.all(np.isfinite(c)):
        return float("nan")
    c = np.trim_zeros(c, "b")
    if c.size == 0:
        return 0.0
    cuts = [0.0, 1.0]
    if c.size > 1:
        r = npoly.polyroots(c)
        real = r[np.abs(r.imag) <= 1e-12 * max(1.0, float(np.max(np.abs(r))))].real
        cuts += [float(v) for v in real if 0.0 < v < 1.0]
    cuts = sorted(cuts)
    ci = npoly.polyint(c)
    total = 0.0
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        piece = sign * float(npoly.polyval(b, ci) - npoly.polyval(a, ci))
        if piece > 0.0:
            total += piece
    return total


def wheel_energy(result: OcpResult, motor: MotorSpec | None = None) -> dict[str, Any]:
    """``positive_work_J``, ``net_work_J`` and ``copper_loss_J`` of a plan, per wheel.

    Parameters
    ----------
    result : OcpResult
        The plan (its mesh, torques and collocation polynomial).
    motor : MotorSpec, optional
        The wheels' motor; without one ``copper_loss_J`` is None.

    Returns
    -------
    dict
        :data:`ENERGY_KEYS` -> a list of 3 floats [J] for wheels 7, 8, 9 (the copper
        loss None without a motor). The work is the motor's, ``int tau_j q_{6+j}' dt``
        (the integral of the CSV's ``power`` column).
    """
    coef = wheel_rate_polynomials(result)
    h = np.diff(result.t)
    U = np.asarray(result.U, dtype=float)
    N = result.N
    deg = coef.shape[2]
    mean = coef @ (1.0 / np.arange(1, deg + 1))  # int_0^1 w ds, (N, 3)
    net = np.sum(h[:, None] * U * mean, axis=0)
    pos = np.zeros(3)
    for k in range(N):
        for j in range(3):
            pos[j] += h[k] * abs(U[k, j]) * _positive_part_integral(coef[k, j], np.sign(U[k, j]))
    copper = None
    if motor is not None:
        c = motor.geared.copper_coefficient
        copper = [float(v) for v in c * np.sum(h[:, None] * U**2, axis=0)]
    return {
        "positive_work_J": [float(v) for v in pos],
        "net_work_J": [float(v) for v in net],
        "copper_loss_J": copper,
    }
