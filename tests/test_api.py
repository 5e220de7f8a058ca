"""The planning API (:mod:`sphere_ocp.api`): ``from sphere_ocp import Problem, solve``.

The same input through Python and through a problem file gives the same problem and
the same error; ``to_csv`` writes the CLI's ``solution.csv`` byte for byte; states are
read by name on the mesh and at any time as the CSV samples them.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from support.paths import PROBLEMS

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.model.params import RobotParams
from sphere_ocp.state import INDEX, STATE_NAMES

S_CURVE = PROBLEMS / "s_curve_tracking.yaml"

#: problems/s_curve_tracking.yaml, written in Python.
S_CURVE_SECTIONS = {
    "name": "s_curve_tracking",
    "robot": RobotParams.paper(),
    "horizon": {"duration": 10.0},
    "discretisation": {"scheme": "radau", "N": 100, "degree": 3},
    "reference": {
        "kind": "s_curve",
        "A1": 0.2,
        "A2": 0.1,
        "sigma": 0.01,
        "omega": 0.4 * np.pi,
        "phi": 0.0,
    },  # fmt: skip
    "cost": {"tracking": 1000.0, "effort": 0.01},
    "limits": {"tau_max": 1.0},
    "initial": {"preset": "reference_start"},
}


def test_public_names_are_plain_attributes():
    """``Problem``, ``Result`` and ``solve`` are ordinary names of the package (no lazy
    import), so type checkers and IDEs see them; an unknown name is an AttributeError."""
    import sphere_ocp
    from sphere_ocp import api

    assert sphere_ocp.Problem is api.Problem and sphere_ocp.Result is api.Result
    assert sphere_ocp.solve is api.solve and "__getattr__" not in vars(sphere_ocp)
    assert "__getattr__" not in vars(api.Result)
    with pytest.raises(AttributeError):
        sphere_ocp.no_such_name  # noqa: B018


def _sections(problem):
    return {f.name: getattr(problem, f.name) for f in dataclasses.fields(problem)}


def test_problem_in_python_is_the_problem_file():
    from sphere_ocp import Problem
    from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, load_problem

    py = Problem(**S_CURVE_SECTIONS)
    assert py == Problem.from_yaml(S_CURVE)
    # the planner's view of the file has the same sections; a Problem is one
    assert isinstance(py, OcpProblem) and _sections(py) == _sections(load_problem(S_CURVE))


def test_one_problem_class_with_typed_sections():
    """``sphere_ocp.Problem`` is the planner's problem (its typed sections) with
    ``solve``; sections given typed and given as mappings make the same problem."""
    from sphere_ocp import CostWeights, Horizon, Limits, Problem, Reference
    from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
    from sphere_ocp.sim.reference import SCurve

    # copyreg adds __slotnames__ to a class once one of its instances is pickled or
    # copied (an earlier test in this process may have).
    assert Problem.__mro__[1] is OcpProblem and set(vars(Problem)) <= {
        "__doc__", "__module__", "solve", "__static_attributes__", "__firstlineno__",
        "__slotnames__",
    }  # fmt: skip
    typed = Problem(
        name="s_curve_tracking", horizon=Horizon(duration=10.0),
        reference=Reference(kind="s_curve", s_curve=SCurve()),
        cost=CostWeights(tracking=1000.0, effort=0.01), limits=Limits(tau_max=1.0),
        initial={"preset": "reference_start"},
    )  # fmt: skip
    assert typed == Problem(**S_CURVE_SECTIONS)
    for name, kind in (("horizon", Horizon), ("cost", CostWeights), ("limits", Limits),
                       ("reference", Reference)):  # fmt: skip
        assert isinstance(getattr(typed, name), kind)


def test_with_methods_return_new_problems():
    from sphere_ocp import Problem

    p = Problem.from_yaml(S_CURVE)
    q = p.with_limits(tau_max=0.3, speed_max=25.0)
    assert (q.limits.tau_max, q.limits.speed_max) == (0.3, 25.0)
    assert p.limits.tau_max == 1.0 and p.limits.speed_max is None
    assert q.with_limits(speed_max=None).limits.speed_max is None
    assert p.with_N(40).discretisation.N == 40 and p.discretisation.N == 100
    assert p.with_horizon(12.0).horizon.duration == 12.0
    assert p.with_cost(effort=0.5).cost == dataclasses.replace(p.cost, effort=0.5)
    assert p.with_solver(max_iter=7).solver.max_iter == 7
    free = Problem.from_yaml(PROBLEMS / "point_to_point_min_time.yaml")
    fixed = free.replace(horizon={"duration": 6.0}, cost={"effort": 1.0})
    assert fixed.horizon.duration == 6.0 and not fixed.horizon.free
    # no guess given: the planner derives one (routes.guess_horizon); the horizon alone
    # falls back to the middle of its bounds
    assert free.with_horizon(min=2.0, max=9.0).horizon.guess is None
    assert free.with_horizon(min=2.0, max=9.0).horizon.initial == 5.5
    assert free.with_horizon(min=2.0, max=9.0, guess=3.0).horizon.initial == 3.0
    # a new problem is validated as a whole, as a file would be
    with pytest.raises(ConfigError) as exc:
        free.with_horizon(6.0)  # the time cost needs a free horizon
    assert exc.value.key == "cost.time"


#: (sections changed, the dotted key the error names): each bad in its own way.
BAD_INPUTS = [
    ({"limits": {"tau_max": -1.0}}, "limits.tau_max"),
    ({"limits": {"torque": 1.0}}, "limits.torque"),
    ({"horizon": {"duration": 10.0, "min": 1.0}}, "horizon"),
    ({"discretisation": {"N": 0}}, "discretisation.N"),
    ({"reference": {"kind": "spiral"}}, "reference.kind"),
    ({"reference": {"kind": "circle", "radius": -1.0, "speed": 0.2}}, "reference.radius"),
    ({"cost": {"tracking": 0.0, "effort": 0.0}}, "cost"),
    ({"initial": {"q9": "fast"}}, "initial.q9"),
    ({"robot": {"r": 0.3}}, None),
    ({"heading": {"kind": "north"}}, "heading.kind"),
    # three waypoints at 0.3 m/s take about 10.3 s, not the horizon's 10 s
    (
        {"reference": {"kind": "waypoints", "speed": 0.3, "points": [[0, 0], [1, 0], [2, 1]]}},
        "horizon.duration",
    ),  # fmt: skip
]


@pytest.mark.parametrize(("changes", "key"), BAD_INPUTS)
def test_api_and_yaml_give_the_same_error(tmp_path, changes, key):
    from sphere_ocp import Problem

    sections = {k: v for k, v in S_CURVE_SECTIONS.items() if k != "robot"}
    sections.update(changes)
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(sections))
    with pytest.raises(ConfigError) as from_file:
        Problem.from_yaml(f)
    with pytest.raises(ConfigError) as from_python:
        Problem(**sections)
    a, b = from_file.value, from_python.value
    assert (a.key, a.reason) == (b.key, b.reason)
    if key is not None:
        assert a.key == key
    assert str(a).startswith(str(f)) and "<problem>" in str(b)
    # and changing a good problem into the bad one, too
    good = Problem.from_yaml(S_CURVE)
    with pytest.raises(ConfigError) as changed:
        good.replace(**changes)
    assert (changed.value.key, changed.value.reason) == (a.key, a.reason)


def test_unknown_section_is_refused():
    from sphere_ocp import Problem

    # the constructor's keywords are the sections: Python's own error names the typo
    with pytest.raises(TypeError, match="'limit'"):
        Problem(limit={"tau_max": 1.0})  # type: ignore[call-arg]
    with pytest.raises(ConfigError, match="key 'limit': unknown key") as exc:
        Problem.from_mapping({"limit": {"tau_max": 1.0}})
    assert exc.value.key == "limit"
    with pytest.raises(ConfigError, match="unknown section 'limit'") as exc:
        Problem.from_yaml(S_CURVE).replace(limit={"tau_max": 1.0})
    assert exc.value.key == "limit"


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The S-curve at N = 50 through the CLI (quiet) and through the API."""
    from sphere_ocp import Problem, solve
    from sphere_ocp.cli import main

    out = tmp_path_factory.mktemp("cli") / "run"
    rc = main(["solve", str(S_CURVE), "--out", str(out), "--N", "50", "--quiet", "--no-report"])
    assert rc == 0
    problem = Problem.from_yaml(S_CURVE).with_N(50)
    return out, problem, solve(problem)


@pytest.mark.slow
def test_solve_is_quiet_unless_asked(capfd):
    from sphere_ocp import Problem, solve

    p = Problem.from_yaml(S_CURVE).with_N(10).with_solver(max_iter=3)
    solve(p, certificate=False)
    quiet = capfd.readouterr().out
    solve(p, verbose=True, certificate=False)
    loud = capfd.readouterr().out
    assert "iter" not in quiet and "Ipopt" not in quiet
    assert "iter" in loud and "Ipopt" in loud


@pytest.mark.slow
def test_to_csv_is_the_cli_solution_csv(coarse, tmp_path):
    out, _, result = coarse
    mine = result.to_csv(tmp_path / "plan.csv")
    assert mine.read_bytes() == (out / schema.SOLUTION_CSV).read_bytes()


@pytest.mark.slow
def test_states_by_name_on_the_mesh_and_at_any_time(coarse):
    out, _, r = coarse
    assert r.passed
    assert np.array_equal(r.time, r.t) and np.array_equal(r.torques, r.U)
    for name in STATE_NAMES:
        assert np.array_equal(r.state(name), r.X[:, INDEX[name]])
    cols = read_csv(out / schema.SOLUTION_CSV)
    t = cols["t"]
    for name in ("x", "q2", "dq7", "q4", "q5"):  # the CSV holds 12 significant digits
        assert np.allclose(r.state(name, t), cols[name], rtol=1e-11, atol=1e-15)
    assert np.allclose(r.torque(t), np.column_stack([cols[c] for c in schema.TORQUE_COLUMNS]))
    # between the CSV's rows: the interpolant lies between its neighbouring rows' values
    # give or take their curvature (the 100 Hz rows, 10 ms apart)
    tm = np.array([0.123, 4.5678])
    y = cols["y"]
    k = np.searchsorted(t, tm) - 1
    lin = y[k] + (y[k + 1] - y[k]) * (tm - t[k]) / (t[k + 1] - t[k])
    assert np.allclose(r.state("y", tm), lin, rtol=0, atol=1e-6)
    assert not np.allclose(r.state("y", tm), lin, rtol=0, atol=0)  # not the rows' line
    with pytest.raises(KeyError, match="unknown state 'q10'"):
        r.state("q10")
    # the reference on the same times: the CSV's x_ref, y_ref columns (12 digits)
    for name in ("x", "y"):
        assert np.allclose(r.reference(name, t), cols[f"{name}_ref"], rtol=1e-11, atol=1e-12)
    assert r.reference("x").shape == r.time.shape
    with pytest.raises(KeyError, match="allowed: x, y"):
        r.reference("z")


@pytest.mark.slow
def test_summary_certificate_and_save(coarse, tmp_path):
    out, problem, r = coarse
    cli = json.loads((out / schema.SUMMARY_FILE).read_text())
    mine = r.summary
    assert tuple(mine) == schema.SOLVE_SUMMARY_KEYS
    for k in ("objective", "iterations", "max_abs_tau_Nm", *schema.ENERGY_SUMMARY_KEYS):
        assert mine[k] == cli[k]
    assert r.certificate is r.raw.certificate and r.certificate.passed
    paths = r.save(tmp_path / "saved", report=False)
    for name in (schema.SOLUTION_CSV, schema.SOLUTION_NPZ, schema.SUMMARY_FILE,
                 schema.SOLVE_INFO_FILE, schema.PROBLEM_FILE):  # fmt: skip
        assert (tmp_path / "saved" / name).is_file()
    assert paths["csv"].read_bytes() == (out / schema.SOLUTION_CSV).read_bytes()
    from sphere_ocp import Problem

    again = Problem.from_yaml(tmp_path / "saved" / schema.PROBLEM_FILE)
    assert again.discretisation.N == 50 and again.reference == problem.reference


@pytest.mark.slow
def test_result_loads_from_its_directory(coarse, tmp_path):
    """``Result.load`` reads what ``sphere-ocp solve`` wrote: the same plan, states and
    summary figures as the solve in memory; a directory without a result is refused,
    naming it."""
    from sphere_ocp import Result
    from sphere_ocp.errors import ConfigError

    out, problem, r = coarse
    back = Result.load(out)
    assert back.problem.reference == problem.reference
    assert np.array_equal(back.X, r.X) and np.array_equal(back.torques, r.torques)
    t = np.array([0.5, 3.25])
    assert np.allclose(back.state("q2", t), r.state("q2", t), rtol=0, atol=1e-14)
    assert back.objective == r.objective and back.passed == r.passed
    assert back.summary["tracking_rms_m"] == r.summary["tracking_rms_m"]
    with pytest.raises(ConfigError, match="solution.npz") as err:
        Result.load(tmp_path)
    assert str(tmp_path) in str(err.value)


@pytest.mark.slow
def test_problem_built_in_python_solves_and_saves(tmp_path):
    from sphere_ocp import Problem, solve

    p = Problem(
        name="short_line",
        horizon={"duration": 4.0},
        discretisation={"N": 20},
        reference={"kind": "line", "speed": 0.2, "ramp_s": 1.0},
        cost={"tracking": 1000.0, "effort": 0.01},
        initial={"preset": "reference_start"},
    )
    r = p.solve()
    assert r.passed and r.success and r.status == "Solve_Succeeded"
    assert r.iterations == r.raw.iterations and r.objective == r.raw.objective
    assert r.final_time == pytest.approx(4.0)
    # a line of 0.2 m/s with ramps of 1 s: 0.2 * (4 - 1) m at the end
    assert r.state("x")[-1] == pytest.approx(0.2 * 3.0, abs=2e-3)
    assert np.allclose(r.reference("y"), 0.0)  # the line runs along x
    assert np.array_equal(solve(p).X, r.X)  # sphere_ocp.solve(problem) is the same
    r.save(tmp_path / "line", report=False)
    text = (tmp_path / "line" / schema.PROBLEM_FILE).read_text()
    assert text.startswith("# The problem as solved: short_line, built in Python.")
    again = Problem.from_yaml(tmp_path / "line" / schema.PROBLEM_FILE)
    assert again.reference == p.reference and again.cost == p.cost
