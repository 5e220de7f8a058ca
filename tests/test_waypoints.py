"""The waypoint reference (``reference.kind: waypoints``): a C2 path through the points,
timed by their speeds or times, which set the horizon.

Independent checks: the path's velocity and acceleration (CasADi's exact derivatives)
against central finite differences of its position; its length against the polyline
of 20001 samples; the duration against sum 2 L_i / (v_i + v_{i+1}) with those lengths.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from support.paths import PROBLEMS

from sphere_ocp.cli import main
from sphere_ocp.errors import ConfigError
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess import guesses as G
from sphere_ocp.ocp.problem.ocp_problem import load_problem, problem_from_mapping
from sphere_ocp.sim.paths import WaypointPath

CASE = PROBLEMS / "suite" / "waypoints.yaml"
XS = (0.0, 1.0, 2.0, 2.5, 2.0, 1.0)
YS = (0.0, 0.3, 0.0, -0.8, -1.5, -1.2)


def _mapping(**ref) -> dict:
    points = [{"x": x, "y": y} for x, y in zip(XS, YS, strict=True)]
    return {
        "reference": {"kind": "waypoints", "points": points, **ref},
        "cost": {"tracking": 1000.0, "effort": 0.01},
        "initial": {"preset": "reference_start"},
    }


def _polyline_lengths(path: WaypointPath, n: int = 20001) -> np.ndarray:
    """Arc length between consecutive waypoints, from a dense polyline in time."""
    tw, _ = path.schedule
    out = []
    for a, b in zip(tw[:-1], tw[1:], strict=True):
        p = path.evaluate(np.linspace(a, b, n))[0]
        out.append(np.sum(np.hypot(*np.diff(p, axis=0).T)))
    return np.array(out)


@pytest.mark.slow
def test_speeds_set_the_timing_and_the_path_passes_every_point():
    v = (0.0, 0.3, 0.4, 0.3, 0.25, 0.0)
    path = WaypointPath(x=XS, y=YS, speeds=v)
    tw, vw = path.schedule
    pos, vel, acc = path.evaluate(tw)
    assert np.allclose(pos, np.column_stack([XS, YS]), rtol=0, atol=1e-12)
    L = _polyline_lengths(path)
    assert np.sum(L) == pytest.approx(path.length, rel=1e-7)
    vv = np.asarray(v)
    assert path.duration == pytest.approx(np.sum(2 * L / (vv[:-1] + vv[1:])), rel=1e-6)
    # at rest at both ends; the timing's u' is the given speed and u'' = 0 at every point
    assert np.allclose(vel[[0, -1]], 0.0, atol=1e-12)
    e = 1e-4
    u = [path._u_numeric(np.clip(tw + k * e, 0.0, tw[-1])) for k in (-1, 0, 1)]
    speed = (u[2] - u[0]) / (2 * e)
    assert np.allclose(speed[1:-1], vv[1:-1], rtol=0, atol=1e-7)
    accel = (u[2] - 2 * u[1] + u[0]) / e**2
    assert np.allclose(accel[1:-1], 0.0, atol=1e-5)


def test_derivatives_are_those_of_the_position_and_continuous():
    path = WaypointPath(x=XS, y=YS, times=(0.0, 4.0, 8.0, 12.0, 15.0, 19.0))
    assert path.duration == 19.0
    t = np.linspace(0.05, 18.95, 397)
    e = 1e-5
    p_plus, v_plus, _ = path.evaluate(t + e)
    p_minus, v_minus, _ = path.evaluate(t - e)
    _, vel, acc = path.evaluate(t)
    assert np.allclose(vel, (p_plus - p_minus) / (2 * e), rtol=0, atol=1e-8)
    assert np.allclose(acc, (v_plus - v_minus) / (2 * e), rtol=0, atol=1e-6)
    # C2 across the waypoints: the acceleration has no jump there
    tw = np.array([4.0, 8.0, 12.0, 15.0])
    a_left = path.evaluate(tw - 1e-7)[2]
    a_right = path.evaluate(tw + 1e-7)[2]
    assert np.allclose(a_left, a_right, rtol=0, atol=1e-5)
    assert np.allclose(path.evaluate(tw)[0], np.column_stack([XS, YS])[1:-1], atol=1e-12)
    # and the path keeps moving forward
    u = path._u_numeric(np.linspace(0.0, 19.0, 4001))
    assert np.all(np.diff(u) >= 0)


def test_yaml_waypoints_set_the_horizon():
    p = problem_from_mapping(_mapping(speed=0.35))
    # From rest, through the interior points at 0.35 m/s, to rest: slower on average
    # than 0.35 m/s along the whole length, but at least half of it.
    L = p.reference.path.length
    assert L / 0.35 < p.horizon.duration < 2 * L / 0.35
    timed = _mapping()
    for q, t in zip(timed["reference"]["points"], (0, 4, 8, 12, 15, 19), strict=True):
        q["t"] = t
    assert problem_from_mapping(timed).horizon.duration == 19.0
    timed["horizon"] = {"duration": 19.0}  # agreeing is fine
    assert problem_from_mapping(timed).horizon.duration == 19.0
    pairs = _mapping(speed=0.35)
    pairs["reference"]["points"] = [[x, y] for x, y in zip(XS, YS, strict=True)]
    assert problem_from_mapping(pairs).reference == p.reference


@pytest.mark.parametrize(
    ("change", "key", "match"),
    [
        ({"horizon": {"duration": 8.0}}, "horizon.duration", "contradicts.*reference.points"),
        ({"horizon": {"min": 5.0, "max": 30.0}}, "horizon", "sets the horizon"),
        ({"points_t": {1: 2.0}}, "reference.points[0].t", "a time at every point"),
        (
            {"point": {2: {"x": 2.0, "y": 0.0, "t": 1.0, "speed": 1.0}}},
            "reference.points[2]",
            "not both",
        ),  # fmt: skip
        ({"point": {3: {"x": 2.0, "y": 0.0}}}, "reference.points[3]", "coincide"),
        (
            {"point": {1: {"x": 1.0, "y": 0.3, "speed": -1.0}}},
            "reference.points[1].speed",
            "speed > 0",
        ),  # fmt: skip
        ({"point": {1: {"x": 1.0, "z": 0.3}}}, "reference.points[1].z", None),
        ({"point": {1: {"x": "one", "y": 0.3}}}, "reference.points[1].x", "a number"),
        ({"nospeed": True}, "reference.points[1]", "give reference.speed"),
        ({"points": [[0.0, 0.0]]}, "reference.points", "two or more"),
    ],
)
def test_bad_waypoints_name_their_key(tmp_path, change, key, match):
    data = _mapping(speed=0.35)
    pts = data["reference"]["points"]
    if "horizon" in change:
        data["horizon"] = change["horizon"]
    for i, t in change.get("points_t", {}).items():
        pts[i]["t"] = t
    for i, q in change.get("point", {}).items():
        pts[i] = q
    if change.get("nospeed"):
        del data["reference"]["speed"]
    if "points" in change:
        data["reference"]["points"] = change["points"]
    with pytest.raises(ConfigError, match=match) as exc:
        problem_from_mapping(data)
    assert exc.value.key == key
    # and the command refuses it before any solve, with exit 2
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(data))
    assert main(["solve", str(f), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_inverse_dynamics_guess_follows_the_waypoints():
    pb = load_problem(CASE)
    run = G.from_inverse(SphereRobot(pb.robot), pb)
    assert run.success and run.t[-1] == pytest.approx(pb.horizon.duration, abs=0.01)
    ref = pb.reference.evaluate(run.t)[:, :2]
    # the inverse integrates the path's accelerations: it follows it to CVODES' tolerance
    assert np.max(np.hypot(*(run.X[:, :2] - ref).T)) < 1e-5
