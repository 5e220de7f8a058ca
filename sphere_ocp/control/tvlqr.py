"""Time-varying LQR around a plan: the discrete Riccati recursion along its samples.

The plan is sampled at the control rate, ``t_k = t0 + k dt`` over [t0, t_end] (its end
included, as the loop's grid does); the
model's one-period map (:class:`~sphere_ocp.control.linearise.DiscreteDynamics`) is
linearised there in the 12-entry error state of :mod:`sphere_ocp.control.linearise`,
and the recursion runs backwards from a terminal cost. The law is

    u = u_plan(t) + K(t) e,    e = error_state(x_measured, x_plan(t)),

with the minus sign of the textbook ``u = -K e`` inside ``K``. ``u_plan`` is the plan's
torque at ``t`` (:meth:`Plan.torque`), switched at the plan's own mesh times; the
controller says so (``plan_feedforward``), so the loop switches it inside a step too.
``K`` and ``x_plan`` are the table rows of the control sample at or before ``t``
(held, so the tables reproduce the law on the sample grid). Past the plan's end: its
final state, zero torque and the last gain, which regulates about the final state.

At rest the vertical angular momentum and the inertia-weighted yaw of shell and platform
that it integrates are uncontrollable (internal torques cannot change them): the linear
closed loop keeps two eigenvalues at 1 there, whatever the gains. In motion rolling
couples them to the rest, weakly; the recursion's horizon is the plan's, so the gains
stay finite either way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from sphere_ocp.control.base import Plan
from sphere_ocp.control.linearise import (
    E_PLATFORM,
    E_SPEEDS,
    E_SPIN,
    E_XY,
    N_ERROR,
    DiscreteDynamics,
    ReducedModel,
    error_state,
    linearise,
)
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.problem.ocp_problem import model_of

__all__ = [
    "DEFAULT_TOLERANCES",
    "TOLERANCE_KEYS",
    "TVLQR",
    "bryson_weights",
    "riccati",
]

#: Acceptable errors for Bryson's rule (weight = 1 / tolerance^2): position [m],
#: platform angles [rad], shell spin [rad], speeds as a surface speed [m/s], torque
#: [N m] (None: the plan's ``tau_max``). The position is the goal: 2 cm, the largest
#: error a tracked plan should show. Angles and speeds are the means of moving, bounded
#: loosely (about 17 deg, twice a plan's typical top speed), which keeps the gains on the
#: noisiest measurements, the angles and the rates, low.
DEFAULT_TOLERANCES: dict[str, float | None] = {
    "position": 0.02,
    "angles": 0.3,
    "spin": 0.3,
    "speeds": 0.5,
    "torque": None,
}
TOLERANCE_KEYS: tuple[str, ...] = tuple(DEFAULT_TOLERANCES)

#: Length of the terminal cost's tail [s]: the default ``Qf`` is the cost-to-go of
#: regulating about the plan's last sample for this long.
DEFAULT_TAIL_S = 2.0

#: Times within this of a control sample or a mesh time count as at it [s] (a loop's
#: ``k / rate`` and the plan's mesh differ in the last bits).
_T_EPS = 1e-9


def bryson_weights(
    tau_max: float,
    shell_radius: float,
    wheel_radius: float,
    tolerances: Mapping[str, float | None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal ``Q`` (12, 12) and ``R`` (3, 3) by Bryson's rule, 1 / tolerance^2.

    ``tolerances`` overrides entries of :data:`DEFAULT_TOLERANCES` by name. The speed
    tolerance is a surface speed: ``v`` for x' and y', ``v / R`` for the shell's spin
    rate, ``v / r`` for the wheel rates (rim speed). The torque's defaults to
    ``tau_max``.
    """
    tol = dict(DEFAULT_TOLERANCES)
    for key, value in (tolerances or {}).items():
        if key not in tol:
            raise KeyError(f"unknown tolerance {key!r}; allowed: {', '.join(TOLERANCE_KEYS)}")
        tol[key] = value
    if tol["torque"] is None:
        tol["torque"] = tau_max
    val = {key: _positive(key, value) for key, value in tol.items()}
    v = val["speeds"]
    err = np.empty(N_ERROR)
    err[E_XY] = val["position"]
    err[E_PLATFORM] = val["angles"]
    err[E_SPIN] = val["spin"]
    err[E_SPEEDS] = [v, v, v / shell_radius, *(3 * [v / wheel_radius])]
    return np.diag(1.0 / err**2), np.eye(3) / val["torque"] ** 2


def _positive(key: str, value: object) -> float:
    """``value`` as a positive finite float, or a ValueError naming ``key``."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not (x > 0.0 and math.isfinite(x)):
        raise ValueError(f"tolerance {key!r} must be a positive number; got {value!r}")
    return x


def riccati(A, B, Q, R, Qf) -> tuple[np.ndarray, np.ndarray]:
    """The backward Riccati recursion of ``e[k+1] = A[k] e[k] + B[k] du[k]``.

    ``P_n = Qf``; ``G_k = (R + B'PB)^-1 B'PA`` and ``P_k = Q + G'RG + (A - BG)' P (A - BG)``
    (Joseph's form of ``Q + A'P(A - BG)``, symmetrised, so it stays positive
    semi-definite in floating point).

    Parameters
    ----------
    A : (n, m, m)
    B : (n, m, p)
    Q, Qf : (m, m)
    R : (p, p)

    Returns
    -------
    K : (n, p, m)
        The gains with the sign inside: ``du[k] = K[k] e[k]`` (``K = -G``).
    P : (n + 1, m, m)
        The cost-to-go matrices, ``P[n] = Qf``.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    n, m, p = B.shape
    K = np.empty((n, p, m))
    P = np.empty((n + 1, m, m))
    P[n] = 0.5 * (Qf + np.transpose(Qf))
    for k in range(n - 1, -1, -1):
        Pn = P[k + 1]
        BtP = B[k].T @ Pn
        G = np.linalg.solve(R + BtP @ B[k], BtP @ A[k])
        Acl = A[k] - B[k] @ G
        Pk = Q + G.T @ R @ G + Acl.T @ Pn @ Acl
        P[k] = 0.5 * (Pk + Pk.T)
        K[k] = -G
    return K, P


def _weight(name: str, M, size: int) -> np.ndarray:
    """A weight matrix: (size, size), finite, positive semi-definite; symmetrised."""
    M = np.asarray(M, dtype=float)
    if M.shape != (size, size):
        raise ValueError(f"{name} must be ({size}, {size}); got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} has entries that are not finite")
    M = 0.5 * (M + M.T)
    if np.linalg.eigvalsh(M).min() < -1e-12 * max(1.0, np.abs(M).max()):
        raise ValueError(f"{name} must be positive semi-definite")
    return M


class TVLQR:
    """Time-varying LQR tracking a plan (a :class:`~sphere_ocp.control.base.Controller`).

    Parameters
    ----------
    plan : Plan
    rate_hz : float
        Control rate; the tables have one row per period from t0, and one at t_end.
    Q, R, Qf : arrays, optional
        Weights on the error state (12, 12), the torque deviation (3, 3) and the final
        error (12, 12). Defaults: :func:`bryson_weights` of ``tolerances``; ``Qf`` the
        cost-to-go of ``tail_s`` seconds of regulation about the last sample.
    tolerances : mapping, optional
        Named acceptable errors for Bryson's rule (keys :data:`TOLERANCE_KEYS`); used
        where ``Q`` or ``R`` is not given.
    tail_s : float
        The default terminal cost's tail [s].
    substeps : int, optional
        RK4 substeps per period (default: steps of at most
        :data:`~sphere_ocp.control.linearise.MAX_SUBSTEP_S`).
    robot : SphereRobot, optional
        The controller's model; default the plan's (its rotors too, if modelled).
    compile : bool
        Evaluate the model as compiled C.

    Attributes
    ----------
    times : (n,) the control samples [s], ``t_end`` the last
    x_plan : (n, 18) planned states at them
    u_plan : (n, 3) planned torques from them on (the mesh interval's, a mesh time
        within 1e-9 s counted as passed; zero from ``t_end`` on)
    K : (n, 3, 12) gains, ``u = u_plan + K e``
    P : (n + 1, 12, 12) cost-to-go matrices (``P[n] = Qf``)
    model : ReducedModel, the linearisation (``A`` (n, 12, 12), ``B`` (n, 12, 3))
    Q, R, Qf : the weights used
    dt : float, the control period [s]
    """

    name = "tvlqr"
    plan_feedforward = True

    def __init__(
        self,
        plan: Plan,
        *,
        rate_hz: float = 100.0,
        Q=None,
        R=None,
        Qf=None,
        tolerances: Mapping[str, float | None] | None = None,
        tail_s: float = DEFAULT_TAIL_S,
        substeps: int | None = None,
        robot: SphereRobot | None = None,
        compile: bool = True,
    ):
        if not (rate_hz > 0.0 and math.isfinite(rate_hz)):
            raise ValueError(f"rate_hz must be a positive number; got {rate_hz}")
        if not tail_s >= 0.0:
            raise ValueError(f"tail_s must be >= 0; got {tail_s}")
        self.plan = plan
        self.dt = 1.0 / float(rate_hz)
        n = int(math.floor((plan.t_end - plan.t0) / self.dt + 1e-6)) + 1
        times = plan.t0 + self.dt * np.arange(n)
        if plan.t_end - times[-1] > _T_EPS:
            times = np.r_[times, plan.t_end]  # a last, shorter period
        self.times = times
        self.x_plan = plan.state(self.times)
        self.u_plan = self._planned_torque(self.times)

        model = model_of(plan.problem) if robot is None else robot
        Q0, R0 = bryson_weights(plan.tau_max, model.R, model.params.r, tolerances)
        self.Q = Q0 if Q is None else _weight("Q", Q, N_ERROR)
        self.R = R0 if R is None else _weight("R", R, 3)
        if np.any(np.linalg.eigvalsh(self.R) <= 0.0):
            raise ValueError("R must be positive definite")
        Qf_given = None if Qf is None else _weight("Qf", Qf, N_ERROR)

        self.dynamics = DiscreteDynamics(model, self.dt, substeps=substeps, compile=compile)
        self.model: ReducedModel = linearise(self.dynamics, self.x_plan, self.u_plan)
        if Qf_given is None:
            steps = int(round(tail_s / self.dt))
            A_end = np.repeat(self.model.A[-1:], steps, axis=0)
            B_end = np.repeat(self.model.B[-1:], steps, axis=0)
            self.Qf = riccati(A_end, B_end, self.Q, self.R, self.Q)[1][0]
        else:
            self.Qf = Qf_given
        self.K, self.P = riccati(self.model.A, self.model.B, self.Q, self.R, self.Qf)

    # ------------------------------------------------------------------ the law
    @staticmethod
    def error_state(x, x_plan) -> np.ndarray:
        """The 12-entry error the gains act on (see
        :func:`sphere_ocp.control.linearise.error_state`)."""
        return error_state(x, x_plan)

    def index(self, t: float) -> int:
        """The row of the control sample at or before ``t`` (a sample within 1e-9 s
        counted as reached; clamped to the tables)."""
        k = int(np.searchsorted(self.times, float(t) + _T_EPS, side="right")) - 1
        return min(max(k, 0), len(self.times) - 1)

    def _planned_torque(self, t) -> np.ndarray:
        """The plan's torque from ``t`` on, a mesh time within ``_T_EPS`` counted as
        passed (the table's; the law takes :meth:`Plan.torque` itself)."""
        return self.plan.torque(np.asarray(t, dtype=float) + _T_EPS)

    def law(self, t: float, x_measured, *, saturate: float | None = None) -> np.ndarray:
        """``plan.torque(t) + K_k error_state(x_measured, x_plan_k)``, (3,) [N m], with
        ``k`` the sample at or before ``t``.

        ``saturate``: clip each torque to [-saturate, saturate] (for example the plan's
        ``tau_max``); the loop saturates itself, so the default does not.
        """
        k = self.index(t)
        e = error_state(np.asarray(x_measured, dtype=float), self.x_plan[k])
        u = self.plan.torque(float(t))[0] + self.K[k] @ e
        if saturate is not None:
            u = np.clip(u, -float(saturate), float(saturate))
        return u

    def reset(self) -> None:
        """Nothing to reset: the law has no memory."""

    def __call__(self, t: float, x_measured: np.ndarray) -> np.ndarray:
        return self.law(t, x_measured)
