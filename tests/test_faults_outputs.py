"""Faults of outputs and inputs: each is injected into ``tmp_path``, and the test asserts
the exit code, the message, and that nothing is lost.

* output directories: a regular file, a path under a regular file, an unwritable
  folder (exit 2 before any work); runs never mix in one directory; a failed run's
  files are moved into place marked failed;
* a failed ``paper`` run keeps its rows, names CVODES's time, and prints one line;
* the ``problem.yaml`` of a result solves again on its own, to the same objective;
* NaN and inf are bad input in a reference, a problem, a robot, a catalog, a
  result CSV and a summary (a result marked failed may hold NaN);
* the robot's geometry is checked (L1 < l + r, r < l, wheels apart).

Faults bite for root too (CI runs as root): regular files where directories are
expected, monkeypatching, or an unprivileged user through ``setpriv``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp import cli, schema
from sphere_ocp.errors import ConfigError, SphereOcpError
from sphere_ocp.io import read_csv, write_csv
from sphere_ocp.model import RobotParams
from sphere_ocp.sim import SCurve

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

#: A robot whose shell reaches cos(q5) = 0 on the paper's S-curve: R = l + r = 0.05 m,
#: so q5 = -y/R passes -pi/2 when y = 0.1 sin(0.4 pi t) reaches 0.0785 m (t = 0.726 s).
TINY_ROBOT = """\
r: 0.01
l: 0.04
L1: 0.03
m1: 17.57
m2: 2.87
m3: 0.45
J_B1: [0.78, 0.78, 0.78]
J_B2: 0.13
J_B3: [0.001, 0.002]
"""


def _cli(*args: object) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "sphere_ocp.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=600, env=env)  # fmt: skip


def _no_work(monkeypatch) -> None:
    """Make every command's computation an error: a bad --out must be found before it."""
    import sphere_ocp.export_c as export_mod
    import sphere_ocp.ocp.problem.inverse_source as inverse_mod
    import sphere_ocp.ocp.solving.solver as solver_mod
    import sphere_ocp.sim as sim_mod

    def work(*args, **kwargs):
        raise AssertionError("the computation ran before --out was checked")

    monkeypatch.setattr(solver_mod, "solve", work)
    monkeypatch.setattr(sim_mod, "run_paper", work)
    monkeypatch.setattr(inverse_mod, "run_source", work)
    monkeypatch.setattr(export_mod, "export_c", work)


def _command(name: str, out: Path) -> list[str]:
    problem = str(PROBLEMS / "s_curve_tracking.yaml")
    return {
        "solve": ["solve", problem, "--out", str(out), "--N", "30", "--quiet"],
        "paper": ["paper", "--out", str(out), "--duration", "0.5"],
        "inverse": ["inverse", problem, "--out", str(out), "--duration", "0.5"],
        "export-c": ["export-c", "--out", str(out), "--no-compile"],
    }[name]


COMMANDS = ("solve", "paper", "inverse", "export-c")


# ---------------------------------------------------------------- output directories
@pytest.mark.parametrize("command", COMMANDS)
def test_out_is_a_regular_file_exits_2_before_any_work(tmp_path, monkeypatch, capsys, command):
    _no_work(monkeypatch)
    target = tmp_path / "taken"
    target.write_text("keep me\n")
    assert cli.main(_command(command, target)) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(target) in err and "--out" in err
    assert "regular file" in err
    assert target.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # no staging left over


@pytest.mark.parametrize("command", COMMANDS)
def test_out_under_a_regular_file_exits_2_before_any_work(tmp_path, monkeypatch, capsys, command):
    _no_work(monkeypatch)
    blocker = tmp_path / "file"
    blocker.write_text("keep me\n")
    assert cli.main(_command(command, blocker / "sub" / "out")) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(blocker) in err and "regular file" in err
    assert blocker.read_text() == "keep me\n"


@pytest.mark.slow
def test_report_out_a_regular_file_exits_2(tmp_path, capsys):
    res = tmp_path / "res"
    assert cli.main(["paper", "--out", str(res), "--duration", "0.2", "--no-compile"]) == 0
    target = tmp_path / "taken"
    target.write_text("keep me\n")
    capsys.readouterr()
    assert cli.main(["report", str(res), "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert str(target) in err and "regular file" in err and target.read_text() == "keep me\n"


def test_unwritable_out_exits_2_before_any_work(tmp_path, monkeypatch, capsys):
    """os.access is what the check asks (root passes it, so it is monkeypatched)."""
    import sphere_ocp.outputs.staging as staging

    _no_work(monkeypatch)
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(staging.os, "access", lambda p, m: Path(p) != ro and real(p, m))
    assert cli.main(_command("solve", ro / "out")) == 2
    assert "not writable" in capsys.readouterr().err
    assert cli.main(_command("paper", ro)) == 2
    err = capsys.readouterr().err
    assert str(ro) in err and "not writable" in err


def _setpriv() -> list[str]:
    if os.geteuid() != 0:
        pytest.skip("setpriv to an unprivileged user needs root")
    exe = shutil.which("setpriv")
    if exe is None:
        pytest.skip("setpriv is not installed")
    probe = subprocess.run([exe, "--reuid=65534", "--regid=65534", "--clear-groups",
                            sys.executable, "-c", f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
                            "import sphere_ocp"], capture_output=True)  # fmt: skip
    if probe.returncode != 0:
        pytest.skip("the unprivileged user cannot run this checkout's Python")
    return [exe, "--reuid=65534", "--regid=65534", "--clear-groups"]


@pytest.fixture
def reachable(tmp_path):
    """tmp_path made reachable (not readable) for other users, restored afterwards."""
    changed = []
    for d in (tmp_path, *tmp_path.parents):
        mode = d.stat().st_mode & 0o777
        if mode & 0o001 == 0:
            changed.append((d, mode))
            d.chmod(mode | 0o001)
    yield tmp_path
    for d, mode in changed:
        d.chmod(mode)


def _paper_as_user(runner: list[str], out: Path, home: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HOME": str(home)}
    return subprocess.run([*runner, sys.executable, "-m", "sphere_ocp.cli", "paper",
                           "--out", str(out), "--duration", "0.2", "--no-compile"],
                          capture_output=True, text=True, timeout=300, env=env)  # fmt: skip


@pytest.mark.slow
def test_unreachable_out_as_an_unprivileged_user_exits_2(tmp_path):
    runner = _setpriv()
    tmp_path.chmod(0o700)  # owned by root: the user 65534 may not enter it
    proc = _paper_as_user(runner, tmp_path / "out", tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and str(tmp_path / "out") in proc.stderr


@pytest.mark.slow
def test_read_only_out_as_an_unprivileged_user_exits_2(reachable):
    runner = _setpriv()
    ro = reachable / "ro"  # owned by root, mode 755: read-only to the user 65534
    ro.mkdir(mode=0o755)
    ro.chmod(0o755)
    for out in (ro, ro / "new"):
        proc = _paper_as_user(runner, out, ro)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr and str(ro) in proc.stderr
        assert "not writable" in proc.stderr
    assert list(ro.iterdir()) == []


@pytest.mark.slow
def test_rerun_replaces_the_result_whole(tmp_path, capsys):
    out = tmp_path / "p"
    assert cli.main(["paper", "--out", str(out), "--duration", "0.3", "--no-compile"]) == 0
    (out / "stale.txt").write_text("from an older run\n")
    assert cli.main(["paper", "--out", str(out), "--duration", "0.2", "--no-compile"]) == 0
    assert not (out / "stale.txt").exists()
    assert len(read_csv(out / schema.PAPER_CSV)["t"]) == 21
    assert json.loads((out / schema.SUMMARY_FILE).read_text())["duration_s"] == 0.2
    assert json.loads((out / schema.RUN_FILE).read_text())["status"] == "complete"
    assert [p.name for p in tmp_path.iterdir()] == ["p"]  # no staging or old copy left
    # report RESULT --out RESULT writes into the result in place
    assert cli.main(["report", str(out), "--out", str(out)]) == 0
    assert (out / schema.REPORT_FILE).is_file() and (out / schema.PAPER_CSV).is_file()


@pytest.mark.slow
def test_a_directory_that_is_not_a_result_is_refused_unless_force(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("precious\n")
    assert cli.main(["paper", "--out", str(out), "--duration", "0.2", "--no-compile"]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "--force" in err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    args = ["paper", "--out", str(out), "--duration", "0.2", "--no-compile", "--force"]
    assert cli.main(args) == 0
    assert not (out / "notes.txt").exists() and (out / schema.PAPER_CSV).is_file()


@pytest.mark.slow
def test_a_run_that_writes_nothing_leaves_the_old_result(tmp_path, monkeypatch, capsys):
    import sphere_ocp.sim as sim_mod

    out = tmp_path / "p"
    assert cli.main(["paper", "--out", str(out), "--duration", "0.2", "--no-compile"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def boom(*args, **kwargs):
        raise SphereOcpError("injected failure before any file")

    monkeypatch.setattr(sim_mod, "run_paper", boom)
    assert cli.main(["paper", "--out", str(out), "--duration", "0.2"]) == 1
    assert "injected failure" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["p"]


def test_a_computation_that_fails_mid_write_is_moved_into_place_marked_failed(
    tmp_path, monkeypatch, capsys
):
    """A failed computation still writes what it has, marked failed (a failed *write*,
    an OSError, keeps the previous result instead: tests/test_faults_results.py)."""
    import sphere_ocp.outputs.paper as paper_out

    out = tmp_path / "p"

    def figures(run, out_dir):
        raise SphereOcpError("the figures failed (injected)")

    monkeypatch.setattr(paper_out, "paper_figures", figures)
    assert cli.main(["paper", "--out", str(out), "--duration", "0.2", "--no-compile"]) == 1
    assert "injected" in capsys.readouterr().err
    assert len(read_csv(out / schema.PAPER_CSV)["t"]) == 21  # what was written is kept
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert summary["success"] is False and "injected" in summary["status"]
    run = json.loads((out / schema.RUN_FILE).read_text())
    assert run["status"] == "failed" and "injected" in run["error"]


# ---------------------------------------------------------------- a failed paper run
@pytest.mark.slow
def test_failed_paper_run_keeps_its_rows_and_prints_one_line(tmp_path):
    robot = tmp_path / "tiny.yaml"
    robot.write_text(TINY_ROBOT)
    out = tmp_path / "p"
    proc = _cli("paper", "--out", out, "--robot", robot, "--quiet")  # no compile progress
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr  # no raw CVODES warnings on the terminal
    assert "cos(q5)" in lines[0] and "t = 0.726 s" in lines[0] and str(out) in lines[0]
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert summary["success"] is False
    assert "cos(q5)" in summary["status"] and "t = 0.7" in summary["status"]
    cols = read_csv(out / schema.PAPER_CSV)
    assert 0.7 <= cols["t"][-1] < 0.726 and len(cols["t"]) == round(cols["t"][-1] * 100) + 1
    assert json.loads((out / schema.RUN_FILE).read_text())["status"] == "failed"


@pytest.mark.slow
def test_cvodes_messages_go_to_the_log(caplog, capfd):
    import logging

    from sphere_ocp.model import SphereRobot
    from sphere_ocp.sim import run_paper

    robot = SphereRobot(RobotParams(**yaml.safe_load(TINY_ROBOT)))
    with caplog.at_level(logging.DEBUG, logger="sphere_ocp"), pytest.raises(SphereOcpError):
        run_paper(robot, duration=1.0, reference=SCurve(), compile=False)
    assert "mxstep" not in capfd.readouterr().err
    assert any("CVODES: " in r.getMessage() and "t = 0.726" in r.getMessage()
               for r in caplog.records)  # fmt: skip


# ---------------------------------------------------------------- a self-contained problem
def _problem_with_files(d: Path) -> Path:
    """A problem naming a robot file, a reference CSV and a motor catalog, relatively."""
    d.mkdir()
    shutil.copy(PROBLEMS / "robot_paper.yaml", d / "robot.yaml")
    shutil.copy(PROBLEMS / "motors.yaml", d / "catalog.yaml")
    t = np.linspace(0.0, 3.0, 31)
    pos, _, _ = SCurve().evaluate(t)
    write_csv(d / "ref.csv", [("t", "s", t), ("x", "m", pos[0]), ("y", "m", pos[1])])
    problem = {
        "name": "with_files",
        "robot": "robot.yaml",
        "horizon": {"duration": 3.0},
        "discretisation": {"N": 100, "degree": 3},
        "reference": {"kind": "csv", "file": "ref.csv"},
        "cost": {"tracking": 1000.0, "effort": 0.01},
        "limits": {"tau_max": 1.0},
        "motor": {"catalog": "catalog.yaml", "name": "brushed_12v_10w",
                  "gearhead": "planetary_1stage", "ratio": 5.2},
        "initial": {"preset": "reference_start"},
    }  # fmt: skip
    path = d / "problem.yaml"
    path.write_text(yaml.safe_dump(problem, sort_keys=False))
    return path


@pytest.mark.slow
def test_saved_problem_solves_again_to_the_same_objective(tmp_path):
    src = _problem_with_files(tmp_path / "src")
    other = tmp_path / "src" / "other_robot.yaml"
    other.write_text((PROBLEMS / "robot_compact.yaml").read_text())
    first = tmp_path / "first"
    proc = _cli("solve", src, "--out", first, "--N", "40", "--degree", "2", "--robot", other,
                "--quiet", "--no-report", "--no-compile")  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    saved = yaml.safe_load((first / schema.PROBLEM_FILE).read_text())
    assert saved["discretisation"]["N"] == 40 and saved["discretisation"]["degree"] == 2
    assert saved["robot"]["L1"] == RobotParams.from_yaml(other).L1  # --robot, inline
    assert saved["solver"]["compile"] is False
    for key, value in (("reference", saved["reference"]["file"]),
                       ("motor", saved["motor"]["catalog"])):  # fmt: skip
        assert (first / value).is_file() and not Path(value).is_absolute(), key
    # the result alone: moved elsewhere, with the original files gone
    moved = tmp_path / "elsewhere" / "first"
    moved.parent.mkdir()
    shutil.move(first, moved)
    shutil.rmtree(tmp_path / "src")
    again = tmp_path / "again"
    proc = _cli("solve", moved / schema.PROBLEM_FILE, "--out", again, "--quiet", "--no-report")
    assert proc.returncode in (0, 1), proc.stderr
    a = json.loads((moved / schema.SUMMARY_FILE).read_text())
    b = json.loads((again / schema.SUMMARY_FILE).read_text())
    assert a["success"] and b["success"]
    # the same NLP and the same IPOPT: the same objective within 1e-8 relative
    assert b["objective"] == pytest.approx(a["objective"], rel=1e-8)
    info = json.loads((again / schema.SOLVE_INFO_FILE).read_text())
    assert info["N"] == 40 and info["degree"] == 2


@pytest.mark.slow
def test_solve_no_report_leaves_no_older_report(tmp_path):
    out = tmp_path / "s"
    problem = PROBLEMS / "s_curve_tracking.yaml"
    assert _cli("solve", problem, "--out", out, "--N", "30", "--quiet").returncode in (0, 1)
    assert (out / schema.REPORT_FILE).is_file()
    proc = _cli("solve", problem, "--out", out, "--N", "30", "--quiet", "--no-report")
    assert proc.returncode in (0, 1), proc.stderr
    assert not (out / schema.REPORT_FILE).exists() and (out / schema.SOLUTION_CSV).is_file()


# ---------------------------------------------------------------- NaN and inf
@pytest.mark.slow
def test_nan_in_a_reference_csv_exits_2_naming_row_and_column(tmp_path):
    src = _problem_with_files(tmp_path / "src")
    ref = tmp_path / "src" / "ref.csv"
    lines = ref.read_text().splitlines()
    cells = lines[3].split(",")
    cells[2] = "nan"
    lines[3] = ",".join(cells)
    ref.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    proc = _cli("solve", src, "--out", out, "--quiet")
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and str(ref) in err and "reference.file" in err
    assert "row 3" in err and "'y'" in err and "finite" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"reference": {"kind": "s_curve", "A1": float("nan")}}, "reference.A1"),
        ({"reference": {"kind": "s_curve", "A2": "inf"}}, "reference.A2"),
        ({"limits": {"tau_max": float("nan")}}, "limits.tau_max"),
        ({"cost": {"tracking": float("inf"), "effort": 0.01}}, "cost.tracking"),
        ({"initial": {"preset": "rest", "x": float("nan")}}, "initial.x"),
        ({"final": {"y": [0.0, float("inf")]}}, "final.y"),
        ({"horizon": {"duration": float("inf")}}, "horizon.duration"),
    ],
    ids=["A1 nan", "A2 'inf'", "tau_max", "tracking", "initial", "final", "horizon"],
)
def test_nan_in_a_problem_exits_2_naming_the_key(tmp_path, capsys, change, key):
    data = yaml.safe_load((PROBLEMS / "s_curve_tracking.yaml").read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    data.update(change)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli.main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and f"key '{key}'" in err, err


@pytest.mark.parametrize("key", ["m1", "J_B2", "alpha_deg", "g"])
def test_nan_in_a_robot_exits_2_naming_the_key(tmp_path, capsys, key):
    data = yaml.safe_load((PROBLEMS / "robot_paper.yaml").read_text())
    data[key] = float("nan")
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli.main(["paper", "--robot", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and f"key '{key}'" in err and "finite" in err


@pytest.mark.slow
def test_nan_in_a_catalog_exits_2_naming_the_key(tmp_path, capsys):
    res = tmp_path / "res"
    assert cli.main(["paper", "--out", str(res), "--duration", "0.2", "--no-compile"]) == 0
    text = (PROBLEMS / "motors.yaml").read_text().replace("R_m: 3.5", "R_m: .nan", 1)
    cat = tmp_path / "motors.yaml"
    cat.write_text(text)
    capsys.readouterr()
    assert cli.main(["size", str(res), "--motors", str(cat), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert str(cat) in err and "R_m" in err and "finite" in err


def _result_with_nan(tmp_path: Path, *, failed: bool) -> Path:
    res = tmp_path / "res"
    assert cli.main(["paper", "--out", str(res), "--duration", "0.2", "--no-compile"]) == 0
    csv = res / schema.PAPER_CSV
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    j = header.index("tau8 [N m]")
    cells = lines[5].split(",")
    cells[j] = "nan"
    lines[5] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    if failed:
        summary = json.loads((res / schema.SUMMARY_FILE).read_text())
        summary.update(success=False, status="singular (injected)")
        (res / schema.SUMMARY_FILE).write_text(json.dumps(summary))
    return res


@pytest.mark.parametrize("command", ["report", "size", "animate"])
@pytest.mark.slow
def test_nan_in_a_result_csv_exits_2_naming_row_and_column(tmp_path, capsys, command):
    res = _result_with_nan(tmp_path, failed=False)
    out = tmp_path / "o"
    args = {"report": ["report", str(res), "--out", str(out)],
            "size": ["size", str(res), "--motors", str(PROBLEMS / "motors.yaml"), "--out",
                     str(out)],
            "animate": ["animate", str(res), "--out", str(out / "a.gif")]}[command]  # fmt: skip
    capsys.readouterr()
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert schema.PAPER_CSV in err and "row 5 (line 6)" in err and "tau8" in err and "finite" in err


@pytest.mark.slow
def test_a_result_marked_failed_may_hold_nan(tmp_path, capsys):
    res = _result_with_nan(tmp_path, failed=True)
    assert cli.main(["report", str(res), "--out", str(res)]) == 0
    assert (res / schema.REPORT_FILE).is_file()


@pytest.mark.slow
def test_nan_in_a_summary_exits_2(tmp_path, capsys):
    res = tmp_path / "res"
    assert cli.main(["paper", "--out", str(res), "--duration", "0.2", "--no-compile"]) == 0
    path = res / schema.SUMMARY_FILE
    path.write_text(path.read_text().replace('"max_T_J": ', '"max_T_J": NaN, "was": ', 1))
    capsys.readouterr()
    assert cli.main(["report", str(res), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "NaN" in err


# ---------------------------------------------------------------- geometry
@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"L1": 0.31}, "L1"),  # the centre of gravity outside the shell (l + r = 0.31)
        ({"L1": 0.40}, "L1"),
        ({"r": 0.25}, "r"),  # r = l
        ({"alpha_deg": 80.0}, "alpha_deg"),  # sqrt(3) 0.25 cos 80 = 0.075 m < 2 r = 0.12 m
    ],
)
def test_an_impossible_robot_exits_2_naming_the_key(tmp_path, capsys, change, key):
    data = yaml.safe_load((PROBLEMS / "robot_paper.yaml").read_text())
    data.update(change)
    if "r" in change:
        data["L1"] = 0.2
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli.main(["paper", "--robot", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(path) in err and f"key '{key}'" in err
    assert not (tmp_path / "out").exists()


def test_the_wheel_check_is_the_documented_bound():
    """sqrt(3) l cos(alpha) > 2 r: just inside passes, just outside is refused."""
    import math

    p = RobotParams.paper()
    limit = math.degrees(math.acos(2 * p.r / (math.sqrt(3) * p.l)))  # 73.9 deg
    RobotParams(**{**p.__dict__, "alpha_deg": limit - 1e-6})
    with pytest.raises(ConfigError, match="wheels intersect") as info:
        RobotParams(**{**p.__dict__, "alpha_deg": limit + 1e-6})
    assert info.value.key == "alpha_deg"


def test_the_paper_and_compact_robots_pass():
    RobotParams.paper()
    RobotParams.from_yaml(PROBLEMS / "robot_paper.yaml")
    RobotParams.from_yaml(PROBLEMS / "robot_compact.yaml")
