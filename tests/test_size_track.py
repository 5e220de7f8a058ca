"""``sphere-ocp size`` of a ``track`` result: the closed-loop requirement at a percentile.

A synthetic track result is written here with known torques and speeds: run r (0..9)
drives wheel j with ``tau = a_r s_j sin(pi t)`` (a_r = 0.1 (r + 1), peak on the sample
t = 0.5) at the constant speed ``c_j (1 + r / 10)``, so every figure's percentile is
known in closed form. Percentiles are by nearest rank: of n values, the k-th smallest
with k = ceil(P n / 100). One catalog motor's envelope takes wheel 7's runs up to
a = 0.8 and no further.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp.cli import main
from sphere_ocp.io import read_csv, write_csv

REPO = Path(__file__).resolve().parents[1]
T = np.linspace(0.0, 1.0, 101)
AMPS = [0.1 * (r + 1) for r in range(10)]
SCALE = {7: 1.0, 8: 0.5, 9: 0.25}
SPEED = {7: 1.0, 8: 2.0, 9: 3.0}
G = 10.0
#: The test motor's current-limited torque, k_t I_max [N m]: wheel 7 with a <= 0.8
#: needs at most 0.08 N m at the shaft through 10:1 at efficiency 1.
LIMIT = 0.085


def _ordered_nearest_rank(values, p):
    """The p-th percentile by nearest rank, from its definition."""
    ordered = sorted(values)
    k = math.ceil(p / 100 * len(ordered) - 1e-12)
    return ordered[max(k, 1) - 1]


def _write_run(path: Path, amp: float, r: int, t: np.ndarray = T) -> None:
    cols = [("t", "s", t)]
    cols += [(f"dq{j}", "rad/s", np.full(t.size, SPEED[j] * (1 + r / 10))) for j in SCALE]
    cols += [(f"tau{j}", "N m", amp * s * np.sin(np.pi * t)) for j, s in SCALE.items()]
    cols += [(f"tau{j}_cmd", "N m", 2 * amp * s * np.sin(np.pi * t)) for j, s in SCALE.items()]
    write_csv(path, cols)


def _plan(root: Path) -> Path:
    """A plan RESULT with a torque of amplitude 0.05 N m on every wheel."""
    root.mkdir()
    cols = [("t", "s", T)]
    cols += [(f"tau{j}", "N m", 0.05 * np.sin(np.pi * T)) for j in SCALE]
    cols += [(f"dq{j}", "rad/s", np.full(T.size, SPEED[j])) for j in SCALE]
    write_csv(root / "solution.csv", cols)
    return root


def _track(root: Path, plan: Path | None, diverged: dict[int, float] | None = None) -> Path:
    """Runs 0..9 as the module says; each of ``diverged`` (run -> amplitude) is a run
    that diverged half way."""
    (root / "runs").mkdir(parents=True)
    per_run = []
    for r, a in enumerate(AMPS):
        _write_run(root / "runs" / f"run_{r:03d}.csv", a, r)
        per_run.append({"run": r, "diverged": False, "duration_s": 1.0,
                        "csv": f"runs/run_{r:03d}.csv"})  # fmt: skip
    for r, a in (diverged or {}).items():
        _write_run(root / "runs" / f"run_{r:03d}.csv", a, r, T[:51])
        per_run.append({"run": r, "diverged": True, "duration_s": 0.5,
                        "csv": f"runs/run_{r:03d}.csv"})  # fmt: skip
    summary = {"success": not diverged, "status": "synthetic", "per_run": per_run,
               "plan": {"result": None if plan is None else str(plan)}}  # fmt: skip
    (root / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    (root / "run.json").write_text(json.dumps({"command": "track", "status": "complete"}))
    return root


@pytest.fixture
def catalog(tmp_path) -> Path:
    doc = {
        "motors": {
            "tight": {
                "k_t": 0.01,
                "R_m": 1.0,
                "V": 24.0,
                "I_max": LIMIT / 0.01,
                "continuous_torque": 1.0,
                "max_speed": 1.0e4,
                "rotor_inertia": 1.0e-9,
                "price": 1,
            },  # fmt: skip
        },
        "gearheads": {"g": {"ratios": [G], "efficiency": 1.0, "price": 1}},
    }
    path = tmp_path / "motors.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def _size(track: Path, catalog: Path, out: Path, *extra: str) -> int:
    return main(["size", str(track), "--motors", str(catalog), "--out", str(out),
                 "--no-figures", *extra])  # fmt: skip


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _trapz_rms(y: np.ndarray, t: np.ndarray) -> float:
    return math.sqrt(float(np.trapezoid(y * y, t)) / (t[-1] - t[0]))


@pytest.mark.parametrize("p", [95.0, 90.0, 50.0])
def test_requirement_is_the_percentile_of_the_runs(tmp_path, catalog, p):
    track = _track(tmp_path / "track", _plan(tmp_path / "plan"), diverged={10: 5.0})
    assert _size(track, catalog, tmp_path / "out", "--percentile", f"{p:g}") == 0
    rows = _rows(tmp_path / "out" / "size_requirements.csv")
    closed = {int(r["wheel"]): r for r in rows if r["basis"] == "closed_loop"}
    plan = {int(r["wheel"]): r for r in rows if r["basis"] == "feedforward"}
    a = _ordered_nearest_rank(AMPS, p)  # the diverged run's 5.0 counts for nothing
    shape_rms = _trapz_rms(np.sin(np.pi * T), T)
    for j, s in SCALE.items():
        assert float(closed[j]["peak_torque [N m]"]) == pytest.approx(a * s, rel=1e-5)
        assert float(closed[j]["rms_torque [N m]"]) == pytest.approx(a * s * shape_rms, rel=1e-5)
        speed = _ordered_nearest_rank([SPEED[j] * (1 + r / 10) for r in range(10)], p)
        assert float(closed[j]["peak_speed [rad/s]"]) == pytest.approx(speed, rel=1e-5)
        assert closed[j]["runs [-]"] == "10"
        assert float(plan[j]["peak_torque [N m]"]) == pytest.approx(0.05, rel=1e-5)
    doc = json.loads((tmp_path / "out" / "size_verdicts.json").read_text())
    req = doc["requirement"]
    assert req["percentile"] == p and req["runs_used"] == list(range(10))
    assert req["runs_left_out"] == [10]
    assert req["runs_needed"] == math.ceil(p / 10 - 1e-12)
    assert req["feedforward"]["available"] is True


@pytest.mark.parametrize(("p", "feasible"), [(80.0, True), (81.0, False), (95.0, False)])
def test_a_motor_passes_when_enough_runs_fit(tmp_path, catalog, p, feasible):
    """Wheel 7 at the shaft needs a_r / 10 against the limit 0.085: runs 0..7 fit."""
    track = _track(tmp_path / "track", _plan(tmp_path / "plan"))
    assert _size(track, catalog, tmp_path / "out", "--percentile", f"{p:g}") == 0
    (row,) = _rows(tmp_path / "out" / "size_verdicts.csv")
    fitting = [a for a in AMPS if a / G <= LIMIT]
    need = math.ceil(p / 100 * len(AMPS) - 1e-12)
    assert row["feasible"] == ("true" if feasible else "false")
    assert (len(fitting) >= need) == feasible
    assert int(row["runs_fit [-]"]) == len(fitting)
    assert int(row["runs_needed [-]"]) == need
    assert row["feedforward_feasible"] == "true"
    margins = sorted(((LIMIT - a / G) / LIMIT for a in AMPS), reverse=True)
    assert float(row["envelope_margin [-]"]) == pytest.approx(margins[need - 1], rel=1e-5)
    assert row["failed"] == ("" if feasible else "envelope")


def test_plan_gone_says_feedforward_not_available(tmp_path, catalog, capsys):
    track = _track(tmp_path / "track", tmp_path / "nowhere")
    assert _size(track, catalog, tmp_path / "out") == 0
    rows = _rows(tmp_path / "out" / "size_requirements.csv")
    assert {r["basis"] for r in rows} == {"closed_loop"}
    assert "not available" in capsys.readouterr().out
    (row,) = _rows(tmp_path / "out" / "size_verdicts.csv")
    assert row["feedforward_feasible"] == ""


@pytest.mark.parametrize("p", ["0", "101", "nan", "-5"])
def test_bad_percentile_exits_2(tmp_path, catalog, capsys, p):
    track = _track(tmp_path / "track", None)
    assert _size(track, catalog, tmp_path / "out", "--percentile", p) == 2
    assert "--percentile" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_percentile_of_a_plan_exits_2(tmp_path, catalog, capsys):
    plan = _plan(tmp_path / "plan")
    assert _size(plan, catalog, tmp_path / "out", "--percentile", "95") == 2
    assert "--percentile" in capsys.readouterr().err


def test_every_run_diverged_exits_2_naming_the_summary(tmp_path, catalog, capsys):
    track = _track(tmp_path / "track", None)
    doc = json.loads((track / "summary.json").read_text())
    for entry in doc["per_run"]:
        entry["diverged"] = True
    (track / "summary.json").write_text(json.dumps(doc))
    assert _size(track, catalog, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert str(track / "summary.json") in err and "diverged" in err


def test_missing_run_csv_exits_2_naming_it(tmp_path, catalog, capsys):
    track = _track(tmp_path / "track", None)
    (track / "runs" / "run_004.csv").unlink()
    assert _size(track, catalog, tmp_path / "out") == 2
    assert str(track / "runs" / "run_004.csv") in capsys.readouterr().err


def test_run_cut_short_exits_2(tmp_path, catalog, capsys):
    track = _track(tmp_path / "track", None)
    _write_run(track / "runs" / "run_002.csv", AMPS[2], 2, T[:60])
    assert _size(track, catalog, tmp_path / "out") == 2
    assert "cut short" in capsys.readouterr().err


@pytest.mark.slow
def test_size_of_a_real_track_result(tmp_path):
    """Solve a coarse S-curve, track it 3 times on the bench scenario, size the runs: at
    the 95th percentile of 3 runs (the 3rd) the requirement is the runs' largest."""
    plan, track, out = tmp_path / "plan", tmp_path / "track", tmp_path / "size"
    problem = REPO / "problems" / "s_curve_tracking.yaml"
    assert main(["solve", str(problem), "--N", "40", "--out", str(plan)]) == 0
    scenario = REPO / "problems" / "scenarios" / "bench.yaml"
    code = main(["track", str(plan), "--scenario", str(scenario), "--runs", "3", "--quiet",
                 "--out", str(track)])  # fmt: skip
    assert code in (0, 1)
    summary = json.loads((track / "summary.json").read_text())
    kept = [e for e in summary["per_run"] if not e["diverged"]]
    assert kept, "every run diverged"
    motors = REPO / "problems" / "motors.yaml"
    assert main(["size", str(track), "--motors", str(motors), "--out", str(out)]) == 0
    rows = _rows(out / "size_requirements.csv")
    closed = {int(r["wheel"]): r for r in rows if r["basis"] == "closed_loop"}
    plan_rows = {int(r["wheel"]): r for r in rows if r["basis"] == "feedforward"}
    runs = [read_csv(track / e["csv"]) for e in kept]
    plan_cols = read_csv(plan / "solution.csv")
    for j in SCALE:
        peak = max(float(np.max(np.abs(c[f"tau{j}"]))) for c in runs)
        assert float(closed[j]["peak_torque [N m]"]) == pytest.approx(peak, rel=1e-5)
        ff = float(np.max(np.abs(plan_cols[f"tau{j}"])))
        assert float(plan_rows[j]["peak_torque [N m]"]) == pytest.approx(ff, rel=1e-5)
    verdicts = _rows(out / "size_verdicts.csv")
    assert len(verdicts) == 28 and all(v["runs_used [-]"] == str(len(kept)) for v in verdicts)
    assert (out / "size_envelopes.png").is_file()
