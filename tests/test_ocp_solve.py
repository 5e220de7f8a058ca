"""End-to-end solves: the S-curve problems through the CLI, limits, failures."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp.cli import main
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.solver import ipopt_options
from sphere_ocp.schema import CERTIFICATE_SUMMARY_KEYS, SOLVE_SUMMARY_KEYS
from sphere_ocp.sim.forward import simulate_sf
from sphere_ocp.state import STATE_NAMES, WHEEL_RATES, XY

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
SUMMARY_KEYS = set(SOLVE_SUMMARY_KEYS)
CERT_KEYS = set(CERTIFICATE_SUMMARY_KEYS)


def _run(problem: Path, out: Path, *extra: str) -> tuple[int, dict]:
    rc = main(["solve", str(problem), "--out", str(out), "--quiet", *extra])
    return rc, json.loads((out / "summary.json").read_text())


def _run_module(tmp_path_factory, problem: str) -> tuple[int, dict, Path]:
    # Module fixtures run before conftest's per-test cache fixture: point to the same cache.
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SPHERE_OCP_CACHE", str(tmp_path_factory.getbasetemp() / "sphere_ocp_cache"))
        out = tmp_path_factory.mktemp(problem)
        rc, summary = _run(PROBLEMS / f"{problem}.yaml", out)
    return rc, summary, out


@pytest.fixture(scope="module")
def loose(tmp_path_factory):
    return _run_module(tmp_path_factory, "s_curve_tracking")


@pytest.fixture(scope="module")
def tight(tmp_path_factory):
    return _run_module(tmp_path_factory, "s_curve_tracking_tight")


def test_s_curve_tracking_solves_and_certifies(loose):
    rc, s, out = loose
    assert rc == 0
    assert set(s) == SUMMARY_KEYS and set(s["certificate"]) == CERT_KEYS
    assert s["success"] is True and s["status"] == "Solve_Succeeded"
    assert s["certificate"]["passed"] is True
    # Tracking: the weights 1e3 against 1e-2 leave millimetre-level errors at most.
    assert s["tracking_max_m"] < 1e-3
    assert s["final_time_s"] == 10.0
    for k in ("max_abs_tau_Nm", "max_abs_speed_rad_s", "max_abs_power_W"):
        assert len(s[k]) == 3
    # The spec's back-of-envelope: torques of a few tenths of a N m, powers under 1 W.
    assert max(s["max_abs_tau_Nm"]) < 1.0 and max(s["max_abs_power_W"]) < 1.0
    for png in ("path", "torques", "wheel_speeds", "platform", "power"):
        assert (out / f"{png}.png").stat().st_size > 1000


def test_csv_conventions(loose):
    _, s, out = loose
    header = (out / "solution.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]"
    assert {"tau7 [N m]", "tau8 [N m]", "tau9 [N m]", "power7 [W]", "q4 [rad]"} <= set(header)
    cols = read_csv(out / "solution.csv")
    assert len(cols["t"]) == 1001
    np.testing.assert_allclose(np.diff(cols["t"]), 0.01, atol=1e-12)
    assert np.max(np.abs(cols["tau7"])) == pytest.approx(s["max_abs_tau_Nm"][0])
    np.testing.assert_allclose(cols["power8"], cols["tau8"] * cols["dq8"], atol=1e-9)


def test_solution_file_samples_and_restarts(loose, tmp_path):
    _, _, out = loose
    res = OcpResult.load(out / "solution.npz")
    # The polynomial passes through the mesh and state points.
    np.testing.assert_allclose(res.sample(res.t), res.X, atol=1e-9)
    h = np.diff(res.t)
    ts = res.t[:-1, None] + h[:, None] * np.array([0.15505103, 0.64494897])[None, :]
    np.testing.assert_allclose(res.sample(ts.ravel()), res.Xs[:, :2].reshape(-1, 18), atol=1e-7)
    # Restart from the file: converges at once to the same plan.
    data = yaml.safe_load((PROBLEMS / "s_curve_tracking.yaml").read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    data["guess"] = {"kind": "file", "file": str(out / "solution.npz")}
    path = tmp_path / "restart.yaml"
    path.write_text(yaml.safe_dump(data))
    rc, s = _run(path, tmp_path / "out")
    assert rc == 0 and s["iterations"] <= 3
    assert s["objective"] == pytest.approx(res.objective, rel=1e-6)


def test_tight_limit_binds_and_holds(loose, tight):
    rc, s, out = tight
    assert rc == 0 and s["success"] and s["certificate"]["passed"]
    res = OcpResult.load(out / "solution.npz")
    tau_max = 0.1
    # IPOPT keeps bounds within its bound_relax_factor (1e-8 relative).
    assert np.max(np.abs(res.U)) <= tau_max * (1 + 1e-7)
    assert np.max(np.abs(res.U)) > 0.999 * tau_max  # the limit binds
    # Re-simulation under the plan's torques stays on the plan.
    sim = simulate_sf(SphereRobot(), res.X[0], res.t, res.U)
    assert np.max(np.hypot(*(sim.X[:, XY] - res.X[:, XY]).T)) < 1e-3
    assert s["tracking_rms_m"] > 10 * loose[1]["tracking_rms_m"]


def test_failed_solve_writes_outputs_exit_1(tmp_path, capsys):
    """Rest at the origin to (5, 0) m at rest in 1 s with 0.05 N m: out of reach."""
    data = {
        "name": "unreachable",
        "horizon": {"duration": 1.0},
        "discretisation": {"scheme": "radau", "N": 10, "degree": 2},
        "cost": {"effort": 1.0},
        "limits": {"tau_max": 0.05},
        "initial": {"preset": "zero"},
        "final": {"preset": "rest", "x": 5.0, "y": 0.0},
        "guess": {"kind": "straight"},
        "solver": {"max_iter": 1000, "compile": False},
    }
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    rc = main(["solve", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] is False and s["status"] == "Infeasible_Problem_Detected"
    assert s["status"] in err and len(err.strip().splitlines()) == 1
    assert (out / "solution.npz").is_file() and (out / "solution.csv").is_file()


def test_problem_from_api_matches_cli(loose):
    """The library path gives what the CLI wrote (no compilation: the VM)."""
    from sphere_ocp.ocp.solving.solver import solve

    p = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    res = solve(p.replace(solver=p.solver.__class__(compile=False)), verbose=False)
    assert res.success
    assert res.objective == pytest.approx(loose[1]["objective"], rel=1e-6)


def _short_s_curve(robot, **limits_and_cost):
    from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
    from sphere_ocp.ocp.problem.reference import Reference, spec_initial_state
    from sphere_ocp.ocp.problem.sections import (
        CostWeights,
        Discretisation,
        Horizon,
        Limits,
        SolverOptions,
        fixed,
    )

    ref = Reference()
    X0 = spec_initial_state(robot, ref)
    return OcpProblem(
        name="short",
        horizon=Horizon(duration=3.0),
        discretisation=Discretisation(N=30, degree=3),
        limits=Limits(tau_max=1.0, power_max=limits_and_cost.get("power_max")),
        cost=CostWeights(tracking=1e3, effort=1e-2, work=limits_and_cost.get("work", 0.0)),
        reference=ref,
        initial=fixed(zip(STATE_NAMES, X0, strict=True)),
        solver=SolverOptions(compile=False),
    )


def _positive_work(res) -> tuple[float, np.ndarray]:
    t = np.linspace(0.0, res.final_time, 3001)
    power = res.controls(t) * res.sample(t)[:, 15:18]
    return float(np.trapezoid(np.maximum(power, 0.0).sum(axis=1), t)), power


def test_power_limit_and_work_cost(paper_robot):
    from sphere_ocp.ocp.solving.solver import solve

    free = solve(_short_s_curve(paper_robot), paper_robot, verbose=False)
    w_free, p_free = _positive_work(free)
    assert np.max(np.abs(p_free)) > 0.3  # without a limit the peak power is above 0.3 W
    # A 0.15 W limit binds at the constrained points and holds (to 2 %) in between.
    lim = solve(_short_s_curve(paper_robot, power_max=0.15), paper_robot, verbose=False)
    assert lim.success and lim.certificate.passed
    pts = np.concatenate([lim.X[:-1, None, WHEEL_RATES], lim.Xs[:, :, WHEEL_RATES]], axis=1)
    p_pts = lim.U[:, None, :] * pts
    assert 0.1499 < np.max(np.abs(p_pts)) <= 0.15 * (1 + 1e-6)
    assert np.max(np.abs(_positive_work(lim)[1])) < 0.15 * 1.02
    # Weighting positive work (slack formulation) lowers it.
    wk = solve(_short_s_curve(paper_robot, work=1.0), paper_robot, verbose=False)
    assert wk.success and wk.certificate.passed
    assert _positive_work(wk)[0] < 0.8 * w_free


def test_user_mesh(paper_robot):
    """A graded mesh (finer at the start) solves, and its time grid is the user's."""
    import dataclasses

    from sphere_ocp.ocp.solving.solver import solve

    pb = _short_s_curve(paper_robot)
    frac = np.linspace(0.0, 1.0, 31) ** 1.5
    pb = pb.replace(discretisation=dataclasses.replace(pb.discretisation, mesh=tuple(frac)))
    res = solve(pb, paper_robot, verbose=False)
    assert res.success and res.certificate.passed
    np.testing.assert_allclose(res.t, 3.0 * frac, atol=1e-12)


def test_certificate_schema():
    """A certificate has a field per criterion of the schema, and its summary has the schema's
    keys in order."""
    from sphere_ocp.ocp.solving.certificate import THRESHOLDS
    from sphere_ocp.ocp.solving.result import Certificate
    from sphere_ocp.schema import CERTIFICATE_CRITERIA, CERTIFICATE_THRESHOLDS

    assert THRESHOLDS is CERTIFICATE_THRESHOLDS
    assert tuple(THRESHOLDS) == CERTIFICATE_CRITERIA
    figures = {k: 0.5 * v for k, v in THRESHOLDS.items()}
    cert = Certificate(**figures)
    summary = cert.summary()
    assert tuple(summary) == CERTIFICATE_SUMMARY_KEYS
    assert summary["passed"] is True
    assert summary["thresholds"] == {**CERTIFICATE_THRESHOLDS, "max_midpoint_residual": None}
    assert all(summary[k] == figures[k] for k in CERTIFICATE_CRITERIA)


def test_certificate_rejects_a_coarse_mesh(paper_robot):
    """Implicit Euler on 10 intervals over 3 s: the plan is off the true motion (kept on
    its mesh); by default that plan is refined until it certifies."""
    import dataclasses

    from sphere_ocp.ocp.solving.solver import solve

    pb = _short_s_curve(paper_robot)
    coarse = dataclasses.replace(pb.discretisation, N=10, degree=1, refine=False)
    res = solve(pb.replace(discretisation=coarse), paper_robot, verbose=False)
    assert res.success
    assert not res.certificate.passed
    assert res.certificate.max_dev_xy_m > 1e-3
    refined = solve(pb.with_discretisation(N=10, degree=1), paper_robot, verbose=False)
    assert refined.certificate.passed and refined.mesh_refinement["automatic"]
    assert refined.mesh_refinement["mesh_rounds"] >= 2


def test_csv_reference_matches_analytic(paper_robot, tmp_path):
    """The S-curve given as a 100 Hz table (kinematic initial guess) gives the same plan."""
    import dataclasses

    from sphere_ocp.io import write_csv
    from sphere_ocp.ocp.problem.reference import Heading, Reference
    from sphere_ocp.ocp.problem.sections import Guess
    from sphere_ocp.ocp.solving.solver import solve

    pb = _short_s_curve(paper_robot)
    t = np.linspace(0.0, 3.0, 301)
    ref = pb.reference.evaluate(t)
    cols = [("t", "s", t), ("x", "m", ref[:, 0]), ("y", "m", ref[:, 1]), ("q4", "rad", ref[:, 2])]
    path = write_csv(tmp_path / "ref.csv", cols)
    cols = read_csv(path)
    table = Reference(kind="table", t=tuple(cols["t"]), x=tuple(cols["x"]), y=tuple(cols["y"]),
                      q4=tuple(cols["q4"]), source=str(path))  # fmt: skip
    analytic = solve(pb, paper_robot, verbose=False, certificate=False)
    # the table's q4 column holds the paper's heading, as the S-curve's default does
    tab = solve(dataclasses.replace(pb, reference=table, guess=Guess(kind="reference"),
                                    heading=Heading(kind="shell_q4")),
                paper_robot, verbose=False, certificate=False)  # fmt: skip
    assert analytic.success and tab.success
    np.testing.assert_allclose(tab.X[:, XY], analytic.X[:, XY], atol=1e-5)
    np.testing.assert_allclose(tab.U, analytic.U, atol=2e-3)


def test_ipopt_options_follow_the_problem():
    """The energy cases' multiplier step and MUMPS' ordering go where they were measured
    (``sphere_ocp.ocp.solving.solver``): minimum energy over a fixed horizon only; QAMD for the
    condensed form, METIS for the lifted one."""
    energy = load_problem(PROBLEMS / "point_to_point_min_energy.yaml")
    assert energy.cost.work > 0 and not energy.horizon.free
    assert ipopt_options(energy)["ipopt.alpha_for_y"] == "min-dual-infeas"
    for name in ("s_curve_tracking.yaml", "point_to_point_min_time.yaml"):
        assert "ipopt.alpha_for_y" not in ipopt_options(load_problem(PROBLEMS / name))
    tracking = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    assert tracking.solver.transcription == "condensed"  # the default
    assert ipopt_options(tracking)["ipopt.mumps_pivot_order"] == 6
    lifted = tracking.replace(solver=dataclasses.replace(tracking.solver, transcription="lifted"))
    assert ipopt_options(lifted)["ipopt.mumps_pivot_order"] == 5
    spral = tracking.replace(solver=dataclasses.replace(tracking.solver, linear_solver="spral"))
    assert "ipopt.mumps_pivot_order" not in ipopt_options(spral)


def test_mu_globalization_follows_the_problem():
    """``solver.mu_globalization: auto`` keeps IPOPT's default (``obj-constr-filter``)
    when tracking and never falls back to the monotone barrier point to point; a set value
    wins; a value IPOPT does not know is a ConfigError naming the key."""
    key = "ipopt.adaptive_mu_globalization"
    tracking = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    assert tracking.reference is not None and tracking.solver.mu_globalization == "auto"
    assert ipopt_options(tracking)[key] == "obj-constr-filter"
    for name in ("point_to_point_min_time.yaml", "point_to_point_min_energy.yaml"):
        p2p = load_problem(PROBLEMS / name)
        assert p2p.reference is None
        assert ipopt_options(p2p)[key] == "never-monotone-mode"
        own = p2p.replace(solver=dataclasses.replace(p2p.solver, mu_globalization="kkt-error"))
        assert ipopt_options(own)[key] == "kkt-error"
    with pytest.raises(ConfigError, match="never-monotone-mode") as err:
        dataclasses.replace(tracking.solver, mu_globalization="monotone")
    assert err.value.key == "solver.mu_globalization"


def test_mu_globalization_from_a_file(tmp_path, capsys):
    """The key is read from a problem file; a bad value exits 2 with one message that
    names the file, the key and the values expected."""
    data = yaml.safe_load((PROBLEMS / "point_to_point_min_time.yaml").read_text())
    data["robot"] = str(PROBLEMS / data["robot"]) if "robot" in data else None
    data = {k: v for k, v in data.items() if v is not None}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({**data, "solver": {"mu_globalization": "kkt-error"}}))
    assert load_problem(path).solver.mu_globalization == "kkt-error"
    path.write_text(yaml.safe_dump({**data, "solver": {"mu_globalization": "fast"}}))
    rc = main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "p.yaml" in err and "solver.mu_globalization" in err and "kkt-error" in err
