"""Geared motors: rotors spinning on the platform at G times the wheel rates."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import random_states
from support.lagrange_oracle import INDEP, oracle_accelerations

from sphere_ocp import ConfigError, RobotParams, SphereRobot
from sphere_ocp.model import DriveParams
from sphere_ocp.state import V_WHEELS

DRIVE = DriveParams(G=19.0, J_rotor=2e-5)  # G^2 J_rotor = 7.2e-3 kg m^2, 3.6x the wheel's


@pytest.fixture(scope="module")
def geared():
    return SphereRobot(RobotParams.paper(), drive=DRIVE)


def test_matches_oracle_with_rotor_bodies(geared, paper_robot):
    """forward_dynamics with drives equals an 11-coordinate Lagrangian with rotor bodies."""
    q, dq, tau = random_states(20, seed=11)
    params = geared.params
    worst, effect = 0.0, 0.0
    for k in range(20):
        q_full = np.r_[0.3, -0.2, q[k], 0.1, 0.5, -0.7, 1.1]
        ref = oracle_accelerations(params, q_full, dq[k], tau[k], drive=(DRIVE.G, DRIVE.J_rotor))
        ref = ref[list(INDEP)]
        got = np.array(geared.forward_dynamics(q[k], dq[k], tau[k])).ravel()
        plain = np.array(paper_robot.forward_dynamics(q[k], dq[k], tau[k])).ravel()
        scale = np.max(np.abs(ref))
        worst = max(worst, np.max(np.abs(got - ref)) / scale)
        effect = max(effect, np.max(np.abs(plain - ref)) / scale)
    assert worst <= 1e-9
    assert effect > 1e-2  # the rotors matter: the plain model is far off


def test_power_balance_with_drive(geared):
    p, v, tau = ca.SX.sym("p", 3), ca.SX.sym("v", 6), ca.SX.sym("tau", 3)
    T, V = geared.energy_sf(p, v)
    dp = geared.rates_sf(p, v, ca.SX.zeros(4))[0]
    dv = geared.forward_dynamics_sf(p, v, tau)
    dE = ca.jtimes(T + V, p, dp) + ca.jtimes(T + V, v, dv)
    f = ca.Function("pb", [p, v, tau], [dE, ca.dot(tau, v[V_WHEELS])])
    q, dq, taus = random_states(10, seed=12)
    for k in range(10):
        a, b = (float(x) for x in f(q[k, :3], dq[k], taus[k]))
        assert abs(a - b) <= 1e-9 * max(abs(a), abs(b), 1e-6)


def test_drive_parametric_twin(geared):
    q, dq, tau = random_states(3, seed=13)
    fp = geared.forward_dynamics_drive_p
    assert fp.name_in()[-2:] == ["p_robot", "p_drive"]
    for k in range(3):
        a = geared.forward_dynamics(q[k], dq[k], tau[k])
        b = fp(q[k], dq[k], tau[k], geared.p_robot, DRIVE.to_vector())
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)
    # J_rotor = 0 is the paper's model
    c = fp(q[0], dq[0], tau[0], geared.p_robot, [19.0, 0.0])
    d = SphereRobot(geared.params).forward_dynamics(q[0], dq[0], tau[0])
    np.testing.assert_allclose(np.array(c), np.array(d), rtol=1e-12, atol=1e-12)


def test_drive_validation():
    with pytest.raises(ConfigError, match="G"):
        DriveParams(G=0.0, J_rotor=1e-6)
    with pytest.raises(ConfigError, match="J_rotor"):
        DriveParams(G=10.0, J_rotor=-1e-6)
