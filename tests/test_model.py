"""Physical laws and identities the model must satisfy (each test can fail)."""

from __future__ import annotations

import inspect

import casadi as ca
import numpy as np
import pytest
from conftest import random_states

from sphere_ocp.model import FUNCTION_NAMES, SIGNATURES, DriveParams, SphereRobot
from sphere_ocp.model.robot import ModelFunction, model_function_names
from sphere_ocp.sim.forward import simulate_sf
from sphere_ocp.state import PLATFORM, Q2, QUAT, SPEEDS


def _robots(paper_robot, odd_robot):
    return [paper_robot, odd_robot]


def test_signatures(paper_robot):
    for name in FUNCTION_NAMES:
        f = getattr(paper_robot, name)
        spec = SIGNATURES[name]
        assert f.name() == name
        assert f.name_in() == [n for n, _, _ in spec["in"]]
        assert f.name_out() == [n for n, _, _ in spec["out"]]
        for i, (_, size, _) in enumerate(spec["in"]):
            assert f.size1_in(i) * f.size2_in(i) == size
        fp = getattr(paper_robot, name + "_p")
        assert fp.name_in()[-1] == "p_robot" and fp.size1_in(fp.n_in() - 1) == 18


def test_functions_are_declared_attributes(paper_robot):
    """Every model Function (and its _p, _drive_p twins) is declared on SphereRobot, so IDEs,
    type checkers and ``inspect`` see it; its doc names the I/O, and it has those I/O names."""
    geared = SphereRobot(drive=DriveParams(G=20.0, J_rotor=1e-5))
    members = dict(inspect.getmembers(SphereRobot))
    for name in FUNCTION_NAMES:
        spec = SIGNATURES[name]
        names_in = [n for n, _, _ in spec["in"]]
        names_out = [n for n, _, _ in spec["out"]]
        for suffix, extra in (("", []), ("_p", ["p_robot"]), ("_drive_p", ["p_robot", "p_drive"])):
            attr = name + suffix
            desc = vars(SphereRobot).get(attr)
            assert isinstance(desc, ModelFunction), attr
            assert members[attr] is desc
            doc = inspect.getdoc(desc)
            for io_name, size, unit in spec["in"] + spec["out"]:
                assert f"{io_name} ({size}) [{unit}]" in doc, (attr, io_name)
            for robot in (paper_robot, geared):
                f = getattr(robot, attr)
                assert isinstance(f, ca.Function), attr
                assert f.name() == (name if suffix == "" else attr)
                assert f.name_in() == names_in + extra, attr
                assert f.name_out() == names_out, attr
            assert getattr(paper_robot, attr) is getattr(paper_robot, attr)  # built once
    assert set(model_function_names()) == {
        n for n, v in vars(SphereRobot).items() if isinstance(v, ModelFunction)
    }
    assert set(paper_robot.functions()) == set(FUNCTION_NAMES)
    with pytest.raises(AttributeError):
        paper_robot.forward_dynamics_q  # noqa: B018


def test_parametric_equals_fixed(paper_robot, odd_robot):
    """The *_p twins with p_robot give the fixed Functions' numbers."""
    q, dq, tau = random_states(5, seed=3)
    for robot in (paper_robot, odd_robot):
        for k in range(5):
            a = robot.forward_dynamics(q[k], dq[k], tau[k])
            b = robot.forward_dynamics_p(q[k], dq[k], tau[k], robot.p_robot)
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)
    # and a different robot does give different numbers
    a = paper_robot.forward_dynamics(q[0], dq[0], tau[0])
    b = paper_robot.forward_dynamics_p(q[0], dq[0], tau[0], odd_robot.p_robot)
    assert np.max(np.abs(np.array(a) - np.array(b))) > 1e-3


def test_mass_matrix_spd(paper_robot, odd_robot):
    q, dq, _ = random_states(30, seed=1)
    for robot in _robots(paper_robot, odd_robot):
        for k in range(30):
            D = np.array(robot.dynamics_terms(q[k], dq[k])[0])
            assert np.max(np.abs(D - D.T)) <= 1e-12 * np.max(np.abs(D))
            assert np.linalg.eigvalsh(D)[0] > 0


def test_inverse_forward_roundtrip(paper_robot, odd_robot):
    q, dq, tau = random_states(20, seed=2)
    for robot in _robots(paper_robot, odd_robot):
        for k in range(20):
            ddq = robot.forward_dynamics(q[k], dq[k], tau[k])
            Q = np.array(robot.inverse_dynamics(q[k], dq[k], ddq)).ravel()
            np.testing.assert_allclose(Q, np.r_[0, 0, 0, tau[k]], atol=1e-11)
            # eqs. 26-28: prescribing x'', y'', q4'' recovers the wheel accelerations and torques
            dda, tt = robot.underactuated_inverse(q[k], dq[k], np.array(ddq)[:3])
            np.testing.assert_allclose(np.array(dda).ravel(), np.array(ddq)[3:].ravel(), rtol=1e-9)
            np.testing.assert_allclose(np.array(tt).ravel(), tau[k], atol=1e-9)


def _power_balance_fn(robot, variant: str) -> ca.Function:
    tau = ca.SX.sym("tau", 3)
    if variant == "paper":
        q, dq = ca.SX.sym("q", 5), ca.SX.sym("dq", 6)
        T, V = robot.energy(q, dq)
        rates = robot.dependent_rates(q, dq)
        qd = ca.vertcat(rates[0:3], dq[2], rates[3])
        dd = robot.forward_dynamics(q, dq, tau)
        w = dq[3:6]
    else:
        q, dq = ca.SX.sym("p", 3), ca.SX.sym("v", 6)
        T, V = robot.energy_sf(q, dq)
        qd = robot.rates_sf(q, dq, ca.SX.zeros(4))[0]
        dd = robot.forward_dynamics_sf(q, dq, tau)
        w = dq[3:6]
    dE = ca.jtimes(T + V, q, qd) + ca.jtimes(T + V, dq, dd)
    return ca.Function("pb", [q, dq, tau], [dE, ca.dot(tau, w), T])


@pytest.mark.parametrize("variant", ["paper", "sf"])
def test_power_balance(paper_robot, odd_robot, variant):
    """d(T+V)/dt = sum tau_j q_{6+j}' at random states, to 1e-9 relative."""
    q, dq, tau = random_states(25, seed=4)
    for robot in _robots(paper_robot, odd_robot):
        f = _power_balance_fn(robot, variant)
        for k in range(25):
            qk = q[k] if variant == "paper" else q[k, :3]
            dE, P, T = (float(x) for x in f(qk, dq[k], tau[k]))
            scale = max(abs(P), abs(dE), 1e-3 * T)
            assert abs(dE - P) <= 1e-9 * scale, (k, dE, P)


@pytest.mark.slow
def test_passive_energy_conservation(paper_robot):
    """Passive motion from a lively state, 10 s with CVODES: T+V drifts < 1e-8 of max T.

    The singularity-free variant is used: a lively shell would cross cos(q5) = 0.
    """
    X0 = np.zeros(18)
    X0[QUAT] = [1.0, 0.0, 0.0, 0.0]
    X0[PLATFORM] = [0.1, 0.3, -0.2]
    X0[SPEEDS] = [0.3, -0.2, 0.5, 3.0, -2.0, 1.0]
    t = np.linspace(0.0, 10.0, 201)
    sim = simulate_sf(paper_robot, X0, t, rtol=1e-12, atol=1e-13)
    T, V = paper_robot.energy_sf.map(len(t))(sim.X[:, PLATFORM].T, sim.X[:, SPEEDS].T)
    E = np.array(T + V).ravel()
    Tmax = float(np.max(np.array(T)))
    assert Tmax > 1.0  # lively indeed
    assert np.max(np.abs(E - E[0])) <= 1e-8 * Tmax
    assert np.max(np.abs(sim.X[:, Q2])) < 1.2  # well clear of cos(q2) = 0
    assert np.ptp(sim.X[:, Q2]) > 0.1  # and the platform did swing


def test_non_rotating_platform_wheel_rates(paper_robot, odd_robot):
    """With w1 = 0, the wheel rates are ((l+r)/r) a_j . w2 (w2 in the platform frame)."""
    rng = np.random.default_rng(5)
    for robot in _robots(paper_robot, odd_robot):
        par = robot.params
        R = par.R
        for _ in range(10):
            p = rng.uniform(-0.8, 0.8, 3)
            w2_world = rng.uniform(-1, 1, 3)
            R01 = _rot(p)
            w2b = R01.T @ w2_world
            a = _axes(par)
            wheel = (R / par.r) * a @ w2b
            v = np.r_[R * w2_world[1], -R * w2_world[0], w2_world[2], wheel]
            dp, _ = robot.rates_sf(p, v, np.r_[1, 0, 0, 0])
            assert np.max(np.abs(np.array(dp))) < 1e-12


def test_equal_wheel_rates_spin_platform_about_e3(paper_robot, odd_robot):
    """Shell at rest, equal wheel rates: the platform spins about its own e3 only."""
    for robot in _robots(paper_robot, odd_robot):
        p = np.array([0.3, -0.2, 0.4])
        v = np.r_[0.0, 0.0, 0.0, 2.0, 2.0, 2.0]
        q = np.r_[p, 0.1, 0.2]
        rates = np.array(robot.dependent_rates(q, v)).ravel()
        # body rate from the Euler rates (eq. 1) must be along e3
        s2, c2, s3, c3 = np.sin(p[1]), np.cos(p[1]), np.sin(p[2]), np.cos(p[2])
        d1, d2, d3 = rates[:3]
        w1 = np.array([c3 * d2 - c2 * s3 * d1, s2 * d1 + d3, c2 * c3 * d1 + s3 * d2])
        assert abs(w1[0]) < 1e-12 and abs(w1[1]) < 1e-12
        par = robot.params
        expected = -par.r / (par.R * np.cos(par.alpha))  # a_j . e3 = cos(alpha)
        assert w1[2] == pytest.approx(expected * 2.0, rel=1e-12)
        np.testing.assert_allclose(rates[3:], 0.0, atol=1e-14)


def test_formulations_agree_where_both_defined(paper_robot, odd_robot):
    """w2z = q4' + s5 q6' maps the paper's speeds onto the variant's; same accelerations."""
    q, dq, tau = random_states(20, seed=6)
    for robot in _robots(paper_robot, odd_robot):
        fd = robot.forward_dynamics
        fsf = robot.forward_dynamics_sf
        for k in range(20):
            qk, dqk = q[k], dq[k]
            rates = np.array(robot.dependent_rates(qk, dqk)).ravel()
            w2z = dqk[2] + np.sin(qk[4]) * rates[4]
            v = np.r_[dqk[:2], w2z, dqk[3:]]
            ddq = np.array(fd(qk, dqk, tau[k])).ravel()
            dv = np.array(fsf(qk[:3], v, tau[k])).ravel()
            np.testing.assert_allclose(
                dv[[0, 1, 3, 4, 5]], ddq[[0, 1, 3, 4, 5]], rtol=1e-10, atol=1e-10
            )
            # w2z' by finite differences of the map along the motion
            h = 1e-6
            qd = np.r_[rates[:3], dqk[2], rates[3]]

            def w2z_of(s, qd=qd, qk=qk, dqk=dqk, ddq=ddq, robot=robot):
                qs, dqs = qk + s * qd, dqk + s * ddq
                rs = np.array(robot.dependent_rates(qs, dqs)).ravel()
                return dqs[2] + np.sin(qs[4]) * rs[4]

            fdiff = (w2z_of(h) - w2z_of(-h)) / (2 * h)
            assert dv[2] == pytest.approx(fdiff, rel=1e-6, abs=1e-6)
            T1, V1 = robot.energy(qk, dqk)
            T2, V2 = robot.energy_sf(qk[:3], v)
            assert float(T1) == pytest.approx(float(T2), rel=1e-12)
            assert float(V1) == pytest.approx(float(V2), rel=1e-12)


def test_potential_zero_is_the_shell_centre(paper_robot):
    par = paper_robot.params
    _, V = paper_robot.energy(np.zeros(5), np.zeros(6))
    expected = -(par.m1 * par.L1 - 3 * par.m3 * par.l * np.sin(par.alpha)) * par.g
    assert float(V) == pytest.approx(expected, rel=1e-14)


def _rot(p):
    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    return rz(p[0]) @ rx(p[1]) @ ry(p[2])


def _axes(par):
    out = []
    for j in range(3):
        psi = par.psi0 + j * 2 * np.pi / 3
        sa, cal = np.sin(par.alpha), np.cos(par.alpha)
        out.append([-sa * np.cos(psi), -sa * np.sin(psi), cal])
    return np.array(out)
