"""Structure design by optimisation (sphere_ocp.design): the design file, the design NLP
against a scan of re-solves, the sensitivities against finite differences, and the
CLI's exits.

The scenario is a 4 s circle on 20 trapezoidal intervals, driven by the catalog's 30 W
motor through a two-stage gearhead."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from support.paths import PROBLEMS, ROOT

from sphere_ocp import cli
from sphere_ocp.design.nlp import DesignNlp
from sphere_ocp.design.sensitivity import ScenarioSensitivity
from sphere_ocp.design.spec import load_design
from sphere_ocp.errors import ConfigError

SCENARIO = f"""\
name: small_circle
robot: {PROBLEMS / "robot_paper.yaml"}
horizon: {{duration: 4.0}}
discretisation: {{scheme: trapezoidal, N: 20}}
reference: {{kind: circle, radius: 0.5, speed: 0.4, ramp_s: 1.0, direction: right}}
cost: {{tracking: 1000.0, effort: 0.01}}
limits: {{tau_max: 1.0}}
initial: {{preset: reference_start}}
"""

MOTOR = (f"motor: {{catalog: {PROBLEMS / 'motors.yaml'}, name: bldc_24v_30w, "
         "gearhead: planetary_2stage}\n")  # fmt: skip


def _files(tmp_path: Path, variables: str, objective: str = "rms_torque",
           scenario: str = SCENARIO, extra: str = "") -> Path:  # fmt: skip
    (tmp_path / "scenario.yaml").write_text(scenario)
    design = (f"name: small\nrobot: {PROBLEMS / 'robot_paper.yaml'}\n{MOTOR}"
              f"variables:\n{variables}scenarios:\n  - file: scenario.yaml\n"
              f"objective: {objective}\n{extra}")  # fmt: skip
    path = tmp_path / "design.yaml"
    path.write_text(design)
    return path


RATIO = "  ratio: {lower: 5, upper: 60, start: 14}\n"


@pytest.mark.slow
def test_one_variable_design_meets_a_fine_scan_of_re_solves(tmp_path):
    """The gear ratio alone: the design NLP's optimum is the best of a scan of the same
    NLP re-solved at fixed ratios (a 1-D scan, fine around its minimum)."""
    spec = load_design(_files(tmp_path, RATIO))
    nlp = DesignNlp(spec)
    solver = nlp.solver()
    lbx, ubx = nlp.bounds()
    x0 = nlp.start_vector()
    lam_g0, lam_x0 = nlp.start_duals()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg, lam_g0=lam_g0,
                 lam_x0=lam_x0)  # fmt: skip
    assert solver.stats()["success"]
    x = np.array(sol["x"]).ravel()
    best_ratio, best_f = nlp.values(x)["ratio"], float(sol["f"])

    def at(ratio: float) -> float:
        lo, hi = nlp.bounds({"ratio": ratio})
        s = solver(x0=nlp.start_vector({"ratio": ratio}), lbx=lo, ubx=hi, lbg=nlp.lbg,
                   ubg=nlp.ubg)  # fmt: skip
        assert solver.stats()["success"], ratio
        return float(s["f"])

    coarse = np.linspace(5, 60, 12)
    fc = [at(g) for g in coarse]
    k = int(np.argmin(fc))
    fine = np.linspace(coarse[max(k - 1, 0)], coarse[min(k + 1, 11)], 41)
    ff = [at(g) for g in fine]
    j = int(np.argmin(ff))
    assert best_f <= min(ff) + 1e-7 * abs(min(ff))
    assert abs(best_ratio - fine[j]) <= 2 * (fine[1] - fine[0])
    # The objective is not flat there: the scan's neighbours cost more.
    assert max(ff[max(j - 5, 0)], ff[min(j + 5, 40)]) > best_f


@pytest.mark.slow
def test_sensitivities_agree_with_central_differences_of_re_solves(tmp_path):
    """dJ*/dtheta and the RMS and energy requirements' derivatives, from the KKT
    conditions, against central differences of full re-solves at L1 = 0.1 m, with
    steps inside the active set's reach (Sensitivity.radius)."""
    spec = load_design(_files(tmp_path, RATIO))
    pb = spec.problems_at({"ratio": 14.0, "L1": 0.1})[0]
    ss = ScenarioSensitivity(pb)
    s = ss.sensitivity()
    assert s.success
    assert not s.one_sided  # the active rows are independent
    for par in ("L1", "alpha_deg", "ratio", "m1", "J_B2"):
        h = 1e-4 * abs(s.theta[par])
        assert s.radius[par] is None or s.radius[par] > h, par  # the step stays in reach
        up = ss.sensitivity({par: s.theta[par] + h})
        dn = ss.sensitivity({par: s.theta[par] - h})
        assert up.radius[par] is None or up.radius[par] > h, par
        for name in ("objective", "rms_torque_8", "energy"):
            fd = (up.values[name] - dn.values[name]) / (2 * h)
            an = s.gradients[name][par]
            assert an == pytest.approx(fd, rel=1e-4, abs=1e-9 * max(1.0, abs(fd))), (par, name)


@pytest.mark.parametrize(
    ("variables", "key"),
    [
        ("  stroke: {lower: 0, upper: 1, start: 0.5}\n", "variables.stroke"),
        ("  L1: {lower: 0.2, upper: 0.1, start: 0.15}\n", "variables.L1.upper"),
        ("  L1: {lower: 0.1, upper: 0.2, start: 0.3}\n", "variables.L1.start"),
        ("  L1: {lower: 0.1, upper: 0.2}\n", "variables.L1"),
        ("  alpha_deg: {lower: 10, upper: 89, start: 80}\n", "variables.alpha_deg.start"),
    ],
)
def test_bad_variables_exit_2_naming_the_key(tmp_path, capsys, variables, key):
    path = _files(tmp_path, variables)
    code = cli.main(["design", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert key in err and str(path) in err
    assert not (tmp_path / "out").exists()


def test_a_missing_scenario_file_exits_2(tmp_path, capsys):
    path = _files(tmp_path, RATIO)
    path.write_text(path.read_text().replace("file: scenario.yaml", "file: nowhere.yaml"))
    code = cli.main(["design", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "scenarios[0].file" in err and "nowhere.yaml" in err


def test_an_unknown_objective_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="objective.torque"):
        load_design(_files(tmp_path, RATIO, objective="torque"))


def test_the_time_objective_needs_a_free_horizon(tmp_path):
    with pytest.raises(ConfigError, match="objective.time"):
        load_design(_files(tmp_path, RATIO, objective="time"))


INFEASIBLE = f"""\
name: too_weak
robot: {PROBLEMS / "robot_paper.yaml"}
horizon: {{duration: 2.0}}
discretisation: {{scheme: trapezoidal, N: 16}}
cost: {{effort: 1.0}}
limits: {{tau_max: 1.0}}
initial: {{preset: zero}}
final: {{preset: rest, x: 2.0}}
"""


@pytest.mark.slow
def test_bounds_that_make_the_scenario_infeasible_exit_1_with_what_it_has(tmp_path, capsys):
    """2 m in 2 s from rest to rest through a ratio of at most 1.2: the current limit
    (1.2 x 0.81 x 0.0255 x 5 = 0.12 N m at the wheel) cannot do it."""
    path = _files(tmp_path, "  ratio: {lower: 1.0, upper: 1.2, start: 1.1}\n",
                  scenario=INFEASIBLE)  # fmt: skip
    out = tmp_path / "out"
    code = cli.main(["design", str(path), "--out", str(out)])
    assert code == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is False
    assert summary["variables"][0]["name"] == "ratio"
    assert (out / "design_history.csv").is_file() and (out / "report.md").is_file()


def test_the_readme_design_command_names_a_valid_design_file():
    text = (ROOT / "README.md").read_text()
    files = re.findall(r"sphere-ocp design (problems/\S+\.yaml) --out", text)
    assert files, "the README shows no design command"
    for f in files:
        spec = load_design(ROOT / f)
        assert spec.scenarios and spec.variables


def test_a_singular_kkt_system_from_dependent_active_rows_is_solved_exactly(monkeypatch):
    # Three active rows, the first two the same: the primal step is unique, the
    # multipliers are not, and K is singular. A regularisation large enough to be
    # visible (1e-4) leaves the answer exact only if it is refined away.
    import casadi as ca

    from sphere_ocp.design import sensitivity
    from sphere_ocp.design.sensitivity import _solve_checked

    monkeypatch.setattr(sensitivity, "REG_SHARE", 1e-4)

    H = np.diag([2.0, 3.0, 1.0])
    A = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    K = np.block([[H, A.T], [A, np.zeros((3, 3))]])
    dx = np.array([0.5, -0.2, 0.7])  # the unique primal answer for this right-hand side
    lam = np.array([0.3, 0.1, -0.4])
    rhs = K @ np.r_[dx, lam]
    out, residual, singular, other = _solve_checked(
        ca.sparsify(ca.DM(K)), ca.DM(rhs), nx_primal=3, second=True
    )
    assert singular
    assert np.allclose(np.array(other).ravel()[:3], dx, atol=1e-10)  # a consistent system
    out = np.array(out).ravel()
    assert residual < 1e-10
    assert np.allclose(out[:3], dx, atol=1e-10)
    assert np.isclose(out[3] + out[4], lam[0] + lam[1], atol=1e-10)


def _toy_derivatives(f, g, x, theta, theta0, lbg, ubg):
    """Solve a toy NLP in ``x`` at ``theta0`` with IPOPT and take kkt_derivatives."""
    import casadi as ca

    from sphere_ocp.design.sensitivity import kkt_derivatives

    lam = ca.SX.sym("lam", g.size1())
    lag = f + ca.dot(lam, g)
    nlp = {"x": x, "p": theta, "f": f, "g": g}
    solver = ca.nlpsol("toy", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0,
                                              "ipopt.tol": 1e-12})  # fmt: skip
    sol = solver(x0=np.zeros(x.size1()), p=theta0, lbg=lbg, ubg=ubg)
    assert solver.stats()["success"]
    parts = ca.Function("parts", [x, theta, lam], [
        ca.hessian(lag, x)[0], ca.jacobian(ca.gradient(lag, x), theta), ca.jacobian(g, x),
        ca.jacobian(g, theta), ca.gradient(lag, theta)])  # fmt: skip
    xs, lg = np.array(sol["x"]).ravel(), np.array(sol["lam_g"]).ravel()
    gs = np.array(ca.Function("g", [x, theta], [g])(xs, theta0)).ravel()
    inf = np.full(x.size1(), np.inf)
    bounds = (np.asarray(lbg, float), np.asarray(ubg, float))
    lam_x = np.array(sol["lam_x"]).ravel()
    return kkt_derivatives(parts(xs, theta0, lg), xs, gs, lg, lam_x, bounds, (-inf, inf))


def test_the_active_sets_reach_is_where_a_row_or_a_multiplier_meets_its_bound():
    # min (x - t1)^2 + (y - t2)^2, x >= 1, y <= 2.5, at t = (0, 2): x = 1 held by its
    # row (multiplier -2(1 - t1), zero at t1 = 1), y = t2 free until t2 = 2.5.
    import casadi as ca

    x, t = ca.SX.sym("x", 2), ca.SX.sym("t", 2)
    f = (x[0] - t[0]) ** 2 + (x[1] - t[1]) ** 2
    k = _toy_derivatives(f, x, x, t, [0.0, 2.0], [1.0, -np.inf], [np.inf, 2.5])
    assert np.allclose(k["dfdp"], [-2.0, 0.0], atol=1e-8)  # v = (1 - t1)^2
    assert np.allclose(k["dxdp"], [[0.0, 0.0], [0.0, 1.0]], atol=1e-8)
    assert np.allclose(k["radius"], [1.0, 0.5], rtol=1e-6)
    assert k["one_sided"] is None


def test_a_kink_from_dependent_active_rows_gives_both_one_sided_derivatives():
    # min x with x >= t and x >= -t: v(t) = |t|. At t = 0 both rows hold x = 0, their
    # multipliers are any pair summing to -1, and v's derivatives are -1 and +1.
    import casadi as ca

    x, t = ca.SX.sym("x"), ca.SX.sym("t")
    k = _toy_derivatives(x, ca.vertcat(x - t, x + t), x, t, [0.0], [0.0, 0.0],
                         [np.inf, np.inf])  # fmt: skip
    assert k["one_sided"] is not None
    assert np.allclose(k["one_sided"][:, 0], [-1.0, 1.0], atol=1e-8)
    assert k["dfdp"][0] == pytest.approx(0.0, abs=1e-6)  # IPOPT's central multipliers
    assert np.allclose(k["dxdp"], 0.0, atol=1e-12)  # x = 0 for every t: dx is determined
    assert k["dxdp_spread"] is None  # solved exactly, not regularised


def test_dependent_active_rows_are_solved_by_least_squares_and_keep_a_weakly_pinned_direction():
    # H = diag(2, 3, 1); rows x1 = 0.5 twice (the second off by 1e-13, as a solve's
    # tolerance leaves dependent rows), and 1e-7 x2 = 0.7e-7, which pins x2 = 0.7
    # however small its row; x3 is free: H's row gives dx3 = -0.3. Stationarity then
    # needs dmu1 + dmu2 = -(2 * 0.5 + 0.1) (the smallest pair: -0.55 each) and
    # 1e-7 dmu3 = -(3 * 0.7 + 0.2).
    import casadi as ca

    from sphere_ocp.design.sensitivity import _least_squares_step

    H = ca.sparsify(ca.DM(np.diag([2.0, 3.0, 1.0])))
    rows = ca.sparsify(ca.DM([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1e-7, 0.0]]))
    Jgp = -np.array([[0.5], [0.5 + 1e-13], [0.7e-7]])
    Hxp = np.array([[0.1], [0.2], [0.3]])
    dx, dmu, rank, null = _least_squares_step(H, rows, Jgp, Hxp, np.array([], dtype=int))
    assert (rank, null) == (2, 1)
    assert np.allclose(dx.ravel(), [0.5, 0.7, -0.3], rtol=1e-12, atol=1e-12)
    assert np.allclose(dmu.ravel(), [-0.55, -0.55, -2.3e7], rtol=1e-9)
    # x3 at a bound instead: it does not move, and its bound's multiplier balances H's row
    dx, dmu, rank, null = _least_squares_step(H, rows, Jgp, Hxp, np.array([2]))
    assert (rank, null) == (2, 0)
    assert np.allclose(dx.ravel(), [0.5, 0.7, 0.0], rtol=1e-12, atol=1e-12)
    assert np.allclose(dmu.ravel(), [-0.55, -0.55, -2.3e7, -0.3], rtol=1e-9)


def test_a_singular_reduced_hessian_gives_the_smallest_step_and_a_warning(caplog):
    # min over x = (x1, x2) with x1 = t twice (dependent rows) and no curvature in x2:
    # the null direction x2 is not determined (not a strict minimum). The step is the
    # smallest, dx2 = 0, and the log says so, rather than the linear algebra failing.
    import casadi as ca

    from sphere_ocp.design.sensitivity import _least_squares_step

    H = ca.sparsify(ca.DM(np.diag([1.0, 0.0])))
    rows = ca.sparsify(ca.DM([[1.0, 0.0], [1.0, 0.0]]))
    Jgp = -np.array([[1.0], [1.0]])
    with caplog.at_level("WARNING", logger="sphere_ocp.design.sensitivity"):
        dx, dmu, rank, null = _least_squares_step(H, rows, Jgp, np.zeros((2, 1)),
                                                  np.array([], dtype=int))  # fmt: skip
    assert (rank, null) == (1, 1)
    assert np.allclose(dx.ravel(), [1.0, 0.0], atol=1e-12)
    assert np.allclose(dmu.ravel(), [-0.5, -0.5], atol=1e-12)  # -(H dx) split evenly
    assert "not positive definite" in caplog.text


def test_the_report_gives_an_objectives_kink_both_ways_and_each_sensitivitys_reach():
    from types import SimpleNamespace

    from sphere_ocp.design.report import design_report

    grads = {"L1": 2.0, "ratio": 0.5}
    sens = {
        "scenario": "move", "kkt_residual": 1e-12,
        "values": {"objective": 1.0, "peak_torque_7": 0.3, "rms_torque_7": 0.1},
        "gradients": {q: grads for q in ("objective", "peak_torque_7", "rms_torque_7", "energy")},
        "kinks": {"peak_torque_7": False, "objective": True},
        "radius": {"L1": 0.005, "ratio": None},
        "one_sided": {"objective": {"L1": [1.0, 3.0], "ratio": [0.5, 0.5]}},
        "spread": {"rms_torque_7": {"L1": 1e-3, "ratio": 1e-9}},
    }  # fmt: skip
    spec = SimpleNamespace(name="s", file="s.yaml", variables=[], objective={"rms_torque": 1.0})
    res = SimpleNamespace(spec=spec, status="Solve_Succeeded", iterations=3, t_solve_s=1.0,
                          t_build_s=1.0, values={}, objective=1.0, plans=None, snapped=None,
                          sensitivities=[sens])  # fmt: skip
    rows = {line.split(" | ")[0]: line for line in design_report(res).splitlines()}
    l1, ratio = rows["| 1 cm more L1"], rows["| a ratio 1 higher"]
    assert "| 0.01 / 0.03 (kink) |" in l1  # backward / forward, per 1 cm
    assert l1.endswith("| +-5 mm |")
    assert "| ~20 |" in l1  # the RMS torque's derivative moves by 1e-3 of 2 between solves
    assert "| 0.5 |" in ratio and "kink" not in ratio and "~" not in ratio
    assert ratio.endswith("| no change ahead |")
