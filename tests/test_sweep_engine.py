"""The sweep engine: chains, incremental and resumable results, local and Dask backends."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from support.sweep_toys import failing_point, toy_point

from sphere_ocp import ConfigError
from sphere_ocp.sweep import Axis, SweepSpec, run_sweep

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow


def _spec(n0=4, n1=3) -> SweepSpec:
    return SweepSpec(
        name="toy",
        problem_file=Path("none.yaml"),
        axes=(
            Axis("s_curve.speed", tuple(0.2 + 0.1 * i for i in range(n0))),
            Axis("robot.m1", tuple(10.0 + i for i in range(n1))),
        ),
    )


def _read(path: Path) -> list[dict]:
    with (path / "results.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_grid_and_chains():
    pts = _spec().points()
    assert len(pts) == 12 and len({p.chain for p in pts}) == 3
    chain0 = [p for p in pts if p.chain == 0]
    assert [p.position for p in chain0] == [0, 1, 2, 3]
    assert all(p.as_dict()["robot.m1"] == 10.0 for p in chain0)


def test_bad_axis_names_the_key():
    with pytest.raises(ConfigError, match="unknown sweep parameter"):
        Axis("robot.colour", (1.0,))
    with pytest.raises(ConfigError, match="distinct"):
        Axis("duration", (1.0, 1.0))


def test_local_run_warm_starts_along_chains(tmp_path):
    run = run_sweep(_spec(), tmp_path, toy_point, {"sleep": 0.0}, workers=2)
    rows = _read(tmp_path)
    assert len(rows) == 12 and run.computed == 12 and run.failed == 0
    by_index = {int(r["index"]): r for r in rows}
    for p in _spec().points():
        expected = sum(
            sum(val * (i + 1) for i, val in enumerate(q.as_dict().values()))
            for q in _spec().points()
            if q.chain == p.chain and q.position <= p.position
        )
        assert float(by_index[p.index]["value"]) == pytest.approx(expected, rel=1e-12)
        assert by_index[p.index]["blas_threads"] == "1"


def test_rerun_skips_done_points(tmp_path):
    run_sweep(_spec(2, 2), tmp_path, toy_point, {}, workers=1)
    again = run_sweep(_spec(2, 2), tmp_path, toy_point, {}, workers=1)
    assert again.computed == 0 and again.skipped == 4
    assert len(_read(tmp_path)) == 4
    with pytest.raises(ConfigError, match="another sweep"):
        run_sweep(_spec(3, 2), tmp_path, toy_point, {}, workers=1)


@pytest.mark.parametrize("fail_at", [0, 1])
def test_failed_point_is_recorded_and_others_finish(tmp_path, fail_at):
    """Also when the failed point is the first row written (fewer columns)."""
    run = run_sweep(_spec(2, 2), tmp_path, failing_point, {"fail_at": fail_at}, workers=1)
    rows = {int(r["index"]): r for r in _read(tmp_path)}
    assert len(rows) == 4 and run.failed == 1
    assert rows[fail_at]["success"] == "False" and "boom" in rows[fail_at]["status"]
    assert all(rows[i]["value"] != "" for i in rows if i != fail_at)
    again = run_sweep(_spec(2, 2), tmp_path, failing_point, {"fail_at": fail_at}, workers=1)
    assert again.computed == 0


def test_interrupted_sweep_loses_nothing(tmp_path):
    """Kill a sweep half way; the rerun computes only what had not finished."""
    script = tmp_path / "run.py"
    script.write_text(
        textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from pathlib import Path
        from support.sweep_toys import toy_point
        from sphere_ocp.sweep import Axis, SweepSpec, run_sweep
        spec = SweepSpec(name="toy", problem_file=Path("none.yaml"),
                         axes=(Axis("duration", tuple(float(i + 1) for i in range(12))),))
        if __name__ == "__main__":
            run_sweep(spec, {str(tmp_path / "out")!r}, toy_point, {{"sleep": 0.3}}, workers=1)
    """)
    )
    proc = subprocess.Popen([sys.executable, str(script)])
    out = tmp_path / "out" / "results.csv"
    deadline = time.time() + 120
    while time.time() < deadline:
        if out.is_file() and len(out.read_text().splitlines()) >= 4:  # header + 3 rows
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _read(tmp_path / "out")
    assert 3 <= len(before) < 12
    spec = SweepSpec(name="toy", problem_file=Path("none.yaml"),
                     axes=(Axis("duration", tuple(float(i + 1) for i in range(12))),))  # fmt: skip
    run = run_sweep(spec, tmp_path / "out", toy_point, {"sleep": 0.0}, workers=1)
    after = _read(tmp_path / "out")
    assert run.computed == 12 - len(before) and len(after) == 12
    assert sorted(int(r["index"]) for r in after) == list(range(12))
    # the chain's running sum continued from the stored warm start
    assert float(after[-1]["value"]) == pytest.approx(sum(range(1, 13)))


def test_dask_gives_identical_results(tmp_path, dask_scheduler):
    run_sweep(_spec(), tmp_path / "dask", toy_point, {}, scheduler=dask_scheduler)
    run_sweep(_spec(), tmp_path / "local", toy_point, {}, workers=2)
    key = lambda r: int(r["index"])  # noqa: E731
    a = sorted(_read(tmp_path / "dask"), key=key)
    b = sorted(_read(tmp_path / "local"), key=key)
    for ra, rb in zip(a, b, strict=True):
        assert float(ra["value"]) == float(rb["value"])
        assert float(ra["det"]) == float(rb["det"])
        assert ra["blas_threads"] == "1"
