"""Reference dynamics of the sphere robot from the full constrained Lagrangian.

This module is a second derivation of the robot's equations of motion, built
only from the geometry and mass data of the model specification, so that the
tests can compare the library's model against it.  It imports nothing from
``sphere_ocp``.

Method
------
* Coordinates ``q_full = (x, y, q1, ..., q9)`` (11), speeds ``q_full'``.
* Every body gets a rotation matrix built from elementary rotations:
  platform ``R01 = Rz(q1) Rx(q2) Ry(q3)``; shell ``R02 = Rz(q4) Rx(q5) Ry(q6)``;
  wheel j ``R0wj = R01 B_j Rz(q_{6+j})`` with ``B_j = [u_j, d_j, a_j]`` a fixed
  frame whose third axis is the spin axis ``a_j``.
* Linear velocities are time derivatives of positions (``jtimes``); angular
  velocities are read off ``R^T R'`` (body frame) or ``R' R^T`` (world frame).
  The spec's eqs. (1), (2) are therefore not used, only checked.
* Kinetic energy ``T`` of the platform, the shell and the three wheels (wheel
  inertia ``diag(Jt, Jt, Ja)`` in its own body frame); potential
  ``V = g (m1 z_COG1 + m3 sum z_wheel_j)`` with heights from the shell centre.
* Constraints ``A(q) q_full' = 0`` from point velocities: the shell's material
  point at the ground contact has zero horizontal velocity (2 rows), and at
  each wheel/shell contact the wheel's rim point and the shell's material
  point have the same velocity along ``d_j = a_j x u_j`` (3 rows).
* Generalized motor forces from the virtual power of ``+tau_j a_j`` on
  wheel j and ``-tau_j a_j`` on the platform.
* Lagrange's equations with multipliers::

      M q'' + h(q, q') = Q + A^T lam,      A q'' + (dA/dt) q' = 0,

  solved as one linear system with numpy.

All quantities are SI: m, kg, kg m^2, rad, s, N m.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

#: Names of the 11 full coordinates, in order.
FULL_NAMES = ("x", "y", "q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8", "q9")
#: Positions in ``q_full`` of the independent speeds (x', y', q4', q7', q8', q9').
INDEP = (0, 1, 5, 8, 9, 10)
#: Positions in ``q_full`` of the dependent rates (q1', q2', q3', q5', q6').
DEP = (2, 3, 4, 6, 7)


@dataclasses.dataclass(frozen=True)
class OracleParams:
    """Robot data in SI units (same attribute names as the library's parameters)."""

    r: float = 0.06
    l: float = 0.25
    L1: float = 0.20
    m1: float = 17.57
    m2: float = 2.87
    m3: float = 0.45
    J_B1: tuple = ((0.78, 0.0, 0.0), (0.0, 0.78, 0.0), (0.0, 0.0, 0.78))
    J_B2: float = 0.13
    J_B3: tuple = (0.001, 0.002)
    alpha_deg: float = 45.0
    psi0_deg: float = 0.0
    g: float = 9.81


def params_key(params) -> tuple:
    """Hashable key of any object carrying the robot's parameter attributes."""
    jb1 = np.asarray(params.J_B1, dtype=float).reshape(3, 3)
    jb3 = np.asarray(params.J_B3, dtype=float).reshape(2)
    return (
        float(params.r),
        float(params.l),
        float(params.L1),
        float(params.m1),
        float(params.m2),
        float(params.m3),
        *jb1.ravel().tolist(),
        float(params.J_B2),
        *jb3.tolist(),
        float(params.alpha_deg),
        float(params.psi0_deg),
        float(params.g),
    )


def wheel_geometry(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors in the platform frame, one row per wheel.

    Returns
    -------
    u, a, d : ndarray (3, 3)
        ``u_j`` direction of wheel j's centre, ``a_j`` its spin axis and
        ``d_j = a_j x u_j`` its driving direction at the contact.
    """
    al = math.radians(float(params.alpha_deg))
    u = np.zeros((3, 3))
    a = np.zeros((3, 3))
    for j in range(3):
        psi = math.radians(float(params.psi0_deg)) + j * 2.0 * math.pi / 3.0
        u[j] = (math.cos(al) * math.cos(psi), math.cos(al) * math.sin(psi), math.sin(al))
        a[j] = (-math.sin(al) * math.cos(psi), -math.sin(al) * math.sin(psi), math.cos(al))
    d = np.cross(a, u)
    return u, a, d


def _rx(t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _ry(t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rz(t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _vee(s):
    """Axial vector of the skew part of a 3x3 matrix."""
    return 0.5 * ca.vertcat(s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1])


class LagrangeOracle:
    """Symbolic constrained Lagrangian of the robot, evaluated numerically.

    Parameters
    ----------
    params
        Any object with attributes r, l, L1, m1, m2, m3, J_B1 (3x3), J_B2
        (float), J_B3 (transverse, axial), alpha_deg, psi0_deg, g (SI units).
    """

    def __init__(self, params, drive=None):
        self.params = params
        self.drive = drive
        r, l, L1 = float(params.r), float(params.l), float(params.L1)
        m1, m2, m3 = float(params.m1), float(params.m2), float(params.m3)
        jb1 = np.asarray(params.J_B1, dtype=float).reshape(3, 3)
        jb2 = float(params.J_B2)
        jt, ja = (float(v) for v in np.asarray(params.J_B3, dtype=float).reshape(2))
        g = float(params.g)
        R = l + r
        u, a, d = wheel_geometry(params)
        self.u, self.a, self.d = u, a, d

        q = ca.SX.sym("q", 11)
        qd = ca.SX.sym("qd", 11)
        tau = ca.SX.sym("tau", 3)

        def rate(expr):
            """Time derivative of an expression of q along q'."""
            return ca.jtimes(expr, q, qd)

        def rate_mat(mat):
            return ca.reshape(rate(ca.vec(mat)), mat.shape[0], mat.shape[1])

        e3 = ca.DM([0.0, 0.0, 1.0])
        centre = ca.vertcat(q[0], q[1], R)
        R01 = _rz(q[2]) @ _rx(q[3]) @ _ry(q[4])
        R02 = _rz(q[5]) @ _rx(q[6]) @ _ry(q[7])
        dR01 = rate_mat(R01)
        dR02 = rate_mat(R02)
        w1_body = _vee(R01.T @ dR01)  # platform, in {1}
        w1_world = _vee(dR01 @ R01.T)
        w2_world = _vee(dR02 @ R02.T)  # shell, in {0}
        w2_body1 = R01.T @ w2_world  # shell, in {1}
        v_centre = rate(centre)

        # Platform.
        p1 = centre + R01 @ ca.DM([0.0, 0.0, -L1])
        v1 = rate(p1)
        T = 0.5 * m1 * ca.dot(v1, v1) + 0.5 * ca.dot(w1_body, ca.DM(jb1) @ w1_body)
        V = g * m1 * (p1[2] - R)
        # Shell (isotropic: the frame of w2 does not matter).
        T += 0.5 * m2 * ca.dot(v_centre, v_centre) + 0.5 * jb2 * ca.dot(w2_world, w2_world)

        # Wheels.
        power = 0
        constraint_rows = []
        normal_slip = []
        w_wheel_in1 = []
        jw = ca.DM(np.diag([jt, jt, ja]))
        for j in range(3):
            Bj = ca.DM(np.column_stack([u[j], d[j], a[j]]))
            R0w = R01 @ Bj @ _rz(q[8 + j])
            ww_body = _vee(R0w.T @ rate_mat(R0w))  # in the wheel's own frame
            ww_world = _vee(rate_mat(R0w) @ R0w.T)
            pw = centre + R01 @ ca.DM(l * u[j])
            vw = rate(pw)
            T += 0.5 * m3 * ca.dot(vw, vw) + 0.5 * ca.dot(ww_body, jw @ ww_body)
            if drive is not None:
                # Motor rotor of axial inertia J_r spinning at G times the wheel angle on
                # the platform; its mass and locked inertia are part of the platform.
                gear, j_r = float(drive[0]), float(drive[1])
                R0r = R01 @ Bj @ _rz(gear * q[8 + j])
                wr_body = _vee(R0r.T @ rate_mat(R0r))
                T += 0.5 * j_r * wr_body[2] ** 2 - 0.5 * j_r * ca.dot(ca.DM(a[j]), w1_body) ** 2
            V += g * m3 * (pw[2] - R)
            ww_in1 = R01.T @ ww_world  # in {1}
            w_wheel_in1.append(ww_in1)
            # Motor: +tau a_j on the wheel, -tau a_j on the platform (a_j in {1}).
            aj = ca.DM(a[j])
            power += tau[j] * (ca.dot(aj, ww_in1) - ca.dot(aj, w1_body))
            # Contact point with the shell's inner surface, radius R, along u_j.
            rim_world = R01 @ ca.DM(r * u[j])
            v_rim = vw + ca.cross(ww_world, rim_world)
            v_shell_pt = v_centre + ca.cross(w2_world, R01 @ ca.DM(R * u[j]))
            slip = v_shell_pt - v_rim
            constraint_rows.append(ca.dot(R01 @ ca.DM(d[j]), slip))
            normal_slip.append(ca.dot(R01 @ ca.DM(u[j]), slip))

        # Ground contact: the shell's material point at (x, y, 0).
        v_ground = v_centre + ca.cross(w2_world, -R * e3)
        ground_rows = [v_ground[0], v_ground[1]]

        c = ca.vertcat(*ground_rows, *constraint_rows)  # A(q) q' (5)
        A = ca.jacobian(c, qd)
        adot_qd = ca.jacobian(A @ qd, q) @ qd  # (dA/dt) q'

        M = ca.hessian(T, qd)[0]
        p_mom = ca.gradient(T, qd)
        h_vel = ca.jacobian(p_mom, q) @ qd - ca.gradient(T, q)
        grad_v = ca.gradient(V, q)
        Q = ca.gradient(power, qd)

        self._terms = ca.Function(
            "oracle_terms",
            [q, qd, tau],
            [M, h_vel, grad_v, Q, A, adot_qd],
            ["q", "qd", "tau"],
            ["M", "h_vel", "grad_V", "Q", "A", "Adot_qd"],
        )
        self._energy = ca.Function("oracle_energy", [q, qd], [T, V], ["q", "qd"], ["T", "V"])
        qdd = ca.SX.sym("qdd", 11)
        e_rate = ca.jtimes(T + V, ca.vertcat(q, qd), ca.vertcat(qd, qdd))
        self._energy_rate = ca.Function(
            "oracle_energy_rate", [q, qd, qdd], [e_rate], ["q", "qd", "qdd"], ["dE"]
        )
        self._kin = ca.Function(
            "oracle_kinematics",
            [q, qd],
            [
                w1_body,
                w1_world,
                w2_world,
                w2_body1,
                ca.vertcat(*normal_slip),
                ca.vertcat(v_ground[2]),
                ca.horzcat(*w_wheel_in1),
                c,
            ],
            ["q", "qd"],
            [
                "w1_body",
                "w1_world",
                "w2_world",
                "w2_in1",
                "normal_slip",
                "ground_vz",
                "w_wheels_in1",
                "constraint",
            ],
        )

    # ------------------------------------------------------------------ numeric
    def terms(self, q_full, qd_full, tau=(0.0, 0.0, 0.0)) -> dict:
        """Numeric M, h_vel, grad_V, Q, A, Adot_qd at a state (all ndarray)."""
        out = self._terms(
            q=np.asarray(q_full, float), qd=np.asarray(qd_full, float), tau=np.asarray(tau, float)
        )
        res = {k: np.array(v, dtype=float) for k, v in out.items()}
        for k in ("h_vel", "grad_V", "Q", "Adot_qd"):
            res[k] = res[k].ravel()
        return res

    def kinematics(self, q_full, qd_full) -> dict:
        """Angular velocities, contact slip and constraint residuals (ndarray)."""
        out = self._kin(q=np.asarray(q_full, float), qd=np.asarray(qd_full, float))
        res = {k: np.array(v, dtype=float) for k, v in out.items()}
        for k, v in res.items():
            if k != "w_wheels_in1":
                res[k] = v.ravel()
        return res

    def constraint_matrix(self, q_full) -> np.ndarray:
        """A(q) (5 x 11): rows ground x, ground y, wheel 1, 2, 3."""
        return self.terms(q_full, np.zeros(11))["A"]

    def rate_map(self, q_full) -> np.ndarray:
        """S(q) (11 x 6) with q_full' = S (x', y', q4', q7', q8', q9')."""
        A = self.constraint_matrix(q_full)
        A_dep = A[:, DEP]
        A_ind = A[:, INDEP]
        S = np.zeros((11, 6))
        S[list(INDEP), :] = np.eye(6)
        S[list(DEP), :] = -np.linalg.solve(A_dep, A_ind)
        return S

    def full_rates(self, q_full, qdot_indep) -> np.ndarray:
        """All 11 rates from the 6 independent speeds, by solving A q' = 0."""
        return self.rate_map(q_full) @ np.asarray(qdot_indep, float)

    def accelerations(self, q_full, qd_full, tau=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """Solve the multiplier form for q_full'' (11) and lambda (5)."""
        t = self.terms(q_full, qd_full, tau)
        M, A = t["M"], t["A"]
        n, m = M.shape[0], A.shape[0]
        K = np.zeros((n + m, n + m))
        K[:n, :n] = M
        K[:n, n:] = -A.T
        K[n:, :n] = A
        rhs = np.concatenate([t["Q"] - t["h_vel"] - t["grad_V"], -t["Adot_qd"]])
        sol = np.linalg.solve(K, rhs)
        return sol[:n], sol[n:]

    def projected_terms(self, q_full, qdot_indep) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """D (6x6), C dq (6), G (6) for the independent speeds.

        D = S^T M S, C dq = S^T (M qdd0 + h_vel), G = S^T grad V, where qdd0 is
        the full acceleration the constraints impose when the independent
        accelerations are zero.
        """
        S = self.rate_map(q_full)
        qd = S @ np.asarray(qdot_indep, float)
        t = self.terms(q_full, qd)
        A = t["A"]
        qdd0 = np.zeros(11)
        qdd0[list(DEP)] = np.linalg.solve(A[:, DEP], -t["Adot_qd"])
        D = S.T @ t["M"] @ S
        cdq = S.T @ (t["M"] @ qdd0 + t["h_vel"])
        G = S.T @ t["grad_V"]
        return D, cdq, G

    def energy(self, q_full, qd_full) -> tuple[float, float]:
        """Kinetic and potential energy (J)."""
        T, V = self._energy(np.asarray(q_full, float), np.asarray(qd_full, float))
        return float(T), float(V)

    def energy_rate(self, q_full, qd_full, qdd_full) -> float:
        """d(T + V)/dt (W) along a given acceleration."""
        return float(
            self._energy_rate(
                np.asarray(q_full, float), np.asarray(qd_full, float), np.asarray(qdd_full, float)
            )
        )


_CACHE: dict[tuple, LagrangeOracle] = {}


def get_oracle(params, drive=None) -> LagrangeOracle:
    """The oracle for these parameters (and optional drive (G, J_rotor)), built once."""
    key = (params_key(params), None if drive is None else tuple(float(x) for x in drive))
    if key not in _CACHE:
        _CACHE[key] = LagrangeOracle(params, drive)
    return _CACHE[key]


def oracle_accelerations(
    params,
    q_full: Sequence[float],
    qdot_indep: Sequence[float],
    tau: Sequence[float],
    drive=None,
) -> np.ndarray:
    """q_full'' (11) at q_full with independent speeds (x', y', q4', q7', q8', q9')."""
    orc = get_oracle(params, drive)
    qd = orc.full_rates(q_full, qdot_indep)
    return orc.accelerations(q_full, qd, tau)[0]


def oracle_energy(
    params, q_full: Sequence[float], q_full_dot: Sequence[float]
) -> tuple[float, float]:
    """(T, V) in J at the full state."""
    return get_oracle(params).energy(q_full, q_full_dot)


def oracle_full_rates(params, q_full: Sequence[float], qdot_indep: Sequence[float]) -> np.ndarray:
    """All 11 rates consistent with the constraints."""
    return get_oracle(params).full_rates(q_full, qdot_indep)


def rk4_passive(orc: LagrangeOracle, q0, qd0, dt: float, steps: int, tau=(0.0, 0.0, 0.0)):
    """RK4 on (q_full, q_full') with constant torques; also integrates the motor work.

    Returns
    -------
    q, qd : ndarray (steps + 1, 11)
    work : ndarray (steps + 1,)  integral of tau . (q7', q8', q9') in J
    """
    tau = np.asarray(tau, float)

    def f(z):
        qq, vv = z[:11], z[11:22]
        acc = orc.accelerations(qq, vv, tau)[0]
        return np.concatenate([vv, acc, [tau @ vv[8:11]]])

    z = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float), [0.0]])
    out = np.zeros((steps + 1, 23))
    out[0] = z
    for k in range(steps):
        k1 = f(z)
        k2 = f(z + 0.5 * dt * k1)
        k3 = f(z + 0.5 * dt * k2)
        k4 = f(z + dt * k3)
        z = z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k + 1] = z
    return out[:, :11], out[:, 11:22], out[:, 22]
