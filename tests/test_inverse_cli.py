"""``sphere-ocp inverse``: the torques a path takes, checked against independent figures.

* the energy balance, recomputed from the written columns (a conservation law the
  inverse does not impose: the work is CVODES' quadrature of tau . q_w');
* the written path against the requested one, row by row;
* the forward dynamics (a different Function, integrated separately) under the
  written torques, and the paper's Euler-coordinate run where its heading and the
  path's spin agree;
* the input errors (exit 2), a run that leaves its domain (exit 1), the schema.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sphere_ocp import cli, schema
from sphere_ocp.io import read_csv, write_csv
from sphere_ocp.model import RobotParams, SphereRobot
from sphere_ocp.results import load_result
from sphere_ocp.sim.forward import simulate_sf
from sphere_ocp.state import PLATFORM, STATE_NAMES, XY

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
CIRCLE = PROBLEMS / "suite" / "circle_r1_v025.yaml"


def _inverse(*args: str) -> int:
    return cli.main(["inverse", *map(str, args)])


def _columns(out: Path) -> dict[str, np.ndarray]:
    return read_csv(out / schema.INVERSE_CSV)


def _summary(out: Path) -> dict:
    return json.loads((out / schema.SUMMARY_FILE).read_text())


def _path_csv(path: Path, duration: float = 2.0, spin: bool = True, **changes) -> Path:
    """A smooth path at 100 Hz from rest-free rolling: x, y and (optionally) w2z."""
    t = np.linspace(0.0, duration, int(round(duration * 100)) + 1)
    cols = {
        "t": ("s", t),
        "x": ("m", 0.3 * t + 0.05 * np.sin(1.3 * t)),
        "y": ("m", 0.2 * np.sin(0.8 * t)),
    }
    if spin:
        cols["w2z"] = ("rad/s", 0.1 * np.sin(t))
    for name, values in changes.items():
        if values is None:
            cols.pop(name)
        else:
            cols[name] = (cols[name][0], values)
    write_csv(path, [(n, u, v) for n, (u, v) in cols.items()], allow_nonfinite=True)
    return path


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory) -> Path:
    """The 1 m circle's first 3 s (the 1 s ramp from rest, then rolling at 0.25 m/s)."""
    out = tmp_path_factory.mktemp("circle") / "out"
    assert _inverse(CIRCLE, "--out", out, "--duration", "3") == 0
    return out


def test_energy_balance_of_the_written_csv_closes(circle_run):
    # The run's CVODES rtol is 1e-9 and max T is ~0.9 J on this circle, so the
    # balance closes to ~1e-7 J; the CSV's 12 digits add ~1e-10 J.
    c = _columns(circle_run)
    E = c["T"] + c["V"]
    resid = E - E[0] - c["work"]
    assert np.max(np.abs(resid)) < 1e-6
    assert c["T"].max() > 0.1  # the shell does move
    s = _summary(circle_run)
    assert s["success"] is True and s["status"] == "ok"
    assert s["energy_residual_J"] == pytest.approx(np.max(np.abs(resid)), rel=1e-3, abs=1e-9)
    assert s["energy_residual_rel_max_T"] == pytest.approx(s["energy_residual_J"] / c["T"].max())
    # The work is the integral of the written powers: Simpson's rule on pairs of
    # 10 ms steps (O(h^4); measured 1.1e-7 J, the ramp's jerk steps included).
    P = sum(c[n] for n in schema.POWER_COLUMNS)
    h = 0.01
    W = np.r_[0.0, np.cumsum(h / 3 * (P[0:-2:2] + 4 * P[1:-1:2] + P[2::2]))]
    assert np.max(np.abs(W - c["work"][::2])) < 1e-6


def test_forward_dynamics_under_the_written_torques_follow_the_path(circle_run):
    # Independent of the inverse's ODE: the model's forward dynamics from the first
    # row, under the torques held on each 10 ms interval at their midpoint value
    # (the average of its two rows: a second-order hold). Measured: 0.13 mm over
    # 3 s (1.4 mm with the left row's torque), so 1 mm leaves room and still fails a
    # wrong torque: the shell is driven open loop through the platform's pendulum.
    c = _columns(circle_run)
    X = np.column_stack([c[n] for n in STATE_NAMES])
    tau = np.column_stack([c[n] for n in schema.TORQUE_COLUMNS])
    sim = simulate_sf(SphereRobot(RobotParams.paper()), X[0], c["t"], 0.5 * (tau[1:] + tau[:-1]))
    dev = np.hypot(*(sim.X[:, XY] - X[:, XY]).T)
    assert dev.max() < 1e-3
    assert np.max(np.abs(sim.X[:, PLATFORM] - X[:, PLATFORM])) < 1e-3


def test_the_paper_run_where_its_heading_and_the_spin_agree(tmp_path):
    # The paper holds the shell's Euler heading q4 = 0, i.e. the spin
    # w2z = q4' + sin(q5) q6' (model-spec). Given that spin as the path's w2z column,
    # the singularity-free inverse must reproduce the paper's Euler-coordinate run.
    # The path is then a cubic spline through the paper's 100 Hz rows: its
    # acceleration is off by O(h^2) inside (5.7e-6 N m measured) and more at the
    # ends, where the spline's end condition decides (4.4e-5 N m).
    assert cli.main(["paper", "--out", str(tmp_path / "paper"), "--duration", "4"]) == 0
    p = read_csv(tmp_path / "paper" / schema.PAPER_CSV)
    w2z = p["dq4"] + np.sin(p["q5"]) * p["dq6"]
    assert np.max(np.abs(w2z)) > 0.1  # not the no-spin case
    path = tmp_path / "s_curve.csv"
    write_csv(path, [("t", "s", p["t"]), ("x", "m", p["x"]), ("y", "m", p["y"]),
                     ("w2z", "rad/s", w2z)])  # fmt: skip
    assert _inverse(path, "--out", tmp_path / "inv") == 0
    c = _columns(tmp_path / "inv")
    for name in schema.TORQUE_COLUMNS:
        assert np.max(np.abs(c[name] - p[name])) < 1e-4, name
        assert np.max(np.abs(c[name] - p[name])[5:-5]) < 2e-5, name
    for name in (*schema.WHEEL_RATE_COLUMNS, *schema.PLATFORM_COLUMNS):
        assert np.max(np.abs(c[name] - p[name])) < 1e-5, name


def test_the_written_states_follow_the_requested_path(tmp_path):
    path = _path_csv(tmp_path / "path.csv")
    req = read_csv(path)
    out = tmp_path / "out"
    assert _inverse(path, "--out", out) == 0
    c = _columns(out)
    np.testing.assert_array_equal(c["t"], req["t"])
    # The spline passes through every row; the CSVs keep 12 digits.
    for name in ("x", "y", "w2z"):
        np.testing.assert_allclose(c[name], req[name], rtol=0, atol=1e-10)
    # The written speeds are the path's: central differences of the rows, O(h^2).
    for name, of in (("dx", "x"), ("dy", "y")):
        fd = np.gradient(req[of], req["t"], edge_order=2)
        np.testing.assert_allclose(c[name], fd, rtol=0, atol=1e-4)
    quat = np.column_stack([c[n] for n in schema.SHELL_QUAT_COLUMNS])
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-8)
    s = _summary(out)
    assert s["success"] is True and s["source"]["kind"] == "path"
    assert s["samples"] == 201 and s["duration_s"] == 2.0


def test_the_s_curve_problem_rolls_without_spin(tmp_path):
    # Its heading is the paper's q4 (shell_q4), which the inverse does not prescribe:
    # it holds w2z = 0 instead (unlike ``sphere-ocp paper``, which holds q4 = 0).
    out = tmp_path / "out"
    assert _inverse(PROBLEMS / "s_curve_tracking.yaml", "--out", out, "--duration", "1") == 0
    assert np.all(_columns(out)["w2z"] == 0.0)
    assert "w2z = 0" in _summary(out)["source"]["spin"]


def test_header_and_rows_follow_the_schema(circle_run):
    header = (circle_run / schema.INVERSE_CSV).read_text().splitlines()[0]
    assert header == ",".join(f"{n} [{u}]" for n, u in schema.INVERSE_COLUMNS)
    assert header.startswith("t [s],")
    for name in schema.TORQUE_COLUMNS:
        assert f"{name} [N m]" in header
    for name in schema.POWER_COLUMNS:
        assert f"{name} [W]" in header
    c = _columns(circle_run)
    np.testing.assert_allclose(c["t"], np.arange(301) / 100, atol=1e-12)  # both ends
    s = _summary(circle_run)
    assert list(s)[: len(schema.INVERSE_SUMMARY_KEYS)] == list(schema.INVERSE_SUMMARY_KEYS)
    for key in schema.WHEEL_PEAK_KEYS:
        assert len(s[key]) == 3
    tau = np.column_stack([c[n] for n in schema.TORQUE_COLUMNS])
    np.testing.assert_allclose(s["max_abs_tau_Nm"], np.abs(tau).max(axis=0), rtol=1e-9)
    for png in ("inverse_path", "inverse_torques_powers", "inverse_platform",
                "inverse_wheel_rates", "inverse_energy_balance"):  # fmt: skip
        assert (circle_run / f"{png}.png").stat().st_size > 1000


def test_result_readers_take_an_inverse_result(circle_run):
    from sphere_ocp.analysis.requirements import load_trajectory

    res = load_result(circle_run)
    assert res.kind == "inverse" and res.csv_path.name == schema.INVERSE_CSV
    traj = load_trajectory(circle_run)
    assert traj.accel_source == "given" and traj.tau.shape == (301, 3)


def test_a_tilt_past_the_limit_keeps_its_rows(tmp_path, capsys):
    # The circle's ramp tilts the platform 4.3 deg; a 2 deg limit stops it early.
    out = tmp_path / "out"
    assert _inverse(CIRCLE, "--out", out, "--tilt-max", "2") == 1
    s = _summary(out)
    assert s["success"] is False
    assert "tilted" in s["status"] and "t = " in s["status"]
    c = _columns(out)
    assert 2 < len(c["t"]) < 1201
    assert all(np.all(np.isfinite(v)) for v in c.values())
    tilt = np.degrees(np.arccos(np.cos(c["q2"]) * np.cos(c["q3"])))
    assert tilt.max() <= 2.0
    stop = float(s["status"].split("t = ")[1].split(" s")[0])
    assert c["t"][-1] < stop <= c["t"][-1] + 0.0100001
    assert "tilted" in capsys.readouterr().err


def test_the_default_tilt_limit_stops_a_platform_that_tips_over(tmp_path):
    # A 0.25 m circle whose speed grows without bound (0.75 t m/s): the pendulum is
    # swung over; past 90 deg the run stops with its rows, and exits 1.
    t = np.arange(501) / 100
    th = 1.5 * t**2
    path = tmp_path / "tip.csv"
    write_csv(path, [("t", "s", t), ("x", "m", 0.25 * np.sin(th)),
                     ("y", "m", 0.25 * (1 - np.cos(th)))])  # fmt: skip
    out = tmp_path / "out"
    assert _inverse(path, "--out", out) == 1
    s = _summary(out)
    assert s["success"] is False and "90 deg" in s["status"]
    assert 80 < s["max_tilt_deg"] <= 90 and s["samples"] < 501


def test_a_problem_tilt_limit_is_reported_not_imposed(tmp_path, capsys):
    problem = tmp_path / "circle.yaml"
    text = CIRCLE.read_text().replace("robot: ../robot_paper.yaml\n", "")  # the paper's
    assert "\nlimits:\n" in text
    problem.write_text(text.replace("\nlimits:\n", "\nlimits:\n  tilt_max_deg: 3.0\n"))
    assert _inverse(problem, "--out", tmp_path / "out", "--duration", "2") == 0
    s = _summary(tmp_path / "out")
    assert s["problem_tilt_limit_deg"] == 3.0 and s["max_tilt_deg"] > 3.0
    assert "limits.tilt_max_deg" in capsys.readouterr().err


@pytest.mark.parametrize(
    "change, where",
    [
        ({"y": None}, "key 'y'"),
        ({"x": np.r_[0.0, np.nan, np.zeros(199)]}, "key 'x'"),
        ({"t": np.r_[0.0, 0.01, 0.01, np.arange(3, 201) / 100]}, "key 't'"),
        ({"t": np.arange(201) * 0.010025}, "multiple of 0.01"),
    ],
    ids=["no y", "NaN", "t not increasing", "duration"],
)
def test_a_bad_path_exits_2_naming_the_file_and_column(tmp_path, capsys, change, where):
    path = _path_csv(tmp_path / "bad.csv", **change)
    assert _inverse(path, "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert str(path) in err and where in err
    assert not (tmp_path / "out").exists()


def test_a_problem_without_a_reference_exits_2(tmp_path, capsys):
    path = PROBLEMS / "point_to_point_min_time.yaml"
    assert _inverse(path, "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert str(path) in err and "reference" in err


def test_a_duration_off_the_100_hz_grid_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's own usage error
        _inverse(CIRCLE, "--out", tmp_path / "out", "--duration", "1.005")
    assert exc.value.code == 2
    assert "--duration" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_duration_past_the_horizon_exits_2(tmp_path, capsys):
    assert _inverse(CIRCLE, "--out", tmp_path / "out", "--duration", "13") == 2
    err = capsys.readouterr().err
    assert str(CIRCLE) in err and "horizon" in err
