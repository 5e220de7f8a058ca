"""A problem written back as a problem file: :func:`problem_to_mapping` inverts the
parser, so every shipped problem, written out and read again, is the same problem;
typed sections and their mappings make the same problem."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from support.paths import PROBLEMS

from sphere_ocp import (
    Circle,
    ConfigError,
    CostWeights,
    FigureEight,
    Horizon,
    LaneChange,
    Line,
    Obstacle,
    Problem,
    Reference,
)
from sphere_ocp.ocp.problem.mapping import problem_to_mapping
from sphere_ocp.ocp.problem.ocp_problem import load_problem

#: The YAML files of problems/ that are problems (robots, catalogs and sweeps are not).
NOT_PROBLEMS = {"motors.yaml", "robot_compact.yaml", "robot_paper.yaml",
                "sizing_s_curve_speed.yaml", "design_paper.yaml",
                "design_compact.yaml"}  # fmt: skip
#: Folders of problems/ that hold other files (closed-loop scenarios).
NOT_PROBLEM_DIRS = {"scenarios"}
PROBLEM_FILES = sorted(
    p
    for p in PROBLEMS.rglob("*.yaml")
    if p.name not in NOT_PROBLEMS and not NOT_PROBLEM_DIRS & set(p.relative_to(PROBLEMS).parts)
)


def _sections(problem):
    """A problem's sections, the boundary constraints as sets (a preset and the states
    named after it come in the preset's order; a mapping names them in the states')."""
    out = {f.name: getattr(problem, f.name) for f in dataclasses.fields(problem)}
    for name in ("initial", "final"):
        out[name] = set(out[name])
    # the files it read, by where they are (a path may be relative, or through "..")
    ref, motor = problem.reference, problem.motor
    if ref is not None and ref.source:
        out["reference"] = dataclasses.replace(ref, source=str(Path(ref.source).resolve()))
    if motor is not None and motor.catalog:
        out["motor"] = dataclasses.replace(motor, catalog=str(Path(motor.catalog).resolve()))
    if problem.guess.file:
        out["guess"] = dataclasses.replace(
            problem.guess, file=str(Path(problem.guess.file).resolve())
        )
    return out


def test_every_problem_file_is_found():
    assert len(PROBLEM_FILES) >= 25
    assert all("horizon" in p.read_text() or "reference" in p.read_text() for p in PROBLEM_FILES)


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=lambda p: str(p.relative_to(PROBLEMS)))
def test_a_problem_written_out_and_read_again_is_the_same(path, tmp_path):
    problem = load_problem(path)
    mapping = problem_to_mapping(problem)
    # written where no relative name could resolve: every file it names is absolute
    again = Problem.from_mapping(mapping, file=str(tmp_path / "elsewhere" / "p.yaml"))
    assert _sections(again) == _sections(problem)
    # and through a file
    out = again.replace(name=problem.name).to_yaml(tmp_path / "p.yaml")
    assert _sections(Problem.from_yaml(out)) == _sections(problem)


def test_a_problem_read_from_a_file_keeps_its_mapping():
    path = PROBLEMS / "s_curve_tracking.yaml"
    p = Problem.from_yaml(path)
    assert p.file == str(path) and p.to_mapping()["reference"]["kind"] == "s_curve"
    changed = p.with_limits(tau_max=0.3)
    # a changed problem is its sections: no file, the new limit in its mapping
    assert changed.file is None and changed.to_mapping()["limits"] == {"tau_max": 0.3}
    assert type(changed) is Problem and type(p.with_N(40)) is Problem


PATHS = [
    (Circle(radius=0.5, speed=0.3, ramp_s=2.0),
     {"kind": "circle", "radius": 0.5, "speed": 0.3, "ramp_s": 2.0}),
    (Circle(radius=0.4, speed=0.2, direction="right", x0=1.0),
     {"kind": "circle", "radius": 0.4, "speed": 0.2, "direction": "right", "x0": 1.0}),
    (Line(speed=0.4, heading_deg=30.0), {"kind": "line", "speed": 0.4, "heading_deg": 30.0}),
    (FigureEight(size=0.6, speed=0.25), {"kind": "figure_eight", "size": 0.6, "speed": 0.25}),
    (LaneChange(offset=-0.5, speed=0.3, stop="rolling"),
     {"kind": "lane_change", "offset": -0.5, "speed": 0.3, "stop": "rolling"}),
]  # fmt: skip


@pytest.mark.parametrize(("typed", "mapping"), PATHS, ids=lambda v: getattr(v, "kind", ""))
def test_a_typed_path_is_its_mapping(typed, mapping):
    common = {"horizon": Horizon(duration=12.0), "initial": {"preset": "reference_start"},
              "cost": CostWeights(tracking=1000.0, effort=0.01)}  # fmt: skip
    a = Problem(reference=typed, **common)
    b = Problem(reference=mapping, **common)
    assert a == b and isinstance(a.reference, Reference) and a.reference.kind == "path"
    assert typed.to_mapping() == mapping


def test_a_bad_typed_section_gets_the_file_error():
    with pytest.raises(ConfigError) as typed:
        Problem(horizon=Horizon(duration=5.0), reference=Circle(radius=-1.0, speed=0.3),
                cost=CostWeights(tracking=1.0))  # fmt: skip
    with pytest.raises(ConfigError) as mapping:
        Problem(horizon={"duration": 5.0}, reference={"kind": "circle", "radius": -1.0,
                "speed": 0.3}, cost={"tracking": 1.0})  # fmt: skip
    assert (typed.value.key, typed.value.reason) == (mapping.value.key, mapping.value.reason)
    assert typed.value.key == "reference.radius"


def test_typed_and_mapped_obstacles_make_one_problem():
    common = {"horizon": {"duration": 8.0}, "cost": {"work": 1.0, "effort": 1e-3},
              "final": {"preset": "rest", "x": 3.0}, "guess": {"kind": "straight"}}  # fmt: skip
    a = Problem(obstacles=[Obstacle(x=1.5, y=0.1, radius=0.3)], **common)
    b = Problem(obstacles=[{"x": 1.5, "y": 0.1, "radius": 0.3}], **common)
    assert a == b and a.obstacles == (Obstacle(1.5, 0.1, 0.3),)


def test_with_methods_name_the_key_of_an_unknown_change():
    p = Problem.from_yaml(PROBLEMS / "s_curve_tracking.yaml")
    with pytest.raises(ConfigError) as exc:
        p.with_cost(trackign=1.0)
    assert exc.value.key == "cost.trackign" and "tracking" in exc.value.reason
    with pytest.raises(ConfigError) as exc:
        p.with_horizon(min=-1.0, max=3.0)
    assert exc.value.key == "horizon.min"


def test_a_table_held_past_its_end_is_written_with_its_extend(tmp_path):
    csv = tmp_path / "ref.csv"
    rows = "\n".join(f"{0.5 * k:g},{0.1 * k:g},0" for k in range(9))  # 0 .. 4 s
    csv.write_text("t [s],x [m],y [m]\n" + rows + "\n")
    data = {"horizon": {"duration": 6.0}, "cost": {"tracking": 1.0},
            "reference": {"kind": "csv", "file": "ref.csv", "extend": "hold"}}  # fmt: skip
    p = Problem.from_mapping(data, file=str(tmp_path / "p.yaml"))
    mapping = problem_to_mapping(p)
    assert mapping["reference"] == {"kind": "csv", "file": str(csv), "extend": "hold"}
    assert _sections(Problem.from_mapping(mapping)) == _sections(p)


@pytest.mark.parametrize("key", ["compile", "warm_start_fixed_time"])
def test_a_typed_solver_section_takes_only_true_or_false(key):
    from sphere_ocp import SolverOptions

    with pytest.raises(ConfigError) as exc:
        SolverOptions(**{key: "yes"})
    assert exc.value.key == f"solver.{key}" and "true or false" in exc.value.reason
    assert getattr(SolverOptions(**{key: True}), key) is True


def test_a_changed_file_problem_keeps_the_rest_of_its_file():
    """Changing one section of a problem read from a file changes that section of its
    mapping: the others stay as written (a preset stays a preset, a file a file)."""
    p = Problem.from_yaml(PROBLEMS / "obstacles" / "one_zone_time.yaml")
    q = p.with_robot(str(PROBLEMS / "robot_compact.yaml")).with_limits(tau_max=0.4)
    assert q.final == p.final and q.initial == p.initial  # the same constraints, in order
    m = q.to_mapping()
    assert m["final"] == {"preset": "rest", "x": 3.0, "y": 0.0}
    assert m["robot"] == str(PROBLEMS / "robot_compact.yaml")
    assert m["limits"] == {"tau_max": 0.4, "speed_max": 30.0, "tilt_max_deg": 30.0}
    assert q.robot.L1 == pytest.approx(0.1) and q.file is None
