"""The model at the control rate, its linearisation along a plan, and the error state.

A controller that samples at ``dt`` sees the model as a map from one sample to the
next with the torque held (zero-order hold). :class:`DiscreteDynamics` is that map,
classical RK4 with a few substeps over the compiled ODE of :mod:`sphere_ocp.model.ode`,
and its Jacobians by CasADi's automatic differentiation (exact for the RK4 map).

The error state (12 entries, :data:`ERROR_NAMES`) keeps what feedback can and should
act on: x, y, the platform angles, the shell's spin angle about the world vertical
and the six speeds. It leaves out the shell's tilt, tied to the position by rolling
(``x - R theta_y`` is an uncontrollable mode at eigenvalue 1), and the wheel angles,
which are cyclic: no rate in the model depends on them. The speeds' and the platform
angles' rates depend only on the platform angles, the speeds and the torques, so the
block (x, y, platform angles, speeds) of the reduced model is exact; the spin angle's
rate also has a term in the tilt error (``(w_plan x dtheta)_z``), which the reduced
model sets to zero at each sample.

The spin error is the vertical component of the rotation vector of
``q_meas (x) conj(q_plan)``: the quaternion maps shell to world, so this rotation is
the error expressed in the world frame, and its z component is the error's turn about
the world vertical (to first order, ``2 e_z`` of the error quaternion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.ode import state_derivative_p
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, SPEEDS, XY

__all__ = [
    "ERROR_NAMES",
    "E_PLATFORM",
    "E_SPEEDS",
    "E_SPIN",
    "E_XY",
    "MAX_SUBSTEP_S",
    "N_ERROR",
    "DiscreteDynamics",
    "ReducedModel",
    "apply_error",
    "error_lift",
    "error_projection",
    "error_state",
    "linearise",
    "spin_error",
]

ERROR_NAMES: tuple[str, ...] = (
    "x", "y", "q1", "q2", "q3", "spin", "dx", "dy", "w2z", "dq7", "dq8", "dq9",
)  # fmt: skip
"""Names of the error state's entries, in order (units: m, rad, rad, m/s, rad/s)."""

N_ERROR: int = len(ERROR_NAMES)

#: Within the error state: the parts, in the order of :data:`ERROR_NAMES`.
E_XY = slice(0, 2)
E_PLATFORM = slice(2, 5)
E_SPIN = 5
E_SPEEDS = slice(6, 12)

#: The longest RK4 substep by default [s]: the step's Jacobians then agree with a fine
#: integration far below anything that changes the gains (the tests check the step).
MAX_SUBSTEP_S = 0.005

_Q1 = PLATFORM.start  # the platform's yaw, the one angle whose error is wrapped


# ------------------------------------------------------------------ quaternions
def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a (x) b`` of scalar-first quaternions, (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def spin_error(q_meas, q_plan) -> np.ndarray:
    """The shell's spin error about the world vertical [rad], (...,).

    The z component of the rotation vector of ``q_meas (x) conj(q_plan)`` (the error
    rotation in the world frame), taken the short way round. Both quaternions may be
    off unit norm: the result does not depend on their norms.
    """
    err = _qmul(np.asarray(q_meas, dtype=float), _conj(np.asarray(q_plan, dtype=float)))
    err = np.where(err[..., :1] < 0.0, -err, err)  # q and -q: the same rotation
    w, vz = err[..., 0], err[..., 3]
    s = np.linalg.norm(err[..., 1:], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(s > 1e-9 * np.abs(w), 2.0 * np.arctan2(s, w) / s, 2.0 / w)
    return scale * vz


# ------------------------------------------------------------------ error state
def error_state(x, x_plan) -> np.ndarray:
    """The reduced error of measured states ``x`` about planned ``x_plan``, (..., 12).

    Entries as in :data:`ERROR_NAMES`: differences of x, y, the platform angles (the
    yaw q1's wrapped to [-pi, pi)) and the speeds, and :func:`spin_error` of the
    quaternions. Shapes (18,) or (n, 18), broadcast against each other.
    """
    x = np.asarray(x, dtype=float)
    xp = np.asarray(x_plan, dtype=float)
    d = x - xp
    d[..., _Q1] = (d[..., _Q1] + np.pi) % (2.0 * np.pi) - np.pi
    spin = spin_error(x[..., QUAT], xp[..., QUAT])
    return np.concatenate([d[..., XY], d[..., PLATFORM], spin[..., None], d[..., SPEEDS]], axis=-1)


def apply_error(x_plan, e) -> np.ndarray:
    """The full state whose :func:`error_state` about ``x_plan`` is ``e``.

    Tilt and wheel angles are the plan's; the quaternion is the plan's turned about the
    world vertical by the spin error. Shapes (18,)/(12,) or batched.
    """
    xp = np.asarray(x_plan, dtype=float)
    e = np.asarray(e, dtype=float)
    x = np.array(np.broadcast_to(xp, e.shape[:-1] + (N_STATE,)), dtype=float)
    x[..., XY] += e[..., E_XY]
    x[..., PLATFORM] += e[..., E_PLATFORM]
    x[..., SPEEDS] += e[..., E_SPEEDS]
    half = 0.5 * e[..., E_SPIN]
    turn = np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=-1)
    x[..., QUAT] = _qmul(turn, x[..., QUAT])
    return x


def error_projection(x_plan) -> np.ndarray:
    """``d error_state(x, x_plan) / dx`` at ``x = x_plan``, (12, 18) or (n, 12, 18)."""
    xp = np.asarray(x_plan, dtype=float)
    E = np.zeros(xp.shape[:-1] + (N_ERROR, N_STATE))
    _identity_rows(E)
    w, qx, qy, qz = np.moveaxis(xp[..., QUAT], -1, 0)
    n2 = w * w + qx * qx + qy * qy + qz * qz
    # spin ~ 2 (dq (x) conj(q))_z / |q|^2, linear in the perturbation dq.
    E[..., E_SPIN, QUAT] = 2.0 * np.stack([-qz, -qy, qx, w], axis=-1) / n2[..., None]
    return E


def error_lift(x_plan) -> np.ndarray:
    """The full perturbation of a reduced error, (18, 12) or (n, 18, 12).

    The derivative of :func:`apply_error` in ``e`` at zero: no tilt and no wheel-angle
    perturbation; the spin turns the quaternion by ``1/2 (0, 0, 0, 1) (x) q``.
    ``error_projection(x) @ error_lift(x)`` is the identity.
    """
    xp = np.asarray(x_plan, dtype=float)
    L = np.zeros(xp.shape[:-1] + (N_ERROR, N_STATE))
    _identity_rows(L)
    L = np.swapaxes(L, -1, -2)
    w, qx, qy, qz = np.moveaxis(xp[..., QUAT], -1, 0)
    L[..., QUAT, E_SPIN] = 0.5 * np.stack([-qz, -qy, qx, w], axis=-1)
    return L


def _identity_rows(E: np.ndarray) -> None:
    """Ones where an error entry is a plain difference of a state entry."""
    for e_part, x_part in ((E_XY, XY), (E_PLATFORM, PLATFORM), (E_SPEEDS, SPEEDS)):
        rows = range(e_part.start, e_part.stop)
        cols = range(x_part.start, x_part.stop)
        for i, j in zip(rows, cols, strict=True):
            E[..., i, j] = 1.0


# ------------------------------------------------------------------ the discrete model
class DiscreteDynamics:
    """One control period ``dt`` of a robot's model with the torque held.

    Classical RK4 with ``substeps`` equal steps over the compiled ODE (the library the
    simulations use, cached); the Jacobians are CasADi's exact derivatives of that RK4
    map. Every method works on batches, one CasADi map call per batch.

    Parameters
    ----------
    robot : SphereRobot
        The model (with its drive's rotors, if it has a drive).
    dt : float
        The control period [s].
    substeps : int, optional
        RK4 steps per period; default the fewest of at most :data:`MAX_SUBSTEP_S`.
    compile : bool
        Evaluate the ODE as compiled C; False: CasADi's virtual machine.
    """

    def __init__(
        self,
        robot: SphereRobot,
        dt: float,
        *,
        substeps: int | None = None,
        compile: bool = True,
    ):
        if not dt > 0.0:
            raise ValueError(f"dt must be positive; got {dt}")
        if substeps is None:
            substeps = max(1, math.ceil(dt / MAX_SUBSTEP_S - 1e-9))
        if substeps < 1:
            raise ValueError(f"substeps must be at least 1; got {substeps}")
        self.dt = float(dt)
        self.substeps = int(substeps)
        drive = robot.p_drive is not None
        f = compile_function(
            state_derivative_p(drive), derivatives=1, compile=compile, fallback=True
        )
        params = [ca.DM(robot.p_robot)]
        if robot.p_drive is not None:
            params.append(ca.DM(robot.p_drive))
        X = ca.MX.sym("X", N_STATE)
        u = ca.MX.sym("u", 3)
        h = self.dt / self.substeps
        x = X
        for _ in range(self.substeps):
            k1 = f(x, u, *params)
            k2 = f(x + 0.5 * h * k1, u, *params)
            k3 = f(x + 0.5 * h * k2, u, *params)
            k4 = f(x + h * k3, u, *params)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self._step = ca.Function("tvlqr_step", [X, u], [x], ["X", "u"], ["X_next"])
        self._jac = ca.Function(
            "tvlqr_step_jac",
            [X, u],
            [x, ca.jacobian(x, X), ca.jacobian(x, u)],
            ["X", "u"],
            ["X_next", "A", "B"],
        )
        self._maps: dict[tuple[str, int], ca.Function] = {}

    def _mapped(self, which: str, n: int) -> ca.Function:
        key = (which, n)
        if key not in self._maps:
            self._maps[key] = (self._step if which == "step" else self._jac).map(n)
        return self._maps[key]

    def step(self, X, u) -> np.ndarray:
        """States one period later, (n, 18), from states (n, 18) and torques (n, 3)
        (or single (18,) and (3,): then (18,))."""
        Xb, ub, single = _batch(X, u)
        out = self._mapped("step", len(Xb))(Xb.T, ub.T)
        res = np.array(out).T
        return res[0] if single else res

    def jacobians(self, X, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(X_next (n, 18), A (n, 18, 18), B (n, 18, 3))``: the step and its
        derivatives in the state and the torque (single inputs give unbatched arrays)."""
        Xb, ub, single = _batch(X, u)
        n = len(Xb)
        Xn, A, B = self._mapped("jac", n)(Xb.T, ub.T)
        Xn = np.array(Xn).T
        A = np.array(A).reshape(N_STATE, n, N_STATE).transpose(1, 0, 2)
        B = np.array(B).reshape(N_STATE, n, 3).transpose(1, 0, 2)
        if single:
            return Xn[0], A[0], B[0]
        return Xn, A, B


def _batch(X, u) -> tuple[np.ndarray, np.ndarray, bool]:
    X = np.asarray(X, dtype=float)
    u = np.asarray(u, dtype=float)
    single = X.ndim == 1
    Xb = np.atleast_2d(X)
    ub = np.broadcast_to(np.atleast_2d(u), (len(Xb), 3))
    return Xb, np.ascontiguousarray(ub), single


# ------------------------------------------------------------------ along a plan
@dataclass(frozen=True)
class ReducedModel:
    """The linearised discrete model in the error state, one entry per sample.

    ``e[k+1] = A[k] e[k] + B[k] (u[k] - u_plan[k])`` to first order, with ``e`` the
    :func:`error_state` about the nominal trajectory.

    Attributes
    ----------
    A : (n, 12, 12)
    B : (n, 12, 3)
    x_next : (n, 18)
        The model's state one period after each sample under the planned torque (the
        nominal successor the error at k+1 is measured against).
    """

    A: np.ndarray
    B: np.ndarray
    x_next: np.ndarray


def linearise(dynamics: DiscreteDynamics, x_plan, u_plan) -> ReducedModel:
    """The reduced model along states ``x_plan`` (n, 18) and torques ``u_plan`` (n, 3).

    ``A_k = E(x_next_k) A_full_k L(x_k)`` and ``B_k = E(x_next_k) B_full_k``: the full
    Jacobians of the step, entered through :func:`error_lift` at the sample and left
    through :func:`error_projection` at the nominal successor.
    """
    x_plan = np.atleast_2d(np.asarray(x_plan, dtype=float))
    Xn, A, B = dynamics.jacobians(x_plan, u_plan)
    E = error_projection(Xn)
    L = error_lift(x_plan)
    return ReducedModel(A=E @ A @ L, B=E @ B, x_next=Xn)
