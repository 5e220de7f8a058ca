"""The time-varying LQR: the discrete model, the error state, the Riccati gains, the law.

Expected values come from elsewhere than the code under test: central differences of
the compiled step, CVODES, a discrete algebraic Riccati equation solved through the
stable eigenspace of the symplectic matrix, the model's own mass matrix.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import _session_cache
from support.paths import PROBLEMS

from sphere_ocp.control.base import Controller, Plan
from sphere_ocp.control.linearise import (
    ERROR_NAMES,
    DiscreteDynamics,
    apply_error,
    error_lift,
    error_projection,
    error_state,
    linearise,
    spin_error,
)
from sphere_ocp.control.tvlqr import TVLQR, bryson_weights, riccati
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.sim.forward import simulate_sf
from sphere_ocp.state import PLATFORM, QUAT, SPEEDS, WHEEL_ANGLES, XY

DT = 0.01
REST = np.r_[np.zeros(5), 1.0, np.zeros(12)]


@pytest.fixture(scope="module")
def robot() -> SphereRobot:
    return SphereRobot()


@pytest.fixture(scope="module")
def dyn(robot, tmp_path_factory) -> DiscreteDynamics:
    with _session_cache(tmp_path_factory):
        return DiscreteDynamics(robot, DT)


@pytest.fixture(scope="module")
def problem():
    return load_problem(PROBLEMS / "s_curve_tracking.yaml")


def constant_plan(problem, x, duration: float, N: int = 10) -> Plan:
    """A plan that holds state ``x`` with zero torques (an equilibrium if at rest)."""
    t = np.linspace(0.0, duration, N + 1)
    result = OcpResult(
        success=True, status="constant", iterations=0, t_build_s=0.0, t_solve_s=0.0,
        objective=0.0, t=t, X=np.tile(x, (N + 1, 1)), U=np.zeros((N, 3)),
        Xs=np.zeros((N, 3, 18)), F=np.zeros((N, 3, 18)), scheme="radau", degree=3,
        w=np.zeros(0), lam_g=np.zeros(0), lam_x=np.zeros(0),
    )  # fmt: skip
    return Plan(problem, result)


def random_state(rng) -> np.ndarray:
    """A moving, tilted state away from every singularity."""
    x = np.zeros(18)
    x[XY] = rng.uniform(-1, 1, 2)
    x[PLATFORM] = rng.uniform(-0.3, 0.3, 3)
    q = rng.normal(size=4)
    x[QUAT] = q / np.linalg.norm(q)
    x[WHEEL_ANGLES] = rng.uniform(-3, 3, 3)
    x[SPEEDS] = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3, 3)]
    return x


def controllable_basis(A, B, tol=1e-9) -> np.ndarray:
    """Orthonormal basis of the reachable subspace (block Krylov in A - I, orthonormalised
    at each step so the powers stay well scaled)."""
    M = A - np.eye(len(A))
    V = np.linalg.svd(B, full_matrices=False)[0]
    while True:
        U, s, _ = np.linalg.svd(np.hstack([V, M @ V]), full_matrices=False)
        r = int(np.sum(s > tol * s[0]))
        if r == V.shape[1]:
            return V
        V = U[:, :r]


def dare_symplectic(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """The stabilising solution of P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q from the stable
    eigenspace of the symplectic matrix; returns (P, G) with the control u = -G x."""
    n = len(A)
    G = B @ np.linalg.solve(R, B.T)
    AiT = np.linalg.inv(A).T
    Z = np.block([[A + G @ AiT @ Q, -G @ AiT], [-AiT @ Q, AiT]])
    ev, W = np.linalg.eig(Z)
    stable = np.abs(ev) < 1.0
    assert stable.sum() == n
    P = np.real(W[n:, stable] @ np.linalg.inv(W[:n, stable]))
    P = 0.5 * (P + P.T)
    return P, np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


# ------------------------------------------------------------------ the discrete model
def test_step_jacobians_match_central_differences(dyn):
    """A and B of the compiled RK4 step against central differences of the same step.

    With h = 1e-5 the differences carry a truncation error of about h^2 / 6 times the
    step's third derivatives and a rounding error of about 1e-16 / h = 1e-11; 1e-7 on
    entries of order 1e-3..1 leaves room for both and catches any missing term.
    """
    rng = np.random.default_rng(3)
    h = 1e-5
    for _ in range(2):
        x, u = random_state(rng), rng.uniform(-0.5, 0.5, 3)
        _, A, B = dyn.jacobians(x, u)
        z = np.r_[x, u]
        dz = h * np.eye(21)
        zs = np.vstack([z + dz, z - dz])
        out = dyn.step(zs[:, :18], zs[:, 18:])
        J = (out[:21] - out[21:]).T / (2 * h)
        np.testing.assert_allclose(A, J[:, :18], atol=1e-7, rtol=1e-7)
        np.testing.assert_allclose(B, J[:, 18:], atol=1e-7, rtol=1e-7)
        assert np.abs(B).max() > 1e-3 and np.abs(A - np.eye(18)).max() > 1e-2


def test_step_matches_cvodes_and_finer_rk4(robot, dyn):
    """The default step against CVODES at tight tolerances over one period (the torque
    held), and its Jacobians against RK4 with 8 substeps: the discretisation's errors
    are far below anything that moves a gain."""
    rng = np.random.default_rng(5)
    x, u = random_state(rng), rng.uniform(-0.5, 0.5, 3)
    ref = simulate_sf(robot, x, [0.0, DT], u, rtol=1e-12, atol=1e-14).X[-1]
    ref[QUAT] *= np.linalg.norm(x[QUAT])  # simulate_sf normalises the start
    np.testing.assert_allclose(dyn.step(x, u), ref, atol=1e-8, rtol=0)
    _, A, B = dyn.jacobians(x, u)
    _, A8, B8 = DiscreteDynamics(robot, DT, substeps=8).jacobians(x, u)
    assert np.abs(A - A8).max() < 1e-7 * np.abs(A8).max()
    assert np.abs(B - B8).max() < 1e-7 * np.abs(B8).max()


def test_speeds_and_platform_do_not_depend_on_position_quaternion_or_wheel_angles(dyn):
    """What the reduced model relies on: one period on, x, y, the platform angles and the
    speeds depend on x, y (only as themselves), the quaternion and the wheel angles not at
    all: A - I has exact zeros there."""
    rng = np.random.default_rng(7)
    _, A, _ = dyn.jacobians(random_state(rng), rng.uniform(-0.5, 0.5, 3))
    rows = np.r_[np.arange(18)[XY], np.arange(18)[PLATFORM], np.arange(18)[SPEEDS]]
    cols = np.r_[np.arange(18)[XY], np.arange(18)[QUAT], np.arange(18)[WHEEL_ANGLES]]
    assert np.all((A - np.eye(18))[np.ix_(rows, cols)] == 0.0)
    assert np.abs(A[np.ix_(rows, np.arange(18)[PLATFORM])]).max() > 1e-3


# ------------------------------------------------------------------ the error state
def test_error_state_inverts_apply_error_and_its_maps_are_its_derivatives():
    rng = np.random.default_rng(11)
    xp = random_state(rng)
    e = rng.normal(size=12) * 0.1
    np.testing.assert_allclose(error_state(apply_error(xp, e), xp), e, atol=1e-12)
    E, L = error_projection(xp), error_lift(xp)
    np.testing.assert_allclose(E @ L, np.eye(12), atol=1e-12)
    h = 1e-6
    J_err = np.column_stack(
        [(error_state(xp + h * d, xp) - error_state(xp - h * d, xp)) / (2 * h) for d in np.eye(18)]
    )
    np.testing.assert_allclose(E, J_err, atol=1e-8)
    J_lift = np.column_stack(
        [(apply_error(xp, h * d) - apply_error(xp, -h * d)) / (2 * h) for d in np.eye(12)]
    )
    np.testing.assert_allclose(L, J_lift, atol=1e-8)
    assert len(ERROR_NAMES) == 12


def qmul(a, b) -> np.ndarray:
    """Hamilton product of scalar-first quaternions."""
    a0, av, b0, bv = a[0], np.asarray(a[1:]), b[0], np.asarray(b[1:])
    return np.r_[a0 * b0 - av @ bv, a0 * bv + b0 * av + np.cross(av, bv)]


def test_spin_error_is_the_world_vertical_turn():
    """A turn by a about the world vertical applied on the world side reads a, whatever
    the tilt; the same turn about the shell's own axis does not; norms and the sign of
    the quaternion do not matter. The platform yaw's difference is wrapped."""
    tilt = np.r_[np.cos(0.4), np.sin(0.4), 0.0, 0.0]  # 0.8 rad about x
    for a in (0.3, -2.5):
        turn = np.r_[np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]
        world_side = qmul(turn, tilt)
        assert spin_error(world_side, tilt) == pytest.approx(a, abs=1e-12)
        assert spin_error(3.0 * world_side, 0.5 * tilt) == pytest.approx(a, abs=1e-12)
        assert spin_error(-world_side, tilt) == pytest.approx(a, abs=1e-12)
        assert abs(spin_error(qmul(tilt, turn), tilt) - a) > 0.01
    x, xp = REST.copy(), REST.copy()
    x[2], xp[2] = np.pi - 0.1, -np.pi + 0.1
    assert error_state(x, xp)[2] == pytest.approx(-0.2)


def test_reduced_model_predicts_the_nonlinear_step_to_first_order(dyn):
    """``e1 = A e0 + B du`` for the nonlinear step of a perturbed moving state: the
    residual falls by a hundred for each tenfold smaller perturbation, down to where a
    first-order slip of 1e-6 (the projection taken at the sample instead of the
    successor) would show."""
    rng = np.random.default_rng(13)
    x, u = random_state(rng), rng.uniform(-0.5, 0.5, 3)
    m = linearise(dyn, x, u)
    A, B, xn = m.A[0], m.B[0], m.x_next[0]
    scale = np.r_[0.01, 0.01, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 1.0, 1.0, 1.0]
    e0 = scale * rng.normal(size=12)
    du = 0.1 * rng.normal(size=3)
    residuals = []
    for s in (1e-1, 1e-2, 1e-3, 1e-4):
        x1 = dyn.step(apply_error(x, s * e0), u + s * du)
        pred = A @ (s * e0) + B @ (s * du)
        residuals.append(np.linalg.norm(error_state(x1, xn) - pred))
    ratios = np.array(residuals[:-1]) / np.array(residuals[1:])
    assert np.all((ratios > 80) & (ratios < 120)), ratios
    assert residuals[0] < 1e-2 * np.linalg.norm(A @ (0.1 * e0) + B @ (0.1 * du))


# ------------------------------------------------------------------ at rest
@pytest.fixture(scope="module")
def rest_tvlqr(problem, tmp_path_factory):
    with _session_cache(tmp_path_factory):
        return TVLQR(constant_plan(problem, REST, 2.0))


def test_rest_plan_linearises_to_constant_matrices(rest_tvlqr):
    m = rest_tvlqr.model
    assert len(rest_tvlqr.times) == 201
    np.testing.assert_allclose(m.A, np.broadcast_to(m.A[0], m.A.shape), atol=1e-14)
    np.testing.assert_allclose(m.B, np.broadcast_to(m.B[0], m.B.shape), atol=1e-14)
    np.testing.assert_allclose(rest_tvlqr.u_plan, 0.0)


def test_at_rest_the_vertical_angular_momentum_is_uncontrollable(rest_tvlqr, robot):
    """One left null vector of [A - I, B]: the momentum conjugate to the shell's spin
    rate (row 2 of the mass matrix D, the total angular momentum about the vertical),
    and a reachable subspace of 10 (the momentum and the yaw it integrates are not)."""
    A, B = rest_tvlqr.model.A[0], rest_tvlqr.model.B[0]
    _, s, Vt = np.linalg.svd(np.hstack([A - np.eye(12), B]).T)
    assert s[-1] < 1e-12 * s[0] and s[-2] > 1e-6 * s[0]
    w = Vt[-1]
    f = robot.inverse_dynamics_sf
    zero = np.array(f(np.zeros(3), np.zeros(6), np.zeros(6))).ravel()
    D = np.column_stack(
        [np.array(f(np.zeros(3), np.zeros(6), d)).ravel() - zero for d in np.eye(6)]
    )
    expected = D[2] / np.linalg.norm(D[2])
    assert np.abs(w[:6]).max() < 1e-12
    assert abs(abs(w[6:] @ expected) - np.linalg.norm(w[6:])) < 1e-9
    assert controllable_basis(A, B).shape == (12, 10)


def test_long_horizon_gain_matches_the_dare_on_the_controllable_part(rest_tvlqr):
    """At rest the Riccati recursion's first gain and cost-to-go, restricted to the
    reachable subspace, are the stabilising DARE solution there (solved through the
    symplectic matrix); the gains on the uncontrollable part stay finite."""
    A, B = rest_tvlqr.model.A[0], rest_tvlqr.model.B[0]
    Q, R = rest_tvlqr.Q, rest_tvlqr.R
    N = 2000
    K, P = riccati(np.repeat(A[None], N, 0), np.repeat(B[None], N, 0), Q, R, Q)
    V = controllable_basis(A, B)
    As, Bs, Qs = V.T @ A @ V, V.T @ B, V.T @ Q @ V
    Pd, Gd = dare_symplectic(As, Bs, Qs, R)
    residual = As.T @ Pd @ As - Pd + Qs - As.T @ Pd @ Bs @ Gd
    assert np.abs(residual).max() < 1e-10 * np.abs(Pd).max()
    np.testing.assert_allclose(K[0] @ V, -Gd, atol=1e-8 * np.abs(Gd).max())
    np.testing.assert_allclose(V.T @ P[0] @ V, Pd, atol=1e-8 * np.abs(Pd).max())
    assert np.all(np.isfinite(K)) and np.abs(K[0] - K[1]).max() < 1e-8 * np.abs(K[0]).max()


def test_closed_loop_at_rest_is_stable_on_what_can_be_controlled(rest_tvlqr):
    """The closed loop contracts on the reachable subspace; the two uncontrollable modes
    stay at eigenvalue 1 (no gain moves them: B has no part there)."""
    A, B = rest_tvlqr.model.A[0], rest_tvlqr.model.B[0]
    K = rest_tvlqr.K[0]
    V = controllable_basis(A, B)
    rho = np.abs(np.linalg.eigvals(V.T @ (A + B @ K) @ V)).max()
    assert rho < 0.999
    W = np.linalg.svd(V, full_matrices=True)[0][:, 10:]
    assert np.abs(W.T @ B).max() < 1e-12
    np.testing.assert_allclose(np.linalg.eigvals(W.T @ A @ W), [1.0, 1.0], atol=1e-9)


def test_the_law_reduces_a_position_error(rest_tvlqr, dyn):
    """Started 2 cm off, the linear reduced model and the nonlinear model, both under the
    controller's law, come back; with the gains' sign flipped the linear one does not."""
    c = rest_tvlqr
    e0 = np.zeros(12)
    e0[0] = 0.02
    x = apply_error(c.x_plan[0], e0)
    e, e_flip = e0.copy(), e0.copy()
    for k in range(len(c.times) - 1):
        t = c.times[k]
        u_lin = c(t, apply_error(c.x_plan[k], e)) - c.u_plan[k]
        e = c.model.A[k] @ e + c.model.B[k] @ u_lin
        e_flip = c.model.A[k] @ e_flip - c.model.B[k] @ (c.K[k] @ e_flip)
        x = dyn.step(x, c(t, x))
    assert abs(e[0]) < 0.1 * e0[0]
    assert abs(error_state(x, c.x_plan[-1])[0]) < 0.1 * e0[0]
    assert np.linalg.norm(e_flip[:2]) > e0[0]


# ------------------------------------------------------------------ the controller
def test_controller_interface_tables_and_lookup(rest_tvlqr):
    c: TVLQR = rest_tvlqr
    assert isinstance(rest_tvlqr, Controller)
    assert c.name == "tvlqr" and c.plan_feedforward
    n = len(c.times)
    assert c.x_plan.shape == (n, 18) and c.u_plan.shape == (n, 3)
    assert c.K.shape == (n, 3, 12) and c.P.shape == (n + 1, 12, 12)
    assert c.times[0] == c.plan.t0 and c.times[-1] == pytest.approx(c.plan.t_end, abs=1e-12)
    assert c.index(c.times[7] - 1e-12) == 7 and c.index(c.times[7] - 1e-4) == 6
    assert c.index(-1.0) == 0 and c.index(c.plan.t_end + 5.0) == n - 1
    x = apply_error(c.x_plan[7], 0.01 * np.ones(12))
    np.testing.assert_allclose(c(c.times[7], x), c.K[7] @ (0.01 * np.ones(12)), atol=1e-12)
    big = apply_error(c.x_plan[7], np.r_[1.0, np.zeros(11)])
    assert np.abs(c.law(c.times[7], big, saturate=0.2)).max() == pytest.approx(0.2)
    c.reset()
    np.testing.assert_allclose(c(c.times[3], c.x_plan[3]), 0.0)


def test_weights_by_brysons_rule_and_overrides(problem, robot):
    R_s, r_w = robot.R, robot.params.r
    Q, R = bryson_weights(0.5, R_s, r_w, {"position": 0.1, "speeds": 0.2})
    assert Q[0, 0] == pytest.approx(100.0) and Q[1, 1] == pytest.approx(100.0)
    assert Q[6, 6] == pytest.approx(25.0) and Q[8, 8] == pytest.approx((R_s / 0.2) ** 2)
    assert Q[9, 9] == pytest.approx((r_w / 0.2) ** 2)
    np.testing.assert_allclose(R, 4.0 * np.eye(3))
    assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 0
    with pytest.raises(KeyError, match="position"):
        bryson_weights(1.0, R_s, r_w, {"postion": 0.1})
    with pytest.raises(ValueError, match="angles"):
        bryson_weights(1.0, R_s, r_w, {"angles": -1.0})
    with pytest.raises(ValueError, match="spin"):
        bryson_weights(1.0, R_s, r_w, {"spin": "wide"})  # type: ignore[dict-item]
    plan = constant_plan(problem, REST, 0.2)
    c = TVLQR(plan, Q=2 * np.eye(12), R=np.eye(3), Qf=np.eye(12), rate_hz=50.0)
    assert c.dt == pytest.approx(0.02) and len(c.times) == 11
    np.testing.assert_allclose(c.P[-1], np.eye(12))
    with pytest.raises(ValueError, match="Q"):
        TVLQR(plan, Q=np.eye(3))
    with pytest.raises(ValueError, match="R must be positive definite"):
        TVLQR(plan, R=np.diag([1.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="Qf must be positive semi-definite"):
        TVLQR(plan, Qf=-np.eye(12))


@pytest.mark.slow
def test_the_controller_models_the_rotors_the_plan_was_made_with(robot):
    """A problem whose motor models its rotors: the controller's step is the geared
    model's (the rotors' inertia, G^2 J_rotor on each wheel, slows its response)."""
    p = load_problem(PROBLEMS / "obstacles" / "two_zones_energy.yaml")
    c = TVLQR(constant_plan(p, REST, 0.1))
    _, _, B_geared = c.dynamics.jacobians(REST, np.zeros(3))
    _, _, B_plain = DiscreteDynamics(robot, DT).jacobians(REST, np.zeros(3))
    wheels = np.arange(18)[SPEEDS][3:]
    assert np.all(np.abs(np.diag(B_geared[wheels])) < 0.99 * np.abs(np.diag(B_plain[wheels])))


@pytest.mark.slow
def test_tvlqr_tracks_the_s_curve_on_the_model(s_curve_solution, problem, dyn):
    """The S-curve's tables, and the model under the law, started 1 cm off: back within
    1 mm by the end and never further than it started."""
    plan = Plan(problem, s_curve_solution)
    c = TVLQR(plan)
    assert len(c.times) == 1001
    np.testing.assert_allclose(c.x_plan, plan.state(c.times))
    np.testing.assert_allclose(c.u_plan[:-1], plan.torque(c.times[:-1] + 1e-9))
    assert np.all(np.isfinite(c.K))
    x = apply_error(c.x_plan[0], np.r_[0.0, 0.01, np.zeros(10)])
    errors = []
    for k in range(len(c.times) - 1):
        x = dyn.step(x, c(c.times[k], x))
        errors.append(np.linalg.norm(x[XY] - c.x_plan[k + 1, XY]))
    assert max(errors) < 0.012 and errors[-1] < 1e-3
