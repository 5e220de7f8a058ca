"""Obstacles (keep-out zones) and via-points: the problem file, the geometry and the
guess, the rows of the NLP, the certificate's clearance, and plans around zones.

Expected values are derived independently: distances by hand, shortest paths from
tangent geometry, the clearance of a plan from a separate re-simulation.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp import cli, schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.ocp.guess.obstacles import (
    DEFAULT_MARGIN_M,
    POINT_ALLOWANCE_M,
    TURN_LATERAL_RATIO,
    Obstacle,
    arclength_law,
    clearances,
    mesh_with_times,
    turn_limited_timing,
)
from sphere_ocp.ocp.guess.visibility import NoPathError, shortest_paths
from sphere_ocp.ocp.problem.ocp_problem import problem_from_mapping
from sphere_ocp.ocp.solving.result import Certificate
from sphere_ocp.state import XY

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "problems" / "obstacles"
ONE = SUITE / "one_zone_energy.yaml"
R_PAPER = 0.25 + 0.06  # l + r of the paper's robot [m]


def _data(**changes) -> dict:
    data = yaml.safe_load(ONE.read_text())
    data["robot"] = str(ROOT / "problems" / "robot_paper.yaml")
    data["motor"]["catalog"] = str(ROOT / "problems" / "motors.yaml")
    data.update(changes)
    return data


def _problem(**changes):
    return problem_from_mapping(_data(**changes), file=str(ONE))


#: one_zone_energy with the positive work alone, on the lossless model (no motor, so
#: the paper's robot is the model the plan was made on)
LOSSLESS = {"motor": None, "cost": {"work": 1.0, "effort": 0.001}, "guess": {"kind": "straight"}}


# ----------------------------------------------------------------------- the file
def test_obstacles_are_read_with_their_margins():
    p = _problem(obstacles=[{"x": 1.0, "y": 2.0, "radius": 0.2},
                            {"x": -1.0, "y": 0.5, "radius": 0.1, "margin": 0.05}],
                 obstacle_margin=0.02)  # fmt: skip
    assert p.obstacles[0] == Obstacle(1.0, 2.0, 0.2)
    # keep-out radius = radius + (l + r) + margin
    np.testing.assert_allclose(p.keep_out_radii(), [0.2 + R_PAPER + 0.02, 0.1 + R_PAPER + 0.05])
    assert _problem(obstacles=[{"x": 9, "y": 9, "radius": 1}]).obstacle_margin == DEFAULT_MARGIN_M


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"obstacles": [{"x": 1, "y": 0, "radius": 0}]}, "obstacles[0].radius"),
        ({"obstacles": [{"x": 5, "y": 5, "radius": 1}, {"x": 1, "y": 0}]}, "obstacles[1].radius"),
        ({"obstacles": [{"x": "a", "y": 0, "radius": 1}]}, "obstacles[0].x"),
        ({"obstacles": [{"x": 1, "y": 0, "radius": 1, "margin": -0.1}]}, "obstacles[0].margin"),
        ({"obstacles": [{"x": 1, "y": 0, "radius": 1, "rad": 1}]}, "obstacles[0].rad"),
        ({"obstacles": {"x": 1}}, "obstacles"),
        ({"obstacles": [3]}, "obstacles[0]"),
        ({"obstacle_margin": -1}, "obstacle_margin"),
        # the start (0, 0) within 0.4 + R + margin of a zone at (0.5, 0)
        ({"obstacles": [{"x": 0.5, "y": 0.0, "radius": 0.4}]}, "initial.x"),
        ({"obstacles": [{"x": 3.0, "y": 0.7, "radius": 0.4}]}, "final.x"),
        ({"via": [{"x": 1, "y": -0.8, "time": 8.5}]}, "via[0].time"),
        ({"via": [{"x": 1, "y": -0.8, "tolerance": 0}]}, "via[0].tolerance"),
        ({"via": [{"y": 0}]}, "via[0].x"),
        ({"via": [{"x": 1.5, "y": 0.3}]}, "via[0]"),  # inside the file's zone
    ],
)
def test_bad_obstacles_and_via_points_name_their_key(changes, key):
    with pytest.raises(ConfigError) as exc:
        _problem(**changes)
    assert exc.value.key == key and exc.value.file == str(ONE)


def test_a_start_inside_a_zone_names_the_zone():
    with pytest.raises(ConfigError, match=r"inside obstacles\[1\]"):
        _problem(obstacles=[{"x": 5, "y": 5, "radius": 0.1}, {"x": 0, "y": 0.6, "radius": 0.3}])
    # just outside its keep-out radius and allowance: accepted
    d = 0.3 + R_PAPER + DEFAULT_MARGIN_M + POINT_ALLOWANCE_M + 1e-6
    _problem(obstacles=[{"x": 0, "y": d, "radius": 0.3}])


def test_cli_refuses_a_start_inside_a_zone_before_solving(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(_data(obstacles=[{"x": 0.2, "y": 0.0, "radius": 0.2}])))
    assert cli.main(["solve", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert not (tmp_path / "o" / schema.SOLUTION_CSV).exists()


def _python_sections(obstacles, via=()):
    """The sections of ``one_zone_energy`` for :class:`sphere_ocp.api.Problem`, with
    the zones and via-points given as their dataclasses."""
    data = _data()
    data.pop("robot")
    data["obstacles"] = list(obstacles)
    if via:
        data["via"] = list(via)
    return data


def test_an_obstacle_problem_built_in_python_is_its_yaml(tmp_path):
    from sphere_ocp.api import Obstacle as ApiObstacle
    from sphere_ocp.api import Problem, ViaPoint

    assert ApiObstacle is Obstacle
    zones = [Obstacle(x=1.5, y=0.1, radius=0.3), Obstacle(x=2.2, y=-0.9, radius=0.2, margin=0.05)]
    vias = [ViaPoint(x=0.8, y=-0.6, tolerance=0.02)]
    p = Problem(**{**_python_sections(zones, vias), "obstacle_margin": 0.02})
    f = tmp_path / "p.yaml"
    p.to_yaml(f)
    q = Problem.from_yaml(f)
    assert p.obstacles == q.obstacles == tuple(zones)
    assert p.via == q.via == tuple(vias)
    # keep-out radius = radius + (l + r) + margin, the problem's margin where none is given
    np.testing.assert_allclose(p.keep_out_radii(), [0.3 + R_PAPER + 0.02, 0.2 + R_PAPER + 0.05])


@pytest.mark.parametrize("as_dataclass", [True, False])
def test_a_start_inside_a_zone_is_refused_in_python_as_in_yaml(tmp_path, as_dataclass):
    from sphere_ocp.api import Problem

    # the start (0, 0) is 0.2 m from the zone's centre, inside 0.2 + R + margin
    zone = {"x": 0.2, "y": 0.0, "radius": 0.2}
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(_data(obstacles=[zone])))
    with pytest.raises(ConfigError) as from_file:
        Problem.from_yaml(f)
    with pytest.raises(ConfigError) as from_python:
        Problem(**_python_sections([Obstacle(**zone) if as_dataclass else zone]))
    a, b = from_file.value, from_python.value
    assert a.key == b.key == "initial.x"
    assert a.reason == b.reason and "inside obstacles[0]" in a.reason
    assert str(a).startswith(str(f)) and "<problem>" in str(b)


def test_cli_walled_in_target_exits_1_with_a_clear_message(tmp_path, capsys):
    ring = [{"x": 3.0 + 0.9 * math.cos(a), "y": 0.9 * math.sin(a), "radius": 0.12}
            for a in np.linspace(0, 2 * math.pi, 9)[:-1]]  # fmt: skip
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(_data(obstacles=ring)))
    assert cli.main(["solve", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    assert "walled in" in capsys.readouterr().err


# ----------------------------------------------------------------------- geometry
def test_shortest_path_around_one_circle_is_the_tangent_path():
    """From (-a, 0) to (a, 0) round a circle of radius rho at the origin: two tangents of
    length sqrt(a^2 - rho^2) and the arc between the tangent points."""
    a, rho, clr = 2.0, 0.5, 0.0
    paths = shortest_paths((-a, 0.0), (a, 0.0), np.zeros((1, 2)), np.array([rho]),
                           clearance=clr, sides=256)  # fmt: skip
    t = math.sqrt(a * a - rho * rho)
    arc = rho * (math.pi - 2 * math.acos(rho / a))
    exact = 2 * t + arc
    assert len(paths) == 2  # above and below: two side words
    for g in paths:
        assert exact <= g.length <= exact * (1 + 1e-3)  # the polygon is outside the circle
        assert np.all(clearances(g.points, np.zeros((1, 2)), [rho]) >= -1e-12)
    assert paths[0].word != paths[1].word


def test_no_path_out_of_a_ring():
    ang = np.linspace(0, 2 * math.pi, 7)[:-1]
    C = np.column_stack([np.cos(ang), np.sin(ang)])
    with pytest.raises(NoPathError, match="walled in"):
        shortest_paths((0.0, 0.0), (3.0, 0.0), C, np.full(6, 0.6))


@pytest.mark.slow
def test_the_default_guess_keeps_out_of_every_zone():
    from sphere_ocp.ocp.guess.guesses import make_guess
    from sphere_ocp.ocp.problem.ocp_problem import model_of

    for f in sorted(SUITE.glob("*.yaml")):
        p = problem_from_mapping(yaml.safe_load(f.read_text()), file=str(f))
        g = make_guess(model_of(p), p)
        xy = g.X_of_t(np.linspace(0.0, g.T, 2001))[:, :2]
        assert np.min(clearances(xy, p.obstacle_centres(), p.keep_out_radii(True))) > 0, f.name


def test_arclength_law_is_rest_to_rest_and_monotone():
    u = np.linspace(0, 1, 1001)
    for ramp in (0.1, 0.5):
        s = arclength_law(u, ramp)
        assert s[0] == 0 and abs(s[-1] - 1) < 1e-12 and np.all(np.diff(s) >= 0)
        v = np.gradient(s, u)
        assert v[0] < 1e-3 and v[-1] < 1e-3
    # the smoothstep ramps average half the peak: peak (1 - ramp) = mean speed = 1
    for ramp in (0.1, 0.25):
        peak = np.max(np.gradient(arclength_law(u, ramp), u))
        assert abs(peak - 1 / (1 - ramp)) < 1e-3


def test_turn_limited_timing_slows_in_turns_and_rests_at_the_ends():
    """On 1 m straight, a quarter circle of radius 0.5 m and 0.5 m straight: rest to rest
    with zero acceleration at both ends, the lateral acceleration v^2 / rho at the arc's
    middle at most TURN_LATERAL_RATIO times the largest tangential one, and a third or
    less of the bell law's there; a horizon twice as long runs the same law at half
    the speed. Every figure is a finite difference of the returned s(t)."""
    rho = 0.5
    th = np.linspace(-np.pi / 2, 0.0, 200)
    pts = np.vstack([[0.0, 0.0], np.column_stack([1 + rho * np.cos(th), rho + rho * np.sin(th)]),
                     [1.5, 1.5]])  # fmt: skip
    L = 1.0 + rho * np.pi / 2 + 1.0
    mid = 1.0 + rho * np.pi / 4  # arclength at the arc's middle
    tg, sg = turn_limited_timing(pts, 6.0)
    # the 200-point polyline's chords fall 2e-6 m short of the arc
    assert sg[0] == 0 and sg[-1] == pytest.approx(L, abs=1e-5) and np.all(np.diff(sg) >= 0)
    v = np.gradient(sg, tg)
    a = np.gradient(v, tg)
    assert max(v[0], v[-1]) < 1e-6 and max(abs(a[0]), abs(a[-1])) < 1e-3
    k = np.argmin(np.abs(sg - mid))
    a_lat = v[k] ** 2 / rho
    assert a_lat <= TURN_LATERAL_RATIO * np.max(np.abs(a))
    sb = L * arclength_law(tg / 6.0)
    vb = np.gradient(sb, tg)
    assert vb[np.argmin(np.abs(sb - mid))] ** 2 / rho > 3 * a_lat
    tg2, sg2 = turn_limited_timing(pts, 12.0)
    np.testing.assert_allclose(tg2, 2 * tg)
    np.testing.assert_allclose(sg2, sg, atol=1e-9)


def test_mesh_with_times_puts_points_there():
    m = mesh_with_times(20, [0.33, 0.8])
    assert len(m) == 21 and m[0] == 0 and m[-1] == 1 and np.all(np.diff(m) > 0)
    assert min(abs(np.array(m) - 0.33)) < 1e-12 and min(abs(np.array(m) - 0.8)) < 1e-12
    p = _problem(via=[{"x": 1.5, "y": -0.8, "tolerance": 0.02, "time": 3.0}])
    f = p.discretisation.fractions()
    assert np.min(np.abs(f * 8.0 - 3.0)) < 1e-12 and len(f) == 61


# ----------------------------------------------------------------------- the NLP rows
def test_obstacle_rows_are_the_distance_ratio_at_every_state_point():
    """The rows of the interval Function are d^2 / (radius + margin + allowance + R)^2,
    at X_k and every interior point, evaluated here at random states."""
    from sphere_ocp.ocp.transcriptions.layout import NX
    from sphere_ocp.ocp.transcriptions.lifted import Transcription

    p = _problem(obstacles=[{"x": 1.5, "y": 0.1, "radius": 0.3},
                            {"x": 2.0, "y": -2.0, "radius": 0.2, "margin": 0.05}])  # fmt: skip
    p = p.replace(solver=p.solver.__class__(compile=False)).with_discretisation(N=4)
    tr = Transcription(p)
    plain = Transcription(p.replace(obstacles=()))
    f = tr._interval_function()
    rng = np.random.default_rng(3)
    ns, nd = tr.scheme.ns, tr.scheme.nd
    args = [rng.normal(size=NX), rng.normal(size=3), rng.normal(size=NX * ns),
            rng.normal(size=6 * nd), rng.normal(size=3 * nd), 0.1, np.zeros(3 * nd)]  # fmt: skip
    gin = np.array(f(*args, tr.p_values[:18], [1.0, 0.0], [0.0, 1.0, 0.0],
                     tr.p_values[23:28], tr.p_values[28:])[1]).ravel()  # fmt: skip
    n0 = plain.n_in_stage
    rows = gin[n0:].reshape(1 + ns, 2)
    pts = np.vstack([args[0][None, :2], np.asarray(args[2]).reshape(ns, NX)[:, :2]])
    rho = np.array([0.3 + DEFAULT_MARGIN_M, 0.2 + 0.05]) + POINT_ALLOWANCE_M + R_PAPER
    C = np.array([[1.5, 0.1], [2.0, -2.0]])
    expect = np.sum((pts[:, None, :] - C[None]) ** 2, axis=2) / rho**2
    np.testing.assert_allclose(rows, expect, rtol=1e-12)
    assert tr.structure() != plain.structure()  # the zones key the compiled code


def test_certificate_clearance_is_a_lower_bound_criterion():
    figures = {k: 0.5 * v for k, v in schema.CERTIFICATE_THRESHOLDS.items()}
    assert Certificate(**{**figures, "min_clearance_m": 1e-4}).passed
    cert = Certificate(**{**figures, "min_clearance_m": -2e-3})
    assert cert.failed == ("min_clearance_m",)
    assert cert.failure_messages() == ("min_clearance_m -2e-03 < 0e+00",)
    none = Certificate(**{**figures, "min_clearance_m": None})
    assert none.passed and none.summary()["thresholds"]["min_clearance_m"] is None


def test_report_verdict_of_the_clearance_is_a_lower_bound():
    from sphere_ocp.outputs.report import criterion_verdicts

    def verdict(value, limit=0.0):
        cert = {"min_clearance_m": value, "thresholds": {"min_clearance_m": limit}}
        return criterion_verdicts(cert)["min_clearance_m"]

    assert verdict(2e-3) == "pass" and verdict(0.0) == "pass"
    assert verdict(-1e-3) == "FAILED" and verdict(None) == "FAILED"  # null: -inf in JSON
    assert verdict(None, None) == "not applied"  # no obstacles


# ----------------------------------------------------------------------- pictures
def test_marks_are_read_from_a_problem_mapping_and_drawn():
    from matplotlib.patches import Circle

    from sphere_ocp.plots.annotations import draw_on_plan, from_problem_mapping, ground_circles
    from sphere_ocp.plots.figures import new_figure

    data = {
        "obstacle_margin": 0.02,
        "obstacles": [{"x": 1, "y": 2, "radius": 0.3}, {"x": 0, "y": 0, "radius": 0.1,
                                                        "margin": 0}, {"x": "?"}],
        "via": [{"x": 1.0, "y": 0.5, "tolerance": 0.05, "time": 2.0}, {"x": 2, "y": 1}],
        "reference": {"kind": "waypoints", "points": [[0, 0], {"x": 1, "y": 1}, [2, 0, 3.0]]},
    }  # fmt: skip
    ann = from_problem_mapping(data, R=R_PAPER)
    assert [(z.radius, z.margin) for z in ann.zones] == [(0.3, 0.02), (0.1, 0.0)]  # "?" skipped
    assert ann.via[0].time == 2.0 and ann.via[1].tolerance == 0.01 and ann.via[1].time is None
    assert ann.waypoints == ((0.0, 0.0), (1.0, 1.0), (2.0, 0.0))
    fig = new_figure()
    ax = fig.subplots()
    draw_on_plan(ax, ann)
    radii = sorted(round(c.get_radius(), 6) for c in ax.patches if isinstance(c, Circle))
    # zone 1: 0.3, its margin 0.32 and keep-out 0.3 + R + 0.02; zone 2 (no margin): 0.1 and
    # 0.1 + R; the via-points' tolerance circles 0.05 and 0.01
    expect = [0.01, 0.05, 0.1, 0.3, 0.32, round(0.1 + R_PAPER, 6), round(0.32 + R_PAPER, 6)]
    assert radii == sorted(expect)
    assert len(ground_circles(ann)) == 2 + 1 + 2  # zone edges, one margin, the via-points
    # no problem, or one without marks: nothing to draw, and no failure
    assert not from_problem_mapping(None) and not from_problem_mapping({"reference": {}})


def test_solve_figure_and_animation_frame_show_the_zones(tmp_path):
    """The path figure of a result and a frame of its animation, from its problem.yaml."""
    from sphere_ocp.plots.animate import RobotScene, trajectory_from_columns
    from sphere_ocp.plots.annotations import from_problem_mapping

    t = np.linspace(0.0, 2.0, 41)
    cols = {"t": t, "x": 0.5 * t, "y": 0.0 * t}
    for name in ("q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8", "q9"):
        cols[name] = 0.0 * t
    traj = trajectory_from_columns(cols)
    from sphere_ocp import RobotParams

    ann = from_problem_mapping({"obstacles": [{"x": 0.6, "y": 0.2, "radius": 0.1}]}, R=R_PAPER)
    sc = RobotScene(traj, RobotParams.paper(), annotations=ann)
    try:
        assert len(sc.ground_lines) == 2  # the zone's edge and its margin
        sc.update(1.0)
        xs = np.asarray(sc.ground_lines[0].get_data_3d()[0], dtype=float)
        assert np.nanmax(xs) == pytest.approx(0.7, abs=1e-3)  # the edge in the window
        sc.fig.savefig(tmp_path / "frame.png")
    finally:
        sc.close()


# ----------------------------------------------------------------------- plans (slow)
@pytest.mark.slow
def test_plan_around_a_zone_certifies_and_keeps_out(paper_robot):
    """The plan of one_zone_energy under the positive work alone (N = 60): an independent
    150 Hz re-simulation of its torques keeps the shell centre outside radius + R +
    margin."""
    from sphere_ocp.ocp.solving.solver import solve
    from sphere_ocp.sim.forward import simulate_sf

    p = _problem(**LOSSLESS)
    r = solve(p, verbose=False)
    assert r.success and r.certificate is not None and r.certificate.passed
    sub = 20  # steps per mesh interval (8 s / 60 / 20: 150 Hz), each on its own torques
    steps = [np.linspace(a, b, sub + 1)[:-1] for a, b in zip(r.t[:-1], r.t[1:], strict=True)]
    t = np.r_[np.concatenate(steps), r.t[-1]]
    k = np.repeat(np.arange(len(r.U)), sub)
    X = simulate_sf(paper_robot, r.X[0], t, r.U[k]).X
    np.testing.assert_allclose(X[::sub, XY], r.X[:, XY], atol=1e-3)  # the plan at its mesh points
    xy = X[:, XY]
    d = np.hypot(xy[:, 0] - 1.5, xy[:, 1] - 0.1) - (0.3 + R_PAPER + DEFAULT_MARGIN_M)
    assert np.min(d) >= 0.0
    assert abs(np.min(d) - r.certificate.min_clearance_m) < 1e-4  # 100 Hz against 150 Hz
    # the straight line would pass through the zone: the plan went round it
    assert np.max(np.abs(xy[:, 1])) > 0.3


@pytest.mark.slow
def test_battery_energy_plan_around_a_zone_from_its_file():
    """one_zone_energy as shipped (positive work + copper loss with a motor, the inverse
    guess): certified and out of the zone, and its objective is the energy the summary
    states, computed apart from the NLP (``sphere_ocp.ocp.solving.energy``)."""
    from sphere_ocp.ocp.problem.ocp_problem import load_problem
    from sphere_ocp.ocp.solving.energy import wheel_energy
    from sphere_ocp.ocp.solving.solver import solve

    p = load_problem(ONE)
    assert p.guess_kind == "inverse" and p.motor is not None  # the default without a reference
    r = solve(p, verbose=False)
    assert r.success and r.certificate is not None and r.certificate.passed
    assert r.certificate.min_clearance_m >= 0.0
    s = wheel_energy(r, p.motor)
    energy = sum(s["positive_work_J"]) + sum(s["copper_loss_J"])
    assert r.objective == pytest.approx(energy, rel=1e-4)
    assert min(s["copper_loss_J"]) > 0.0


@pytest.mark.slow
def test_minimum_time_around_a_zone_from_its_file():
    """one_zone_time as shipped (one free-horizon solve from the inverse guess), on a
    coarse mesh: certified, out of the zone, no faster than the rest-to-rest bound over
    the straight distance at the plan's own peaks, and faster than its guess."""
    from sphere_ocp.ocp.guess.routes import guess_horizon
    from sphere_ocp.ocp.problem.ocp_problem import load_problem
    from sphere_ocp.ocp.solving.solver import solve
    from sphere_ocp.state import XY_RATES

    p = load_problem(SUITE / "one_zone_time.yaml").with_discretisation(N=30)
    assert p.guess_kind == "inverse" and not p.solver.warm_start_fixed_time  # the defaults
    r = solve(p, verbose=False)
    assert r.success and r.certificate is not None and r.certificate.passed
    assert r.certificate.min_clearance_m >= 0.0
    assert "fixed_time" not in r.stage_iterations  # one stage (and refined: N = 30 is coarse)
    D = 3.0
    A = np.max(np.linalg.norm(r.F[:, :, XY_RATES], axis=-1))
    V = max(np.max(np.linalg.norm(r.X[:, XY_RATES], axis=-1)),
            np.max(np.linalg.norm(r.Xs[:, :, XY_RATES], axis=-1)))  # fmt: skip
    assert r.final_time >= 0.98 * max(2.0 * np.sqrt(D / A), D / V)
    # the guess's horizon, estimated from the robot's limits along the route, is near
    # the optimum (a bang-bang estimate that leaves out the turn and the pendulum)
    assert abs(r.final_time / guess_horizon(p) - 1.0) < 0.1


@pytest.mark.slow
def test_via_points_are_passed_within_their_tolerance(paper_robot):
    """A timed and a free via-point: the re-simulated plan passes within each tolerance
    (at the timed one's time)."""
    from sphere_ocp.ocp.solving.certificate import fine_resimulation
    from sphere_ocp.ocp.solving.solver import solve

    via = [{"x": 0.9, "y": -0.45, "tolerance": 0.02, "time": 3.0},
           {"x": 2.3, "y": -0.2, "tolerance": 0.03}]  # fmt: skip
    p = _problem(via=via, **LOSSLESS)
    r = solve(p, verbose=False)
    assert r.success and r.certificate is not None and r.certificate.passed
    t, X = fine_resimulation(r, paper_robot)
    i = int(np.argmin(np.abs(t - 3.0)))
    assert abs(t[i] - 3.0) < 1e-12
    # within the tolerance, plus the certificate's 1 mm between plan and re-simulation
    xy = X[:, XY]
    assert math.hypot(xy[i, 0] - 0.9, xy[i, 1] + 0.45) <= 0.02 + 1e-3
    assert np.min(np.hypot(xy[:, 0] - 2.3, xy[:, 1] + 0.2)) <= 0.03 + 1e-3


@pytest.mark.slow
def test_example_runs_coarse(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "avoid.png"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "avoid_obstacles.py"), "--N", "20",
         "--out", str(out)], capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0


def test_a_waypoint_problem_marks_its_points_from_the_loaded_problem_and_its_file():
    """The marks of a loaded ``waypoints`` problem are the points its file lists."""
    from sphere_ocp.ocp.problem.ocp_problem import load_problem
    from sphere_ocp.plots.annotations import from_problem, from_problem_mapping

    path = ROOT / "problems" / "suite" / "waypoints.yaml"
    listed = yaml.safe_load(path.read_text())["reference"]["points"]
    expected = tuple((float(p["x"]), float(p["y"])) for p in listed)
    assert len(expected) == 6
    assert from_problem(load_problem(path)).waypoints == expected
    assert from_problem_mapping(yaml.safe_load(path.read_text())).waypoints == expected
