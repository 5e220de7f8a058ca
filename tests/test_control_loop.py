"""The closed loop (sphere_ocp.control.loop), the open loop and the run's figures
(sphere_ocp.control.metrics), on slices of the S-curve's plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.paths import PROBLEMS

from sphere_ocp.control import (
    OpenLoop,
    Plan,
    Scenario,
    control_grid,
    ensemble_summary,
    load_scenario,
    run_closed_loop,
    run_metrics,
)
from sphere_ocp.control.metrics import PER_WHEEL_FIGURES, SCALAR_FIGURES
from sphere_ocp.io import read_csv
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.certificate import rotation_angle
from sphere_ocp.schema import TORQUE_COLUMNS
from sphere_ocp.state import PLATFORM, QUAT, STATE_NAMES, WHEEL_RATES, XY

SCENARIOS = PROBLEMS / "scenarios"
# Integration tolerance between two CVODES runs of the same motion cut into different
# steps (rtol 1e-10 on states of order 1, over a few hundred steps).
INTEGRATION_SLACK = 1e-8


@pytest.fixture(scope="module")
def plan(s_curve_solution) -> Plan:
    return Plan(load_problem(PROBLEMS / "s_curve_tracking.yaml"), s_curve_solution)


class HeldOpenLoop(OpenLoop):
    """The open loop without mesh switching: the plan's torque at each sample, held."""

    name = "held"
    plan_feedforward = False


class Constant:
    """Asks for the same torques at every sample."""

    name = "constant"

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def reset(self) -> None:
        pass

    def __call__(self, t, x_measured):
        return self.u


class Counting:
    """The plan's torque plus ``step * k`` on wheel 7 at the k-th call (held)."""

    name = "counting"

    def __init__(self, plan: Plan, step: float):
        self.plan, self.step, self.k = plan, step, 0

    def reset(self) -> None:
        self.k = 0

    def __call__(self, t, x_measured):
        u = self.plan.torque(t)[0] + np.array([self.step * self.k, 0.0, 0.0])
        self.k += 1
        return u


def test_control_grid():
    np.testing.assert_allclose(control_grid(0.0, 1.0, 100.0), np.linspace(0, 1, 101))
    g = control_grid(0.5, 0.8, 7.0)  # 0.3 s is 2.1 periods: a last, shorter step
    np.testing.assert_allclose(g, [0.5, 0.5 + 1 / 7, 0.5 + 2 / 7, 0.8])


def test_open_loop_on_a_perfect_plant_replays_the_plan(plan):
    """At 100/3 Hz the samples (every 0.03 s) lie on the certificate's dense grid (every
    0.01 s), while most mesh times (every 0.1 s) fall inside control steps. The loop
    switches the plan's torques there, so the run is the plan's re-simulation: within
    the certificate's dense deviations, plus integration slack. Holding each sample's
    torque instead misses that by far."""
    cert = plan.result.certificate
    assert cert is not None and cert.max_dense_dev_xy_m is not None
    sc = load_scenario(SCENARIOS / "nominal.yaml").with_changes(rate_hz=100.0 / 3.0)
    rec = run_closed_loop(plan, OpenLoop(plan), sc, t_end=1.5)
    assert not rec.diverged and rec.reason == ""
    assert rec.t[-1] == 1.5 and len(rec.t) == 51
    assert np.max(rec.position_error) <= cert.max_dense_dev_xy_m + INTEGRATION_SLACK
    dp = np.max(np.abs(rec.X[:, PLATFORM] - rec.X_plan[:, PLATFORM]))
    assert dp <= cert.max_dense_dev_platform_rad + INTEGRATION_SLACK
    shell = np.max(rotation_angle(rec.X[:, QUAT], rec.X_plan[:, QUAT]))
    assert shell <= cert.max_dense_dev_shell_rad + INTEGRATION_SLACK
    # The plant received the plan's interval torques, switched at its mesh times.
    k = np.searchsorted(plan.mesh, rec.segments.t + 0.5 * rec.segments.dt) - 1
    np.testing.assert_array_equal(rec.segments.tau, plan.result.U[k])
    assert len(rec.segments.t) > len(rec.t) - 1  # some steps were split
    held = run_closed_loop(plan, HeldOpenLoop(plan), sc, t_end=1.5)
    assert np.max(held.position_error) > 100 * (cert.max_dense_dev_xy_m + INTEGRATION_SLACK)


def test_delay_applies_the_plans_torques_first(plan):
    sc = Scenario(delay=2)
    rec = run_closed_loop(plan, Counting(plan, 1e-3), sc, t_end=0.2)
    cmd, app = rec.tau_commanded, rec.tau_applied
    np.testing.assert_array_equal(app[:2], plan.torque(rec.t[:2]))
    np.testing.assert_array_equal(app[2:-1], cmd[:-3])
    expect_cmd = plan.torque(rec.t[:-1]) + np.outer(np.arange(len(rec.t) - 1), [1e-3, 0, 0])
    np.testing.assert_allclose(cmd[:-1], expect_cmd, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(cmd[-1], cmd[-2])  # the last row repeats the one before


def test_a_delayed_feedforward_is_the_plans_torque_signal_shifted(plan):
    """Open loop, 3 samples late at 100/3 Hz: the plant receives the plan's torques at
    their own mesh times, shifted by 3 periods, after the plan's own for the first 3."""
    d = 3.0 * 0.03
    rec = run_closed_loop(plan, OpenLoop(plan), Scenario(delay=3, rate_hz=100.0 / 3.0), t_end=1.0)
    s = rec.segments
    mid = s.t + 0.5 * s.dt
    k = np.searchsorted(plan.mesh, np.where(mid < d, mid, mid - d)) - 1
    np.testing.assert_array_equal(s.tau, plan.result.U[k])
    assert np.sum(s.dt) == pytest.approx(1.0)
    assert np.any(np.diff(k) != 0) and len(s.t) > len(rec.t) - 1


def test_saturation_and_torque_figures(plan):
    """tau_max = 1 N m: 2 and -3 N m saturate for the whole run, 0.5 never."""
    assert plan.tau_max == 1.0
    rec = run_closed_loop(plan, Constant([2.0, -3.0, 0.5]), Scenario(), t_end=0.3)
    assert np.all(rec.saturated[:, :2]) and not np.any(rec.saturated[:, 2])
    np.testing.assert_array_equal(rec.tau_applied, np.tile([1.0, -1.0, 0.5], (len(rec.t), 1)))
    m = run_metrics(rec, plan)
    np.testing.assert_allclose(m["saturation_time_s"], [0.3, 0.3, 0.0], rtol=1e-12)
    np.testing.assert_allclose(m["peak_tau_Nm"], [1.0, 1.0, 0.5])
    np.testing.assert_allclose(m["rms_tau_Nm"], [1.0, 1.0, 0.5], rtol=1e-12)


def test_metrics_of_the_open_loop(plan):
    rec = run_closed_loop(plan, OpenLoop(plan), Scenario(), t_end=1.0)
    m = run_metrics(rec, plan)
    cert = plan.result.certificate
    assert m["diverged"] is False and m["reason"] == ""
    assert m["position_error_max_m"] <= cert.max_dense_dev_xy_m + INTEGRATION_SLACK
    assert m["heading_error_max_rad"] < 1e-5
    assert m["duration_s"] == pytest.approx(1.0)
    # Torques: the plan's interval torques on [0, 1] s (mesh every 0.1 s, 10 intervals).
    U = plan.result.U[:10]
    np.testing.assert_allclose(m["peak_tau_Nm"], np.max(np.abs(U), axis=0), rtol=1e-14)
    np.testing.assert_allclose(m["rms_tau_Nm"], np.sqrt(np.mean(U**2, axis=0)), rtol=1e-12)
    assert m["saturation_time_s"] == [0.0, 0.0, 0.0]
    # Wheel speeds and tilt: the plan's at the samples, up to the plan's deviation.
    Xp = plan.state(rec.t)
    np.testing.assert_allclose(
        m["peak_wheel_speed_rad_s"], np.max(np.abs(Xp[:, WHEEL_RATES]), axis=0), atol=1e-5
    )
    tilt = np.degrees(np.arccos(np.cos(Xp[:, 3]) * np.cos(Xp[:, 4])))
    assert m["peak_tilt_deg"] == pytest.approx(float(np.max(tilt)), abs=1e-4)
    for key in (*SCALAR_FIGURES, *PER_WHEEL_FIGURES):
        assert np.all(np.isfinite(m[key])), key


def test_a_heavier_platform_diverges_and_the_record_stops_there(plan):
    """With m1 50 % heavier the plan's torques no longer carry the robot along; open
    loop it leaves a 5 mm corridor within the first seconds."""
    sc = Scenario(parameters=(("m1", 0.5, 0.5),), divergence_position_m=0.005)
    rec = run_closed_loop(plan, OpenLoop(plan), sc, t_end=2.0)
    assert rec.diverged and rec.reason.startswith("position error")
    assert rec.t[-1] < 2.0
    e = rec.position_error
    assert e[-1] > 0.005 and np.all(e[:-1] <= 0.005)
    for arr in (rec.X, rec.X_measured, rec.X_plan, rec.tau_commanded, rec.tau_applied):
        assert len(arr) == len(rec.t) and np.all(np.isfinite(arr))
    m = run_metrics(rec, plan)
    assert m["diverged"] is True and m["reason"] == rec.reason


def test_tilt_divergence_comes_when_the_plan_tilts_past_the_threshold(plan):
    rec = run_closed_loop(plan, OpenLoop(plan), Scenario(divergence_tilt_deg=0.5), t_end=2.0)
    assert rec.diverged and rec.reason.startswith("platform tilt")
    grid = control_grid(plan.t0, 2.0, 100.0)
    Xp = plan.state(grid)
    tilt = np.degrees(np.arccos(np.cos(Xp[:, 3]) * np.cos(Xp[:, 4])))
    first = int(np.argmax(tilt > 0.5))
    assert rec.t[-1] == pytest.approx(grid[first])


def test_a_failing_plant_or_controller_ends_the_run(plan):
    push = load_scenario(SCENARIOS / "push.yaml").push
    assert push is not None
    hard = Scenario(push=type(push)(0.1, 0.5, (0.0, 300.0)), divergence_tilt_deg=180.0,
                    divergence_position_m=100.0)  # fmt: skip
    rec = run_closed_loop(plan, OpenLoop(plan), hard, t_end=1.0)
    assert rec.diverged and rec.reason.startswith("the plant failed") and "cos(q2)" in rec.reason
    assert np.all(np.isfinite(rec.X)) and rec.t[-1] < 1.0
    rec = run_closed_loop(plan, Constant([np.nan, 0.0, 0.0]), Scenario(), t_end=0.5)
    assert rec.diverged and "non-finite" in rec.reason and len(rec.t) == 1
    assert np.all(np.isfinite(rec.tau_commanded))


def test_record_csv(plan, tmp_path):
    sc = load_scenario(SCENARIOS / "bench.yaml")
    rec = run_closed_loop(plan, OpenLoop(plan), sc, run=2, t_end=0.2)
    path = rec.to_csv(tmp_path / "run.csv")
    data = read_csv(path)
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header[0] == "t [s]" and header[1] == "x [m]" and "dq9 [rad/s]" in header
    assert "tau7 [N m]" in header and "tau9_cmd [N m]" in header and "sat8 [1]" in header
    assert len(data["t"]) == len(rec.t) == 21
    for i, name in enumerate(STATE_NAMES):
        np.testing.assert_allclose(data[name], rec.X[:, i], rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(data[f"{name}_meas"], rec.X_measured[:, i], rtol=1e-11,
                                   atol=1e-14)  # fmt: skip
    for j, name in enumerate(TORQUE_COLUMNS):
        np.testing.assert_allclose(data[name], rec.tau_applied[:, j], rtol=1e-11, atol=1e-14)
    # The bench's noise and mismatch: measured differs from true, the draw is recorded.
    assert np.max(np.abs(data["x_meas"] - data["x"])) > 1e-4
    assert set(rec.errors) == {"m1", "m2", "m3", "J_B1", "J_B2", "J_B3", "L1"}
    assert rec.errors == sc.draw(2, plan).errors


def test_ensemble_summary():
    def fig(run, value, diverged=False):
        m = {k: float(value) for k in SCALAR_FIGURES}
        m.update({k: [float(value), 2.0 * value, 0.0] for k in PER_WHEEL_FIGURES})
        return {**m, "run": run, "diverged": diverged, "reason": "x" if diverged else ""}

    runs = [fig(i, v) for i, v in enumerate([5.0, 1.0, 4.0, 2.0, 3.0])] + [fig(5, 99.0, True)]
    s = ensemble_summary(runs)
    assert s["runs"] == 6 and s["diverged"] == 1 and s["diverged_runs"] == [5]
    assert s["error"] is None
    # Over 1..5: the median 3; the 95th percentile 4 + 0.8 (1) = 4.8 by linear
    # interpolation between the 4th and 5th values; the largest 5 (the diverged 99 left out).
    st = s["position_error_max_m"]
    assert (st["median"], st["max"]) == (3.0, 5.0)
    assert st["p95"] == pytest.approx(4.8)
    assert s["peak_tau_Nm"]["max"] == [5.0, 10.0, 0.0]
    none = ensemble_summary([fig(0, 1.0, True)])
    assert none["diverged"] == 1 and "diverged" in none["error"]
    assert none["position_error_max_m"] == {"median": None, "p95": None, "max": None}


@pytest.mark.slow
def test_full_s_curve_runs(plan):
    """The whole 10 s S-curve at 100 Hz, open loop: on the benchmark's plant it stays
    within the divergence thresholds but drifts centimetres; the push moves it off."""
    bench = run_closed_loop(plan, OpenLoop(plan), load_scenario(SCENARIOS / "bench.yaml"))
    assert not bench.diverged and len(bench.t) == 1001
    m = run_metrics(bench, plan)
    assert 1e-3 < m["position_error_max_m"] < 0.5
    push = run_closed_loop(plan, OpenLoop(plan), load_scenario(SCENARIOS / "push.yaml"))
    e = push.position_error
    before = push.t < 5.0
    assert np.max(e[before]) < 1e-6  # a perfect plant until the push
    assert e[-1] > 1e-2
    # The push's lateral impulse (0.5 N s on about 23 kg) moves the shell along +y.
    dy = push.X[:, XY][:, 1] - push.X_plan[:, 1]
    assert dy[-1] > 0.0 and math.isfinite(float(dy[-1]))
