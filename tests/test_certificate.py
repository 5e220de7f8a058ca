"""The certificate names what failed: its criteria, the shell's rotation angle, q4 past the
gimbal limit, the plan between the mesh points (the dense deviations), the CLI's exit code
and message, results written before the dense figures, and sweeps that size no motor for a
failed point.

The plan under test is the S-curve at N = 50 (re-simulated within 1e-5 of its mesh points
and its polynomial, so an injected failure stands out). Failures are injected into that
real plan, so each test knows which criterion must fail and by how much without reading
the code's output first.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from conftest import _session_cache
from support.paths import PROBLEMS

from sphere_ocp import schema
from sphere_ocp.cli import main
from sphere_ocp.ocp.problem.ocp_problem import load_problem, model_of
from sphere_ocp.ocp.solving.certificate import certify, dense_grid, q4_defined, rotation_angle
from sphere_ocp.ocp.solving.result import Certificate
from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.state import PLATFORM, QUAT, XY

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

N = 50
DRIFT = 2.3e-4  # the quaternion norm drift injected: 2.3 times its threshold


# --------------------------------------------------------------- independent helpers
def _axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def _rodrigues(axis, angle: float) -> np.ndarray:
    """The rotation matrix of an axis and an angle, without quaternions."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product, scalar first, broadcast over leading axes."""
    w1, v1 = a[..., :1], a[..., 1:]
    w2, v2 = b[..., :1], b[..., 1:]
    return np.concatenate(
        [w1 * w2 - np.sum(v1 * v2, axis=-1, keepdims=True), w1 * v2 + w2 * v1 + np.cross(v1, v2)],
        axis=-1,
    )


# ------------------------------------------------------------------ the rotation angle
def test_rotation_angle_matches_rotation_matrices():
    """Against the angle of R1^T R2 from Rodrigues' matrices, for random orientations."""
    rng = np.random.default_rng(3)
    q1s, q2s, expected = [], [], []
    for _ in range(50):
        a1, a2 = rng.normal(size=3), rng.normal(size=3)
        t1, t2 = rng.uniform(-np.pi, np.pi, 2)
        R = _rodrigues(a1, t1).T @ _rodrigues(a2, t2)
        expected.append(math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
        q1s.append(_axis_angle(a1, t1))
        q2s.append(_axis_angle(a2, t2))
    got = rotation_angle(np.array(q1s), np.array(q2s))
    keep = (np.array(expected) > 1e-3) & (np.array(expected) < np.pi - 1e-3)  # acos is exact
    np.testing.assert_allclose(got[keep], np.array(expected)[keep], atol=1e-12)
    assert keep.sum() > 40


@pytest.mark.parametrize("phi", [1e-9, 1e-4, 0.3, 2.0, np.pi - 1e-6])
def test_rotation_angle_is_exact_for_small_and_large_angles(phi):
    """q2 = q1 * (rotation by phi): the angle is phi, also for -q2 and unnormalised input."""
    q1 = _axis_angle([0.3, -1.0, 0.5], 1.1)
    q2 = _qmul(q1, _axis_angle([1.0, 2.0, -0.4], phi))
    assert rotation_angle(q1, q2) == pytest.approx(phi, rel=1e-7)
    assert rotation_angle(q1, -q2) == pytest.approx(phi, rel=1e-7)
    assert rotation_angle(1.01 * q1, 0.98 * q2) == pytest.approx(phi, rel=1e-7)


def test_q4_defined_follows_q5():
    """R02 = Rz(q4) Rx(q5) Ry(q6): a rotation about x alone is q5."""
    assert q4_defined(np.array([_axis_angle([1, 0, 0], math.radians(79.0))]))
    assert not q4_defined(np.array([_axis_angle([1, 0, 0], math.radians(81.0))]))
    assert not q4_defined(np.array([_axis_angle([1, 0, 0], math.radians(-81.0))]))
    # a heading and a roll about y do not move q5
    q = _qmul(_axis_angle([0, 0, 1], 2.5), _axis_angle([0, 1, 0], 1.5))
    assert q4_defined(q[None, :])


# ------------------------------------------------------------- the certificate itself
def _figures(**changes) -> dict:
    figures = {k: 0.5 * v for k, v in schema.CERTIFICATE_THRESHOLDS.items()}
    return figures | changes


def test_failed_names_each_criterion_and_the_summary_lists_every_one():
    cert = Certificate(**_figures(quat_norm_error=2.3e-4, max_dev_shell_rad=math.inf))
    assert cert.failed == ("quat_norm_error", "max_dev_shell_rad") and not cert.passed
    assert cert.failure_messages() == (
        "quat_norm_error 2.3e-04 > 1e-04",
        "max_dev_shell_rad inf > 1e-03",
    )
    s = cert.summary()
    assert tuple(s) == schema.CERTIFICATE_SUMMARY_KEYS
    assert set(s["thresholds"]) == set(schema.CERTIFICATE_FIGURES) and s["passed"] is False
    # a value exactly at its threshold passes, a NaN fails
    assert Certificate(**_figures(max_dev_xy_m=1e-3)).passed
    assert Certificate(**_figures(max_dense_dev_shell_rad=math.nan)).failed == (
        "max_dense_dev_shell_rad",
    )


def test_the_midpoint_residual_is_a_diagnostic_that_decides_nothing():
    for residual in (0.5 * 1e-2, 1.23e-2, 1e3, math.inf, math.nan):
        cert = Certificate(**_figures(max_midpoint_residual=residual))
        assert cert.passed and cert.failed == ()
        assert cert.summary()["thresholds"]["max_midpoint_residual"] is None
    assert "max_midpoint_residual" in schema.CERTIFICATE_DIAGNOSTICS
    assert "max_midpoint_residual" not in schema.CERTIFICATE_THRESHOLDS
    # every figure with a threshold decides: the dense ones as the mesh points' do
    for k in schema.CERTIFICATE_THRESHOLDS:
        if k in schema.CERTIFICATE_LOWER_BOUNDS:
            continue
        over = 1.01 * schema.CERTIFICATE_THRESHOLDS[k]
        assert Certificate(**_figures(**{k: over})).failed == (k,)
    for k in schema.DENSE_DEVIATION_CRITERIA:  # same quantity, units, threshold
        mesh = k.replace("max_dense_dev_", "max_dev_")
        assert schema.CERTIFICATE_THRESHOLDS[k] == schema.CERTIFICATE_THRESHOLDS[mesh]


def test_a_null_q4_decides_nothing():
    cert = Certificate(**_figures(max_dev_q4_rad=None))
    assert cert.passed and cert.failed == ()
    s = cert.summary()
    assert s["max_dev_q4_rad"] is None and s["thresholds"]["max_dev_q4_rad"] is None
    assert s["thresholds"]["max_dev_xy_m"] == schema.CERTIFICATE_THRESHOLDS["max_dev_xy_m"]
    # q4 is still a criterion where it is defined
    assert Certificate(**_figures(max_dev_q4_rad=2e-3)).failed == ("max_dev_q4_rad",)


def test_a_failed_resimulation_keeps_its_error():
    inf = math.inf
    cert = Certificate(
        **_figures(max_dev_xy_m=inf, max_dev_q4_rad=inf, max_dev_platform_rad=inf,
                   max_dev_shell_rad=inf),
        error="CVODES: singular at t = 1.2 s",
    )  # fmt: skip
    assert cert.failed == schema.DEVIATION_CRITERIA
    assert cert.failure_messages()[-1] == "re-simulation failed: CVODES: singular at t = 1.2 s"


def test_a_summary_written_before_the_dense_figures_still_reads():
    """A certificate entry as results before the dense deviations hold it: the residual was
    a criterion (threshold 1e-2), the dense keys are absent. They read as None and decide
    nothing; the residual, a diagnostic now, decides nothing either."""
    old = {
        "max_dev_xy_m": 2.4e-6, "max_dev_q4_rad": 4.4e-7, "max_dev_platform_rad": 1.6e-5,
        "max_midpoint_residual": 0.0123, "quat_norm_error": 3e-8, "max_dev_shell_rad": 7.6e-6,
        "min_clearance_m": None,
        "thresholds": {"max_dev_xy_m": 1e-3, "max_dev_q4_rad": 1e-3,
                       "max_dev_platform_rad": 1e-3, "max_midpoint_residual": 1e-2,
                       "quat_norm_error": 1e-4, "max_dev_shell_rad": 1e-3,
                       "min_clearance_m": None},
        "passed": False,
    }  # fmt: skip
    cert = Certificate.from_summary(old)
    for k in schema.DENSE_DEVIATION_CRITERIA:
        assert cert.figure(k) is None and cert.applied_thresholds()[k] is None
    assert cert.max_dev_xy_m == 2.4e-6 and cert.max_midpoint_residual == 0.0123
    assert cert.passed and cert.min_clearance_m is None
    assert tuple(cert.summary()) == schema.CERTIFICATE_SUMMARY_KEYS
    # a null deviation under its threshold was an infinite one (JSON has no inf): it fails
    broken = Certificate.from_summary({**old, "max_dev_shell_rad": None})
    assert broken.failed == ("max_dev_shell_rad",)
    # and a new entry reads back as it was written
    new = Certificate(**_figures(max_midpoint_residual=0.02, max_dev_q4_rad=None))
    again = Certificate.from_summary(json.loads(json.dumps(new.summary())))
    assert again.summary() == new.summary()


# ------------------------------------------------------------------- a real plan
@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    """The S-curve plan (uncertified) and its problem and model."""
    from sphere_ocp.ocp.solving.solver import solve

    with _session_cache(tmp_path_factory):
        problem = load_problem(PROBLEMS / "s_curve_tracking.yaml").with_discretisation(N=N)
        result = solve(problem, verbose=False, certificate=False)
    assert result.success
    return result, problem, model_of(problem, None)


def _drifted(result, drift: float = DRIFT):
    """The plan with its quaternion's norm growing linearly to 1 + drift at t_f (the
    orientation, the initial state and everything else unchanged)."""
    X = result.X.copy()
    X[:, QUAT] *= (1.0 + drift * result.t / result.t[-1])[:, None]
    return dataclasses.replace(result, X=X, certificate=None)


def _rolled(result, deg: float = 85.0):
    """The plan with the shell turned by a constant ``deg`` about its body x axis:
    ``quat -> quat * c``. The shell is a uniform sphere, so this is again a motion of the
    same model (``quat' = w * quat / 2`` is linear in quat), now with |q5| near ``deg``."""
    c = _axis_angle([1.0, 0.0, 0.0], math.radians(deg))

    def turn(A):
        A = A.copy()
        A[..., QUAT] = _qmul(A[..., QUAT], c)
        return A

    return dataclasses.replace(
        result, X=turn(result.X), Xs=turn(result.Xs), F=turn(result.F), certificate=None
    )


def test_an_injected_norm_drift_fails_exactly_quat_norm_error(plan):
    result, _, robot = plan
    clean = certify(result, robot)
    assert clean.passed and clean.quat_norm_error < 1e-6
    cert = certify(_drifted(result), robot)
    assert cert.failed == ("quat_norm_error",)
    assert cert.quat_norm_error == pytest.approx(DRIFT, abs=1e-6)
    # the orientation did not change, so neither did the shell's deviation
    assert cert.max_dev_shell_rad == pytest.approx(clean.max_dev_shell_rad, rel=1e-9)


def test_the_shell_deviation_is_the_resimulations_rotation(plan):
    result, _, robot = plan
    cert = certify(result, robot)
    angles = [
        math.acos(np.clip(2 * np.dot(a / np.linalg.norm(a), b / np.linalg.norm(b)) ** 2 - 1, -1, 1))
        for a, b in zip(result.X[:, QUAT], cert.resim_X[:, QUAT], strict=True)
    ]  # cos(angle) = 2 <q1, q2>^2 - 1: another form of the same angle
    assert cert.max_dev_shell_rad == pytest.approx(max(angles), rel=1e-3, abs=1e-9)
    assert 0 < cert.max_dev_shell_rad < schema.CERTIFICATE_THRESHOLDS["max_dev_shell_rad"]


def test_past_80_degrees_q4_is_null_and_decides_nothing(plan):
    """With a q4 threshold of zero the upright plan fails on q4 alone; the same plan
    rolled 85 deg about x leaves q4 out (null) and passes, its other figures unchanged."""
    result, _, robot = plan
    strict = {**schema.CERTIFICATE_THRESHOLDS, "max_dev_q4_rad": 0.0}
    upright = certify(result, robot, thresholds=strict)
    assert upright.failed == ("max_dev_q4_rad",)
    rolled = _rolled(result)
    w, x, y, z = rolled.X[:, QUAT].T
    q5 = np.degrees(np.arcsin(np.clip(2 * (y * z + w * x), -1, 1)))  # R02[2, 1] = sin q5
    assert np.max(np.abs(q5)) > 80.0
    cert = certify(rolled, robot, thresholds=strict)
    assert cert.max_dev_q4_rad is None and cert.passed and cert.failed == ()
    assert cert.summary()["thresholds"]["max_dev_q4_rad"] is None
    # the model cannot tell the rolled plan from the upright one
    assert cert.max_dev_xy_m == pytest.approx(upright.max_dev_xy_m, rel=1e-3)
    assert cert.max_dev_shell_rad == pytest.approx(upright.max_dev_shell_rad, rel=1e-3)


def _bulged(result, k: int, a: float, component: int):
    """The plan with ``4 a s (1 - s)`` added to state ``component`` on interval ``k`` (s in
    [0, 1] across it). The mesh points, the initial state and the torques stay as they
    were, so the motion (the re-simulation) is the same, and the polynomial is ``a`` off
    it halfway through interval k. A quadratic is exact for the polynomial: its derivative
    ``4 a (1 - 2 s) / h`` is linear, and the polynomial's derivative interpolates the
    dynamics points."""
    c = make_scheme(result.scheme, result.degree).c_dyn
    h = result.t[k + 1] - result.t[k]
    F = result.F.copy()
    F[k, :, component] += 4.0 * a * (1.0 - 2.0 * c) / h
    return dataclasses.replace(result, F=F, certificate=None)


def test_the_dense_figures_compare_the_polynomial_with_one_dense_run(plan, monkeypatch):
    """One CVODES run, on a grid of at least 100 Hz that holds the mesh points: the mesh
    points' figures are taken on it, and the polynomial (as solution.csv samples it) is
    compared with it everywhere."""
    import sphere_ocp.ocp.solving.certificate as certificate

    result, _, robot = plan
    runs = []
    real = certificate.simulate_sf

    def counted(*args, **kwargs):
        runs.append(args[2])
        return real(*args, **kwargs)

    monkeypatch.setattr(certificate, "simulate_sf", counted)
    cert = certify(result, robot)
    assert len(runs) == 1
    t = np.asarray(runs[0])
    np.testing.assert_array_equal(t, cert.dense_t)
    assert np.max(np.diff(t)) <= 0.01 + 1e-12 and len(t) >= 1001
    at_mesh = np.searchsorted(t, result.t)
    np.testing.assert_allclose(t[at_mesh], result.t, atol=1e-12)
    np.testing.assert_array_equal(cert.resim_X, cert.dense_X[at_mesh])
    P, S = result.sample(t), cert.dense_X
    assert cert.max_dense_dev_xy_m == pytest.approx(
        np.max(np.linalg.norm(P[:, XY] - S[:, XY], axis=1)), rel=1e-12
    )
    assert cert.max_dense_dev_platform_rad == pytest.approx(
        np.max(np.abs(P[:, PLATFORM] - S[:, PLATFORM])), rel=1e-12
    )
    # between the points the plan can only be further off than at them
    assert cert.max_dense_dev_xy_m >= cert.max_dev_xy_m
    assert cert.max_dense_dev_shell_rad >= cert.max_dev_shell_rad
    assert cert.passed and cert.max_dense_dev_shell_rad < 1e-4
    # the 100 Hz grid of solution.csv is part of it
    grid, _ = dense_grid(result.t)
    assert np.all(np.isin(np.round(np.arange(1001) * 0.01, 9), np.round(grid, 9)))


@pytest.mark.parametrize(
    "component, criterion",
    [(0, "max_dense_dev_xy_m"), (2, "max_dense_dev_platform_rad")],  # x [m], q1 [rad]
)
def test_a_plan_wrong_between_its_points_fails_on_a_dense_figure(plan, component, criterion):
    """2 mm (or 2 mrad) off the motion halfway through one interval, exact at every mesh
    point: the mesh points' figures are unchanged, the dense one is 2e-3 and fails."""
    result, _, robot = plan
    clean = certify(result, robot)
    a = 2e-3
    cert = certify(_bulged(result, 20, a, component), robot)
    assert cert.failed == (criterion,)
    assert cert.figure(criterion) == pytest.approx(a, abs=clean.figure(criterion))
    for k in schema.DEVIATION_CRITERIA:
        assert cert.figure(k) == pytest.approx(clean.figure(k), rel=1e-9, abs=1e-15)


# ------------------------------------------------------------------------ the CLI
def _patch_solve(monkeypatch, plan, transform):
    """``solve`` returns the fixture's plan, transformed, and certified for real."""
    result, _, robot = plan

    def fake_solve(problem, *args, **kwargs):
        assert problem.discretisation.N == N
        changed = transform(result)
        return changed.with_certificate(certify(changed, robot))

    monkeypatch.setattr("sphere_ocp.ocp.solving.solver.solve", fake_solve)


def _solve_cli(tmp_path, capsys, heading: str | None = None):
    out = tmp_path / "out"
    problem = PROBLEMS / "s_curve_tracking.yaml"
    if heading is not None:  # the same problem under another heading kind
        data = yaml.safe_load(problem.read_text())
        data["robot"] = str(PROBLEMS / "robot_paper.yaml")
        data["heading"] = {"kind": heading}
        problem = tmp_path / "problem.yaml"
        problem.write_text(yaml.safe_dump(data))
    rc = main(["solve", str(problem), "--out", str(out), "--N", str(N), "--quiet"])
    return rc, capsys.readouterr(), out


def test_cli_names_the_failed_criterion_and_exits_1_with_its_files(plan, tmp_path, capsys,
                                                                    monkeypatch):  # fmt: skip
    _patch_solve(monkeypatch, plan, _drifted)
    rc, io, out = _solve_cli(tmp_path, capsys)
    assert rc == 1
    failures = [ln for ln in io.err.splitlines() if "certificate NOT passed" in ln]
    assert failures == ["sphere-ocp: certificate NOT passed: quat_norm_error 2.3e-04 > 1e-04"]
    assert all(k in io.out for k in schema.CERTIFICATE_FIGURES)  # every figure printed
    s = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert s["success"] is True  # the solver converged; the plan did not certify
    cert = s["certificate"]
    assert tuple(cert) == schema.CERTIFICATE_SUMMARY_KEYS and cert["passed"] is False
    assert cert["quat_norm_error"] == pytest.approx(DRIFT, abs=1e-6)
    # without obstacles the clearance decides nothing: null, with a null threshold
    assert cert["thresholds"] == {
        **schema.CERTIFICATE_THRESHOLDS,
        "min_clearance_m": None,
        "max_midpoint_residual": None,
    }
    for name in (schema.SOLUTION_CSV, schema.SOLUTION_NPZ, schema.SOLVE_INFO_FILE, "report.html"):
        assert (out / name).is_file()
    page = (out / "report.html").read_text(encoding="utf-8")
    assert 'id="certificate-verdict">FAILED<' in page
    assert '<p id="certificate-failed">Failed: quat_norm_error</p>' in page
    for k in schema.CERTIFICATE_FIGURES:  # every figure has its row, one failed
        assert f'<tr id="criterion-{k}">' in page
    assert page.count('<td class="failed">FAILED</td>') == 1


def test_cli_past_80_degrees_prints_q4_as_not_applied(plan, tmp_path, capsys, monkeypatch):
    """Past |q5| = 80 deg under a heading defined everywhere (spin); under the paper's
    heading q4 the same plan is refused (tests/test_suite.py)."""
    _patch_solve(monkeypatch, plan, _rolled)
    rc, io, out = _solve_cli(tmp_path, capsys, heading="spin")
    assert rc == 0, io.err
    assert "max_dev_q4_rad n/a" in io.out and "certificate passed" in io.out
    cert = json.loads((out / schema.SUMMARY_FILE).read_text())["certificate"]
    assert cert["max_dev_q4_rad"] is None and cert["thresholds"]["max_dev_q4_rad"] is None
    assert cert["passed"] is True
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "not applied" in page and "FAILED" not in page


def test_the_s_curve_on_40_intervals_certifies_from_the_cli(tmp_path, capsys):
    """Right at its mesh points and between them (its CSV against an independent CVODES
    run), so it certifies on its own mesh, with no refinement; the midpoint residual is
    reported with a null threshold."""
    from sphere_ocp.sim.forward import simulate_sf

    out = tmp_path / "out"
    rc = main(["solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--N", "40", "--out",
               str(out), "--quiet", "--no-report"])  # fmt: skip
    io = capsys.readouterr()
    assert rc == 0, io.err
    s = json.loads((out / schema.SUMMARY_FILE).read_text())
    cert = s["certificate"]
    assert s["success"] is True and cert["passed"] is True
    assert s["mesh_rounds"] is None and s["final_N"] is None  # its own mesh
    for k in schema.DENSE_DEVIATION_CRITERIA:
        assert cert["thresholds"][k] == 1e-3 and 0.0 < cert[k] < 1e-3, k
    assert cert["thresholds"]["max_midpoint_residual"] is None
    assert cert["max_midpoint_residual"] > 0.0
    # the CSV's 100 Hz rows against the plan's torques re-simulated on the same rows
    with (out / schema.SOLUTION_CSV).open(newline="") as fh:
        rows = np.array([[float(v) for v in r] for r in list(csv.reader(fh))[1:]])
    t, x, y = rows[:, 0], rows[:, 1], rows[:, 2]
    with np.load(out / schema.SOLUTION_NPZ) as z:
        mesh, U, X0 = z["t"], z["U"], z["X"][0]
    # each 0.01 s step under the torque of the interval it starts in (mesh times carry
    # rounding: 10 * 0.075 is not 0.75)
    k = np.clip(np.searchsorted(mesh, t[:-1] + 1e-9, side="right") - 1, 0, len(U) - 1)
    problem = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    sim = simulate_sf(model_of(problem, None), X0, t, U[k])
    off = np.max(np.hypot(x - sim.X[:, 0], y - sim.X[:, 1]))
    assert off <= cert["max_dense_dev_xy_m"] * (1 + 1e-3) + 1e-9


# ----------------------------------------------------------------------- sweeps
def test_a_sweep_point_whose_certificate_failed_gets_no_motor(plan, monkeypatch):
    from sphere_ocp.model.catalog import load_catalog
    from sphere_ocp.sweep.points import make_payload, solve_point
    from sphere_ocp.sweep.rows import point_failed
    from sphere_ocp.sweep.spec import load_sweep

    result, _, robot = plan
    certified = result.with_certificate(certify(result, robot))
    drifted = _drifted(result)
    failed = drifted.with_certificate(certify(drifted, robot))
    spec = load_sweep(PROBLEMS / "sizing_s_curve_speed.yaml")
    point = next(p for p in spec.points() if p.as_dict()["s_curve.speed"] == 0.2)  # the base
    payload = make_payload(PROBLEMS / "s_curve_tracking.yaml", load_catalog(spec.motors_file),
                           (("N", N),))  # fmt: skip
    rows = {}
    for name, res in (("certified", certified), ("failed", failed)):
        monkeypatch.setattr("sphere_ocp.ocp.solving.solver.solve", lambda *a, _r=res, **k: _r)
        rows[name], _ = solve_point(payload, point, None)
    ok, bad = rows["certified"], rows["failed"]
    assert ok["motor"] and ok["motor_status"] == "ok" and not point_failed(ok)  # the control
    assert bad["success"] is True and bad["certificate_passed"] is False
    assert bad["failed_criteria"] == "quat_norm_error" and point_failed(bad)
    assert bad["motor"] == "" and bad["ratio"] == "" and bad["n_feasible"] == ""
    assert "certificate failed: quat_norm_error" in bad["motor_status"]
    assert bad["peak_tau_Nm"] == pytest.approx(ok["peak_tau_Nm"])  # requirements still shown


def _certificate_failed_point(payload, point, warm):
    """A toy point function: point 1 solved but did not certify."""
    row = {"success": True, "status": "ok", "certificate_passed": point.index != 1,
           "peak_tau7_Nm": 0.1 * (point.index + 1), "motor": ""}  # fmt: skip
    return row, None


def test_the_engine_counts_an_uncertified_point_as_failed(tmp_path):
    from pathlib import Path

    from sphere_ocp.sweep import Axis, SweepSpec, run_sweep

    spec = SweepSpec(name="t", problem_file=Path("none.yaml"),
                     axes=(Axis("duration", (1.0, 2.0, 3.0)),))  # fmt: skip
    run = run_sweep(spec, tmp_path, _certificate_failed_point, {}, workers=1)
    assert run.failed == 1 and run.computed == 3


def test_rows_written_before_the_failed_criteria_column_still_read(tmp_path, monkeypatch):
    """An older results.csv: no failed_criteria column, and a motor recommended for a point
    whose certificate failed. The point reads as failed and the figure shows it."""
    import sphere_ocp.plots.sweep as plots_sweep
    from sphere_ocp.sweep.rows import point_failed, point_verdict

    fields = ["index", "point_key", "duration", "success", "status", "certificate_passed",
              "peak_tau7_Nm", "motor", "ratio"]  # fmt: skip
    old = [["0", "duration=1", "1.0", "True", "Solve_Succeeded", "True", "0.2", "m1", "5.2"],
           ["1", "duration=2", "2.0", "True", "Solve_Succeeded", "False", "0.3", "m1", "5.2"],
           ["2", "duration=3", "3.0", "False", "Infeasible", "None", "0.4", "", ""]]  # fmt: skip
    path = tmp_path / "results.csv"
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([fields, *old])
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [point_failed(r) for r in rows] == [False, True, True]
    assert point_verdict(rows[1]) == "certificate failed"
    assert point_verdict(rows[2]) == "solve failed (Infeasible)"
    labels = []
    real_save = plots_sweep.save

    def save(fig, path):
        labels.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        return real_save(fig, path)

    monkeypatch.setattr(plots_sweep, "save", save)
    png = plots_sweep.requirements_figure(rows, "duration", "s", tmp_path / "req.png")
    assert png.stat().st_size > 1000
    assert labels == ["m1\n5.2:1", "not\ncertified", "not\nsolved"]  # the motor strip
