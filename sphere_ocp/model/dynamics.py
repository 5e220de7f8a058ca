"""Equations of motion by Kane's method, written in the platform frame {1}.

The core is the shell-singularity-free formulation with speeds
``v = (x', y', w2z, q7', q8', q9')``; the paper's speeds
``dq = (x', y', q4', q7', q8', q9')`` are a linear change of speeds of it
(:func:`paper_speed_map`). Both give ``D dv + Cdq + G = Q`` with
``Q = (0, 0, 0, tau7, tau8, tau9)``.

Derivation (docs/model.md has it in full):

* Rolling: ``w2 = E v`` in the world frame, ``E = [[0,-1/R,0],[1/R,0,0],[0,0,1]]``
  on the first three speeds; the shell centre moves with ``(x', y', 0)``.
* Wheel contacts ``R a_j . (w2 - w1) = r q_{6+j}'`` (vectors in {1}) give
  ``w1 = R01^T w2 + B w``, ``B = -(r/R) A^-1``, ``A`` the matrix of rows ``a_j``.
* Platform and wheels move as one composite about the shell centre O with
  mass ``m1 + 3 m3``, first moment ``s`` and inertia ``J_O``; the wheel spins
  add the terms in ``J_a``. The 120-degree wheel spacing makes
  ``sum u_j = 3 sin(alpha) e3`` and ``A^T A`` diagonal exactly; these identities
  are used in closed form.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from sphere_ocp.model.kinematics import euler_rates_from_body_rate, rot_zxy, skew, wheel_geometry


class ParamSymbols:
    """Named views of the 18-entry parameter vector (SX or DM)."""

    def __init__(self, P):
        self.P = P
        (
            self.r,
            self.l,
            self.L1,
            self.m1,
            self.m2,
            self.m3,
            jxx,
            jxy,
            jxz,
            jyy,
            jyz,
            jzz,
            self.J2,
            self.Jt,
            self.Ja,
            self.alpha,
            self.psi0,
            self.g,
        ) = (P[i] for i in range(18))
        self.J1 = ca.vertcat(
            ca.horzcat(jxx, jxy, jxz), ca.horzcat(jxy, jyy, jyz), ca.horzcat(jxz, jyz, jzz)
        )
        self.R = self.l + self.r
        self.u, self.a = wheel_geometry(self.alpha, self.psi0)
        sa, cal = ca.sin(self.alpha), ca.cos(self.alpha)
        # A has rows a_j^T; A^T A = diag(3/2 sa^2, 3/2 sa^2, 3 ca^2) for 120-deg spacing.
        A = self.a.T
        ainv = ca.diag(ca.vertcat(2 / (3 * sa**2), 2 / (3 * sa**2), 1 / (3 * cal**2)))
        self.A = A
        self.B = -(self.r / self.R) * ca.mtimes(ainv, A.T)
        # Composite of platform + wheels about O (in {1}).
        self.mc = self.m1 + 3 * self.m3
        self.sz = -self.m1 * self.L1 + 3 * self.m3 * self.l * sa
        # sum_j m3 l^2 (I - u u^T) + m1 L1^2 diag(1, 1, 0) + J1 + sum_j (Jt I + (Ja-Jt) a a^T)
        uu = ca.vertcat(1.5 * cal**2, 1.5 * cal**2, 3 * sa**2)
        aa = ca.vertcat(1.5 * sa**2, 1.5 * sa**2, 3 * cal**2)
        ml2 = self.m3 * self.l**2
        diag = (
            ml2 * (3 - uu)
            + self.m1 * self.L1**2 * ca.vertcat(1, 1, 0)
            + 3 * self.Jt
            + (self.Ja - self.Jt) * aa
        )
        self.JO = self.J1 + ca.diag(diag)


def sf_terms(p, v, P, drive=None):
    """Dynamics terms of the singularity-free formulation.

    Parameters
    ----------
    p : SX (3,)
        Platform angles (q1, q2, q3) [rad].
    v : SX (6,)
        Speeds (x' [m/s], y' [m/s], w2z [rad/s], q7', q8', q9' [rad/s]).
    P : SX or DM (18,)
        Parameter vector in the order of ``sphere_ocp.model.params.PARAM_NAMES``.
    drive : SX or DM (2,), optional
        ``(G, J_rotor)``: each wheel is driven through a gear of ratio G by a motor
        whose rotor (axial inertia J_rotor [kg m^2], axis parallel to a_j) spins at
        ``w1 + G q_{6+j}' a_j``. The rotor's mass and its inertia as if locked belong
        to the platform (m1, J_B1); the drive adds the spin and its coupling to the
        platform's rotation. ``tau`` stays the torque at the wheel (G times the
        motor's, ideal gear).

    Returns
    -------
    dict
        ``D`` (6x6), ``Cdq`` (6,), ``G`` (6,), ``T``, ``V``, ``w1`` (platform
        angular velocity in {1}), ``w2`` (shell angular velocity, world),
        ``R01``.
    """
    k = ParamSymbols(P)
    R01 = rot_zxy(p[0], p[1], p[2])
    Rt = R01.T
    ghat = Rt[:, 2]  # world up, in {1}
    w = v[3:6]
    # w2 (world) = E v[0:3];  columns of Rt E:
    e0 = Rt[:, 1] / k.R  # from x':  w2 += (0, x'/R, 0)
    e1 = -Rt[:, 0] / k.R  # from y':  w2 += (-y'/R, 0, 0)
    RtE = ca.horzcat(e0, e1, ghat)
    w2b = ca.mtimes(RtE, v[0:3])
    w1 = w2b + ca.mtimes(k.B, w)
    Pw = ca.horzcat(RtE, k.B)  # d w1 / d v (3x6)
    PvO = ca.horzcat(Rt[:, 0:2], ca.SX.zeros(3, 4))  # d vO / d v in {1}
    beta = ca.cross(w2b, w1)  # velocity part of the platform's angular acceleration
    s = ca.vertcat(0, 0, k.sz)
    S = skew(s)
    At = ca.horzcat(ca.SX.zeros(3, 3), k.a)  # sum_j a_j e_{3+j}^T
    I6w = ca.diag(ca.vertcat(0, 0, 0, 1, 1, 1))

    # Shell (translation m2, rotation J2 about the world axes).
    E = ca.SX(3, 6)
    E[0, 1] = -1 / k.R
    E[1, 0] = 1 / k.R
    E[2, 2] = 1
    D_shell = ca.diag(ca.vertcat(k.m2 + k.mc, k.m2 + k.mc, 0, 0, 0, 0)) + k.J2 * ca.mtimes(E.T, E)

    cross_term = ca.mtimes([Pw.T, S, PvO])
    # Spin of the wheels (and rotors) about a_j relative to the platform: coupling
    # coefficient c1 and own-axis coefficient c2 (c1 = c2 = J_a without drives).
    if drive is None:
        c1 = c2 = k.Ja
    else:
        c1 = k.Ja + drive[0] * drive[1]
        c2 = k.Ja + drive[0] ** 2 * drive[1]
    D = (
        D_shell
        + cross_term
        + cross_term.T
        + ca.mtimes([Pw.T, k.JO, Pw])
        + c1 * (ca.mtimes(Pw.T, At) + ca.mtimes(At.T, Pw))
        + c2 * I6w
    )
    spin = ca.mtimes(k.a, w)  # sum_j q_{6+j}' a_j
    lin = -ca.cross(s, beta) + ca.cross(w1, ca.cross(w1, s))
    ang = ca.mtimes(k.JO, beta) + ca.cross(w1, ca.mtimes(k.JO, w1)) + c1 * ca.cross(w1, spin)
    Cdq = (
        ca.mtimes(PvO.T, lin)
        + ca.mtimes(Pw.T, ang)
        + c1 * ca.vertcat(0, 0, 0, ca.mtimes(k.A, beta))
    )
    G = k.g * ca.mtimes(Pw.T, ca.cross(s, ghat))
    T = 0.5 * ca.dot(v, ca.mtimes(D, v))
    V = k.g * ca.dot(s, ghat)
    return {
        "D": D,
        "Cdq": Cdq,
        "G": G,
        "T": T,
        "V": V,
        "w1": w1,
        "w2": ca.mtimes(E, v),
        "R01": R01,
        "params": k,
    }


def spd_solve(D, b):
    """Solve ``D x = b`` for a symmetric positive definite ``D`` by an unpivoted LDL^T.

    Written out element by element so the generated code is a short straight line.
    """
    n = D.shape[0]
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    dinv: list[Any] = [None] * n
    d: list[Any] = [None] * n
    for j in range(n):
        dj = D[j, j]
        for m in range(j):
            dj = dj - L[j][m] * L[j][m] * d[m]
        d[j] = dj
        dinv[j] = 1 / dj
        for i in range(j + 1, n):
            lij = D[i, j]
            for m in range(j):
                lij = lij - L[i][m] * L[j][m] * d[m]
            L[i][j] = lij * dinv[j]
    y: list[Any] = [None] * n
    for i in range(n):
        yi = b[i]
        for m in range(i):
            yi = yi - L[i][m] * y[m]
        y[i] = yi
    x: list[Any] = [None] * n
    for i in reversed(range(n)):
        xi = y[i] * dinv[i]
        for m in range(i + 1, n):
            xi = xi - L[m][i] * x[m]
        x[i] = xi
    return ca.vertcat(*x)


def platform_rates(p, w1):
    """Platform Euler-angle rates (q1', q2', q3') from its body angular velocity."""
    return euler_rates_from_body_rate(p, w1)


def paper_speed_map(q, dq, R):
    """The change of speeds from the paper's ``dq`` to the variant's ``v``.

    ``v = S(q) dq`` with ``w2z = q4' + tan(q5) (c4 x' + s4 y') / R``; returns
    ``(S, gamma)`` with ``gamma = (dS/dt dq)[2]``, the only non-zero entry.
    Singular at cos(q5) = 0.
    """
    s4, c4 = ca.sin(q[3]), ca.cos(q[3])
    c5 = ca.cos(q[4])
    t5 = ca.tan(q[4])
    S = ca.SX.eye(6)
    S[2, 0] = t5 * c4 / R
    S[2, 1] = t5 * s4 / R
    xd, yd, q4d = dq[0], dq[1], dq[2]
    fwd = c4 * xd + s4 * yd  # = R c5 q6'
    side = s4 * xd - c4 * yd  # = R q5'
    gamma = (side * fwd / (R * c5**2) - t5 * q4d * side) / R
    return S, gamma


def shell_rates(q, dq, R):
    """The paper's eqs. (7)-(8): (q5', q6') from (x', y') and the heading q4."""
    s4, c4 = ca.sin(q[3]), ca.cos(q[3])
    c5 = ca.cos(q[4])
    q5d = (s4 * dq[0] - c4 * dq[1]) / R
    q6d = (c4 * dq[0] + s4 * dq[1]) / (R * c5)
    return q5d, q6d
