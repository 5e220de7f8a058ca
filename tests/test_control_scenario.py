"""Scenario files (the plant's mismatch, friction, noise, delay, push) and each run's
draws (sphere_ocp.control.scenario)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.paths import PROBLEMS

from sphere_ocp.control import Plan, Push, Scenario, load_scenario, scenario_from_mapping
from sphere_ocp.control.scenario import PARAMETER_KEYS
from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import RobotParams
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.state import PLATFORM, QUAT, SPEEDS, WHEEL_ANGLES, XY
from sphere_ocp.yaml_io import read_yaml_mapping

SCENARIOS = PROBLEMS / "scenarios"


@pytest.fixture(scope="module")
def plan(s_curve_solution) -> Plan:
    return Plan(load_problem(PROBLEMS / "s_curve_tracking.yaml"), s_curve_solution)


# ------------------------------------------------------------------ shipped files
def test_nominal_is_a_perfect_plant():
    sc = load_scenario(SCENARIOS / "nominal.yaml")
    assert sc.perfect
    assert sc.rate_hz == 100.0 and sc.delay == 0


def test_bench_is_the_closed_loop_benchmark_scenario():
    sc = load_scenario(SCENARIOS / "bench.yaml")
    for name in PARAMETER_KEYS:
        assert sc.relative_error(name) == (-0.1, 0.1), name
    assert sc.viscous == (0.002, 0.002, 0.002)
    assert sc.coulomb == (0.0, 0.0, 0.0)
    assert sc.noise_position == 0.001
    assert sc.noise_angles == pytest.approx(0.5 * math.pi / 180.0, rel=1e-15)
    assert sc.noise_rates == 0.01
    assert sc.delay == 1 and sc.rate_hz == 100.0
    assert sc.divergence_position_m == 0.5 and sc.divergence_tilt_deg == 60.0


def test_push_is_mid_s_curve():
    sc = load_scenario(SCENARIOS / "push.yaml")
    horizon = read_yaml_mapping(PROBLEMS / "s_curve_tracking.yaml")["horizon"]["duration"]
    assert sc.push is not None
    assert sc.push.time == pytest.approx(horizon / 2.0)
    assert sc.push.duration == 0.1
    assert float(np.hypot(*sc.push.force)) == pytest.approx(5.0)
    np.testing.assert_allclose(np.hypot(*sc.push.impulse), 0.5)


def test_defaults_and_overrides():
    sc = scenario_from_mapping({
        "parameters": {"all": [-0.2, 0.1], "L1": 0.05},
        "friction": {"viscous": [0.001, 0.002, 0.003], "coulomb": 0.01},
        "noise": {"angles": 0.01},
        "divergence": {"tilt": math.pi / 6},
    })  # fmt: skip
    assert sc.relative_error("m1") == (-0.2, 0.1)
    assert sc.relative_error("L1") == (0.05, 0.05)
    assert sc.viscous == (0.001, 0.002, 0.003) and sc.coulomb == (0.01, 0.01, 0.01)
    assert sc.noise_angles == 0.01
    assert sc.divergence_tilt_deg == pytest.approx(30.0)
    assert sc.divergence_position_m == 0.5 and sc.rate_hz == 100.0 and sc.seed == 0


# ------------------------------------------------------------------ bad files
BAD = [
    ("nosie: {position: 0.001}\n", "nosie"),
    ("noise: {position: 0.001, speed: 0.1}\n", "noise.speed"),
    ("parameters: {m1: [0.1, -0.1]}\n", "parameters.m1"),
    ("parameters: {all: [-0.1, 0.1, 0.2]}\n", "parameters.all"),
    ("parameters: {m4: 0.1}\n", "parameters.m4"),
    ("parameters: {m2: -1.5}\n", "parameters.m2"),
    ("noise: {position: -0.001}\n", "noise.position"),
    ("noise: {angles_deg: -0.5}\n", "noise.angles_deg"),
    ("noise: {rates: -0.01}\n", "noise.rates"),
    ("noise: {angles: 0.01, angles_deg: 0.5}\n", "noise.angles_deg"),
    ("friction: {viscous: [0.1, 0.2]}\n", "friction.viscous"),
    ("friction: {coulomb: [0.1, -0.2, 0.1]}\n", "friction.coulomb[1]"),
    ("delay: 1.5\n", "delay"),
    ("delay: -1\n", "delay"),
    ("delay: true\n", "delay"),
    ("rate_hz: 0\n", "rate_hz"),
    ("seed: abc\n", "seed"),
    ("push: {time: 5.0, duration: 0.1}\n", "push.force"),
    ("push: {time: 5.0, duration: -0.1, force: [5.0, 0.0]}\n", "push.duration"),
    ("push: {time: 5.0, duration: 0.1, force: [5.0, 0.0, 1.0]}\n", "push.force"),
    ("push: {time: 5.0, duration: 0.1, force: 5.0}\n", "push.force"),
    ("push: {time: 5.0, duration: 0.1, force: [5.0, 0.0], at: 1}\n", "push.at"),
    ("divergence: {position: 0}\n", "divergence.position"),
    ("divergence: {tilt_deg: 200}\n", "divergence.tilt_deg"),
]


@pytest.mark.parametrize(("text", "key"), BAD, ids=[k for _, k in BAD])
def test_bad_scenario_names_the_file_and_key(tmp_path, text, key):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == key
    assert info.value.file == str(path)
    assert str(path) in str(info.value) and key in str(info.value)


def test_an_invalid_plant_robot_is_named(tmp_path, plan):
    # L1 = 0.2 m; +60 % is 0.32 m, past the shell's radius l + r = 0.31 m.
    path = tmp_path / "long.yaml"
    path.write_text("parameters: {L1: 0.6}\n", encoding="utf-8")
    sc = load_scenario(path)
    with pytest.raises(ConfigError) as info:
        sc.draw(0, plan)
    assert info.value.key == "parameters.L1" and info.value.file == str(path)
    assert "L1 < l + r" in info.value.reason


# ------------------------------------------------------------------ draws
def _noise(draw, n: int = 4) -> np.ndarray:
    X = np.zeros(18)
    X[QUAT] = (1.0, 0.0, 0.0, 0.0)
    return np.array([draw.measure(X) for _ in range(n)])


def test_draws_depend_on_seed_and_run_only(plan):
    sc = load_scenario(SCENARIOS / "bench.yaml")
    fresh = sc.draw(3, plan)
    other = load_scenario(SCENARIOS / "bench.yaml")
    for run in range(3):
        other.draw(run, plan)
    after = other.draw(3, plan)
    assert fresh.errors == after.errors
    assert fresh.robot == after.robot
    np.testing.assert_array_equal(_noise(fresh), _noise(after))
    # Another run, or another seed, draws other errors and other noise.
    for draw in (sc.draw(4, plan), sc.with_changes(seed=1).draw(3, plan)):
        assert all(draw.errors[n] != fresh.errors[n] for n in PARAMETER_KEYS)
        assert not np.allclose(_noise(draw), _noise(sc.draw(3, plan)))


def test_drawn_errors_lie_in_their_ranges_and_scale_the_robot(plan):
    sc = scenario_from_mapping({"parameters": {"all": [-0.1, 0.1], "m2": 0.2}})
    base = RobotParams.paper()
    seen = []
    for run in range(20):
        d = sc.draw(run, plan)
        e = d.errors
        assert all(-0.1 <= e[n] <= 0.1 for n in PARAMETER_KEYS if n != "m2")
        assert e["m2"] == 0.2
        seen.append(e["m1"])
        r = d.robot
        assert r.m1 == pytest.approx(base.m1 * (1 + e["m1"]), rel=1e-14)
        assert r.m2 == pytest.approx(base.m2 * 1.2, rel=1e-14)
        assert r.L1 == pytest.approx(base.L1 * (1 + e["L1"]), rel=1e-14)
        np.testing.assert_allclose(r.J_B1, np.array(base.J_B1) * (1 + e["J_B1"]), rtol=1e-14)
        assert r.J_B2 == pytest.approx(base.J_B2 * (1 + e["J_B2"]), rel=1e-14)
        np.testing.assert_allclose(r.J_B3, np.array(base.J_B3) * (1 + e["J_B3"]), rtol=1e-14)
        assert (r.r, r.l, r.g, r.alpha_deg) == (base.r, base.l, base.g, base.alpha_deg)
    assert len(set(seen)) == 20 and min(seen) < -0.03 and max(seen) > 0.03


def test_noise_has_the_stated_deviations(plan):
    sc = scenario_from_mapping(
        {"noise": {"position": 0.002, "angles_deg": 1.0, "rates": 0.01}, "seed": 7}
    )
    d = sc.draw(0, plan)
    X = plan.state(plan.t0 + 1.0)[0]
    M = np.array([d.measure(X) for _ in range(4000)])
    # Each deviation's sample estimate over 4000 draws is within 5 % (its own standard
    # error is about 1.1 %).
    np.testing.assert_allclose(np.std(M[:, XY] - X[XY], axis=0), 0.002, rtol=0.05)
    sigma = math.radians(1.0)
    np.testing.assert_allclose(np.std(M[:, PLATFORM] - X[PLATFORM], axis=0), sigma, rtol=0.05)
    np.testing.assert_array_equal(M[:, WHEEL_ANGLES], np.tile(X[WHEEL_ANGLES], (4000, 1)))
    # The shell's orientation: unit quaternions turned by a rotation vector of three
    # independent N(0, sigma^2) components, so the mean squared angle is 3 sigma^2.
    np.testing.assert_allclose(np.linalg.norm(M[:, QUAT], axis=1), 1.0, atol=1e-14)
    q = X[QUAT] / np.linalg.norm(X[QUAT])
    dots = np.clip(np.abs(M[:, QUAT] @ q), 0.0, 1.0)
    angle = 2.0 * np.arccos(dots)
    assert np.mean(angle**2) == pytest.approx(3.0 * sigma**2, rel=0.05)
    # Rates: 1 % of each speed's largest magnitude along the plan (on a fine grid).
    fine = plan.state(np.linspace(plan.t0, plan.t_end, 20001))[:, SPEEDS]
    largest = np.max(np.abs(fine), axis=0)
    np.testing.assert_allclose(d.noise_rates, 0.01 * largest, rtol=1e-3, atol=1e-12)
    big = largest > 1e-3
    np.testing.assert_allclose(
        np.std(M[:, SPEEDS] - X[SPEEDS], axis=0)[big], 0.01 * largest[big], rtol=0.05
    )


def test_push_force_window():
    p = Push(1.0, 0.5, (3.0, -4.0))
    np.testing.assert_array_equal(p.force_at(0.999), [0.0, 0.0])
    np.testing.assert_array_equal(p.force_at(1.0), [3.0, -4.0])
    np.testing.assert_array_equal(p.force_at(1.499), [3.0, -4.0])
    np.testing.assert_array_equal(p.force_at(1.5), [0.0, 0.0])
    np.testing.assert_allclose(p.impulse, [1.5, -2.0])


def test_scenario_in_python_is_validated():
    with pytest.raises(ConfigError) as info:
        Scenario(noise_rates=-1.0)
    assert info.value.key == "noise.rates"
    with pytest.raises(ConfigError) as info:
        Scenario(parameters=(("L1", 0.2, 0.1),))
    assert info.value.key == "parameters.L1"
