"""The closed loop's plant (sphere_ocp.control.plant): the model's equations with the
plant's robot, wheel friction and a push."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from sphere_ocp.control import Plant, Push
from sphere_ocp.errors import SingularityError, SphereOcpError
from sphere_ocp.model import RobotParams, SphereRobot
from sphere_ocp.sim.forward import simulate_sf
from sphere_ocp.state import PLATFORM, QUAT, SPEEDS, WHEEL_RATES, XY_RATES


def _at_rest() -> np.ndarray:
    X = np.zeros(18)
    X[QUAT] = (1.0, 0.0, 0.0, 0.0)
    return X


def _run(plant: Plant, X0: np.ndarray, dt: float, n: int, u=None) -> np.ndarray:
    """States at ``k dt``, k = 0..n, from ``X0`` (torques ``u`` (n, 3), default zero)."""
    out = [np.asarray(X0, dtype=float)]
    for k in range(n):
        out.append(plant.step(out[-1], np.zeros(3) if u is None else u[k], k * dt, dt))
    return np.array(out)


def _energy(robot: SphereRobot, X: np.ndarray) -> np.ndarray:
    """T + V of states X (n, 18) [J], from the model's energy Function."""
    T, V = robot.energy_sf.map(len(X))(X[:, PLATFORM].T, X[:, SPEEDS].T)
    return np.array(T).ravel() + np.array(V).ravel()


def test_a_perfect_plant_is_the_models_simulation(s_curve_solution, paper_robot):
    res = s_curve_solution
    grid = np.linspace(0.0, 0.8, 81)
    U = res.controls(grid[:-1])
    ref = simulate_sf(paper_robot, res.X[0], grid, U)
    got = _run(Plant(SphereRobot(RobotParams.paper())), ref.X[0], 0.01, 80, U)
    np.testing.assert_allclose(got, ref.X, rtol=0.0, atol=1e-10)


@pytest.mark.parametrize(("viscous", "coulomb"), [(0.004, 0.0), (0.0, 0.01), (0.002, 0.005)])
def test_wheel_friction_dissipates_its_work(paper_robot, viscous, coulomb):
    """A wheel spinning freely on the robot at rest, no motor torque. The friction is a
    torque between the platform and the wheel about its axis, as a motor's is, so its
    power is ``tau_f . q'``: T + V falls by ``int (viscous q'^2 + coulomb q' tanh(q'/eps))
    dt``, and without friction it stays."""
    X0 = _at_rest()
    X0[WHEEL_RATES] = (5.0, -2.0, 0.0)
    eps = 0.01
    plant = Plant(paper_robot, viscous=viscous, coulomb=coulomb, coulomb_eps=eps)
    dt, n = 1e-3, 300
    X = _run(plant, X0, dt, n)
    E = _energy(paper_robot, X)
    w = X[:, WHEEL_RATES]
    power = -np.sum(viscous * w**2 + coulomb * w * np.tanh(w / eps), axis=1)
    work = float(np.sum(0.5 * (power[1:] + power[:-1])) * dt)  # trapezoid, O(dt^2)
    assert work < 0.0
    assert E[-1] - E[0] == pytest.approx(work, rel=1e-4)
    assert np.all(np.diff(E) < 0.0)
    free = _run(Plant(paper_robot), X0, dt, 30)
    E_free = _energy(paper_robot, free)
    assert abs(E_free[-1] - E_free[0]) < 1e-6 * abs(work)  # far below what friction takes


def test_friction_torque_opposes_the_rates(paper_robot):
    plant = Plant(paper_robot, viscous=[0.1, 0.2, 0.3], coulomb=0.05, coulomb_eps=0.01)
    w = np.array([2.0, -1.0, 0.0])
    expect = -np.array([0.2, -0.2, 0.0]) - 0.05 * np.tanh(w / 0.01)
    np.testing.assert_allclose(plant.friction_torque(w), expect, rtol=1e-15)


@pytest.mark.parametrize("force", [(5.0, 0.0), (-3.0, 4.0)])
def test_a_push_does_the_work_of_its_force(paper_robot, force):
    """A force F on the shell centre, which moves with (x', y', 0), does the work
    ``int F . (x', y') dt``; with no motor torque and no friction, T + V gains it."""
    dt, n = 1e-3, 100
    plant = Plant(paper_robot, push=Push(0.0, n * dt, force))
    X = _run(plant, _at_rest(), dt, n)
    E = _energy(paper_robot, X)
    power = X[:, XY_RATES] @ np.asarray(force)
    work = float(np.sum(0.5 * (power[1:] + power[:-1])) * dt)
    assert work > 0.0
    assert E[-1] - E[0] == pytest.approx(work, rel=1e-5)


def _mass_matrix(robot: SphereRobot, p: np.ndarray) -> np.ndarray:
    """D(p) as the Hessian of the kinetic energy T = v' D v / 2 in the speeds."""
    ps, vs = ca.SX.sym("p", 3), ca.SX.sym("v", 6)
    T, _ = robot.energy_sf(ps, vs)
    return np.array(ca.Function("D", [ps], [ca.hessian(T, vs)[0]])(p))


def test_a_short_push_at_rest_gives_the_impulse_as_momentum(paper_robot):
    """Impulse and momentum. From rest, ``D(p) v`` (the generalised momentum) grows by
    ``int (Q_push - C v - G + D' v) dt``; a push of impulse J over tau gives speeds of
    order J, so the pendulum's swing (tilt ~ J tau), and with it G, C v and D' v, add
    an error of order J tau^2. So ``D v`` after the push is ``(Jx, Jy, 0, 0, 0, 0)`` up
    to an error that falls by about 4 when tau halves; the shell's own momentum
    ``(m1 + m2 + 3 m3) v`` is not, as the platform swings against it."""
    J = np.array([0.05, 0.02])  # [N s]
    D0 = _mass_matrix(paper_robot, np.zeros(3))
    errors = []
    for tau in (2e-3, 1e-3):
        plant = Plant(paper_robot, push=Push(0.0, tau, tuple(J / tau)))
        x = plant.step(_at_rest(), np.zeros(3), 0.0, tau)
        momentum = D0 @ x[SPEEDS]
        errors.append(np.max(np.abs(momentum - np.r_[J, 0.0, 0.0, 0.0, 0.0])))
    assert errors[0] < 1e-4 * np.linalg.norm(J)
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_a_step_is_split_at_the_push_edges(paper_robot):
    """A push starting and ending inside control steps acts over its own window only:
    the same as integrating with steps that end on its edges."""
    push = Push(0.013, 0.0042, (40.0, -10.0))
    coarse = Plant(paper_robot, push=push)
    x = _at_rest()
    for k in range(3):
        x = coarse.step(x, np.zeros(3), 0.01 * k, 0.01)
    fine = Plant(paper_robot, push=push)
    y = _at_rest()
    for a, b in [(0.0, 0.013), (0.013, 0.0172), (0.0172, 0.03)]:
        y = fine.step(y, np.zeros(3), a, b - a)
    np.testing.assert_allclose(x, y, rtol=0.0, atol=1e-10)
    # And the push did act: the shell moved along the force.
    assert x[XY_RATES][0] > 1e-3 and x[XY_RATES][1] < -1e-4


def test_the_plant_fails_clearly(paper_robot):
    bad = _at_rest()
    bad[0] = np.nan
    with pytest.raises(SphereOcpError, match="not finite"):
        Plant(paper_robot).step(bad, np.zeros(3), 0.0, 0.01)
    # A hard push across the path rolls the platform over, to cos(q2) = 0.
    plant = Plant(paper_robot, push=Push(0.0, 0.5, (0.0, 300.0)))
    with pytest.raises(SingularityError, match="cos"):
        _run(plant, _at_rest(), 0.01, 50)
