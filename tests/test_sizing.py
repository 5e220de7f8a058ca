"""Motor sizing: figures against closed forms, the gear transform, the envelope, the catalog,
and the ``size`` command end to end on a short paper run."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp.analysis import (
    Catalog,
    Gearhead,
    Motor,
    WheelTrajectory,
    judge,
    load_catalog,
    load_trajectory,
    motor_speed,
    motor_torque,
    shaft_profile,
    wheel_requirements,
)
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv, write_csv
from sphere_ocp.state import WHEELS

REPO = Path(__file__).resolve().parents[1]
CATALOG = REPO / "problems" / "motors.yaml"


def _traj(t, tau, speed, accel=None, wheels=(7,)):
    tau = np.asarray(tau, float).reshape(len(t), -1)
    speed = np.asarray(speed, float).reshape(len(t), -1)
    accel = np.zeros_like(speed) if accel is None else np.asarray(accel, float).reshape(speed.shape)
    return WheelTrajectory(t=t, tau=tau, speed=speed, accel=accel, wheels=wheels)


# --- figures against closed forms -------------------------------------------------------------

A, W0, OM = 0.3, 2.0, 2 * np.pi  # torque amplitude [N m], speed [rad/s], 1 Hz
# two whole periods, 4 samples per ms: trapezoid errors ~1e-7 relative
T_GRID = np.linspace(0.0, 2.0, 8001)


def test_figures_sine_torque_constant_speed():
    """tau = A sin(w t), speed W0: RMS A/sqrt(2), work +-2 A W0 per period / w."""
    (f,) = wheel_requirements(_traj(T_GRID, A * np.sin(OM * T_GRID), np.full(T_GRID.size, W0)))
    assert f.rms_torque == pytest.approx(A / np.sqrt(2), rel=1e-6)
    assert f.peak_abs_torque == pytest.approx(A, rel=1e-9)
    assert f.peak_abs_speed == pytest.approx(W0)
    assert f.peak_power == pytest.approx(A * W0, rel=1e-9)
    assert f.positive_work == pytest.approx(2 * 2 * A * W0 / OM, rel=1e-5)
    assert f.negative_work == pytest.approx(-2 * 2 * A * W0 / OM, rel=1e-5)
    assert f.duration == pytest.approx(2.0)


def test_figures_in_phase_and_in_quadrature():
    """In phase: P = A W0 sin^2 >= 0, work A W0 T / 2; in quadrature: +- A W0 / (2 w) per half."""
    s, c = np.sin(OM * T_GRID), np.cos(OM * T_GRID)
    (f,) = wheel_requirements(_traj(T_GRID, A * s, W0 * s))
    assert f.positive_work == pytest.approx(A * W0 * 2.0 / 2, rel=1e-6)
    assert f.negative_work == pytest.approx(0.0, abs=1e-12)
    assert f.peak_abs_power == pytest.approx(A * W0, rel=1e-6)
    (g,) = wheel_requirements(_traj(T_GRID, A * s, W0 * c))
    # P = (A W0 / 2) sin(2 w t): 4 positive half-waves of area A W0 / (2 w) each
    assert g.positive_work == pytest.approx(4 * A * W0 / (2 * OM), rel=1e-5)
    assert g.negative_work == pytest.approx(-4 * A * W0 / (2 * OM), rel=1e-5)
    assert g.peak_power == pytest.approx(A * W0 / 2, rel=1e-6)


def test_rms_of_a_step_uses_the_time_weights():
    """A non-uniform grid: RMS must weight by dt, not by sample count."""
    t = np.array([0.0, 1.0, 1.0 + 1e-9, 4.0])
    tau = np.array([2.0, 2.0, 0.0, 0.0])  # 2 N m for 1 s of 4 s (up to the 1e-9 ramp)
    (f,) = wheel_requirements(_traj(t, tau, np.ones(4)))
    assert f.rms_torque == pytest.approx(np.sqrt(4.0 * 1.0 / 4.0), rel=1e-6)


# --- loading ------------------------------------------------------------------------------------


def _synthetic_columns(t, with_accel: bool):
    cols = [("t", "s", t)]
    for i, j in enumerate(WHEELS):
        cols.append((f"dq{j}", "rad/s", np.sin(t + i)))
    for i, j in enumerate(WHEELS):
        cols.append((f"tau{j}", "N m", 0.1 * (i + 1) * np.cos(t)))
    if with_accel:
        for i, j in enumerate(WHEELS):
            cols.append((f"ddq{j}", "rad/s^2", np.full(t.size, 10.0 + i)))  # tells them apart
    return cols


def test_loader_accepts_csv_dir_npz_and_objects(tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    res = tmp_path / "result"
    res.mkdir()
    write_csv(res / "solution.csv", _synthetic_columns(t, with_accel=True))
    from_dir = load_trajectory(res)
    assert from_dir.accel_source == "given"
    np.testing.assert_allclose(from_dir.accel[:, 2], 11.0 + 1.0)
    np.testing.assert_allclose(from_dir.tau[:, 1], 0.2 * np.cos(t))

    plain = tmp_path / "plain.csv"
    write_csv(plain, _synthetic_columns(t, with_accel=False))
    from_csv = load_trajectory(plain, wheels="8")
    assert from_csv.wheels == (8,) and from_csv.accel_source == "central difference"
    # second-order differences of sin(t + 1) on h = 0.01: error <= h^2 / 6 * max|y'''| (ends: more)
    np.testing.assert_allclose(from_csv.accel[1:-1, 0], np.cos(t[1:-1] + 1), atol=2e-5)
    np.testing.assert_allclose(from_csv.accel[[0, -1], 0], np.cos(t[[0, -1]] + 1), atol=1e-4)

    speed6 = np.zeros((t.size, 6))
    speed6[:, 3:] = np.column_stack([np.sin(t + i) for i in range(3)])
    tau = np.column_stack([0.1 * (i + 1) * np.cos(t) for i in range(3)])
    npz = tmp_path / "run.npz"
    np.savez(npz, t=t, tau=tau, dq=speed6)
    from_npz = load_trajectory(npz, wheels=(7, 9))
    np.testing.assert_allclose(from_npz.speed, speed6[:, [3, 5]])
    np.testing.assert_allclose(from_npz.tau, tau[:, [0, 2]])

    class Run:  # PaperRun-like
        pass

    run = Run()
    run.t, run.tau, run.dq, run.ddq_a = t, tau, speed6, np.ones((t.size, 3))
    from_obj = load_trajectory(run)
    assert from_obj.accel_source == "given"
    np.testing.assert_allclose(from_obj.speed, speed6[:, 3:])
    np.testing.assert_allclose(from_obj.accel, 1.0)


def test_loader_errors_name_the_source(tmp_path):
    with pytest.raises(ConfigError, match="none of solution.csv, paper_s_curve.csv"):
        load_trajectory(tmp_path)
    t = np.linspace(0.0, 1.0, 11)
    bad = tmp_path / "bad.csv"
    write_csv(bad, [("t", "s", t), ("tau7", "N m", t)])
    with pytest.raises(ConfigError, match="missing column.*dq7") as exc:
        load_trajectory(bad, wheels="7")
    assert exc.value.file == str(bad)
    with pytest.raises(ConfigError, match="distinct wheels"):
        load_trajectory(bad, wheels="7,6")
    raw = tmp_path / "solution.npz"
    np.savez(raw, t=t, X=np.zeros((11, 18)), U=np.zeros((10, 3)))
    with pytest.raises(ConfigError, match="raw solver result"):
        load_trajectory(raw)
    back = tmp_path / "back.csv"
    write_csv(back, [("t", "s", t[::-1]), ("tau7", "N m", t), ("dq7", "rad/s", t)])
    with pytest.raises(ConfigError, match="strictly increasing"):
        load_trajectory(back, wheels="7")


# --- gear transform --------------------------------------------------------------------------


def test_gear_transform_by_hand():
    G, eta, J = 10.0, 0.8, 1e-4
    tau = np.array([2.0, -2.0, 2.0, -2.0, 1.0])
    w = np.array([1.0, 1.0, -1.0, -1.0, 0.0])  # driving, braking, braking, driving, held
    acc = np.array([0.0, 0.0, 0.0, 0.0, 5.0])
    np.testing.assert_allclose(motor_speed(w, G), 10 * w)
    got = motor_torque(tau, w, acc, G, eta)
    np.testing.assert_allclose(got, [2 / 8, -2 * 0.08, 2 * 0.08, -2 / 8, 1 / 8])
    with_rotor = motor_torque(tau, w, acc, G, eta, rotor_inertia=J)
    np.testing.assert_allclose(with_rotor - got, [0, 0, 0, 0, J * G * 5.0])


def test_shaft_work_follows_the_efficiency():
    """J_rotor = 0: the motor delivers W+ / eta and takes back eta W- (energy bookkeeping)."""
    t = T_GRID
    traj = _traj(t, A * np.sin(OM * t), W0 * np.cos(0.5 * OM * t))
    (wheel,) = wheel_requirements(traj)
    prof = shaft_profile(traj, ratio=19.0, efficiency=0.7)
    (shaft,) = prof.figures
    assert shaft.positive_work == pytest.approx(wheel.positive_work / 0.7, rel=1e-12)
    assert shaft.negative_work == pytest.approx(wheel.negative_work * 0.7, rel=1e-12)
    assert shaft.peak_abs_speed == pytest.approx(19.0 * W0)


def test_rotor_inertia_uses_the_acceleration():
    """Constant wheel acceleration a, no load: the motor torque is J G a everywhere."""
    t = np.linspace(0.0, 1.0, 101)
    a = 3.0
    traj = _traj(t, np.zeros(t.size), a * t, np.full(t.size, a))
    prof = shaft_profile(traj, ratio=27.0, efficiency=0.8, rotor_inertia=2e-6)
    np.testing.assert_allclose(prof.torque[:, 0], 2e-6 * 27.0 * a)


# --- envelope ---------------------------------------------------------------------------------

# k_t 0.02 N m/A, 2 ohm, 12 V, 1.5 A: 0.03 N m up to (12 - 2*1.5)/0.02 = 450 rad/s,
# then (12 - 0.02 w)/2 * 0.02, zero at the no-load speed 600 rad/s.
TEST_MOTOR = dict(
    name="test",
    k_t=0.02,
    R_m=2.0,
    V=12.0,
    I_max=1.5,
    continuous_torque=10.0,
    max_speed=1e4,
    rotor_inertia=1e-9,
)
UNIT_GEAR = Gearhead(name="direct", ratios=(1.0,), efficiency=1.0)


def _one_point(w, tau):
    t = np.array([0.0, 1.0])
    return _traj(t, np.full(2, tau), np.full(2, w))


def test_envelope_formula():
    m = Motor(**TEST_MOTOR)
    assert m.stall_torque == pytest.approx(0.12) and m.no_load_speed == pytest.approx(600.0)
    assert m.peak_torque == pytest.approx(0.03)
    np.testing.assert_allclose(
        m.torque_limit([0.0, 450.0, -500.0, 600.0]), [0.03, 0.03, 0.02, 0.0], atol=1e-15
    )


@pytest.mark.parametrize(
    "w, tau, inside",
    [
        (100.0, 0.0299, True),
        (100.0, 0.0301, False),  # current limit
        (500.0, 0.0199, True),
        (500.0, 0.0201, False),  # voltage limit
        (-500.0, -0.0199, True),  # symmetric
        (-500.0, 0.0201, False),
        (599.0, 0.0, True),
        (601.0, 0.0, False),  # beyond the no-load speed nothing is available
    ],
)
def test_envelope_check_just_inside_and_outside(w, tau, inside):
    v = judge(_one_point(w, tau), Motor(**TEST_MOTOR), UNIT_GEAR, 1.0)
    assert v.feasible is inside
    assert v.failed == (() if inside else ("envelope",))
    assert (v.envelope_margin >= 0) is inside
    if w > 600.0:
        assert "beyond the no-load speed 600 rad/s" in v.reasons[0]


def test_rms_and_speed_limits():
    m = Motor(**{**TEST_MOTOR, "continuous_torque": 0.01, "max_speed": 300.0})
    assert judge(_one_point(299.0, 0.0099), m, UNIT_GEAR, 1.0).feasible
    v = judge(_one_point(299.0, 0.0101), m, UNIT_GEAR, 1.0)
    assert v.failed == ("rms",) and v.rms_ratio == pytest.approx(1.01)
    v = judge(_one_point(301.0, 0.0099), m, UNIT_GEAR, 1.0)
    assert v.failed == ("speed",) and "maximum 300 rad/s" in v.reasons[0]
    # through G = 10 the same motor point comes from 30.1 rad/s and 0.099 N m at the wheel
    gear = Gearhead(name="g", ratios=(10.0,), efficiency=1.0)
    v = judge(_one_point(30.1, 0.099), m, gear, 10.0)
    assert v.failed == ("speed",)
    assert judge(_one_point(29.9, 0.099), m, gear, 10.0).feasible


# --- catalog ----------------------------------------------------------------------------------


def test_shipped_catalog_loads():
    cat = load_catalog(CATALOG)
    assert len(cat.motors) >= 3 and len(cat.gearheads) >= 2
    for m in cat.motors:
        assert 10.0 <= m.V <= 24.0
        assert m.stall_torque == pytest.approx(m.k_t * m.V / m.R_m)
        assert m.no_load_speed == pytest.approx(m.V / m.k_t)
        assert m.continuous_torque < m.peak_torque  # a continuous rating above peak is nonsense
    for g in cat.gearheads:
        assert 0.7 <= g.efficiency <= 0.9
    assert "illustrative" in CATALOG.read_text().lower()


def _catalog_dict():
    return yaml.safe_load(CATALOG.read_text())


@pytest.mark.parametrize(
    "edit, key, match",
    [
        (
            lambda d: d["motors"]["brushed_24v_20w"].update(k_tt=1.0),
            "motors.brushed_24v_20w.k_tt",
            "allowed keys",
        ),
        (
            lambda d: d["motors"]["brushed_24v_20w"].update(k_t=-0.02),
            "motors.brushed_24v_20w.k_t",
            "positive",
        ),
        (lambda d: d["motors"]["bldc_24v_30w"].pop("R_m"), "motors.bldc_24v_30w.R_m", "missing"),
        (lambda d: d["motors"]["bldc_24v_30w"].update(V="24 V"), "motors.bldc_24v_30w.V", "number"),
        (
            lambda d: d["gearheads"]["planetary_2stage"].update(efficiency=1.2),
            "gearheads.planetary_2stage.efficiency",
            r"\(0, 1\]",
        ),
        (
            lambda d: d["gearheads"]["planetary_2stage"].update(ratios=[14, 0]),
            "gearheads.planetary_2stage.ratios[1]",
            "positive",
        ),
        (
            lambda d: d["gearheads"]["planetary_2stage"].update(ratios=[]),
            "gearheads.planetary_2stage.ratios",
            "at least one",
        ),
        (lambda d: d.update(motor={}), "motor", "allowed keys"),
        (lambda d: d.update(motors={}), "motors", "non-empty"),
    ],
)
def test_catalog_errors_name_file_and_key(tmp_path, edit, key, match):
    data = _catalog_dict()
    edit(data)
    path = tmp_path / "bad_motors.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=match) as exc:
        load_catalog(path)
    assert exc.value.key == key
    assert exc.value.file == str(path)
    assert str(path) in str(exc.value) and key in str(exc.value)


def test_dataclasses_are_frozen_and_validated():
    m = Motor(**TEST_MOTOR)
    with pytest.raises(AttributeError):
        m.k_t = 1.0  # type: ignore[misc]
    with pytest.raises(ConfigError, match="positive"):
        Motor(**{**TEST_MOTOR, "rotor_inertia": 0.0})
    with pytest.raises(ConfigError, match="no motor"):
        Catalog(motors=(), gearheads=(UNIT_GEAR,))


# --- end to end --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_result(tmp_path_factory, paper_robot):
    from sphere_ocp.outputs.paper import write_paper_outputs
    from sphere_ocp.sim import run_paper

    out = tmp_path_factory.mktemp("paper2s")
    run = run_paper(paper_robot, duration=2.0)
    write_paper_outputs(run, out, figures=False)
    return out, run


def _size(argv):
    from sphere_ocp.cli.size import add_parser

    parser = argparse.ArgumentParser(prog="sphere-ocp")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args(["size", *argv])
    return args.func(args)


WEAK = {  # plenty of thermal and speed reserve, almost no current: the envelope must fail
    "k_t": 0.01,
    "R_m": 5.0,
    "V": 12.0,
    "I_max": 0.01,
    "continuous_torque": 1.0,
    "max_speed": 5000.0,
    "rotor_inertia": 1.0e-7,
    "price": 1,
}
SLOW = {**WEAK, "I_max": 50.0, "R_m": 0.5, "max_speed": 5.0}  # strong but may not spin fast


@pytest.mark.slow
def test_size_end_to_end_on_a_paper_run(tmp_path, paper_result, capsys):
    result_dir, run = paper_result
    data = _catalog_dict()
    data["motors"]["too_weak"] = WEAK
    data["motors"]["too_slow"] = SLOW
    cat_path = tmp_path / "motors.yaml"
    cat_path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "size"
    assert _size([str(result_dir), "--motors", str(cat_path), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "cheapest feasible:" in printed

    cat = load_catalog(cat_path)
    n_rows = len(cat.motors) * sum(len(g.ratios) for g in cat.gearheads)
    with (out / "size_verdicts.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == n_rows
    assert {(r["motor"], float(r["ratio [-]"])) for r in rows} == {
        (m.name, G) for m in cat.motors for g in cat.gearheads for G in g.ratios
    }
    weak = [r for r in rows if r["motor"] == "too_weak"]
    assert weak and all(r["feasible"] == "false" and r["failed"] == "envelope" for r in weak)
    slow = [r for r in rows if r["motor"] == "too_slow"]
    assert slow and all(r["feasible"] == "false" and r["failed"] == "speed" for r in slow)
    assert all("speed" in r["why"] for r in slow)

    doc = json.loads((out / "size_verdicts.json").read_text())
    assert doc["n_combinations"] == n_rows and len(doc["verdicts"]) == n_rows
    best = doc["cheapest_feasible"]
    assert best is not None
    feasible = [v for v in doc["verdicts"] if v["feasible"]]
    assert best["price"] == min(v["price"] for v in feasible)
    assert best["motor"] not in ("too_weak", "too_slow")
    assert (out / "size_envelopes.png").stat().st_size > 10_000

    # wheel-side figures against the paper run's own numbers
    summary = json.loads((result_dir / "summary.json").read_text())
    got = [w["peak_abs_torque_Nm"] for w in doc["wheel_side"]]
    np.testing.assert_allclose(got, summary["max_abs_tau_Nm"], rtol=1e-9)
    # trapezoidal work on 100 Hz samples vs the CVODES work quadrature (O(h^2), stated 1e-3)
    net = sum(w["positive_work_J"] + w["negative_work_J"] for w in doc["wheel_side"])
    assert net == pytest.approx(run.work[-1] - run.work[0], rel=1e-3)
    # the run in memory and its CSV give the same trajectory; the CSV's ddq columns are used
    traj = load_trajectory(run)
    from_csv = load_trajectory(result_dir)
    assert traj.accel_source == from_csv.accel_source == "given"
    cols = read_csv(result_dir / "paper_s_curve.csv")
    np.testing.assert_allclose(from_csv.accel[:, 1], cols["ddq8"])
    np.testing.assert_allclose(traj.accel, from_csv.accel, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(traj.tau, from_csv.tau, rtol=1e-9, atol=1e-12)
    # and the central difference of the speed agrees with the model's ddq to O(h^2)
    fd = load_trajectory({"t": run.t, "tau": run.tau, "dq": run.dq})
    assert fd.accel_source == "central difference"
    np.testing.assert_allclose(fd.accel, traj.accel, atol=1e-3 * np.max(np.abs(traj.accel)))


def test_size_wheel_subset_and_bad_input(tmp_path, paper_result):
    result_dir, _ = paper_result
    out = tmp_path / "one"
    argv = [str(result_dir), "--motors", str(CATALOG), "--out", str(out), "--no-figures"]
    assert _size([*argv, "--wheels", "8"]) == 0
    doc = json.loads((out / "size_verdicts.json").read_text())
    assert doc["wheels"] == [8] and [w["wheel"] for w in doc["wheel_side"]] == [8]
    assert not (out / "size_envelopes.png").exists()
    with pytest.raises(ConfigError, match="distinct wheels"):
        _size([*argv, "--wheels", "7,10"])
    with pytest.raises(ConfigError, match="file not found"):
        _size([str(result_dir), "--motors", str(tmp_path / "nope.yaml"), "--out", str(out)])
    with pytest.raises(ConfigError, match="not a RESULT directory"):
        _size([str(tmp_path), "--motors", str(CATALOG), "--out", str(out)])
