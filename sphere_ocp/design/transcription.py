"""A scenario's lifted NLP as a function of the robot's design: the pieces the design NLP
(:mod:`sphere_ocp.design.nlp`) and the sensitivities (:mod:`sphere_ocp.design.sensitivity`)
share.

The planner's lifted transcription takes the robot, drive and motor numbers as the NLP
parameter ``p`` (:mod:`sphere_ocp.ocp.transcriptions.nlp_parameters`), but its compiled
per-interval Function marks them non-differentiable. :class:`DesignTranscription` is the
same NLP with derivatives in every input, so that the numbers can be decision variables
(co-design) or parameters of a parametric sensitivity.

:func:`design_parameters` maps the design quantities ``theta`` (the
:data:`PARAMETERS`, physical units, angles in degrees) to that ``p``:

* the geometry and the masses and inertias enter ``p_robot``;
* the gear ratio G of the design's motor enters ``p_drive = (G, J_rotor)`` (with rotor
  dynamics) and ``p_motor = (c, b, R_m / (G eta k_t)^2)``, the voltage line
  ``|tau| + c |w| <= b`` at the wheel with ``c = G^2 eta k_t k_e / R_m`` and
  ``b = G eta k_t V / R_m``;
* the current limit ``|tau| <= G eta k_t I_max`` becomes constraint rows
  (:func:`current_rows`): the planner imposes it as a bound on the torques, which cannot
  follow a decision variable.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.model.motor import GearedMotor
from sphere_ocp.model.params import N_DRIVE, N_PARAMS, PARAM_NAMES
from sphere_ocp.ocp.transcriptions.layout import NX
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.ocp.transcriptions.nlp_parameters import N_MOTOR
from sphere_ocp.state import WHEEL_RATES

#: Design quantities a sensitivity can be taken in, and a design variable can be (the
#: first five). Angles in degrees; ``ratio`` is the gear ratio of the design's motor.
VARIABLES = ("L1", "alpha_deg", "psi0_deg", "r", "ratio")
PARAMETERS = (
    *VARIABLES, "m1", "m2", "m3", "J_B1_xx", "J_B1_yy", "J_B1_zz", "J_B2", "J_B3_transverse",
    "J_B3_axial",
)  # fmt: skip
_P_INDEX = {n: i for i, n in enumerate(PARAM_NAMES)}
_DEG = {"alpha_deg": "alpha", "psi0_deg": "psi0"}


class DesignTranscription(Transcription):
    """The lifted transcription with derivatives in the robot's, drive's and motor's
    numbers (its per-interval Function differentiable in all inputs)."""

    #: IPOPT runs on it as on the lifted form (``registry.kind_of``).
    runs_as = "lifted"

    def structure(self) -> tuple:
        return (*super().structure(), "differentiable in p")

    def _interval_function(self) -> ca.Function:
        f = super()._interval_function()
        ins = f.sx_in()
        return ca.Function("ocp_interval_design", ins, f.call(ins), f.name_in(), f.name_out())


def theta_of(robot_p: np.ndarray, motor: GearedMotor | None) -> dict[str, float]:
    """The :data:`PARAMETERS` of a robot's ``p_robot`` and a motor (ratio 1 without)."""
    out: dict[str, float] = {}
    for name in PARAMETERS:
        if name == "ratio":
            out[name] = 1.0 if motor is None else float(motor.ratio)
        elif name in _DEG:
            out[name] = math.degrees(float(robot_p[_P_INDEX[_DEG[name]]]))
        else:
            out[name] = float(robot_p[_P_INDEX[name]])
    return out


def design_parameters(
    tr: Transcription,
    theta: Mapping[str, Any],
    motor: GearedMotor | None,
    rotor_dynamics: bool,
) -> tuple[Any, Any]:
    """``(p, current_limit)``: the NLP parameter vector of ``tr`` with ``theta`` (values
    by :data:`PARAMETERS` name, numbers or CasADi expressions; names left out keep the
    transcription's own values) in it, and the wheel's current-limit torque
    ``G eta k_t I_max`` (None without a motor)."""
    base = tr.nlp_parameter_values
    entries: list[Any] = [float(v) for v in base]
    for name, value in theta.items():
        if name == "ratio":
            continue
        if name in _DEG:
            entries[_P_INDEX[_DEG[name]]] = value * (math.pi / 180.0)
        else:
            entries[_P_INDEX[name]] = value
    limit = None
    if motor is not None:
        G = theta.get("ratio", motor.ratio)
        m, eta = motor.motor, motor.efficiency
        if rotor_dynamics:
            entries[N_PARAMS] = G
            entries[N_PARAMS + 1] = m.rotor_inertia
        o = N_PARAMS + N_DRIVE
        entries[o] = G**2 * eta * m.k_t * m.k_e / m.R_m
        entries[o + 1] = G * eta * m.k_t * m.V / m.R_m
        entries[o + 2] = m.R_m / (G * eta * m.k_t) ** 2
        assert N_MOTOR == 3
        limit = G * eta * m.k_t * m.I_max
    if any(isinstance(v, (ca.MX, ca.SX)) for v in entries):
        return ca.vertcat(*entries), limit
    return np.asarray(entries, dtype=float), limit


def torques(tr: Transcription, w: Any) -> Any:
    """The torques of decision vector ``w`` as an (N, 3) CasADi matrix (N x 3)."""
    lay = tr.layout
    sl = lay.slices()["U"]
    W = ca.reshape(w[: lay.N * lay.nb], lay.nb, lay.N)
    return W[sl, :].T


def mesh_states(tr: Transcription, w: Any) -> Any:
    """The states at the mesh points, (N+1, 18), of decision vector ``w``."""
    lay = tr.layout
    sl = lay.slices()["X"]
    W = ca.reshape(w[: lay.N * lay.nb], lay.nb, lay.N)
    XN = w[lay.N * lay.nb : lay.N * lay.nb + NX]
    return ca.horzcat(W[sl, :], XN).T


def steps(tr: Transcription, w: Any) -> tuple[Any, Any]:
    """``(h, T)``: the interval lengths (N,) and the horizon of ``w``."""
    lay = tr.layout
    if lay.free_time:
        W = ca.reshape(w[: lay.N * lay.nb], lay.nb, lay.N)
        T = W[lay.slices()["T"], :][0, lay.N - 1]
    else:
        T = tr._fixed_duration()
    return T * ca.DM(tr.dtau), T


def current_rows(tr: Transcription, w: Any, limit: Any) -> Any:
    """``tau / limit`` for every torque, (3N,): the current limit is ``[-1, 1]``."""
    return ca.vec(torques(tr, w)) / limit


def open_torque_bounds(tr: Transcription) -> None:
    """Bound the torques by ``limits.tau_max`` only (the current limit becomes rows)."""
    lay = tr.layout
    sl = lay.slices()["U"]
    tau_max = tr.problem.limits.tau_max
    lbx, ubx = tr.lbx.copy(), tr.ubx.copy()
    for k in range(lay.N):
        lbx[k * lay.nb + sl.start : k * lay.nb + sl.stop] = -tau_max
        ubx[k * lay.nb + sl.start : k * lay.nb + sl.stop] = tau_max
    tr.lbx, tr.ubx = lbx, ubx


def positive_work(tr: Transcription, w: Any, U: Any, h: Any) -> Any:
    """The quadrature of ``sum_j max(0, tau_j w_j)`` at the dynamics points [J] (its
    derivative is the active terms')."""
    lay, sc = tr.layout, tr.scheme
    W = ca.reshape(w[: lay.N * lay.nb], lay.nb, lay.N)
    sl = lay.slices()
    Xk = W[sl["X"], :]
    Xs = W[sl["Xs"], :]
    pts = ([Xk] if sc.left_is_dyn else []) + [Xs[NX * j : NX * (j + 1), :] for j in range(sc.ns)]
    total: Any = 0
    for l, Xl in enumerate(pts[: sc.nd]):
        rate = Xl[WHEEL_RATES.start : WHEEL_RATES.stop, :]
        total = total + float(sc.b[l]) * ca.mtimes(ca.sum1(ca.fmax(0, rate * U.T)), h)
    return total
