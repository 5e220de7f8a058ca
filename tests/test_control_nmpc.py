"""NMPC (sphere_ocp.control.nmpc) and its NLP, the lifted form with a full-state
tracking cost (sphere_ocp.ocp.transcriptions.state_tracking).

The plan is the first second of the S-curve on 10 intervals (``short_s_curve_result``).
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
from conftest import _session_cache
from support.paths import PROBLEMS

from sphere_ocp import cli, schema
from sphere_ocp.api import Result
from sphere_ocp.control import (
    NMPC,
    OpenLoop,
    Plan,
    Push,
    Scenario,
    SolveLog,
    load_scenario,
    run_closed_loop,
)
from sphere_ocp.control.linearise import apply_error, error_state
from sphere_ocp.control.metrics import real_time_summary, run_metrics
from sphere_ocp.io import read_csv
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.transcriptions.state_tracking import (
    POSE,
    StateTrackingTranscription,
    tracking_error,
)
from sphere_ocp.state import N_STATE, QUAT, STATE_NAMES

SCENARIOS = PROBLEMS / "scenarios"
# Two CVODES runs of the same motion cut into different steps (see test_control_loop).
INTEGRATION_SLACK = 1e-8


@pytest.fixture(scope="module")
def plan(short_s_curve_result) -> Plan:
    result = Result.load(short_s_curve_result)
    return Plan(result.problem, result.raw)


def _random_states(rng, n: int) -> np.ndarray:
    X = rng.normal(size=(n, N_STATE))
    X[:, QUAT] /= np.linalg.norm(X[:, QUAT], axis=1, keepdims=True)
    return X


# ------------------------------------------------------------------ the tracking error
def test_tracking_error_is_the_tvlqr_error_state_to_first_order():
    """Every entry but the spin is the same difference; the spin of a turn by phi about
    the vertical is sin(phi), the error state's phi, whatever the tilt."""
    X, Xr = ca.SX.sym("X", N_STATE), ca.SX.sym("Xr", N_STATE)
    f = ca.Function("e", [X, Xr], [tracking_error(X, Xr)])
    rng = np.random.default_rng(3)
    plans = _random_states(rng, 20)
    for xp in plans:
        e = rng.normal(scale=0.1, size=12)
        e[2] = rng.uniform(-0.5, 0.5)  # the yaw's difference, not wrapped
        x = apply_error(xp, e)
        got = np.array(f(x, xp)).ravel()
        ref = error_state(x, xp)
        np.testing.assert_allclose(ref[5], e[5], atol=1e-12)  # the construction
        keep = [i for i in range(12) if i != 5]
        np.testing.assert_allclose(got[keep], ref[keep], atol=1e-12)
        assert got[5] == pytest.approx(math.sin(e[5]), abs=1e-12)
        # A quaternion of the other sign changes nothing.
        x2 = x.copy()
        x2[QUAT] *= -1.0
        np.testing.assert_allclose(np.array(f(x2, xp)).ravel(), got, atol=1e-12)


# ------------------------------------------------------------------ the NLP
@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The S-curve's problem on a 0.3 s horizon of 3 trapezoidal intervals, all of its
    initial state fixed, evaluated by CasADi's VM."""
    pb = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    pb = pb.with_horizon(0.3).with_discretisation(scheme="trapezoidal", N=3)
    pb = pb.with_solver(transcription="lifted", compile=False)
    with _session_cache(tmp_path_factory):
        return StateTrackingTranscription(pb)


def _quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])  # fmt: skip


def _error(x, r) -> np.ndarray:
    """The tracking error written out: differences, and 2 e_w e_z of q (x) conj(r)."""
    conj = np.array([r[QUAT][0], *(-r[QUAT][1:])])
    ew, _, _, ez = _quat_mul(x[QUAT], conj)
    d = x - r
    return np.r_[d[0:5], 2 * ew * ez, d[12:18]]


def test_tracking_cost_is_the_quadrature_of_the_error(small):
    """The NLP's objective less the problem's own equals the trapezoidal quadrature of
    e' Q e, the torque term and the terminal term, computed here from the decision
    vector's parts; a pose factor scales the pose weights alone."""
    tr = small
    lay = tr.layout
    nlp = tr.nlp_p
    f = ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])
    rng = np.random.default_rng(5)
    w = rng.normal(size=lay.nw)
    for k in range(lay.N + 1):  # unit quaternions: the problem's heading term reads them
        for o in [k * lay.nb] + ([k * lay.nb + 21] if k < lay.N else []):
            q = slice(o + QUAT.start, o + QUAT.stop)
            w[q] /= np.linalg.norm(w[q])
    parts = tr.unpack(w)
    assert np.allclose(np.linalg.norm(parts["Xs"][:, 0, QUAT], axis=1), 1.0)
    base = float(f(w, tr.nlp_parameter_values))  # zero weights: the problem's own cost
    Q, R, Qf = rng.uniform(0.5, 2.0, 12), rng.uniform(0.5, 2.0, 3), rng.uniform(0.5, 2.0, 12)
    ref = _random_states(rng, lay.N * lay.nd).reshape(lay.N, lay.nd, N_STATE)
    u_ref = rng.normal(size=(lay.N, 3))
    end = _random_states(rng, 1)[0]
    m = rng.uniform(0.0, 1.0, (lay.N, lay.nd))
    tr.retarget(states=ref, torques=u_ref, end_state=end, pose_factors=m, end_factor=0.25,
                weights=(Q, R, Qf))  # fmt: skip
    got = float(f(w, tr.nlp_parameter_values)) - base
    h = 0.1
    expect = 0.0
    pose = np.isin(np.arange(12), POSE)
    for k in range(lay.N):
        points = [parts["X"][k], parts["Xs"][k, 0]]  # trapezoid: both ends are dynamics points
        for l, (x, b) in enumerate(zip(points, (0.5, 0.5), strict=True)):
            e = _error(x, ref[k, l])
            q = np.where(pose, Q * m[k, l], Q)
            expect += h * b * e @ (q * e)
        du = parts["U"][k] - u_ref[k]
        expect += h * du @ (R * du)
    e = _error(parts["X"][-1], end)
    expect += e @ (np.where(pose, 0.25 * Qf, Qf) * e)
    assert got == pytest.approx(expect, rel=1e-12)
    with pytest.raises(ValueError, match="sizes"):
        tr.retarget(weights=(Q[:3], R, Qf))
    with pytest.raises(ValueError, match=">= 0"):
        tr.retarget(weights=(-Q, R, Qf))


def test_a_free_horizon_is_refused():
    pb = load_problem(PROBLEMS / "point_to_point_min_time.yaml")
    assert pb.horizon.free
    with pytest.raises(ValueError, match="fixed horizon"):
        StateTrackingTranscription(pb.with_solver(transcription="lifted", compile=False))


# ------------------------------------------------------------------ the controller
@pytest.fixture(scope="module")
def aligned(plan, tmp_path_factory):
    """NMPC on the plan's own collocation and mesh: Radau IIA of degree 3 on 0.1 s
    intervals, a 0.3 s horizon, one solve per plan interval (10 Hz)."""
    with _session_cache(tmp_path_factory):
        return NMPC(plan, rate_hz=10.0, intervals=3, interval_s=0.1, scheme="radau", degree=3,
                    compile=False)  # fmt: skip


def test_on_the_plans_own_mesh_nmpc_returns_the_plan(plan, aligned):
    """From the plan's state, with the plan's scheme and mesh and its robot, the plan
    itself is feasible with zero tracking cost: the optimum is the plan, so NMPC asks
    for the plan's torques and the closed loop replays it (within the certificate's
    dense deviations, as the open loop does). The horizon stays inside the plan."""
    cert = plan.result.certificate
    assert cert is not None and cert.max_dense_dev_xy_m is not None
    sc = load_scenario(SCENARIOS / "nominal.yaml")
    rec = run_closed_loop(plan, aligned, sc, t_end=0.7)
    assert not rec.diverged
    assert len(rec.solves) == 7 and all(rec.solves.used)
    np.testing.assert_allclose(rec.solves.t, 0.1 * np.arange(7), atol=1e-12)
    np.testing.assert_allclose(rec.tau_commanded[:-1], plan.torque(rec.t[:-1] + 1e-9), atol=1e-5)
    assert np.max(rec.position_error) <= cert.max_dense_dev_xy_m + INTEGRATION_SLACK


def test_the_warm_start_is_the_last_solve_shifted(plan, aligned):
    """Shifted by one interval, the start's mesh states are the last solution's next
    ones, its torques the next intervals'; the tail comes from the plan."""
    aligned.reset()
    x0 = plan.state(0.2)[0]
    aligned(0.2, x0)
    tr = aligned.transcription
    old = tr.unpack(aligned._last["w"])
    tr.retarget(x0=old["X"][1])  # as the next solve does before it starts
    w0, duals = aligned._start(0.3, old["X"][1])
    new = tr.unpack(w0)
    np.testing.assert_allclose(new["X"][:-1], old["X"][1:], atol=1e-12)
    np.testing.assert_allclose(new["U"][:-1], old["U"][1:], atol=1e-12)
    np.testing.assert_allclose(new["U"][-1], plan.torque(0.3 + 0.2 + 1e-9)[0], atol=1e-12)
    assert set(duals) == {"lam_x0", "lam_g0"}


def test_past_the_plans_end_only_the_speeds_and_angles_are_weighed(plan, aligned):
    aligned.reset()
    t = plan.t_end - 0.15
    aligned(t, plan.state(t)[0])
    tr = aligned.transcription
    nd = tr.layout.nd
    dyn = t + tr.times(aligned.horizon_s)["dyn"]
    factors = tr._ref_cols[N_STATE * nd : (N_STATE + 1) * nd, :].T
    np.testing.assert_array_equal(factors, (dyn <= plan.t_end + 1e-9).astype(float))
    assert tr._ref_end[N_STATE] == 0.0
    np.testing.assert_allclose(tr._ref_end[:N_STATE], plan.state(plan.t_end)[0])


def test_a_measured_quaternion_is_projected_to_unit_norm(plan, aligned):
    aligned.reset()
    x = plan.state(0.3)[0]
    x[QUAT] *= 1.3
    aligned(0.3, x)
    x0 = aligned.transcription.lbx[:N_STATE]
    assert np.linalg.norm(x0[QUAT]) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(x0[QUAT], x[QUAT] / 1.3, atol=1e-15)


def test_bad_settings_are_refused(plan):
    bad = (({"rate_hz": 0.0}, "rate_hz"), ({"interval_s": -1.0}, "interval_s"),
           ({"intervals": 0}, "intervals"), ({"terminal_s": -1.0}, "terminal_s"))  # fmt: skip
    for kw, match in bad:
        with pytest.raises(ValueError, match=match):
            NMPC(plan, compile=False, **kw)


@pytest.mark.slow
def test_nmpc_recovers_from_a_push(plan, tmp_path_factory):
    """A 5 N push for 0.1 s at 0.2 s on a perfect plant: the plan's torques alone keep
    the velocity it gave and drift on; NMPC at its defaults brings the robot back, and
    logs one solve per 50 ms."""
    sc = Scenario(name="push", push=Push(0.2, 0.1, (0.0, 5.0)))
    with _session_cache(tmp_path_factory):
        rec = run_closed_loop(plan, NMPC(plan), sc)
    drift = run_closed_loop(plan, OpenLoop(plan), sc)
    assert not rec.diverged
    assert rec.position_error[-1] <= drift.position_error[-1] / 3
    assert len(rec.solves) == 20 and rec.solves.period_s == 0.05
    m = run_metrics(rec, plan)
    assert m["solves"]["solves"] == 20 and m["solves"]["not_used"] == 0


# ------------------------------------------------------------------ the solve log
def test_real_time_summary_by_nearest_rank():
    a, b = SolveLog(0.05), SolveLog(0.05)
    for k in range(1, 101):
        (a if k % 2 else b).add(k * 0.01, k * 1e-3, k % 4, "Solve_Succeeded", True)
    b.status[0], b.used[0] = "Maximum_Iterations_Exceeded", False
    s = real_time_summary([a, b])
    assert s["solves"] == 100 and s["period_s"] == 0.05
    assert s["p99_s"] == pytest.approx(0.099)  # the 99th of 100 values, 1 .. 100 ms
    assert s["median_s"] == pytest.approx(0.0505) and s["max_s"] == pytest.approx(0.1)
    assert s["real_time"] is False and s["iterations_max"] == 3
    assert s["not_converged"] == 1 and s["not_used"] == 1
    a.wall_s[:] = [0.01] * 50
    b.wall_s[:] = [0.01] * 49 + [0.06]  # one of 100 late: the 99th percentile is in time
    assert real_time_summary([a, b])["real_time"] is True
    assert real_time_summary([])["real_time"] is None


@pytest.mark.slow
def test_track_nmpc_from_the_command_line(short_s_curve_result, tmp_path_factory):
    """``sphere-ocp track --controller nmpc`` writes every run's solves and the summary's
    real-time figures, recomputed here from the solves' CSV, and the report shows them."""
    out = tmp_path_factory.mktemp("nmpc") / "track"
    args = ["track", str(short_s_curve_result), "--scenario", str(SCENARIOS / "nominal.yaml"),
            "--controller", "nmpc", "--runs", "1", "--out", str(out), "--quiet"]  # fmt: skip
    with _session_cache(tmp_path_factory):
        assert cli.main(args) == 0
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    run = summary["per_run"][0]
    assert run["solves_csv"] == f"{schema.TRACK_RUNS_DIR}/{schema.track_solves_csv(0)}"
    cols = read_csv(out / run["solves_csv"])
    solve_s = cols["solve_s"]
    assert len(solve_s) == 20
    np.testing.assert_allclose(cols["t"], 0.05 * np.arange(20), atol=1e-9)
    rt = summary["real_time"]
    assert rt["solves"] == 20 and rt["period_s"] == 0.05
    assert rt["p99_s"] == pytest.approx(np.sort(solve_s)[19], rel=1e-9)  # 99th of 20: the largest
    assert rt["median_s"] == pytest.approx(np.median(solve_s), rel=1e-9)
    assert rt["real_time"] == bool(rt["p99_s"] <= 0.05)
    assert summary["controller_settings"]["solve_rate_hz"] == 20.0
    assert summary["statistics"]["position_error_max_m"]["max"] < 1e-3
    page = (out / schema.REPORT_FILE).read_text()
    assert 'id="real-time"' in page and schema.TRACK_SOLVES_FIGURE in page
    assert (out / schema.TRACK_SOLVES_FIGURE).stat().st_size > 0
    assert page.count("data:image/png;base64,") == len(schema.TRACK_FIGURES) + 1
    assert set(STATE_NAMES) <= set(read_csv(out / run["csv"]))
