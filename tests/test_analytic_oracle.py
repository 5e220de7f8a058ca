"""Exact solutions of the equations of motion, derived by hand, as an oracle.

The derivation is written out in ``docs/analytic_oracle.md`` (Kane's equations
with the conventions of ``model-spec.md``, cross-checked by Newton-Euler and
by the power balance). The expected values below come from those closed forms
with numpy; nothing here calls the model to build them.

Notation: R = l + r, s_a = sin(alpha), c_a = cos(alpha),
psi_j = psi0 + (j - 1) 120 deg, M = m1 + m2 + 3 m3, mu = m1 L1 - 3 m3 l s_a,
J2 = J_B2, (Jt, Ja) = J_B3, wheel speeds w_j = q_{6+j}'.

1. Steady straight-line acceleration along world x (q4 = q5 = 0, y = 0,
   w2 = (0, x'/R, 0)), the platform not rotating, R01 = Ry(theta):

       mu (g sin theta - a cos theta) = -a K,   K = M R + J2/R + 3 Ja s_a^2 / (2 r),
       theta = atan2(a, g) - asin(a K / (mu sqrt(g^2 + a^2)))   (hanging branch),
       w_j  = -(x'/r) s_a sin psi_j,     w_j' = -(a/r) s_a sin psi_j,
       tau_j = -a sin psi_j [Ja s_a / r + 2 r (M + J2/R^2) / (3 s_a)].

   Independent of the speed x' (the wheels spin about axes fixed in the world,
   so there is no gyroscopic term), of J_B1 and of Jt. Rotating the whole
   motion about the vertical by beta gives q1 = beta, q3 = theta and the same
   wheel quantities.
2. Yaw spin: centre at rest, platform upright (q1 free), shell spinning at
   w2z = Omega, all wheels at w, k = r/(R c_a), rho = l/R,
   I = J1zz + 3 m3 l^2 c_a^2 + 3 Jt s_a^2, q1' = Omega - k w:

       Omega' = (I k - 3 Ja rho c_a) w' / (J2 + I + 3 Ja c_a^2),
       tau = -k I (Omega' - k w') / 3 + Ja rho (c_a Omega' + rho w')  (each wheel).

3. Uniform rolling in any direction with any w2z, platform upright and not
   rotating, w_j = (R/r) a_j . (Rz(q1)^T w2): a relative equilibrium,
   tau = 0 and dv = 0.

Tolerances. The expected values are closed forms evaluated in double
precision, and the model Functions are exact up to rounding, so the
agreement should be near 1e-13. The checks use the tolerances of the
requirement: torques to 1e-6 relative, the unactuated rows of Q to 1e-9
times the torque scale, accelerations to 1e-6 (relative to max(1, |ddq|)).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sphere_ocp import RobotParams, SphereRobot

ACCELERATIONS = (0.1, 0.5, 2.0, -0.5)  # m/s^2
SPEEDS = (0.0, 0.4, 1.5)  # m/s, forward speed x'
TAU_RTOL = 1e-6
UNACT_RTOL = 1e-9
ACC_TOL = 1e-6


def _make_params(name: str) -> RobotParams:
    p = RobotParams.paper()
    if name == "paper":
        return p
    if name == "modified":
        return dataclasses.replace(p, alpha_deg=30.0, L1=0.15, m3=0.8, psi0_deg=10.0)
    if name == "anisotropic":
        # Different geometry and inertias; J_B1 keeps e3 as a principal axis,
        # which the yaw-spin solution needs.
        return dataclasses.replace(
            p,
            r=0.05,
            l=0.30,
            m2=3.5,
            alpha_deg=60.0,
            psi0_deg=-25.0,
            J_B1=((0.5, 0.0, 0.0), (0.0, 0.6, 0.0), (0.0, 0.0, 0.9)),
            J_B2=0.2,
            J_B3=(0.002, 0.005),
        )
    raise ValueError(name)


ROBOTS = ("paper", "modified", "anisotropic")


@pytest.fixture(scope="module", params=ROBOTS)
def case(request):
    p = _make_params(request.param)
    return Hand(p), SphereRobot(p)


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _call(f, *args) -> np.ndarray:
    out = f(*[np.asarray(a, dtype=float) for a in args])
    return np.asarray(out, dtype=float).ravel()


class Hand:
    """Closed-form quantities of ``docs/analytic_oracle.md`` for one robot."""

    def __init__(self, p: RobotParams):
        self.p = p
        self.r, self.l, self.g = p.r, p.l, p.g
        self.R = p.l + p.r
        al = math.radians(p.alpha_deg)
        self.sa, self.ca = math.sin(al), math.cos(al)
        self.psi = math.radians(p.psi0_deg) + np.arange(3) * 2.0 * math.pi / 3.0
        sp, cp = np.sin(self.psi), np.cos(self.psi)
        self.sin_psi = sp
        # rows u_j^T and a_j^T, platform frame
        self.U = np.column_stack([self.ca * cp, self.ca * sp, np.full(3, self.sa)])
        self.A = np.column_stack([-self.sa * cp, -self.sa * sp, np.full(3, self.ca)])
        self.M = p.m1 + p.m2 + 3.0 * p.m3
        self.mu = p.m1 * p.L1 - 3.0 * p.m3 * p.l * self.sa
        self.J2 = float(p.J_B2)
        self.Jt, self.Ja = (float(v) for v in p.J_B3)
        self.J1zz = float(np.asarray(p.J_B1, dtype=float)[2, 2])
        self.K = self.M * self.R + self.J2 / self.R + 1.5 * self.Ja * self.sa**2 / self.r

    # --- section 1: steady straight-line acceleration -------------------
    def tilt(self, a: float) -> float:
        g = self.g
        return math.atan2(a, g) - math.asin(a * self.K / (self.mu * math.hypot(g, a)))

    def steady_wheel_rates(self, v: float) -> np.ndarray:
        return -(v / self.r) * self.sa * self.sin_psi

    def steady_torques(self, a: float) -> np.ndarray:
        c = self.Ja * self.sa / self.r + 2.0 * self.r * (self.M + self.J2 / self.R**2) / (
            3.0 * self.sa
        )
        return -a * self.sin_psi * c

    def steady(self, a: float, v: float, beta: float = 0.0, q4: float = 0.0, q5: float = 0.0):
        th = self.tilt(a)
        wd = self.steady_wheel_rates(v)
        wdd = self.steady_wheel_rates(a)  # same linear map: w_j' = -(a/r) s_a sin psi_j
        cb, sb = math.cos(beta), math.sin(beta)
        xd, yd, xdd, ydd = v * cb, v * sb, a * cb, a * sb
        q4d, q4dd, q5d, q6d = self.shell_euler(q4, q5, xd, yd, xdd, ydd, 0.0, 0.0)
        return dict(
            q=[beta, 0.0, th, q4, q5],
            dq=[xd, yd, q4d, *wd],
            ddq=[xdd, ydd, q4dd, *wdd],
            p=[beta, 0.0, th],
            v=[xd, yd, 0.0, *wd],
            dv=[xdd, ydd, 0.0, *wdd],
            tau=self.steady_torques(a),
            rates=[0.0, 0.0, 0.0, q5d, q6d],
        )

    # --- section 2: yaw spin ---------------------------------------------
    def yaw_spin(self, omega: float, w: float, wdd: float, q1: float, q4: float, q5: float):
        k = self.r / (self.R * self.ca)
        rho = self.l / self.R
        inertia = self.J1zz + 3.0 * self.p.m3 * self.l**2 * self.ca**2 + 3.0 * self.Jt * self.sa**2
        om_d = (
            (inertia * k - 3.0 * self.Ja * rho * self.ca)
            * wdd
            / (self.J2 + inertia + 3.0 * self.Ja * self.ca**2)
        )
        q1dd = om_d - k * wdd
        tau = -k * inertia * q1dd / 3.0 + self.Ja * rho * (self.ca * om_d + rho * wdd)
        q4d, q4dd, q5d, q6d = self.shell_euler(q4, q5, 0.0, 0.0, 0.0, 0.0, omega, om_d)
        return dict(
            q=[q1, 0.0, 0.0, q4, q5],
            dq=[0.0, 0.0, q4d, w, w, w],
            ddq=[0.0, 0.0, q4dd, wdd, wdd, wdd],
            p=[q1, 0.0, 0.0],
            v=[0.0, 0.0, omega, w, w, w],
            dv=[0.0, 0.0, om_d, wdd, wdd, wdd],
            tau=np.full(3, tau),
            rates=[omega - k * w, 0.0, 0.0, q5d, q6d],
        )

    # --- section 3: uniform rolling --------------------------------------
    def rolling(self, xd: float, yd: float, w2z: float, q1: float, q4: float, q5: float):
        w2 = np.array([-yd / self.R, xd / self.R, w2z])
        wd = (self.R / self.r) * self.A @ (_rz(q1).T @ w2)
        q4d, q4dd, q5d, q6d = self.shell_euler(q4, q5, xd, yd, 0.0, 0.0, w2z, 0.0)
        return dict(
            q=[q1, 0.0, 0.0, q4, q5],
            dq=[xd, yd, q4d, *wd],
            ddq=[0.0, 0.0, q4dd, 0.0, 0.0, 0.0],
            p=[q1, 0.0, 0.0],
            v=[xd, yd, w2z, *wd],
            dv=np.zeros(6),
            tau=np.zeros(3),
            rates=[0.0, 0.0, 0.0, q5d, q6d],
        )

    # --- section 4: shell Euler kinematics -------------------------------
    def shell_euler(self, q4, q5, xd, yd, xdd, ydd, w2z, w2z_d):
        """q4', q4'', q5', q6' of a motion with the given x'', y'' and w2z, w2z'."""
        R = self.R
        c4, s4, c5, s5 = math.cos(q4), math.sin(q4), math.cos(q5), math.sin(q5)
        q5d = (s4 * xd - c4 * yd) / R
        n = c4 * xd + s4 * yd
        q6d = n / (R * c5)
        q4d = w2z - s5 * q6d
        nd = c4 * xdd + s4 * ydd + (-s4 * xd + c4 * yd) * q4d
        q6dd = nd / (R * c5) + n * s5 * q5d / (R * c5**2)
        q4dd = w2z_d - c5 * q5d * q6d - s5 * q6dd
        return q4d, q4dd, q5d, q6d


# ---------------------------------------------------------------------------
# Case lists
# ---------------------------------------------------------------------------
STEADY = [(a, v) for a in ACCELERATIONS for v in SPEEDS]
# (a, v, beta, q4, q5): the same motion along another heading, generic shell angles
STEADY_ROTATED = [(0.5, 0.7, 0.6, 0.4, -0.3), (2.0, -0.3, -2.2, -1.1, 0.5)]
# (Omega, w, w', q1, q4, q5)
YAW = [(0.0, 0.0, 3.0, 0.0, 0.0, 0.0), (1.3, -4.0, -2.5, 0.8, 0.3, -0.4)]
# (x', y', w2z, q1, q4, q5)
ROLLING = [(0.8, 0.0, 0.0, 0.0, 0.0, 0.0), (0.5, -0.7, 1.2, 0.9, 0.35, -0.45)]


def _check_gen_forces(Q: np.ndarray, tau: np.ndarray, hand: Hand) -> None:
    tau_scale = max(float(np.max(np.abs(tau))), 1e-3 * hand.M * hand.g * hand.R)
    np.testing.assert_allclose(Q[:3], 0.0, rtol=0.0, atol=UNACT_RTOL * tau_scale)
    np.testing.assert_allclose(Q[3:], tau, rtol=TAU_RTOL, atol=UNACT_RTOL * tau_scale)


def _check_acc(got: np.ndarray, want) -> None:
    want = np.asarray(want, dtype=float)
    tol = ACC_TOL * max(1.0, float(np.max(np.abs(want))))
    np.testing.assert_allclose(got, want, rtol=0.0, atol=tol)


def _all_cases(hand: Hand):
    for a, v in STEADY:
        yield f"steady a={a} v={v}", hand.steady(a, v)
    for args in STEADY_ROTATED:
        yield f"steady rotated {args}", hand.steady(*args)
    for args in YAW:
        yield f"yaw {args}", hand.yaw_spin(*args)
    for args in ROLLING:
        yield f"rolling {args}", hand.rolling(*args)


# ---------------------------------------------------------------------------
# The oracle checked against itself by a second route (no model involved)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_oracle_self_consistency(name):
    h = Hand(_make_params(name))
    assert h.mu > 0.0
    for a, v in STEADY:
        th = h.tilt(a)
        R01 = _ry(th)
        assert abs(th) < math.pi / 2 and th * a <= 0.0  # hanging, COG ahead of the centre
        # x-row equation of section 1
        res = h.mu * (h.g * math.sin(th) - a * math.cos(th)) + a * h.K
        assert abs(res) < 1e-12 * h.K * max(1.0, abs(a))
        # contact constraint with w1 = 0: R a_j . w2 = r w_j, w2 = R01^T (0, v/R, 0)
        w2_1 = R01.T @ np.array([0.0, v / h.R, 0.0])
        np.testing.assert_allclose(h.R * h.A @ w2_1, h.r * h.steady_wheel_rates(v), atol=1e-12)
        # Newton-Euler, wheel by wheel: friction M a, shell moment balance about O
        # gives the tangential wheel forces F (A^T F = -(M + J2/R^2) a e2), and the
        # wheel's axial balance Ja w' = tau + r F.
        F = np.linalg.solve(h.A.T, np.array([0.0, -(h.M + h.J2 / h.R**2) * a, 0.0]))
        tau_ne = h.Ja * h.steady_wheel_rates(a) - h.r * F
        np.testing.assert_allclose(tau_ne, h.steady_torques(a), rtol=1e-12, atol=1e-14)
        # power balance: sum tau w = dT/dt
        T_coef = h.M + h.J2 / h.R**2 + 1.5 * h.Ja * h.sa**2 / h.r**2
        power = float(h.steady_torques(a) @ h.steady_wheel_rates(v))
        assert abs(power - a * v * T_coef) < 1e-12 * (1.0 + abs(a * v) * T_coef)
        # whole system about the contact point: -g mu sin(th) = dH_Cy/dt, with H_Cy
        # summed body by body from the positions and velocities
        rho_p = R01 @ np.array([0.0, 0.0, -h.p.L1])
        rho_w = (R01 @ (h.l * h.U.T)).T
        hc = h.J2 * v / h.R + h.p.m2 * h.R * v  # shell
        hc += h.p.m1 * v * (h.R + rho_p[2])  # platform (not rotating)
        hc += sum(h.p.m3 * v * (h.R + rw[2]) for rw in rho_w)  # wheel centres
        hc += h.Ja * float(h.steady_wheel_rates(v) @ (R01 @ h.A.T)[1])  # wheel spin
        if v != 0.0:
            dhc = hc * a / v  # every term is linear in v
            assert abs(-h.g * h.mu * math.sin(th) - dhc) < 1e-12 * h.K * (1.0 + abs(a))
    # the tilt must not be an artefact of a symmetric choice of wheels: its
    # small-a slope is -(K/mu - 1)/g
    slope = (h.tilt(1e-6) - h.tilt(-1e-6)) / 2e-6
    assert slope == pytest.approx(-(h.K / h.mu - 1.0) / h.g, rel=1e-6)


# ---------------------------------------------------------------------------
# The model against the oracle
# ---------------------------------------------------------------------------
def test_inverse_dynamics(case):
    hand, robot = case
    for label, c in _all_cases(hand):
        Q = _call(robot.inverse_dynamics, c["q"], c["dq"], c["ddq"])
        try:
            _check_gen_forces(Q, c["tau"], hand)
        except AssertionError as e:
            raise AssertionError(f"{label}: Q = {Q}, expected tau = {c['tau']}\n{e}") from None


def test_inverse_dynamics_sf(case):
    hand, robot = case
    for label, c in _all_cases(hand):
        Q = _call(robot.inverse_dynamics_sf, c["p"], c["v"], c["dv"])
        try:
            _check_gen_forces(Q, c["tau"], hand)
        except AssertionError as e:
            raise AssertionError(f"{label}: Q = {Q}, expected tau = {c['tau']}\n{e}") from None


def test_forward_dynamics(case):
    hand, robot = case
    for label, c in _all_cases(hand):
        ddq = _call(robot.forward_dynamics, c["q"], c["dq"], c["tau"])
        try:
            _check_acc(ddq, c["ddq"])
        except AssertionError as e:
            raise AssertionError(f"{label}: ddq = {ddq}, expected {c['ddq']}\n{e}") from None


def test_forward_dynamics_sf(case):
    hand, robot = case
    for label, c in _all_cases(hand):
        dv = _call(robot.forward_dynamics_sf, c["p"], c["v"], c["tau"])
        try:
            _check_acc(dv, c["dv"])
        except AssertionError as e:
            raise AssertionError(f"{label}: dv = {dv}, expected {c['dv']}\n{e}") from None


def test_dependent_rates(case):
    hand, robot = case
    for label, c in _all_cases(hand):
        rates = _call(robot.dependent_rates, c["q"], c["dq"])
        np.testing.assert_allclose(rates, c["rates"], rtol=0.0, atol=1e-12, err_msg=label)


def test_steady_tilt_is_sharp(case):
    """The oracle can fail: a tilt off by 1e-4 rad leaves a clear residual."""
    hand, robot = case
    c = hand.steady(0.5, 0.4)
    q = list(c["q"])
    q[2] += 1e-4
    Q = _call(robot.inverse_dynamics, q, c["dq"], c["ddq"])
    expected_x = hand.mu * (hand.g * math.cos(q[2]) + 0.5 * math.sin(q[2])) * 1e-4 / hand.R
    assert abs(Q[0]) > 1e3 * UNACT_RTOL * float(np.max(np.abs(c["tau"])))
    assert Q[0] == pytest.approx(expected_x, rel=1e-3)
