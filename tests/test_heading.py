"""Headings defined everywhere and built-in paths: parsing, defaults and refusals
(model-spec, "Heading"), and the paths' geometry against closed forms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from support.paths import PROBLEMS, load_script

from sphere_ocp.cli import main
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import write_csv
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.reference import Heading
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.ocp.transcriptions.nlp_parameters import cost_index
from sphere_ocp.sim.paths import Path as RefPath
from sphere_ocp.sim.paths import Timing, unit_gerono_lap

SUITE = PROBLEMS / "suite"


def _write(tmp_path: Path, data: dict, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _circle(**extra) -> dict:
    data = yaml.safe_load((SUITE / "circle_r1_v025.yaml").read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    data.update(extra)
    return data


def _csv(tmp_path: Path, heading: str | None = None) -> Path:
    t = np.linspace(0.0, 12.0, 1201)
    cols = [("t", "s", t), ("x", "m", 0.2 * t), ("y", "m", 0.0 * t)]
    if heading:
        unit = "rad/s" if heading == "w2z" else "rad"
        cols.append((heading, unit, 0.01 + 0.0 * t))
    return write_csv(tmp_path / "ref.csv", cols)


# ------------------------------------------------------------------ defaults
def test_default_heading_by_reference_kind():
    s_curve = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    assert s_curve.heading is None and s_curve.heading_term == Heading("shell_q4")
    for f in sorted(SUITE.glob("*.yaml")):
        p = load_problem(f)
        want = "shell_q4" if p.reference.kind == "s_curve" else "spin"
        assert p.heading_term.kind == want, f.name
        assert p.heading_weight == p.cost.tracking  # the default weight
    # without a reference there is no heading term unless the section is given
    p2p = load_problem(PROBLEMS / "point_to_point_min_time.yaml")
    assert p2p.heading_term is None and p2p.heading_weight == 0.0


@pytest.mark.slow
def test_heading_section_sets_kind_weight_value(tmp_path):
    p = load_problem(_write(tmp_path, _circle(heading={"kind": "platform_yaw", "weight": 5.0,
                                                       "value": 0.3})))  # fmt: skip
    assert p.heading_term == Heading("platform_yaw", 5.0, 0.3)
    np.testing.assert_allclose(p.heading_reference([0.0, 3.0]), 0.3)
    tr = Transcription(p)
    assert tr.heading_kind == "platform_yaw"
    assert tr.p_values[cost_index("heading")] == 5.0
    assert tr.p_values[cost_index("tracking")] == 1000.0
    # the heading reference reaches every dynamics point's third entry
    ref = tr.reference_values()
    np.testing.assert_allclose(ref[2::3, :], 0.3)


@pytest.mark.parametrize(
    ("section", "key"),
    [
        ({"kind": "yaw"}, "heading.kind"),
        ({"kind": "spin", "weight": -1.0}, "heading.weight"),
        ({"kind": "spin", "value": "fast"}, "heading.value"),
        ({"kind": "spin", "gain": 1.0}, "heading.gain"),
    ],
)
def test_bad_heading_section(tmp_path, section, key):
    path = _write(tmp_path, _circle(heading=section))
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == key and str(path) in str(err.value)


# ------------------------------------------------------------------ CSV columns
@pytest.mark.parametrize(
    ("column", "kind", "ok"),
    [
        ("w2z", "spin", True),
        ("q1", "platform_yaw", True),
        ("q4", "shell_q4", True),
        ("q4", "spin", False),
        ("w2z", "platform_yaw", False),
        ("q1", "shell_q4", False),
    ],
)
@pytest.mark.slow
def test_csv_heading_column_must_match_the_kind(tmp_path, column, kind, ok):
    ref = _csv(tmp_path, column)
    data = _circle(reference={"kind": "csv", "file": str(ref)}, heading={"kind": kind})
    path = _write(tmp_path, data)
    if ok:
        p = load_problem(path)
        np.testing.assert_allclose(p.heading_reference([1.0, 5.0]), 0.01)
    else:
        with pytest.raises(ConfigError) as err:
            load_problem(path)
        assert err.value.key == "heading.kind" and "ref.csv" in str(err.value)
        rc = main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"])
        assert rc == 2


def test_csv_column_and_value_together_are_refused(tmp_path):
    ref = _csv(tmp_path, "w2z")
    data = _circle(reference={"kind": "csv", "file": str(ref)},
                   heading={"kind": "spin", "value": 0.0})  # fmt: skip
    with pytest.raises(ConfigError) as err:
        load_problem(_write(tmp_path, data))
    assert err.value.key == "heading.value"


def test_two_heading_columns_are_refused(tmp_path):
    t = np.linspace(0.0, 12.0, 121)
    cols = [("t", "s", t), ("x", "m", t), ("y", "m", 0 * t), ("w2z", "rad/s", 0 * t),
            ("q1", "rad", 0 * t)]  # fmt: skip
    ref = write_csv(tmp_path / "ref.csv", cols)
    with pytest.raises(ConfigError) as err:
        load_problem(_write(tmp_path, _circle(reference={"kind": "csv", "file": str(ref)})))
    assert err.value.key == "reference.file" and "w2z" in str(err.value)


@pytest.mark.slow
def test_plan_csv_carries_the_matching_reference_column(tmp_path):
    """A plan's CSV names its heading reference after the kind: w2z_ref for spin."""
    path = _write(tmp_path, _circle())
    out = tmp_path / "out"
    rc = main(["solve", str(path), "--out", str(out), "--quiet", "--no-report"])
    assert rc == 0
    header = (out / "solution.csv").read_text().splitlines()[0].split(",")
    assert header[-3:] == ["x_ref [m]", "y_ref [m]", "w2z_ref [rad/s]"]
    s_curve = tmp_path / "s"
    rc = main(["solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--out", str(s_curve),
               "--quiet", "--no-report", "--N", "50"])  # fmt: skip
    assert rc == 0
    header = (s_curve / "solution.csv").read_text().splitlines()[0].split(",")
    assert header[-1] == "q4_ref [rad]"


# ------------------------------------------------------------------ built-in paths
def test_timing_law_is_c2_and_travels_its_length():
    tm = Timing(speed=0.4, duration=10.0, ramp_s=2.0)
    p = RefPath("line", tm, heading_deg=30.0)
    t = np.linspace(0.0, 10.0, 10001)
    pos, vel, acc = p.evaluate(t)
    speed = np.hypot(*vel.T)
    assert speed[0] == pytest.approx(0.0, abs=1e-12) and speed[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.max(speed) == pytest.approx(0.4, rel=1e-12)
    # the ramp's acceleration is 1.5 V / Ta at its peak and zero at both of its ends
    assert np.max(np.hypot(*acc.T)) == pytest.approx(1.5 * 0.4 / 2.0, rel=1e-4)
    assert np.hypot(*acc[0]) == pytest.approx(0.0, abs=1e-12)
    # travel: V (T - Ta) along the heading
    L = 0.4 * (10.0 - 2.0)
    np.testing.assert_allclose(pos[-1], [L * math.cos(math.pi / 6), L * math.sin(math.pi / 6)],
                               atol=1e-12)  # fmt: skip
    # the velocity is the derivative of the position (finite differences)
    np.testing.assert_allclose(np.gradient(pos, t, axis=0)[1:-1], vel[1:-1], atol=1e-6)


def test_circle_is_a_circle():
    rho, V = 0.5, 0.3
    p = RefPath("circle", Timing(V, 12.0, 1.0, start="rolling"), radius=rho, direction="right")
    t = np.linspace(0.0, 11.0, 500)
    pos, vel, acc = p.evaluate(t)
    centre = np.array([0.0, -rho])  # to the right of the +x tangent at the origin
    np.testing.assert_allclose(np.hypot(*(pos - centre).T), rho, atol=1e-12)
    cruise = t < 11.0  # before the stop ramp: lateral acceleration V^2 / rho
    np.testing.assert_allclose(np.hypot(*acc[cruise].T), V**2 / rho, rtol=1e-9)
    np.testing.assert_allclose(vel[0], [V, 0.0], atol=1e-12)  # rolling start


def test_figure_eight_and_lane_change():
    assert unit_gerono_lap() == pytest.approx(6.097223470105, rel=1e-10)
    eight = RefPath("figure_eight", Timing(0.3, 20.0, 1.0), radius=1.0)
    pos, _, _ = eight.evaluate(np.linspace(0.0, 20.0, 2001))
    # Gerono's eight, turned by -45 deg: in its own frame |y| = |x| sqrt(1 - x^2)
    c = math.sqrt(0.5)
    gx, gy = c * (pos[:, 0] - pos[:, 1]), c * (pos[:, 0] + pos[:, 1])
    np.testing.assert_allclose(np.abs(gy), np.abs(gx) * np.sqrt(1 - gx**2), atol=1e-12)
    lane = RefPath("lane_change", Timing(0.4, 8.0, 1.0), offset=1.0, transition=2.0, at=0.6)
    pos, _, _ = lane.evaluate(np.array([0.0, 8.0]))
    np.testing.assert_allclose(pos[-1], [0.4 * 7.0, 1.0], atol=1e-12)


@pytest.mark.parametrize(
    ("reference", "key"),
    [
        ({"kind": "circle", "radius": 1.0}, "reference.speed"),
        ({"kind": "circle", "speed": 0.3, "radius": -1.0}, "reference.radius"),
        ({"kind": "circle", "speed": 0.3, "direction": "up"}, "reference.direction"),
        ({"kind": "circle", "speed": 0.3, "size": 1.0}, "reference.size"),
        ({"kind": "line", "speed": 0.3, "start": "fast"}, "reference.start"),
        ({"kind": "line", "speed": 0.3, "ramp_s": 7.0}, "reference.ramp_s"),
        ({"kind": "spiral", "speed": 0.3}, "reference.kind"),
    ],
)
def test_bad_path_is_refused(tmp_path, reference, key):
    path = _write(tmp_path, _circle(reference=reference))
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == key and str(path) in str(err.value)


def test_path_needs_a_fixed_horizon(tmp_path):
    data = _circle(horizon={"min": 5.0, "max": 20.0}, cost={"time": 1.0})
    with pytest.raises(ConfigError) as err:
        load_problem(_write(tmp_path, data))
    assert err.value.key == "horizon.duration"


def test_suite_tables_are_what_their_script_makes(tmp_path):
    """problems/suite/make_tables.py regenerates the suite's CSV references exactly,
    and each runs at 100 Hz from rest at the origin along the path's timing law."""
    mod = load_script(SUITE / "make_tables.py", "make_tables")
    for path in mod.main(tmp_path):
        assert path.read_bytes() == (SUITE / path.name).read_bytes(), path.name
        t, x, y = np.loadtxt(path, delimiter=",", skiprows=1).T
        np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)
        assert (x[0], y[0]) == (0.0, 0.0)
        speed = np.hypot(np.diff(x), np.diff(y)) / 0.01
        timing = mod.TABLES[path.name][1]
        assert speed[0] < 1e-3 and speed[-1] < 1e-3  # from rest, to rest
        assert np.max(speed) == pytest.approx(timing.speed, rel=2e-3)
