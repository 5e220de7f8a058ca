"""Initial guesses: the under-actuated inverse along any path, its fallback, and the
straight guess (no solves)."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from sphere_ocp.model import SphereRobot
from sphere_ocp.model.params import RobotParams, load_robot
from sphere_ocp.ocp.guess import guesses as G
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, load_problem, model_of
from sphere_ocp.ocp.problem.sections import CostWeights, Guess, Horizon, fixed
from sphere_ocp.sim.inverse import run_inverse
from sphere_ocp.state import PLATFORM, SPEEDS, W2Z, WHEEL_RATES, XY, XY_RATES

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "problems" / "suite"


def test_inverse_guess_satisfies_the_forward_dynamics():
    """The inverse's wheel accelerations are what the forward dynamics make of its
    torques (forward_dynamics_sf solves all six rows; the inverse solved three)."""
    pb = load_problem(SUITE / "lane_change.yaml")
    robot = SphereRobot(pb.robot)
    run = G.from_inverse(robot, pb)
    assert run.success
    k = np.arange(0, len(run.t), 37)
    X = run.X[k]
    dv = np.array(robot.forward_dynamics_sf.map(len(k))(X[:, PLATFORM].T, X[:, SPEEDS].T,
                                                       run.tau[k].T)).T  # fmt: skip
    np.testing.assert_allclose(dv, run.dv[k], atol=1e-9)
    # the prescribed part: the path's acceleration and the spin's (held at 0)
    np.testing.assert_allclose(dv[:, :2], pb.reference.acceleration(run.t[k]), atol=1e-9)
    np.testing.assert_allclose(run.X[:, W2Z], 0.0)
    # and it follows the path exactly
    np.testing.assert_allclose(run.X[:, XY], pb.reference.motion(run.t)[0], atol=1e-12)


def test_inverse_energy_balance():
    """Delta(T + V) equals the motor work (a quadrature of tau . q_w') to 1e-6 J."""
    pb = load_problem(SUITE / "figure_eight.yaml")
    run = G.from_inverse(SphereRobot(pb.robot), pb)
    assert run.success
    assert np.max(np.abs(run.energy_residual)) < 1e-6
    assert np.max(run.T) > 0.5  # a real motion, not a trivial one


def test_default_guess_is_the_inverse_and_falls_back(caplog):
    """The compact robot on the 0.25 m circle swings past its 30 deg limit + 15 deg:
    the guess is then kinematic (zero torque), said in one log line."""
    compact = load_robot(ROOT / "problems" / "robot_compact.yaml")
    pb = load_problem(SUITE / "circle_r025_v06.yaml", robot=compact)
    pb = pb.replace(limits=dataclasses.replace(pb.limits, tilt_max_deg=30.0))
    robot = SphereRobot(compact)
    assert G.inverse_domain_deg(pb) == 45.0
    with caplog.at_level(logging.INFO, logger="sphere_ocp.ocp.guess.guesses"):
        tr = G.make_guess(robot, pb)
    assert [r for r in caplog.records if "kinematic guess instead" in r.getMessage()]
    np.testing.assert_allclose(tr.tau_of_t(np.linspace(0, 10, 11)), 0.0)
    # on the paper's robot the same path stays in the domain: torques from the inverse
    paper = load_problem(SUITE / "circle_r025_v06.yaml")
    tr = G.make_guess(SphereRobot(paper.robot), paper)
    assert np.max(np.abs(tr.tau_of_t(np.linspace(0, 10, 101)))) > 0.5


def test_kinematic_guess_kind():
    pb = load_problem(SUITE / "circle_r05_v04.yaml")
    pb = pb.replace(guess=dataclasses.replace(pb.guess, kind="kinematic"))
    tr = G.make_guess(SphereRobot(pb.robot), pb)
    t = np.linspace(0.0, 10.0, 51)
    X = tr.X_of_t(t)
    np.testing.assert_allclose(X[:, PLATFORM], 0.0)
    np.testing.assert_allclose(X[:, XY], pb.reference.evaluate(t)[:, :2], atol=1e-9)
    np.testing.assert_allclose(tr.tau_of_t(t), 0.0)


def test_straight_guess_honours_the_initial_speed():
    """Without a final section the straight guess rolls on at the initial velocity."""
    robot = SphereRobot(RobotParams.paper())
    X0 = np.zeros(18)
    X0[5] = 1.0
    X0[XY_RATES] = (0.3, -0.1)
    names = ("x", "y", "q1", "q2", "q3", "quat_w", "quat_x", "quat_y", "quat_z", "q7", "q8",
             "q9", "dx", "dy", "w2z", "dq7", "dq8", "dq9")  # fmt: skip
    pb = OcpProblem(horizon=Horizon(duration=4.0), initial=fixed(zip(names, X0, strict=True)),
                    guess=Guess(kind="straight"), cost=CostWeights(effort=1.0))  # fmt: skip
    tr = G.make_guess(robot, pb)
    X = tr.X_of_t(np.array([0.0, 2.0, 4.0]))
    np.testing.assert_allclose(X[:, XY], [[0, 0], [0.6, -0.2], [1.2, -0.4]], atol=1e-9)
    np.testing.assert_allclose(X[:, XY_RATES], [[0.3, -0.1]] * 3, atol=1e-9)
    # the wheels turn as rolling with an upright platform needs
    assert np.max(np.abs(X[:, WHEEL_RATES])) > 0.1


def test_straight_guess_follows_a_reference():
    pb = load_problem(SUITE / "lane_change.yaml")
    pb = pb.replace(guess=dataclasses.replace(pb.guess, kind="straight"))
    tr = G.make_guess(SphereRobot(pb.robot), pb)
    t = np.linspace(0.0, 8.0, 17)
    np.testing.assert_allclose(tr.X_of_t(t)[:, XY], pb.reference.evaluate(t)[:, :2], atol=1e-9)


@pytest.mark.parametrize("kind", ["platform_yaw", "shell_q4"])
def test_other_headings_take_their_guesses(kind):
    """platform_yaw starts from the spin guess (spin 0); shell_q4 from today's."""
    from sphere_ocp.ocp.problem.reference import Heading

    pb = load_problem(SUITE / "circle_r1_v025.yaml").replace(heading=Heading(kind))
    robot = SphereRobot(pb.robot)
    tr = G.make_guess(robot, pb)
    t = np.linspace(0.0, 12.0, 61)
    taus = tr.tau_of_t(t)
    if kind == "platform_yaw":
        ref = run_inverse(robot, pb.reference.symbolic, 12.0)  # spin held at 0
        want = np.column_stack([np.interp(t, ref.t, ref.tau[:, j]) for j in range(3)])
        np.testing.assert_allclose(taus, want, atol=1e-9)
        assert np.max(np.abs(taus)) > 0.1
    else:
        np.testing.assert_allclose(taus, 0.0)  # kinematic, as before headings


@pytest.mark.parametrize(
    "case", ["point_to_point_min_energy.yaml", "obstacles/two_zones_energy.yaml"]
)
@pytest.mark.slow
def test_inverse_guess_kind_rolls_along_the_straight_path_with_its_torques(case):
    """``guess.kind: inverse``: the same path as ``straight`` (the cubic, timed alike; or
    the route around the zones, which it times more slowly in the turns), with the
    platform swinging and the torques the forward dynamics turn into the path's
    acceleration (where ``straight``'s are zero)."""
    pb = load_problem(ROOT / "problems" / case)
    pb = pb.replace(guess=dataclasses.replace(pb.guess, kind="inverse"))
    robot = model_of(pb)  # with the motor's rotors where the problem has a motor
    inv = G.make_guess(robot, pb)
    st = G.make_guess(robot, pb.replace(guess=dataclasses.replace(pb.guess, kind="straight")))
    T = pb.horizon.initial
    assert inv.T == pytest.approx(T)
    t = np.linspace(0.02 * T, 0.98 * T, 49)
    Xi, Xs = inv.X_of_t(t), st.X_of_t(t)
    if pb.obstacles:
        # the same route: each point within 2 mm of straight's path, which it covers
        dense = st.X_of_t(np.linspace(0.0, T, 20001))[:, XY]
        gap = [np.min(np.hypot(*(dense - xy).T)) for xy in Xi[:, XY]]
        assert max(gap) < 2e-3
        np.testing.assert_allclose(inv.X_of_t(np.array([0.0, T]))[:, XY],
                                   st.X_of_t(np.array([0.0, T]))[:, XY], atol=1e-6)  # fmt: skip
    else:
        np.testing.assert_allclose(Xi[:, XY], Xs[:, XY], atol=2e-3)
    np.testing.assert_allclose(st.tau_of_t(t), 0.0)
    tau = inv.tau_of_t(t)
    assert np.max(np.abs(tau)) > 0.01
    assert np.max(np.abs(Xi[:, PLATFORM])) > 1e-3  # the pendulum swings; straight's is upright
    if pb.obstacles:
        return  # along the route the swing is sharp where an arc begins: see the cubic
    # the torques are the dynamics' own: the forward dynamics of (state, torque) give the
    # acceleration of the path, which the guess's speeds have (finite differences)
    dv = np.array(robot.forward_dynamics_sf.map(len(t))(Xi[:, PLATFORM].T, Xi[:, SPEEDS].T,
                                                        tau.T)).T  # fmt: skip
    h = 1e-3
    acc = (inv.X_of_t(t + h)[:, XY_RATES] - inv.X_of_t(t - h)[:, XY_RATES]) / (2 * h)
    np.testing.assert_allclose(dv[:, :2], acc, atol=2e-3)


def test_inverse_guess_kind_falls_back_to_kinematic_outside_its_domain(monkeypatch, caplog):
    """Where the inverse dynamics tilts the platform past its domain (here a 1 deg
    domain), ``inverse`` gives the kinematic guess, zero torque, with one log line."""
    pb = load_problem(ROOT / "problems" / "obstacles" / "two_zones_energy.yaml")
    monkeypatch.setattr(G, "inverse_domain_deg", lambda problem: 1.0)
    robot = model_of(pb)
    with caplog.at_level(logging.INFO, logger="sphere_ocp.ocp.guess.guesses"):
        g = G.make_guess(robot, pb)
    assert [r for r in caplog.records if "kinematic guess instead" in r.getMessage()]
    t = np.linspace(0.0, g.T, 41)
    np.testing.assert_allclose(g.tau_of_t(t), 0.0)
    np.testing.assert_allclose(g.X_of_t(t)[:, PLATFORM], 0.0)
