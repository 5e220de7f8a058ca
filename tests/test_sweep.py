"""Sweeps with the planner: the CLI, resuming, local against Dask, and no recompiles."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import yaml
from support.paths import PROBLEMS

from sphere_ocp import cli
from sphere_ocp.errors import ConfigError
from sphere_ocp.ocp.problem.ocp_problem import problem_from_mapping
from sphere_ocp.sweep.points import apply_point, make_payload
from sphere_ocp.sweep.spec import load_sweep

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

NUMERIC = ("objective", "peak_tau7_Nm", "rms_tau8_Nm", "peak_speed9_rad_s", "peak_power7_W",
           "work_neg8_J", "final_time_s")  # fmt: skip


def _sweep_file(tmp_path: Path, axes: list[dict], name="t") -> Path:
    data = {
        "name": name,
        "problem": str(PROBLEMS / "s_curve_sizing.yaml"),
        "motors": str(PROBLEMS / "motors.yaml"),
        "axes": axes,
        "discretisation": {"N": 50},  # the coarsest mesh whose certificate passes here
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _rows(out: Path) -> list[dict]:
    with (out / "results.csv").open(newline="") as fh:
        return sorted(csv.DictReader(fh), key=lambda r: int(r["index"]))


def test_shipped_study_loads():
    spec = load_sweep(PROBLEMS / "sizing_s_curve_speed.yaml")
    assert spec.axes[0].name == "s_curve.speed"
    assert spec.axes[0].values[0] == 0.2 and spec.axes[0].values[-1] == 1.0


def test_speed_axis_keeps_the_path_shape():
    spec = load_sweep(PROBLEMS / "sizing_s_curve_speed.yaml")
    payload = make_payload(spec.problem_file, None)
    base = payload.problem_data["reference"]
    data = apply_point(payload, {"s_curve.speed": 0.5})
    ref, T = data["reference"], data["horizon"]["duration"]
    s = 0.5 / base["A1"]
    assert ref["A1"] == 0.5 and ref["omega"] == pytest.approx(base["omega"] * s)
    assert ref["sigma"] == pytest.approx(base["sigma"] * s) and T == pytest.approx(10.0 / s)
    assert ref["A1"] * T == pytest.approx(2.0)  # the same 2 m forward
    problem = problem_from_mapping(data, file=str(spec.problem_file))
    assert problem.horizon.duration == pytest.approx(4.0)


def test_robot_and_distance_axes():
    payload = make_payload(PROBLEMS / "point_to_point_min_time.yaml", None)
    data = apply_point(payload, {"robot.m1": 12.0, "distance": 5.0})
    problem = problem_from_mapping(data, file=str(PROBLEMS / "point_to_point_min_time.yaml"))
    assert problem.robot.m1 == 12.0 and problem.robot.m2 == 2.87
    assert math.hypot(data["final"]["x"], data["final"]["y"]) == pytest.approx(5.0)
    with pytest.raises(ConfigError, match="s_curve reference"):
        apply_point(payload, {"s_curve.A2": 0.2})


def test_bad_sweep_file_exits_2(tmp_path, capsys):
    path = _sweep_file(tmp_path, [{"name": "s_curve.speed", "values": [0.2, "fast"]}])
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "axes[0].values[1]" in err
    path = _sweep_file(tmp_path, [{"name": "robot.colour", "values": [1]}], name="u")
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "unknown sweep parameter" in capsys.readouterr().err
    # a value that makes a bad robot is found before any solve, naming the sweep's axis
    path = _sweep_file(tmp_path, [{"name": "robot.m1", "values": [17.57, -1.0]}], name="v")
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "axes[0].values" in err[0]
    assert "m1" in err[0] and not (tmp_path / "v").exists()


def test_sweep_cli_local_resume_and_dask_identical(tmp_path, capsys, dask_scheduler):
    """Two chains of two points: local (2 workers), rerun (resumes), and on Dask."""
    axes = [{"name": "s_curve.speed", "values": [0.2, 0.3]},
            {"name": "s_curve.A2", "values": [0.08, 0.1]}]  # fmt: skip
    path = _sweep_file(tmp_path, axes)
    local = tmp_path / "local"
    assert cli.main(["sweep", str(path), "--out", str(local), "--workers", "2"]) == 0
    out = capsys.readouterr()
    assert "4 points (4 computed" in out.out and "points" in out.err  # progress on stderr
    rows = _rows(local)
    assert len(rows) == 4 and all(r["success"] == "True" for r in rows)
    assert all(r["certificate_passed"] == "True" for r in rows)
    # the parent compiled before dispatch: no point compiled anything
    assert all(int(r["compiles"]) == 0 for r in rows)
    assert all(r["motor"] for r in rows)  # a catalog motor drives these slow curves
    assert all(r["motor_status"] == "ok" for r in rows)
    assert not any(v.lower() == "nan" for r in rows for v in r.values())
    assert (local / "requirements.png").stat().st_size > 10_000
    # rerun: nothing to do
    assert cli.main(["sweep", str(path), "--out", str(local)]) == 0
    assert "0 computed, 4 already done" in capsys.readouterr().out

    dask_out = tmp_path / "dask"
    rc = cli.main(["sweep", str(path), "--out", str(dask_out), "--scheduler", dask_scheduler])
    assert rc == 0
    for a, b in zip(_rows(local), _rows(dask_out), strict=True):
        assert a["point_key"] == b["point_key"] and a["iterations"] == b["iterations"]
        for k in NUMERIC:
            va, vb = float(a[k]), float(b[k])
            assert abs(va - vb) <= 1e-9 * max(abs(va), abs(vb), 1e-300), (k, va, vb)
        assert a["motor"] == b["motor"] and a["ratio"] == b["ratio"]
