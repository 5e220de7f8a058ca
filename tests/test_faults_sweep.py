"""Faults of sweeps: stale results, torn rows and warm starts, points that all fail.

Each test injects the fault into ``tmp_path`` and checks the exit code (or the
exception), the message, and that nothing is lost: refused results stay as they
were, torn ones are computed again, once, and nothing is duplicated. Toy point
functions (``tests/sweep_toys.py``) keep them fast; the last test solves for real.
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
from pathlib import Path

import pytest
import yaml
from support.paths import PROBLEMS
from support.sweep_toys import planner_toy_point, toy_point

from sphere_ocp import ConfigError, cli
from sphere_ocp.sweep import Axis, SweepSpec, keys, points, run_sweep
from sphere_ocp.sweep.rows import POINT_HASH, ROW_SHA, VERDICT

ENGINE_LOG = "sphere_ocp.sweep.engine"


def _chain(n: int = 4) -> SweepSpec:
    """One chain of ``n`` points (each warm-started from the one before)."""
    return SweepSpec(name="toy", problem_file=Path("none.yaml"),
                     axes=(Axis("duration", tuple(float(i + 1) for i in range(n))),))  # fmt: skip


def _rows(out: Path) -> list[dict]:
    with (out / "results.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _values(out: Path) -> dict[int, str]:
    rows = _rows(out)
    indices = [int(r["index"]) for r in rows]
    assert len(indices) == len(set(indices)), "a row is duplicated"
    return {int(r["index"]): r["value"] for r in rows}


def _warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.name == ENGINE_LOG and r.levelno == logging.WARNING]  # fmt: skip


def _lines(path: Path) -> list[bytes]:
    return path.read_bytes().split(b"\r\n")[:-1]  # csv ends every line with CRLF


# ---------------------------------------------------------------- torn results rows
@pytest.mark.parametrize("fault", ["cut_mid_line", "half_row_appended", "garbage_appended"])
@pytest.mark.slow
def test_torn_row_is_computed_again(tmp_path, caplog, fault):
    out = tmp_path / "out"
    run_sweep(_chain(), out, toy_point, {}, workers=1)
    expected = _values(out)
    csv_path = out / "results.csv"
    lines = _lines(csv_path)
    last = lines[-1]
    if fault == "cut_mid_line":  # killed while writing the last row
        data = b"\r\n".join(lines[:-1]) + b"\r\n" + last[: len(last) // 2]
    elif fault == "half_row_appended":  # killed before the row, and half of it written
        data = b"\r\n".join(lines[:-1]) + b"\r\n" + last[: len(last) // 2] + b"\r\n"
    else:
        data = b"\r\n".join(lines[:-1]) + b"\r\n" + b'3,"\x00\xff\xfe' + b"\r\n"
    csv_path.write_bytes(data)
    caplog.set_level(logging.WARNING)
    run = run_sweep(_chain(), out, toy_point, {}, workers=1)
    assert run.computed == 1 and run.skipped == 3
    warns = _warnings(caplog)
    assert len(warns) == 1 and "torn" in warns[0] and "index" in warns[0]
    assert _values(out) == expected  # nothing lost, nothing duplicated, no NaN
    assert all(r[ROW_SHA] for r in _rows(out))
    # and the repaired table is trusted from then on
    caplog.clear()
    assert run_sweep(_chain(), out, toy_point, {}, workers=1).computed == 0
    assert not _warnings(caplog)


@pytest.mark.slow
def test_complete_row_without_its_line_end_is_kept(tmp_path, caplog):
    """A cut that took only the line end lost nothing: the row is kept, the file repaired."""
    out = tmp_path / "out"
    run_sweep(_chain(), out, toy_point, {}, workers=1)
    expected = _values(out)
    csv_path = out / "results.csv"
    csv_path.write_bytes(csv_path.read_bytes()[:-2])
    caplog.set_level(logging.WARNING)
    assert run_sweep(_chain(5), out, toy_point, {}, workers=1).computed == 1
    assert not _warnings(caplog)
    values = _values(out)
    assert len(values) == 5 and all(values[i] == v for i, v in expected.items())


# ---------------------------------------------------------------- torn warm starts
@pytest.mark.parametrize("fault", ["truncated", "garbage", "missing", "emptied"])
@pytest.mark.slow
def test_torn_warm_start_is_computed_again(tmp_path, caplog, fault):
    """Point 3 was killed before its row; the warm start point 2 handed on is torn: the
    rerun computes point 2 again (from point 1's) and then point 3, with one warning."""
    out = tmp_path / "out"
    run_sweep(_chain(), out, toy_point, {}, workers=1)
    expected = _values(out)
    csv_path = out / "results.csv"
    csv_path.write_bytes(b"\r\n".join(_lines(csv_path)[:-1]) + b"\r\n")
    warm = out / "warm" / "2.pkl"
    if fault == "truncated":
        warm.write_bytes(warm.read_bytes()[:7])
    elif fault == "garbage":
        warm.write_bytes(b"\x80\x05not a pickle at all")
    elif fault == "missing":
        warm.unlink()
    else:
        warm.write_bytes(b"")
    caplog.set_level(logging.WARNING)
    run = run_sweep(_chain(), out, toy_point, {}, workers=1)
    assert run.computed == 2
    warns = _warnings(caplog)
    assert len(warns) == 1 and "warm-start" in warns[0] and "2" in warns[0]
    # the chain's running sum continued from an intact warm start: the same numbers
    assert _values(out) == expected
    assert float(expected[3]) == pytest.approx(1 + 2 + 3 + 4)


@pytest.mark.slow
def test_kill_leftovers_are_removed(tmp_path):
    """A temporary file of a write cut short is not left behind."""
    out = tmp_path / "out"
    run_sweep(_chain(2), out, toy_point, {}, workers=1)
    (out / "warm" / ".1.pkl.123.tmp").write_bytes(b"half")
    run_sweep(_chain(2), out, toy_point, {}, workers=1)
    assert not list(out.rglob("*.tmp"))


# ---------------------------------------------------------------- stale results
@pytest.mark.slow
def test_other_settings_are_refused_naming_the_setting(tmp_path):
    out = tmp_path / "out"
    run_sweep(_chain(2), out, toy_point, {}, workers=1, settings={"discretisation.N": "40"})
    before = (out / "results.csv").read_bytes()
    with pytest.raises(ConfigError) as err:
        run_sweep(_chain(2), out, toy_point, {}, workers=1, settings={"discretisation.N": "60"})
    assert err.value.key == "discretisation.N"
    assert "discretisation.N is 60 now, 40 in sweep.json" in str(err.value)
    assert (out / "results.csv").read_bytes() == before  # nothing lost
    assert json.loads((out / "sweep.json").read_text())["settings"]["discretisation.N"] == "40"
    # the same settings resume
    run = run_sweep(_chain(3), out, toy_point, {}, settings={"discretisation.N": "40"})
    assert run.computed == 1 and run.skipped == 2


@pytest.mark.slow
def test_another_source_is_refused(tmp_path, monkeypatch):
    """The package's version stays 0.1.0 across changes: its source hash is in the key."""
    out = tmp_path / "out"
    run_sweep(_chain(2), out, toy_point, {}, workers=1)
    assert json.loads((out / "sweep.json").read_text())["settings"][keys.SOURCE_SETTING] == (
        keys.source_hash()
    )
    monkeypatch.setattr(keys, "source_hash", lambda: "0" * 32)
    with pytest.raises(ConfigError, match="sphere_ocp source is 0{32} now") as err:
        run_sweep(_chain(2), out, toy_point, {}, workers=1)
    assert err.value.key == keys.SOURCE_SETTING


def test_source_hash_follows_the_files(tmp_path, monkeypatch):
    """The hash reads the package's .py files: one byte more, another hash."""
    pkg = tmp_path / "sphere_ocp"
    shutil.copytree(Path(keys.__file__).parents[1], pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    copy = pkg / "sweep" / "keys.py"
    monkeypatch.setattr(keys, "__file__", str(copy))
    keys.source_hash.cache_clear()
    try:
        a = keys.source_hash()
        assert a == keys.source_hash()
        (pkg / "state.py").write_text((pkg / "state.py").read_text() + "\n# edited\n")
        keys.source_hash.cache_clear()
        assert keys.source_hash() != a
    finally:
        keys.source_hash.cache_clear()


# ---------------------------------------------------------------- stale results, CLI
def _sweep_file(tmp_path: Path, problem: Path, name: str = "sw", n: int = 40) -> Path:
    data = {
        "name": name,
        "problem": str(problem),
        "motors": str(PROBLEMS / "motors.yaml"),
        "axes": [{"name": "s_curve.speed", "values": [0.2, 0.3]}],
        "discretisation": {"N": n},
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture
def toy_planner(monkeypatch):
    """The CLI's sweep with a point function that does not solve."""
    monkeypatch.setattr(points, "solve_point", planner_toy_point)


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.slow
def test_cli_rerun_with_other_n_exits_2(tmp_path, capsys, toy_planner):
    out = tmp_path / "out"
    problem = PROBLEMS / "s_curve_sizing.yaml"
    assert cli.main(["sweep", str(_sweep_file(tmp_path, problem)), "--out", str(out)]) == 0
    capsys.readouterr()
    assert cli.main(["sweep", str(_sweep_file(tmp_path, problem)), "--out", str(out)]) == 0
    assert "0 computed, 2 already done" in capsys.readouterr().out
    before = (out / "results.csv").read_bytes()
    path60 = _sweep_file(tmp_path, problem, name="sw60", n=60)
    assert cli.main(["sweep", str(path60), "--out", str(out)]) == 2
    err = _one_error(capsys)
    assert str(out / "results.csv") in err and "discretisation.N" in err
    assert "60 now, 40 in sweep.json" in err and "--out" in err
    assert (out / "results.csv").read_bytes() == before
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["settings"]["discretisation.N"] == "40"


@pytest.mark.slow
def test_cli_rerun_with_another_robot_exits_2(tmp_path, capsys, toy_planner):
    out = tmp_path / "out"
    path = _sweep_file(tmp_path, PROBLEMS / "s_curve_sizing.yaml")
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 0
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["robot"]["source"] == str(PROBLEMS / "robot_paper.yaml")
    assert meta["robot"]["parameters"]["L1"] == 0.2 and meta["settings"]["robot.L1"] == "0.2"
    capsys.readouterr()
    before = (out / "results.csv").read_bytes()
    compact = PROBLEMS / "robot_compact.yaml"
    assert cli.main(["sweep", str(path), "--out", str(out), "--robot", str(compact)]) == 2
    err = _one_error(capsys)
    assert "key 'robot." in err and "in sweep.json" in err
    assert (out / "results.csv").read_bytes() == before
    # a sweep run with --robot records it
    out2 = tmp_path / "out2"
    assert cli.main(["sweep", str(path), "--out", str(out2), "--robot", str(compact)]) == 0
    meta = json.loads((out2 / "sweep.json").read_text())
    assert meta["robot"]["source"] == f"--robot {compact}"


@pytest.mark.parametrize("edit", ["problem", "catalog_file", "robot_file", "sweep_motors"])
@pytest.mark.slow
def test_cli_rerun_with_other_content_exits_2(tmp_path, capsys, toy_planner, edit):
    """An edit of the problem, or of a file it names, is a change of the sweep."""
    for name in ("s_curve_tracking_motor.yaml", "motors.yaml", "robot_paper.yaml"):
        shutil.copy(PROBLEMS / name, tmp_path / name)
    problem = tmp_path / "s_curve_tracking_motor.yaml"
    path = _sweep_file(tmp_path, problem)
    data = yaml.safe_load(path.read_text())
    data["motors"] = str(tmp_path / "motors.yaml")
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 0
    capsys.readouterr()
    before = (out / "results.csv").read_bytes()
    target, old, new, key = {
        "problem": (problem, "tracking: ", "tracking: 2", "cost.tracking"),
        "catalog_file": (tmp_path / "motors.yaml", "R_m: 3.5", "R_m: 3.6", "motor.catalog"),
        "robot_file": (tmp_path / "robot_paper.yaml", "m1: 17.57", "m1: 17.6", "robot.m1"),
        "sweep_motors": (tmp_path / "motors.yaml", "R_m: 3.5", "R_m: 3.6", "motors"),
    }[edit]
    text = target.read_text()
    assert old in text
    target.write_text(text.replace(old, new, 1))
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 2
    err = _one_error(capsys)
    assert key in err and "other settings" in err
    assert (out / "results.csv").read_bytes() == before


@pytest.mark.slow
def test_cli_row_of_older_format_exits_2(tmp_path, capsys, toy_planner):
    """Rows written before the keys existed cannot be told apart: refused, not trusted."""
    out = tmp_path / "out"
    path = _sweep_file(tmp_path, PROBLEMS / "s_curve_sizing.yaml")
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 0
    capsys.readouterr()
    rows = _rows(out)
    with (out / "results.csv").open("w", newline="") as fh:
        fields = [k for k in rows[0] if k not in (POINT_HASH, ROW_SHA)]
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 2
    assert "older sphere_ocp" in _one_error(capsys)


# ---------------------------------------------------------------- failed points
def test_failed_points_recommend_no_motor_in_the_figure(tmp_path, monkeypatch):
    """Rows of failed points, even ones that name a motor, show their failure."""
    from sphere_ocp.plots import sweep as plots

    shown: list[str] = []

    def capture(fig, path, **kw):
        shown.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        return Path(path)

    monkeypatch.setattr(plots, "save", capture)
    rows = [{"s_curve.speed": str(v), "success": ok, "certificate_passed": cert,
             "motor": "brushed_12v_10w", "ratio": "27.0", "peak_tau7_Nm": "0.2"}
            for v, ok, cert in ((0.2, "False", "True"), (0.3, "True", "False"))]  # fmt: skip
    plots.requirements_figure(rows, "s_curve.speed", "m/s", tmp_path / "r.png")
    assert shown == ["not\nsolved", "not\ncertified"]


@pytest.mark.slow
def test_sweep_whose_points_all_fail_recommends_nothing(tmp_path, capsys):
    """A real sweep whose every solve stops at its iteration limit: exit 1, every row,
    table line and the figure say so, and no motor is named anywhere."""
    problem = yaml.safe_load((PROBLEMS / "s_curve_sizing.yaml").read_text())
    problem["robot"] = str(PROBLEMS / "robot_paper.yaml")
    problem["solver"] = {"max_iter": 2}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(problem))
    path = _sweep_file(tmp_path, tmp_path / "p.yaml", n=50)  # test_sweep's mesh: its cache
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out)]) == 1
    cap = capsys.readouterr()
    table = [ln for ln in cap.out.splitlines() if ln.startswith("  s_curve.speed")]
    assert len(table) == 2
    assert all("no motor, FAILED: solve failed (Maximum_Iterations_Exceeded)" in ln
               for ln in table)  # fmt: skip
    assert "brushed" not in cap.out and "brushless" not in cap.out
    assert "2 point(s) did not solve" in cap.err
    rows = _rows(out)
    assert len(rows) == 2
    for r in rows:
        assert r["success"] == "False" and r[VERDICT].startswith("solve failed")
        assert r["motor"] == r["gearhead"] == r["ratio"] == r["price"] == ""
        assert r["motor_status"].startswith("not sized: solve failed")
    saved = json.loads((out / "results.json").read_text())
    assert saved["failed"] == 2
    assert all(r["motor"] == "" and r[VERDICT] != "ok" for r in saved["rows"])
    assert (out / "requirements.png").stat().st_size > 10_000
