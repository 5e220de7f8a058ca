"""Mesh refinement: the estimate's order, the intervals' own dense deviations, the refined
plan against its re-simulation, the refinement rule, bad input and the summary's keys.

The refined plans are checked by the certificate (a CVODES re-simulation under the
plan's torques, compared with the plan at the mesh points and with its polynomial
between them), not by the estimate that drove the refinement. Cases:
``problems/suite/lane_change.yaml`` (the estimate was developed on the S-curve). The
refinement by default has its own tests (``tests/test_refine_default.py``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp import schema
from sphere_ocp.cli import main
from sphere_ocp.errors import ConfigError
from sphere_ocp.ocp import model_of, solve
from sphere_ocp.ocp.guess.guesses import from_result
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.sections import CostWeights
from sphere_ocp.ocp.solving.certificate import certify, interval_deviations
from sphere_ocp.ocp.solving.mesh import (
    MAX_SPLIT,
    ErrorEstimate,
    error_estimate,
    next_mesh,
    torque_jumps,
)
from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.outputs.solve import solve_summary
from sphere_ocp.state import PLATFORM, QUAT, XY

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
LANE = PROBLEMS / "suite" / "lane_change.yaml"
TOL = 1e-5
DEVIATIONS = ("max_dev_xy_m", "max_dev_platform_rad", "max_dev_shell_rad")


# ------------------------------------------------------------------ the rule (no solve)
def _est(ratio, nd=3) -> ErrorEstimate:
    r = np.asarray(ratio, dtype=float)
    return ErrorEstimate(error=r * 1e-6, order=nd + 1, nd=nd)


def test_within_tolerance_gives_no_new_mesh():
    fr = np.linspace(0, 1, 5)
    assert next_mesh(fr, "radau", 3, _est([0.5, 0.9, 1.0, 0.1]), 1e-6) is None


def test_h_splits_only_the_intervals_over_by_the_order():
    fr = np.linspace(0, 1, 6)
    # ratio 10, order 4: ceil(10^(1/4)) = 2 parts; ratio 1e6: 32 parts, clipped; 2 of
    # 5 intervals over: not spread, so h
    new, deg = next_mesh(fr, "radau", 3, _est([0.5, 10.0, 0.2, 1e6, 0.3]), 1e-6)
    assert deg == 3
    split = 0.6 + 0.2 * np.arange(1, MAX_SPLIT) / MAX_SPLIT
    np.testing.assert_allclose(new, np.r_[0, 0.2, 0.3, 0.4, 0.6, split, 0.8, 1.0])


def test_the_dense_deviation_alone_also_refines():
    fr = np.linspace(0, 1, 3)
    est = ErrorEstimate(error=np.zeros(2), order=4, nd=3)
    dev = np.array([1e-5, 1e-7])  # [m, rad], against a tolerance of 1e-6
    new, _ = next_mesh(fr, "radau", 3, est, 1e-6, deviation=dev, strategy="h")
    np.testing.assert_allclose(new, [0, 0.25, 0.5, 1.0])  # 2 = ceil((1e-5 / 1e-6)^(1/4))
    assert next_mesh(fr, "radau", 3, est, 1e-6, deviation=dev / 100) is None


def test_p_where_the_error_is_spread_and_h_otherwise():
    fr = np.linspace(0, 1, 5)
    spread = _est([20.0, 30.0, 50.0, 0.5])  # 3 of 4 over
    new, deg = next_mesh(fr, "radau", 3, spread, 1e-6)
    # Patterson and Rao: raise by ceil(log(50) / log(3)) = 4, at most to degree 5
    assert deg == 5 and np.array_equal(new, fr)
    new, deg = next_mesh(fr, "radau", 3, _est([2.0, 2.0, 2.0, 0.5]), 1e-6)
    assert deg == 3 + math.ceil(math.log(2.0) / math.log(3)) and np.array_equal(new, fr)
    assert next_mesh(fr, "radau", 3, spread, 1e-6, strategy="h")[1] == 3
    assert next_mesh(fr, "radau", 5, spread, 1e-6)[1] == 5  # highest degree: h
    assert next_mesh(fr, "trapezoidal", 3, spread, 1e-6)[0].size > fr.size
    with pytest.raises(ValueError, match="strategy"):
        next_mesh(fr, "radau", 3, spread, 1e-6, strategy="p")


def test_a_torque_step_halves_both_intervals_beside_it():
    class Plan:
        U = np.array([[0.1, 0, 0], [0.1, 0, 0], [-0.9, 0, 0], [-0.9, 0.1, 0]])

    jumps = torque_jumps(Plan(), 1.0)  # type: ignore[arg-type]
    np.testing.assert_allclose(jumps, [0.0, 1.0, 1.0, 0.1])
    fr = np.linspace(0, 1, 5)
    new, deg = next_mesh(fr, "radau", 3, _est([0.1] * 4), 1e-6, halve=jumps > 0.5)
    np.testing.assert_allclose(new, [0, 0.25, 0.375, 0.5, 0.625, 0.75, 1.0])
    assert deg == 3


# ------------------------------------------------------------------ bad input
def _write(tmp_path: Path, disc: dict) -> Path:
    data = yaml.safe_load((PROBLEMS / "s_curve_tracking.yaml").read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    data["discretisation"] = {**data["discretisation"], **disc}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("disc", "key"),
    [
        ({"tolerance": -1e-6}, "discretisation.tolerance"),
        ({"tolerance": 0}, "discretisation.tolerance"),
        ({"tolerance": "small"}, "discretisation.tolerance"),
        ({"tolerance": 1.5}, "discretisation.tolerance"),
        ({"tolerance": float("nan")}, "discretisation.tolerance"),
        ({"tolerance": 1e-5, "max_rounds": 0}, "discretisation.max_rounds"),
        ({"tolerance": 1e-5, "max_rounds": 2.5}, "discretisation.max_rounds"),
        ({"tolerance": 1e-5, "max_rounds": True}, "discretisation.max_rounds"),
        ({"tolerance": 1e-5, "max_rounds": 21}, "discretisation.max_rounds"),
        ({"tolerence": 1e-5}, "discretisation.tolerence"),
        ({"max_rounds": 3, "refine": False}, "discretisation.max_rounds"),  # no refinement
        ({"refine": "no"}, "discretisation.refine"),
        ({"refine": 0}, "discretisation.refine"),
    ],
)
def test_bad_tolerance_names_file_and_key(tmp_path, disc, key):
    path = _write(tmp_path, disc)
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == key
    assert str(path) in str(err.value)


def test_tolerance_is_read_and_off_by_default(tmp_path):
    d = load_problem(PROBLEMS / "s_curve_tracking.yaml").discretisation
    assert d.tolerance is None and d.refine is True
    d = load_problem(_write(tmp_path, {"tolerance": 1e-5, "max_rounds": 3})).discretisation
    assert (d.tolerance, d.max_rounds) == (1e-5, 3)
    d = load_problem(_write(tmp_path, {"refine": False})).discretisation
    assert d.refine is False and d.tolerance is None
    # without a tolerance, max_rounds bounds the refinement by default
    assert load_problem(_write(tmp_path, {"max_rounds": 2})).discretisation.max_rounds == 2


def test_cli_bad_tolerance_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--out", str(out),
               "--tolerance", "-1"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "--tolerance" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


# ------------------------------------------------------------------ solves
@pytest.fixture(scope="module")
def lane():
    return load_problem(LANE)


@pytest.fixture(scope="module")
def coarse(lane):
    """The lane change on a uniform 0.4 s mesh (no refinement)."""
    return solve(lane.with_discretisation(N=20, refine=False), verbose=False)


@pytest.fixture(scope="module")
def refined(lane):
    return solve(lane.with_discretisation(N=20, tolerance=TOL), verbose=False)


def _bulged(result, k: int, a: float, component: int = 0):
    """The plan with ``4 a s (1 - s)`` added to state ``component`` on interval ``k``
    (s in [0, 1] across it): the same mesh points, initial state and torques, so the
    same motion, but a polynomial ``a`` off it halfway through interval k. (A quadratic
    is exact for the collocation polynomial: its derivative ``4 a (1 - 2 s) / h`` is
    linear, and the polynomial's derivative interpolates the dynamics points.)"""
    import dataclasses

    c = make_scheme(result.scheme, result.degree).c_dyn
    h = result.t[k + 1] - result.t[k]
    F = result.F.copy()
    F[k, :, component] += 4.0 * a * (1.0 - 2.0 * c) / h
    return dataclasses.replace(result, F=F, certificate=None)


@pytest.mark.slow
def test_the_first_intervals_own_deviation_is_the_whole_runs(coarse, lane):
    # Interval 0's own re-simulation and the certificate's whole run both start from the
    # plan's initial state under the same torque: on it, they are the same motion.
    d = interval_deviations(coarse, model_of(lane))
    cert = coarse.certificate
    first = cert.dense_t <= coarse.t[1] + 1e-12
    P, S = coarse.sample(cert.dense_t[first]), cert.dense_X[first]
    p, q = P[:, QUAT], S[:, QUAT]
    w = np.sum(p * q, axis=1) / (np.linalg.norm(p, axis=1) * np.linalg.norm(q, axis=1))
    whole = max(
        np.max(np.hypot(*(P[:, XY] - S[:, XY]).T)),  # [m]
        np.max(np.abs(P[:, PLATFORM] - S[:, PLATFORM])),  # [rad]
        np.max(2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))),  # |<p, q>| = cos(angle / 2)
    )
    assert d.shape == (coarse.N,) and np.all(np.isfinite(d))
    assert d[0] == pytest.approx(whole, rel=1e-3, abs=1e-8)


@pytest.mark.slow
def test_a_bulge_between_points_marks_its_interval_alone(coarse, lane):
    # 5 mm off the motion halfway through interval 7, exact at every mesh point: the
    # interval's own deviation is 5 mm (within what it was before), the others' are as
    # they were, and the refinement splits interval 7 alone.
    model = model_of(lane)
    before = interval_deviations(coarse, model)
    a, k = 5e-3, 7
    bulged = _bulged(coarse, k, a)
    np.testing.assert_array_equal(bulged.sample(coarse.t), coarse.sample(coarse.t))
    after = interval_deviations(bulged, model)
    assert abs(after[k] - a) <= before[k] + 1e-9
    np.testing.assert_allclose(np.delete(after, k), np.delete(before, k), rtol=1e-12)
    tol = 0.6 * a
    assert np.max(np.delete(before, k)) < tol  # so that only interval 7 is over
    fr = coarse.t / coarse.final_time
    none = ErrorEstimate(error=np.zeros(coarse.N), order=4, nd=3)
    new, _ = next_mesh(fr, "radau", 3, none, tol, deviation=after, strategy="h")
    assert len(new) == len(fr) + 1 and np.isclose(new[k + 1], 0.5 * (fr[k] + fr[k + 1]))
    # the certificate sees it too, between the points only
    cert = certify(bulged, model, problem=lane)
    assert cert.max_dense_dev_xy_m == pytest.approx(a, abs=coarse.certificate.max_dense_dev_xy_m)
    assert cert.max_dev_xy_m == pytest.approx(coarse.certificate.max_dev_xy_m, rel=1e-6)


@pytest.mark.slow
def test_estimate_decreases_at_order_nd_plus_one(lane):
    # Radau degree 3: the defect is O(h^3) (P' interpolates f at 3 points); integrated
    # over the interval, the local error is O(h^4): halving h divides it by 16. In the
    # asymptotic range: 0.2 s against 0.1 s intervals (the 8 s lane change).
    model = model_of(lane)
    e1 = error_estimate(solve(lane.with_discretisation(N=40, refine=False), verbose=False), model)
    e2 = error_estimate(solve(lane.with_discretisation(N=80, refine=False), verbose=False), model)
    assert e1.order == 4
    slope = math.log2(e1.max_error / e2.max_error)
    assert 3.3 < slope < 4.7, slope


@pytest.mark.slow
def test_refined_plan_meets_the_tolerance_in_its_resimulation(coarse, refined):
    # The uniform 0.4 s mesh misses it, so the test can fail ...
    assert max(coarse.certificate.figure(k) for k in DEVIATIONS) > TOL
    # ... the refined plan's re-simulation (CVODES, rtol 1e-10) is within it.
    cert = refined.certificate
    assert refined.success and cert.passed, cert.failure_messages()
    for k in DEVIATIONS:
        assert cert.figure(k) <= TOL, (k, cert.figure(k))
    mr = refined.mesh_refinement
    assert mr["mesh_rounds"] >= 2 and mr["max_error_estimate"] <= TOL
    assert mr["final_N"] == refined.N and mr["mesh_rounds"] == len(mr["history"])
    np.testing.assert_allclose(mr["mesh"], refined.t)
    assert refined.iterations == sum(h["iterations"] for h in mr["history"])


@pytest.mark.slow
def test_summary_keys_are_stable(coarse, lane, refined):
    off = solve_summary(coarse, lane)
    on = solve_summary(refined, lane.with_discretisation(tolerance=TOL))
    assert tuple(off) == tuple(on) == schema.SOLVE_SUMMARY_KEYS
    assert all(off[k] is None for k in schema.MESH_SUMMARY_KEYS)
    assert on["final_N"] == refined.N and on["mesh_rounds"] >= 2
    assert on["mesh"] == [float(v) for v in refined.t]
    assert on["max_error_estimate"] <= TOL


@pytest.mark.slow
def test_a_neighbour_starts_on_the_refined_mesh(lane, refined):
    # A sweep's warm start: the neighbour's first solve is on the refined mesh and
    # degree, from its primal and dual solution (no re-indexing across meshes).
    pb = lane.with_discretisation(N=20, tolerance=TOL).replace(
        cost=CostWeights(tracking=1000.0, effort=0.011)
    )
    r = solve(pb, verbose=False, guess=from_result(refined))
    first = r.mesh_refinement["history"][0]
    assert (first["N"], first["degree"]) == (refined.N, refined.degree)
    assert r.success and r.certificate.passed


@pytest.mark.slow
def test_cli_tolerance_goes_into_the_written_problem(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["solve", str(LANE), "--out", str(out), "--quiet", "--N", "20",
               "--tolerance", "1e-4", "--no-report"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    assert "mesh refined in" in capsys.readouterr().out
    text = (out / schema.PROBLEM_FILE).read_text()
    assert "--tolerance 0.0001" in text.splitlines()[0]
    disc = yaml.safe_load(text)["discretisation"]
    assert (disc["N"], disc["tolerance"], disc["max_rounds"]) == (20, 1e-4, 5)
    summary = yaml.safe_load((out / schema.SUMMARY_FILE).read_text())
    assert summary["final_N"] == len(summary["mesh"]) - 1 and summary["mesh_rounds"] >= 1
    assert load_problem(out / schema.PROBLEM_FILE).discretisation.tolerance == 1e-4


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, N, tol",
    [("point_to_point_min_time.yaml", 20, 1e-3), ("s_curve_tracking_motor.yaml", 20, 1e-4)],
)
def test_refinement_keeps_free_horizons_and_motors_working(name, N, tol):
    # A free horizon (two stages per round) and a motor's envelope rows: the refined
    # plan converges, certifies, and its re-simulation is within the tolerance.
    pb = load_problem(PROBLEMS / name).with_discretisation(N=N, tolerance=tol)
    r = solve(pb, verbose=False)
    cert = r.certificate
    assert r.success and cert.passed, (r.status, cert.failure_messages())
    for k in DEVIATIONS:
        assert cert.figure(k) <= tol, (k, cert.figure(k))
    mr = r.mesh_refinement
    assert mr["final_N"] == r.N and mr["max_error_estimate"] <= tol
    if pb.horizon.free:
        # The plan ends at rest at the target the file asks for.
        final = {c.name: c.lower for c in pb.final if c.lower == c.upper}
        assert abs(r.X[-1, 0] - final["x"]) < 1e-6 and abs(r.X[-1, 1] - final["y"]) < 1e-6


def _lane_file(tmp_path, **sections) -> Path:
    """The lane change as a file in ``tmp_path`` (robot inline), with ``sections`` merged."""
    data = yaml.safe_load(LANE.read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    for key, value in sections.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    path = tmp_path / "lane.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.slow
def test_refined_plan_keeps_the_clearance_criterion(tmp_path):
    # A zone 1.5 m beside the lane: the refined plan's certificate measures the clearance
    # (from the re-simulation), as the one-mesh solve's does.
    path = _lane_file(tmp_path, obstacles=[{"x": 1.5, "y": 2.5, "radius": 0.2}],
                      discretisation={"N": 20, "tolerance": 1e-3, "max_rounds": 2})  # fmt: skip
    r = solve(load_problem(path), verbose=False)
    cert = r.certificate
    assert r.success and cert.passed, cert.failure_messages()
    keep_out = 0.2 + (0.25 + 0.06) + 0.01  # the zone, l + r of the paper's robot, the margin
    xy = r.X[:, :2]
    d_mesh = float(np.min(np.hypot(xy[:, 0] - 1.5, xy[:, 1] - 2.5))) - keep_out
    assert cert.min_clearance_m is not None
    assert 0.0 < cert.min_clearance_m <= d_mesh + 1e-3


@pytest.mark.slow
def test_a_tolerance_not_met_is_a_failure_with_its_files(tmp_path, capsys):
    # One round cannot bring the lane change on 0.4 s intervals to 1e-9: the CLI says
    # so, exits 1 and writes the plan with tolerance_met false.
    path = _lane_file(tmp_path, discretisation={"N": 20, "tolerance": 1e-9, "max_rounds": 1})
    out = tmp_path / "out"
    rc = main(["solve", str(path), "--out", str(out), "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert rc == 1 and "without meeting the tolerance" in err
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert summary["tolerance_met"] is False and summary["mesh_rounds"] <= 2
    assert summary["max_error_estimate"] > 1e-9
