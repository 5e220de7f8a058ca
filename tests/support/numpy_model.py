"""An independent NumPy implementation of the robot's forward dynamics (a test oracle).

:func:`numpy_forward_dynamics` implements docs/model.md separately from the
CasADi model: body-by-body Kane sums with numerical matrices and an LU solve,
where the model builds the closed-form composite symbolically and solves by
LDL^T. ``tests/test_bench_numpy_baseline.py`` checks the two against each
other, and ``benchmarks/bench_eval.py`` times it as its NumPy baseline (it
loads this file by its path).

The module takes the robot's numbers from any object with the attributes of
:class:`sphere_ocp.model.RobotParams` and imports nothing from ``sphere_ocp``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sphere_ocp.model.params import RobotParams

__all__ = ["numpy_forward_dynamics"]


def _rot(axis: int, ang: np.ndarray) -> np.ndarray:
    """Batched rotation matrices (N, 3, 3) about coordinate axis ``axis`` by ``ang`` (N,)."""
    c, s = np.cos(ang), np.sin(ang)
    out = np.zeros(ang.shape + (3, 3))
    i, j = [k for k in range(3) if k != axis]
    out[:, axis, axis] = 1.0
    out[:, i, i] = c
    out[:, j, j] = c
    # Right-handed: -s above the diagonal for x (rows y, z) and z (rows x, y); y is the other way.
    sign = -1.0 if axis == 1 else 1.0
    out[:, i, j] = -sign * s
    out[:, j, i] = sign * s
    return out


def _skew(c: np.ndarray) -> np.ndarray:
    """Cross-product matrix of a constant 3-vector."""
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


def _tmul(P: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``P[n].T @ x[n]`` for partial velocities P (N, 3, 6) and vectors x (N, 3)."""
    return (x[:, None, :] @ P)[:, 0, :]


def _quad(P: np.ndarray, J: np.ndarray | float) -> np.ndarray:
    """``P[n].T @ J @ P[n]`` (N, 6, 6) for a constant J (3x3 matrix or scalar)."""
    JP = P * J if np.isscalar(J) else J @ P
    return np.transpose(P, (0, 2, 1)) @ JP


def numpy_forward_dynamics(
    params: RobotParams, q: np.ndarray, dq: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """Forward dynamics of the robot in plain NumPy, vectorised over a batch.

    An implementation of docs/model.md separate from the CasADi one: Kane's
    method in the platform frame {1} with the singularity-free speeds
    ``v = (x', y', w2z, q7', q8', q9')``, summed body by body (shell, platform,
    each wheel as a point mass plus a rotor) with numerical matrices instead of
    the closed-form composite, ``D v' = Q - Cdq - G`` solved by LU
    (``np.linalg.solve``), then mapped back to the paper's speeds.

    Parameters
    ----------
    params : RobotParams
        The robot.
    q : ndarray (N, 5)
        (q1, ..., q5) [rad].
    dq : ndarray (N, 6)
        (x', y' [m/s], q4', q7', q8', q9' [rad/s]).
    tau : ndarray (N, 3)
        Motor torques of wheels 7, 8, 9 [N m].

    Returns
    -------
    ndarray (N, 6)
        ddq = (x'', y'' [m/s^2], q4'', q7'', q8'', q9'' [rad/s^2]).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    dq = np.atleast_2d(np.asarray(dq, dtype=float))
    tau = np.atleast_2d(np.asarray(tau, dtype=float))
    n = q.shape[0]
    r, l_, R, g = params.r, params.l, params.R, params.g
    sa, cal = math.sin(params.alpha), math.cos(params.alpha)
    psi = params.psi0 + np.arange(3) * (2.0 * math.pi / 3.0)
    centres = l_ * np.stack([cal * np.cos(psi), cal * np.sin(psi), np.full(3, sa)], axis=1)
    axes = np.stack([-sa * np.cos(psi), -sa * np.sin(psi), np.full(3, cal)], axis=1)  # rows a_j
    jt, ja = params.J_B3

    # Paper's speeds -> singularity-free speeds: w2z = q4' + sin(q5) q6',
    # with R cos(q5) q6' = c4 x' + s4 y' and R q5' = s4 x' - c4 y' (rolling).
    xd, yd, q4d = dq[:, 0], dq[:, 1], dq[:, 2]
    s4, c4 = np.sin(q[:, 3]), np.cos(q[:, 3])
    c5, t5 = np.cos(q[:, 4]), np.tan(q[:, 4])
    fwd = c4 * xd + s4 * yd
    q5d = (s4 * xd - c4 * yd) / R
    v = dq.copy()
    v[:, 2] = q4d + t5 * fwd / R

    # Kinematics in {1}. Rolling: w2 (world) = E v[0:3]. Wheel contacts:
    # A (w2 - w1) = (r / R) (q7', q8', q9') with A the rows a_j, all in {1}.
    R01 = _rot(2, q[:, 0]) @ _rot(0, q[:, 1]) @ _rot(1, q[:, 2])
    Rt = np.transpose(R01, (0, 2, 1))
    E = np.array([[0.0, -1.0 / R, 0.0], [1.0 / R, 0.0, 0.0], [0.0, 0.0, 1.0]])
    Pw = np.empty((n, 3, 6))  # partial angular velocities of the platform
    Pw[:, :, :3] = Rt @ E
    Pw[:, :, 3:] = -(r / R) * np.linalg.inv(axes)
    PvO = np.zeros((n, 3, 6))  # partial velocities of the shell centre O, in {1}
    PvO[:, :, :2] = Rt[:, :, :2]
    w2b = (Pw[:, :, :3] @ v[:, :3, None])[..., 0]
    w1 = (Pw @ v[:, :, None])[..., 0]
    # d/dt w1 = Pw v' + beta: the columns Rt E turn with -[w1]x.
    beta = np.cross(w2b, w1)
    ghat = Rt[:, :, 2]  # world up in {1}

    D = np.zeros((n, 6, 6))
    Cdq = np.zeros((n, 6))
    G = np.zeros((n, 6))
    Q = np.zeros((n, 6))

    def point_mass(m: float, c: np.ndarray) -> None:
        """A mass at the point ``c`` fixed in {1}: a_c = P_c v' + beta x c + w1 x (w1 x c)."""
        nonlocal D, Cdq, G
        Pc = PvO - _skew(c) @ Pw
        rem = np.cross(beta, c) + np.cross(w1, np.cross(w1, c))
        D = D + _quad(Pc, m)
        Cdq = Cdq + m * _tmul(Pc, rem)
        G = G + m * g * _tmul(Pc, ghat)  # gravity -m g ghat, moved to the left-hand side

    # Shell: mass m2 at O, isotropic inertia J2, angular velocity E v[0:3] (constant map).
    E6 = np.zeros((3, 6))
    E6[:, :3] = E
    D = D + params.m2 * (PvO.transpose(0, 2, 1) @ PvO) + params.J_B2 * (E6.T @ E6)

    # Platform: mass m1 at (0, 0, -L1), inertia J_B1 about its centre of gravity.
    J1 = np.array(params.J_B1)
    point_mass(params.m1, np.array([0.0, 0.0, -params.L1]))
    D = D + _quad(Pw, J1)
    Cdq = Cdq + _tmul(Pw, beta @ J1.T + np.cross(w1, w1 @ J1.T))

    # Wheels: mass m3 at l u_j; rotor with inertia Jt I + (Ja - Jt) a a^T (constant in {1}),
    # angular velocity w = w1 + q_{6+j}' a_j. Inertial rate of change of its momentum J w:
    # J w' + [w1]x J w - J [w1]x w, with w' = P v' + beta + q_{6+j}' (w1 x a_j).
    for j in range(3):
        a = axes[j]
        point_mass(params.m3, centres[j])
        Jw = jt * np.eye(3) + (ja - jt) * np.outer(a, a)
        Pj = Pw.copy()
        Pj[:, :, 3 + j] += a
        spin = v[:, 3 + j, None]
        om = w1 + spin * a
        rem = (
            (beta + spin * np.cross(w1, a)) @ Jw.T
            + np.cross(w1, om @ Jw.T)
            - np.cross(w1, om) @ Jw.T
        )
        D = D + _quad(Pj, Jw)
        Cdq = Cdq + _tmul(Pj, rem)
        # Motor: +tau_j a_j on the wheel, -tau_j a_j on the platform.
        torque = tau[:, j, None] * a
        Q = Q + _tmul(Pj, torque) - _tmul(Pw, torque)

    vdot = np.linalg.solve(D, (Q - Cdq - G)[..., None])[..., 0]

    # Back to the paper's speeds: q4'' = w2z' - d/dt(tan(q5) fwd / R).
    fwd_dot = c4 * vdot[:, 0] + s4 * vdot[:, 1] + q4d * (c4 * yd - s4 * xd)
    ddq = vdot.copy()
    ddq[:, 2] = vdot[:, 2] - (q5d * fwd / c5**2 + t5 * fwd_dot) / R
    return ddq
