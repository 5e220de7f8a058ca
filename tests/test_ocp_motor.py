"""The planner with motors: one compiled library for every robot and drive, the
torque-speed envelope, the rotors' dynamics, the copper-loss cost and the motor
section of problem files.

Tolerances: IPOPT's ``tol`` and ``constr_viol_tol`` are 1e-8 and it relaxes bounds
by ``bound_relax_factor * max(1, |bound|)`` (1e-8), so constraints are checked to
1e-7: absolute [N m] for the torque bound (below 1 N m), relative for the scaled
voltage rows.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from sphere_ocp import codegen
from sphere_ocp.errors import ConfigError
from sphere_ocp.model import DriveParams, SphereRobot
from sphere_ocp.model.robot import parametric_functions
from sphere_ocp.ocp.guess.guesses import from_result
from sphere_ocp.ocp.problem.ocp_problem import load_problem, model_of
from sphere_ocp.ocp.problem.reference import Reference, spec_initial_state
from sphere_ocp.ocp.problem.sections import CostWeights, Discretisation, Horizon, MotorSpec, fixed
from sphere_ocp.ocp.solving.certificate import certify
from sphere_ocp.ocp.solving.motor import copper_loss_energy, envelope_margins
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.ocp.transcriptions import lifted as trmod
from sphere_ocp.ocp.transcriptions import nlp_parameters
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.state import STATE_NAMES, WHEEL_RATES

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: Objective of problems/s_curve_tracking.yaml for the paper robot, computed by the
#: planner as of commit bd2e9e2 (robot numbers built into the compiled code):
#: ``solve(load_problem("problems/s_curve_tracking.yaml")).objective``.
PAPER_OBJECTIVE = 0.0028639290533538854
TOL = 1e-7


@pytest.fixture(scope="module")
def s_curve():
    return load_problem(PROBLEMS / "s_curve_tracking.yaml")


@pytest.fixture
def paper_solution(s_curve_solution):
    return s_curve_solution


def _short(problem, T=3.0, N=30, compile_=False):
    """The first ``T`` seconds of a problem, on N intervals, on the VM by default."""
    return problem.replace(
        horizon=Horizon(duration=T),
        discretisation=Discretisation(N=N, degree=3),
        solver=dataclasses.replace(problem.solver, compile=compile_),
    )


@pytest.fixture(scope="module")
def motor_problem():
    return _short(load_problem(PROBLEMS / "s_curve_tracking_motor.yaml"))


@pytest.fixture(scope="module")
def motor_solution(motor_problem):
    return solve(motor_problem, verbose=False)


@pytest.fixture(scope="module")
def free_solution(motor_problem):
    free = motor_problem.replace(motor=None, cost=CostWeights(tracking=1e3, effort=1e-2))
    return solve(free, verbose=False, certificate=False)


def test_drive_1_0_is_the_plain_model():
    """p_drive = (1, 0) reproduces the Functions without a drive (to rounding)."""
    plain, drive = parametric_functions(False), parametric_functions(True)
    rng = np.random.default_rng(3)
    P = SphereRobot().p_robot
    for _ in range(5):
        p, v, dv = rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 6), rng.normal(size=6)
        quat = rng.normal(size=4)
        a = plain["inverse_dynamics_sf"](p, v, dv, P)
        b = drive["inverse_dynamics_sf"](p, v, dv, P, [1.0, 0.0])
        np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-13, atol=1e-13)
        rates_d = drive["rates_sf"](p, v, quat, P, [1.0, 0.0])
        for x, y in zip(plain["rates_sf"](p, v, quat, P), rates_d, strict=True):
            np.testing.assert_allclose(np.array(y), np.array(x), rtol=1e-13, atol=1e-13)
    # and a real drive changes them
    c = drive["inverse_dynamics_sf"](p, v, dv, P, [20.0, 5e-6])
    assert np.max(np.abs(np.array(c) - np.array(a))) > 1e-4


def test_one_library_for_every_robot(s_curve, paper_solution, monkeypatch):
    """The paper robot gives the earlier planner's optimum; another robot with a drive
    then compiles nothing, even with the in-process cache of Functions cleared (the
    generated C is the same, so the library is found on disk)."""
    assert paper_solution.success and paper_solution.certificate.passed
    assert paper_solution.objective == pytest.approx(PAPER_OBJECTIVE, rel=1e-8)
    n0 = codegen.compile_count()
    monkeypatch.setattr(trmod, "_INTERVALS", {})
    params = dataclasses.replace(s_curve.robot, m1=1.1 * s_curve.robot.m1)
    robot = SphereRobot(params, drive=DriveParams(20.0, 5e-6))
    other = solve(s_curve.replace(robot=params), robot, verbose=False, certificate=False)
    assert codegen.compile_count() == n0
    assert other.success
    # The numbers are used: the objective and the torques move.
    assert abs(other.objective / paper_solution.objective - 1) > 1e-3
    assert np.max(np.abs(other.U - paper_solution.U)) > 1e-3


def test_parameters_enter_as_nlp_parameters(s_curve):
    """Same structure, other robot: the NLP differs only in the value of ``p``."""
    a = Transcription(_short(s_curve))
    b = Transcription(_short(s_curve.replace(robot=dataclasses.replace(s_curve.robot, m2=3.0))))
    assert a.interval is b.interval
    # p_robot (18), p_drive (2), p_motor (3), p_cost (5: four weights and the heading),
    # then the reference at the dynamics points
    assert a.p_values.size == nlp_parameters.N_P == 18 + 2 + 3 + 5
    assert a.nlp_p["p"].size1() == a.nlp_parameter_values.size == a.p_values.size + a.ref.size
    assert not np.allclose(a.p_values, b.p_values)
    f = ca.Function("f", [a.nlp_p["x"], a.nlp_p["p"]], [a.nlp_p["f"], a.nlp_p["g"]])
    w = np.random.default_rng(0).uniform(-0.1, 0.1, a.layout.nw)
    ga, gb = (np.array(f(w, t.nlp_parameter_values)[1]).ravel() for t in (a, b))
    assert np.max(np.abs(ga - gb)) > 1e-6
    # The NLP with the numbers built in is the same function at p = p_values.
    fb = ca.Function("fb", [b.nlp["x"]], [b.nlp["g"]])
    np.testing.assert_allclose(np.array(fb(w)).ravel(), gb, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("form", ["lifted", "condensed"])
def test_warm_start_from_a_neighbour(s_curve, paper_solution, form):
    """A1 = 0.3 from the A1 = 0.2 plan: same optimum; on the lifted form in fewer
    iterations than from the default guess, on the condensed one (5 from the guess) in
    no more."""
    ref = Reference(s_curve=dataclasses.replace(s_curve.reference.s_curve, A1=0.3))
    X0 = spec_initial_state(model_of(s_curve), ref)
    solver = dataclasses.replace(s_curve.solver, transcription=form)
    pb = s_curve.replace(reference=ref, initial=fixed(zip(STATE_NAMES, X0, strict=True)),
                         solver=solver)  # fmt: skip
    cold = solve(pb, verbose=False, certificate=False)
    warm = solve(pb, verbose=False, certificate=False, guess=from_result(paper_solution))
    assert cold.success and warm.success
    assert warm.objective == pytest.approx(cold.objective, rel=1e-7)
    if form == "lifted":
        assert warm.iterations < cold.iterations
    else:
        assert warm.iterations <= cold.iterations


def _envelope(motor: MotorSpec, w, tau):
    """The envelope written out from the data: G eta k_t min(I_max, (V - k_t G |w|) / R_m)."""
    G, eta, dc = motor.geared.ratio, motor.geared.efficiency, motor.geared.motor
    current = (dc.V - dc.k_t * G * np.abs(w)) / dc.R_m
    return G * eta * dc.k_t * np.minimum(dc.I_max, current) - np.abs(tau)


def test_envelope_holds_binds_and_changes_the_plan(motor_problem, motor_solution, free_solution):
    res, m = motor_solution, motor_problem.motor
    assert res.success and res.certificate.passed
    pts = np.concatenate([res.X[:-1, None, WHEEL_RATES], res.Xs[:, :, WHEEL_RATES]], axis=1)
    margin = _envelope(m, pts, res.U[:, None, :])
    np.testing.assert_allclose(envelope_margins(res, m), margin, atol=1e-14)
    assert margin.min() >= -TOL  # holds at every state point
    assert margin.min() <= TOL  # and binds
    # The unconstrained plan leaves the envelope; the motor's plan differs from it.
    free_pts = np.concatenate(
        [free_solution.X[:-1, None, WHEEL_RATES], free_solution.Xs[:, :, WHEEL_RATES]], 1
    )
    assert _envelope(m, free_pts, free_solution.U[:, None, :]).min() < -0.05
    assert np.max(np.abs(res.U - free_solution.U)) > 0.05
    # In the re-simulation, the torques are inside the envelope at the simulated speeds.
    sim = res.certificate.resim_X
    for Xe in (sim[:-1], sim[1:]):
        margin = _envelope(m, Xe[:, WHEEL_RATES], res.U).min()
        assert margin >= -1e-4 * m.geared.current_limit_torque


def test_voltage_limit_holds_and_binds(motor_problem):
    """An inline 3 V motor at G = 19: the back-EMF line, not the current, limits."""
    m = MotorSpec.from_numbers(k_t=0.0135, R_m=3.5, V=3.0, I_max=1.5, rotor_inertia=4e-7,
                               ratio=19.0, efficiency=0.81)  # fmt: skip
    g = m.geared
    # the voltage line is below the current limit everywhere
    assert g.stall_torque < g.current_limit_torque
    res = solve(motor_problem.replace(motor=m), verbose=False, certificate=False)
    assert res.success
    pts = np.concatenate([res.X[:-1, None, WHEEL_RATES], res.Xs[:, :, WHEEL_RATES]], axis=1)
    lhs = np.abs(res.U[:, None, :]) + g.torque_speed_slope * np.abs(pts)
    assert lhs.max() <= g.stall_torque * (1 + TOL)
    assert lhs.max() >= g.stall_torque * (1 - TOL)
    # the current limit is not what binds
    assert np.abs(res.U).max() < g.current_limit_torque * 0.99


def test_copper_loss_is_the_integral_of_the_torques(motor_problem, motor_solution):
    """The NLP's copper-loss term equals sum_k h_k sum_j R_m (tau_kj / (G eta k_t))^2."""
    res, m = motor_solution, motor_problem.motor
    tr = Transcription(motor_problem)
    f = ca.Function("f", [tr.nlp_p["x"], tr.nlp_p["p"]], [tr.nlp_p["f"]])
    p_off = tr.nlp_parameter_values.copy()
    p_off[nlp_parameters.cost_index("copper_loss")] = 0.0
    term = float(f(res.w, tr.nlp_parameter_values)) - float(f(res.w, p_off))
    h = np.diff(res.t)
    g = m.geared
    current = res.U / (g.ratio * g.efficiency * g.motor.k_t)
    energy = float(np.sum(h[:, None] * g.motor.R_m * current**2))
    assert energy > 1e-3
    assert term == pytest.approx(motor_problem.cost.copper_loss * energy, rel=1e-10)
    assert copper_loss_energy(res, m) == pytest.approx(energy, rel=1e-12)
    assert float(f(res.w, tr.nlp_parameter_values)) == pytest.approx(res.objective, rel=1e-10)


def test_rotor_dynamics_change_the_torques_and_certify(motor_problem):
    """A 60 W motor at G = 27: G^2 J_rotor = 6.6e-3 kg m^2, 3.3 times a wheel's 2e-3."""
    m = MotorSpec.from_numbers(name="bldc_24v_60w", k_t=0.035, R_m=0.6, V=24.0, I_max=8.0,
                               rotor_inertia=9.0e-6, ratio=27.0, efficiency=0.81)  # fmt: skip
    assert m.geared.reflected_inertia == pytest.approx(27.0**2 * 9.0e-6, rel=1e-15)
    assert m.geared.reflected_inertia > 3 * 0.002
    on = solve(motor_problem.replace(motor=m), verbose=False)
    off_pb = motor_problem.replace(motor=dataclasses.replace(m, rotor_dynamics=False))
    off = solve(off_pb, verbose=False, certificate=False)
    assert on.success and off.success
    assert on.certificate.passed  # the re-simulation has the rotors too
    # The difference is of the size of the rotors' reflected inertia times the wheels'
    # accelerations (most of the torque moves the platform and the shell).
    dU = np.max(np.abs(on.U - off.U))
    reflected = m.geared.reflected_inertia * np.max(np.abs(off.F[:, :, WHEEL_RATES]))
    assert dU > 5e-3 and 0.3 < dU / reflected < 3.0
    # Without the rotors in the re-simulation the plan would not certify.
    plain = certify(on, SphereRobot(motor_problem.robot))
    assert not plain.passed and plain.max_dev_xy_m > 1e-2


def test_motor_problem_file():
    p = load_problem(PROBLEMS / "s_curve_tracking_motor.yaml")
    m = p.motor
    g = m.geared
    assert (m.name, m.gearhead, g.ratio, g.efficiency) == ("brushed_12v_10w", "planetary_1stage",
                                                           5.2, 0.9)  # fmt: skip
    assert m.rotor_dynamics and g.motor.rotor_inertia == 4.0e-7 and p.cost.copper_loss > 0
    assert m.catalog == str(PROBLEMS / "motors.yaml")
    assert model_of(p).drive == DriveParams(5.2, 4.0e-7)
    data = yaml.safe_load((PROBLEMS / "s_curve_tracking_motor.yaml").read_text())
    assert data["motor"]["catalog"] == "motors.yaml"


def _write(tmp_path, motor, **extra):
    data = yaml.safe_load((PROBLEMS / "s_curve_tracking_motor.yaml").read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    data["motor"] = motor
    data.update(extra)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


CAT = {"catalog": str(PROBLEMS / "motors.yaml"), "name": "brushed_12v_10w",
       "gearhead": "planetary_2stage", "ratio": 19}  # fmt: skip
INLINE = {"k_t": 0.0135, "R_m": 3.5, "V": 12.0, "I_max": 1.5, "rotor_inertia": 4e-7,
          "ratio": 19, "efficiency": 0.81}  # fmt: skip


def test_inline_motor_equals_catalog_motor(tmp_path):
    a = load_problem(_write(tmp_path, CAT)).motor
    b = load_problem(_write(tmp_path, INLINE)).motor
    # the same physics (the dataclasses compare every number), different provenance
    assert a.geared == b.geared
    assert (a.name, a.gearhead) == ("brushed_12v_10w", "planetary_2stage")
    assert (b.name, b.gearhead, b.catalog) == ("inline", "", "")


@pytest.mark.parametrize(
    ("motor", "key", "match"),
    [
        (CAT | {"name": "brushed_99v"}, "motor.name", "allowed: brushed_12v_10w, brushed_24v_20w"),
        (CAT | {"gearhead": "harmonic"}, "motor.gearhead", "allowed: planetary_1stage"),
        (CAT | {"ratio": 20}, "motor.ratio", "allowed: 14, 19, 27"),
        (CAT | {"bogus": 1}, "motor.bogus", "allowed keys are: catalog, name"),
        (CAT | {"catalog": "nowhere.yaml"}, "motor.catalog", "not found"),
        (CAT | {"rotor_dynamics": "yes"}, "motor.rotor_dynamics", "true or false"),
        ({k: v for k, v in CAT.items() if k != "gearhead"}, "motor.gearhead", "missing"),
        (INLINE | {"R_m": -1.0}, "motor.R_m", "positive"),
        (INLINE | {"efficiency": 1.5}, "motor.efficiency", "efficiency"),
        ({k: v for k, v in INLINE.items() if k != "V"}, "motor.V", "missing"),
        ([1, 2], "motor", "mapping"),
    ],
)
def test_bad_motor_sections(tmp_path, motor, key, match):
    path = _write(tmp_path, motor)
    with pytest.raises(ConfigError, match=match) as err:
        load_problem(path)
    assert err.value.key == key
    assert str(path) in str(err.value)


def test_copper_loss_needs_a_motor(tmp_path):
    path = _write(tmp_path, None)
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == "cost.copper_loss" and str(path) in str(err.value)


def test_cli_solves_the_motor_example(tmp_path):
    """The shipped example: solves, certifies, and solve_info.json carries the motor."""
    import json

    from sphere_ocp.cli import main

    out = tmp_path / "out"
    rc = main(["solve", str(PROBLEMS / "s_curve_tracking_motor.yaml"), "--out", str(out),
               "--quiet"])  # fmt: skip
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] and s["certificate"]["passed"]
    info = json.loads((out / "solve_info.json").read_text())["motor"]
    assert (info["name"], info["ratio"]) == ("brushed_12v_10w", 5.2)
    assert -TOL <= info["min_envelope_margin_Nm"] <= TOL  # the envelope binds
    assert max(s["max_abs_tau_Nm"]) <= info["tau_peak_Nm"] + TOL
    assert info["copper_loss_J"] > 0


def test_one_motor_model_for_planner_and_sizing(tmp_path):
    """The planner's wheel envelope is the catalog motor's shaft envelope through the gear,
    G eta limit_m(G w), and its names mean the same at the shaft and at the wheel."""
    from sphere_ocp.model.catalog import load_catalog

    spec = load_problem(_write(tmp_path, CAT)).motor.geared
    cat = load_catalog(PROBLEMS / "motors.yaml")
    m = cat.motor(CAT["name"])
    G, eta = spec.ratio, spec.efficiency
    w = np.linspace(-1.2, 1.2, 25) * spec.no_load_speed
    np.testing.assert_allclose(
        spec.torque_limit(w), G * eta * m.torque_limit(G * w), rtol=1e-12, atol=1e-15
    )
    assert spec.stall_torque == pytest.approx(G * eta * m.stall_torque, rel=1e-12)
    assert spec.no_load_speed == pytest.approx(m.no_load_speed / G, rel=1e-12)
    assert spec.peak_torque == pytest.approx(G * eta * m.peak_torque, rel=1e-12)
    assert spec.current_limit_torque == pytest.approx(G * eta * m.k_t * m.I_max, rel=1e-12)
    assert spec.motor == m.dc
    np.testing.assert_allclose(
        spec.torque_margin(w, 0.01), spec.torque_limit(w) - 0.01, rtol=0, atol=0
    )
    assert spec.drive() == DriveParams(G, m.rotor_inertia)
