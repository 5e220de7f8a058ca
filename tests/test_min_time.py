"""The minimum-time problem in two stages (fixed-time effort plan, then free horizon)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.paths import PROBLEMS

from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.min_time import torque_limited_horizon
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.state import Q2, SPEEDS, WHEEL_RATES, XY, XY_RATES, index

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

#: t_f [s] of ``point_to_point_min_time.yaml`` at N = 40, as measured before the
#: two-stage start changed (docs/benchmarks.md, "Minimum time": 4.4460 / 4.4442 /
#: 4.4438 s at N = 40 / 80 / 160). The meshes differ by 0.05 %; another local minimum
#: lies 2.5 % higher (4.559 s at N = 40), so 0.2 % tells them apart while allowing
#: IPOPT's tolerance (1e-8) and the rounding of the reference figure.
T_F_N40 = 4.4460
RTOL_T_F = 2e-3


@pytest.fixture(scope="module")
def problem():
    """The file at N = 40 in two stages (``solver.warm_start_fixed_time: true``, which
    stays selectable; the default is one stage, :func:`test_the_default_one_stage_solve`)."""
    p = load_problem(PROBLEMS / "point_to_point_min_time.yaml").with_discretisation(N=40)
    return p.replace(solver=dataclasses.replace(p.solver, warm_start_fixed_time=True))


def test_the_default_one_stage_solve_finds_the_known_minimum():
    """The file as shipped, from the defaults: one free-horizon solve from the guess over
    the estimated horizon, to the same minimum as the two stages."""
    p = load_problem(PROBLEMS / "point_to_point_min_time.yaml").with_discretisation(N=40)
    assert not p.solver.warm_start_fixed_time and p.horizon.guess is None
    r = solve(p, verbose=False)
    assert r.success and r.certificate.passed, (r.status, r.certificate)
    assert r.stage_iterations in ({}, None)
    np.testing.assert_allclose(r.final_time, T_F_N40, rtol=RTOL_T_F)


@pytest.fixture(scope="module")
def result(problem):
    return solve(problem, verbose=False)


def test_min_time_succeeds_certifies_and_finds_the_known_minimum(problem, result):
    assert result.success, result.status
    assert result.certificate.passed, result.certificate
    np.testing.assert_allclose(result.final_time, T_F_N40, rtol=RTOL_T_F)
    lim = problem.limits
    assert np.max(np.abs(result.U)) <= lim.tau_max * (1 + 1e-6)
    speeds = np.concatenate([result.X[:, WHEEL_RATES], result.Xs[:, :, WHEEL_RATES].reshape(-1, 3)])
    assert np.max(np.abs(speeds)) <= lim.speed_max * (1 + 1e-6)
    tilt = np.degrees(np.arccos(np.cos(result.X[:, Q2]) * np.cos(result.X[:, index("q3")])))
    assert np.max(tilt) <= lim.tilt_max_deg * (1 + 1e-6)
    np.testing.assert_allclose(result.X[-1, XY], [2.0, 1.0], atol=1e-8)
    np.testing.assert_allclose(result.X[-1, SPEEDS], 0.0, atol=1e-8)


def test_both_stages_are_reported(result):
    st = result.stage_iterations
    assert set(st) == {"fixed_time", "free_horizon"}
    assert min(st.values()) > 0
    assert result.iterations == st["fixed_time"] + st["free_horizon"]
    assert result.stats["warm_start_s"] > 0


def test_summary_reports_both_stages(problem, result):
    from sphere_ocp.outputs.solve import solve_summary

    summary = solve_summary(result, problem)
    st = summary["stage_iterations"]
    assert set(st) == {"fixed_time", "free_horizon"}
    assert st["fixed_time"] + st["free_horizon"] == summary["iterations"]


def test_torque_limited_horizon_scales_with_the_square_root_of_the_peak(problem, result):
    # A plan whose peak torque is a quarter of the bound meets it at half its horizon
    # (torques scale with (T / T_n)^2); t_min clips it.
    tau = problem.limits.tau_max
    T = result.final_time
    quarter = dataclasses.replace(result, U=result.U / np.max(np.abs(result.U)) * tau / 4)
    assert torque_limited_horizon(quarter, problem) == pytest.approx(T / 2, rel=1e-12)
    tiny = dataclasses.replace(result, U=result.U * 1e-6)
    assert torque_limited_horizon(tiny, problem) == problem.horizon.t_min


def test_the_plan_re_simulated_reaches_the_target(problem, result):
    # The planned torques, integrated by an adaptive integrator from the planned start
    # (independently of the collocation), bring the shell to rest at (2, 1) m.
    from sphere_ocp.ocp.problem.ocp_problem import model_of
    from sphere_ocp.sim.forward import simulate_sf

    sim = simulate_sf(model_of(problem, None), result.X[0], result.t, result.U)
    np.testing.assert_allclose(sim.X[-1, XY], [2.0, 1.0], atol=5e-3)
    np.testing.assert_allclose(sim.X[-1, XY_RATES], 0.0, atol=5e-3)


def test_t_f_is_no_less_than_the_rest_to_rest_bound(result):
    # A rest-to-rest motion over the distance D with |a| <= A and |v| <= V takes at
    # least max(2 sqrt(D / A), D / V): half the way at the most accelerating. A and V
    # are the plan's own peaks (at its mesh and collocation points, so A and V are
    # under-estimated by at most the sampling: 2 % margin).
    D = np.hypot(2.0, 1.0)
    A = np.max(np.linalg.norm(result.F[:, :, XY_RATES], axis=-1))
    V = max(
        np.max(np.linalg.norm(result.X[:, XY_RATES], axis=-1)),
        np.max(np.linalg.norm(result.Xs[:, :, XY_RATES], axis=-1)),
    )
    bound = max(2.0 * np.sqrt(D / A), D / V)
    assert result.final_time >= bound * 0.98, (result.final_time, bound)


def test_both_stages_take_few_iterations(result):
    # Measured 16 + 44 = 60 at N = 40 (before the free stage's regularisation options:
    # 16 + 51; IPOPT's defaults, unstretched: hundreds). A cap with a 50 % margin.
    assert result.iterations <= 90, result.stage_iterations


@pytest.mark.slow
def test_one_stage_free_horizon_scales_t_f_and_returns_the_unscaled_multipliers(monkeypatch):
    """A free-horizon solve in one stage (``one_zone_time``, coarse) has IPOPT minimise
    100 t_f; the plan it returns is a KKT point of the unscaled NLP: the gradient of
    f + lam_g^T g, evaluated here from the NLP's own expressions, plus lam_x vanishes
    (so a later warm start from its multipliers starts right)."""
    import casadi as ca

    import sphere_ocp.ocp.solving.solver as solver_module

    seen = []
    original = solver_module.solve_transcription

    def spy(tr, guess, **kwargs):
        out = original(tr, guess, **kwargs)
        seen.append((tr, kwargs.get("options"), out))
        return out

    monkeypatch.setattr(solver_module, "solve_transcription", spy)
    p = load_problem(PROBLEMS / "obstacles" / "one_zone_time.yaml").with_discretisation(N=30)
    r = solve(p, verbose=False, certificate=False)
    assert r.success and len(seen) == 1
    tr, options, raw = seen[0]
    assert options == {"ipopt.obj_scaling_factor": 100.0}
    nlp = tr.nlp_p
    lam = ca.MX.sym("lam", nlp["g"].shape[0])
    grad = ca.Function("grad_L", [nlp["x"], nlp["p"], lam],
                       [ca.gradient(nlp["f"] + ca.dot(lam, nlp["g"]), nlp["x"])])  # fmt: skip
    stationarity = np.asarray(grad(raw.w, tr.nlp_parameter_values, raw.lam_g)).ravel() + raw.lam_x
    assert np.max(np.abs(stationarity)) < 1e-6


@pytest.mark.parametrize("robot_file", ["robot_paper.yaml", "robot_compact.yaml"])
def test_acceleration_limit_follows_from_the_models_energy_and_wheel_rates(robot_file):
    """The torque bound of :func:`acceleration_limit`, derived apart from its formula: roll
    the robot straight at speed v (platform upright, not turning) in each heading, take
    its kinetic energy from the model (``energy_sf``) and its wheel rates from the
    contact constraint; the motors' largest power tau_max sum |q_j'| accelerates the
    energy 0.5 M_eff v^2, so A(heading) = tau_max sum |q_j'| / (M_eff v). The estimate is
    the worst heading's. With no tilt limit only the torque bound counts."""
    from sphere_ocp.model import SphereRobot
    from sphere_ocp.ocp.problem.parser import load_robot
    from sphere_ocp.ocp.solving.min_time import acceleration_limit
    from sphere_ocp.sim.paper import initial_wheel_rates

    params = load_robot(PROBLEMS / robot_file)
    base = load_problem(PROBLEMS / "point_to_point_min_time.yaml")
    problem = base.replace(robot=params, limits=dataclasses.replace(base.limits, tilt_max_deg=None))
    robot = SphereRobot(params)
    v = 0.7
    A = []
    for th in np.linspace(0.0, 2 * np.pi, 721):
        vxy = (v * np.cos(th), v * np.sin(th))
        w = initial_wheel_rates(robot, vxy, 0.0)
        speeds = [vxy[0], vxy[1], 0.0, *w]
        T = float(robot.energy_sf([0.0, 0.0, 0.0], speeds)[0])
        M_eff = 2.0 * T / v**2
        A.append(problem.limits.tau_max * np.sum(np.abs(w)) / (M_eff * v))
    assert acceleration_limit(problem) == pytest.approx(min(A), rel=1e-4)


def test_the_guess_horizon_of_a_free_horizon_is_the_robots_minimum_time_estimate():
    """Without ``horizon.guess``: the estimate over the straight distance (no zones),
    within [min, max]; a given guess is kept."""
    from sphere_ocp.ocp.guess.routes import guess_horizon
    from sphere_ocp.ocp.solving.min_time import minimum_time_estimate

    p = load_problem(PROBLEMS / "point_to_point_min_time.yaml")
    assert p.horizon.guess is None
    assert guess_horizon(p) == pytest.approx(minimum_time_estimate(p, np.hypot(2.0, 1.0)))
    given = p.replace(horizon=dataclasses.replace(p.horizon, guess=7.0))
    assert guess_horizon(given) == 7.0
    short = p.replace(horizon=dataclasses.replace(p.horizon, t_max=3.0))
    assert guess_horizon(short) == 3.0
