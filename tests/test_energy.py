"""The energy of a plan (``positive_work_J``, ``net_work_J``, ``copper_loss_J``) and
minimum-energy point-to-point plans from YAML.

Independent checks:
- net work: the model is lossless, so the sum of the wheels' net work equals the
  change of T + V between the plan's ends, from the model's own ``energy_sf``. The
  plan meets the dynamics at the collocation points only, so the balance holds to
  the discretisation error; the tolerance is 1e-4 of the work that flows through
  the wheels (the largest certificate residual is 1e-2 relative to |f|, and the
  energy error is second order in it).
- positive and net work per wheel: a brute-force midpoint quadrature of
  ``tau_j q_{6+j}'`` on 400 points per interval of the collocation polynomial (its
  error, h^2 / 24 times the second derivative, is below 1e-8 J here).
- copper loss: ``R_m I^2`` with ``I = tau / (G eta k_t)`` from the motor's data, on
  the same dense grid.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from support.paths import PROBLEMS

import sphere_ocp.ocp.solving.solver as solver_mod
from sphere_ocp import schema
from sphere_ocp.ocp.problem.ocp_problem import load_problem, model_of, problem_from_mapping
from sphere_ocp.ocp.problem.sections import CostWeights, MotorSpec
from sphere_ocp.ocp.solving.energy import _positive_part_integral, wheel_energy
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.state import PLATFORM, SPEEDS, WHEEL_RATES
from sphere_ocp.yaml_io import read_yaml_mapping

pytestmark = pytest.mark.slow

P2P = PROBLEMS / "point_to_point_min_energy.yaml"


def _dense(result, n: int = 400):
    """Midpoints of n equal pieces of every interval, their widths, torques and rates."""
    t0, t1 = result.t[:-1], result.t[1:]
    s = (np.arange(n) + 0.5) / n
    t = (t0[:, None] + (t1 - t0)[:, None] * s[None, :]).ravel()
    dt = np.repeat((t1 - t0) / n, n)
    tau = np.repeat(result.U, n, axis=0)
    w = result.sample(t)[:, WHEEL_RATES]
    return dt, tau, w


@pytest.fixture(scope="module")
def p2p_plan():
    problem = load_problem(P2P).with_discretisation(N=40)
    return problem, solve(problem, verbose=False)


def test_positive_part_of_a_polynomial_against_its_closed_form():
    # w(s) = s - 1/3: int_0^1 max(0, w) = (2/3)^2 / 2; int max(0, -w) = (1/3)^2 / 2
    c = np.array([-1.0 / 3.0, 1.0])
    assert _positive_part_integral(c, 1.0) == pytest.approx(2.0 / 9.0, rel=1e-14)
    assert _positive_part_integral(c, -1.0) == pytest.approx(1.0 / 18.0, rel=1e-14)
    # a quadratic with two roots in (0, 1): w = (s - 0.2)(s - 0.7), positive outside
    c = np.array([0.14, -0.9, 1.0])
    F = lambda s: s**3 / 3 - 0.45 * s**2 + 0.14 * s  # noqa: E731
    exact = F(0.2) - F(0.0) + F(1.0) - F(0.7)
    assert _positive_part_integral(c, 1.0) == pytest.approx(exact, rel=1e-12)
    assert _positive_part_integral(np.zeros(3), 1.0) == 0.0


def test_min_energy_point_to_point_solves_from_yaml(p2p_plan):
    problem, result = p2p_plan
    assert result.success, result.status
    assert result.certificate is not None and result.certificate.passed
    assert np.allclose(result.X[-1, :2], (1.5, 0.5), atol=1e-7)
    e = wheel_energy(result, problem.motor)
    # the objective is the work's quadrature (slacks at the collocation points) plus
    # the effort term: the exact positive work agrees to the quadrature's error
    effort = problem.cost.effort * float(np.sum(np.diff(result.t)[:, None] * result.U**2))
    assert result.objective == pytest.approx(sum(e["positive_work_J"]) + effort, rel=2e-3)


def test_net_work_is_the_energy_balance(p2p_plan):
    problem, result = p2p_plan
    robot = model_of(problem)
    ends = [robot.energy_sf(x[PLATFORM], x[SPEEDS]) for x in (result.X[0], result.X[-1])]
    dE = sum(float(v) for v in ends[1]) - sum(float(v) for v in ends[0])
    e = wheel_energy(result)
    through = sum(e["positive_work_J"])
    assert sum(e["net_work_J"]) == pytest.approx(dE, abs=1e-4 * through)
    assert e["copper_loss_J"] is None


def test_work_per_wheel_against_a_dense_quadrature(p2p_plan):
    _, result = p2p_plan
    dt, tau, w = _dense(result)
    power = tau * w
    e = wheel_energy(result)
    assert np.allclose(e["net_work_J"], (dt[:, None] * power).sum(axis=0), rtol=0, atol=1e-7)
    pos = (dt[:, None] * np.maximum(power, 0.0)).sum(axis=0)
    assert np.allclose(e["positive_work_J"], pos, rtol=0, atol=1e-7)


def test_min_copper_loss_with_a_motor_and_its_summary(tmp_path):
    data = read_yaml_mapping(P2P)
    data["name"] = "p2p_min_copper"
    data["cost"] = {"copper_loss": 1.0}
    data["limits"] = {"tau_max": 0.5}
    data["motor"] = {"catalog": "motors.yaml", "name": "brushed_24v_20w",
                     "gearhead": "planetary_1stage", "ratio": 5.2}  # fmt: skip
    problem = problem_from_mapping(data, file=str(P2P)).with_discretisation(N=40)
    result = solve(problem, verbose=False)
    assert result.success, result.status
    m: MotorSpec = problem.motor  # type: ignore[assignment]
    dt, tau, _ = _dense(result, n=2)
    g = m.geared
    current = tau / (g.ratio * g.efficiency * g.motor.k_t)
    copper = (dt[:, None] * g.motor.R_m * current**2).sum(axis=0)
    e = wheel_energy(result, m)
    assert np.allclose(e["copper_loss_J"], copper, rtol=1e-12, atol=0)
    # the objective is the copper loss alone
    assert result.objective == pytest.approx(sum(copper), rel=1e-9)

    from sphere_ocp.outputs.solve import write_solve_outputs

    write_solve_outputs(result, problem, tmp_path, figures=False)
    summary = json.loads((tmp_path / schema.SUMMARY_FILE).read_text())
    assert tuple(summary) == schema.SOLVE_SUMMARY_KEYS
    for k in schema.ENERGY_SUMMARY_KEYS:
        assert summary[k] == pytest.approx(e[k], rel=1e-12)
        assert len(summary[k]) == 3


def test_copper_loss_alone_needs_a_motor():
    from sphere_ocp.errors import ConfigError

    problem = load_problem(P2P)
    with pytest.raises(ConfigError, match="copper-loss cost needs a motor"):
        dataclasses.replace(problem, cost=CostWeights(copper_loss=1.0))


def test_energy_options_change_the_path_not_the_optimum(p2p_plan, monkeypatch):
    """The minimum-energy solve's multiplier step (``solver.ENERGY_OPTIONS``) is a choice
    of IPOPT's path: with IPOPT's primal step instead the same problem reaches the same
    plan (objective within 1e-6 relative, torques within 1e-4 N m; measured at N = 40:
    27 iterations against 41, 6e-9 and 2e-7 apart)."""
    problem, result = p2p_plan
    assert solver_mod.ipopt_options(problem)["ipopt.alpha_for_y"] == "min-dual-infeas"
    monkeypatch.setattr(solver_mod, "ENERGY_OPTIONS", {})
    assert "ipopt.alpha_for_y" not in solver_mod.ipopt_options(problem)
    primal = solve(problem, verbose=False, certificate=False)
    assert primal.success, primal.status
    assert primal.objective == pytest.approx(result.objective, rel=1e-6)
    np.testing.assert_allclose(primal.U, result.U, atol=1e-4)
