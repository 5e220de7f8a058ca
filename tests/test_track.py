"""``sphere-ocp track`` and ``Result.track``: ensembles of closed-loop runs, their files,
their summary recomputed from the runs' CSVs, workers, exit codes.

The plan is the first second of the S-curve (``short_s_curve_result``); its mesh times
(every 0.1 s) fall on the 100 Hz control samples, so every control step is one piece
of constant torque and a run's CSV holds every torque the plant received.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import threading

import numpy as np
import pytest
import yaml
from conftest import _session_cache
from matplotlib.figure import Figure
from support.paths import PROBLEMS

import sphere_ocp
from sphere_ocp import cli, schema
from sphere_ocp.api import Result
from sphere_ocp.control import Plan, Push, RunRecord, Scenario, load_scenario
from sphere_ocp.control.ensemble import CONTROLLERS, track_ensemble
from sphere_ocp.control.scenario import scenario_from_mapping
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv
from sphere_ocp.outputs.track import scenario_mapping

SCENARIOS = PROBLEMS / "scenarios"
# Two CVODES runs of the same motion in different step pieces, and the CSV's 12 digits.
SLACK = 1e-8


@pytest.fixture(scope="module")
def result(short_s_curve_result) -> Result:
    return Result.load(short_s_curve_result)


@pytest.fixture(scope="module")
def plan(result) -> Plan:
    return Plan(result.problem, result.raw)


@pytest.fixture(scope="module")
def bench(short_s_curve_result, tmp_path_factory):
    """``sphere-ocp track RESULT --scenario bench.yaml --runs 3``, run once."""
    out = tmp_path_factory.mktemp("track") / "bench"
    args = ["track", str(short_s_curve_result), "--scenario", str(SCENARIOS / "bench.yaml"),
            "--runs", "3", "--out", str(out), "--quiet"]  # fmt: skip
    with _session_cache(tmp_path_factory):
        code = cli.main(args)
    return code, out


def _write(path, data) -> str:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return str(path)


def test_track_writes_every_file(bench):
    code, out = bench
    assert code == 0
    for k in range(3):
        assert (out / schema.TRACK_RUNS_DIR / schema.track_run_csv(k)).is_file()
    assert not (out / schema.TRACK_RUNS_DIR / schema.track_run_csv(3)).exists()
    for name in schema.TRACK_FIGURES.values():
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert tuple(summary) == schema.TRACK_SUMMARY_KEYS
    assert summary["success"] is True and summary["diverged"] == 0 and summary["runs"] == 3
    assert summary["controller"] == "tvlqr" and summary["error"] is None
    assert summary["controller_settings"]["rate_hz"] == 100.0
    assert summary["plan"]["result"].endswith("result")
    assert json.loads((out / schema.RUN_FILE).read_text())["status"] == "complete"
    # The scenario as read: loading it gives the scenario file's scenario.
    assert load_scenario(out / schema.TRACK_SCENARIO_FILE) == load_scenario(
        SCENARIOS / "bench.yaml"
    )
    assert summary["scenario"] == yaml.safe_load((out / schema.TRACK_SCENARIO_FILE).read_text())
    page = (out / schema.REPORT_FILE).read_text()
    assert page.count("data:image/png;base64,") == len(schema.TRACK_FIGURES)
    for sid in ("overview", "headroom", "statistics", "runs", "scenario"):
        assert f'id="{sid}"' in page


def test_summary_agrees_with_the_run_csvs(bench, result, short_s_curve_result):
    """Every figure recomputed from the CSVs and the RESULT's own plan."""
    _, out = bench
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    pos_max, peaks = [], []
    for entry in summary["per_run"]:
        data = read_csv(out / entry["csv"])
        t = data["t"]
        e = np.hypot(data["x"] - result.state("x", t), data["y"] - result.state("y", t))
        assert entry["position_error_max_m"] == pytest.approx(np.max(e), abs=SLACK)
        assert entry["position_error_rms_m"] == pytest.approx(np.sqrt(np.mean(e**2)), abs=SLACK)
        assert entry["final_position_error_m"] == pytest.approx(e[-1], abs=SLACK)
        # Every step is one piece of 0.01 s (the last row repeats the one before).
        tau = np.column_stack([data[n] for n in schema.TORQUE_COLUMNS])[:-1]
        np.testing.assert_allclose(entry["peak_tau_Nm"], np.max(np.abs(tau), axis=0), rtol=1e-10)
        np.testing.assert_allclose(entry["rms_tau_Nm"], np.sqrt(np.mean(tau**2, axis=0)),
                                   rtol=1e-10)  # fmt: skip
        tilt = np.degrees(np.arccos(np.cos(data["q2"]) * np.cos(data["q3"])))
        assert entry["peak_tilt_deg"] == pytest.approx(np.max(tilt), abs=1e-8)
        assert entry["diverged"] is False and entry["reason"] == ""
        pos_max.append(np.max(e))
        peaks.append(np.max(np.abs(tau), axis=0))
    stats = summary["statistics"]["position_error_max_m"]
    assert stats["median"] == pytest.approx(np.median(pos_max), abs=SLACK)
    assert stats["p95"] == pytest.approx(np.percentile(pos_max, 95), abs=SLACK)
    assert stats["max"] == pytest.approx(np.max(pos_max), abs=SLACK)
    # The headroom: the plan's torques in the RESULT's CSV against the runs' peaks.
    plan_csv = read_csv(short_s_curve_result / schema.SOLUTION_CSV)
    ff = np.max(np.abs([plan_csv[n] for n in schema.TORQUE_COLUMNS]), axis=1)
    np.testing.assert_allclose(summary["feedforward_peak_tau_Nm"], ff, rtol=1e-10)
    p95 = np.percentile(peaks, 95, axis=0)
    np.testing.assert_allclose(summary["peak_tau_p95_Nm"], p95, rtol=1e-10)
    np.testing.assert_allclose(summary["headroom_ratio"], p95 / ff, rtol=1e-10)
    np.testing.assert_allclose(summary["max_abs_tau_Nm"], np.max(peaks, axis=0), rtol=1e-10)


@pytest.mark.slow
def test_one_and_two_workers_give_identical_runs(plan, tmp_path_factory):
    bench = load_scenario(SCENARIOS / "bench.yaml")
    with _session_cache(tmp_path_factory):
        one = track_ensemble(plan, bench, "tvlqr", runs=2, workers=1)
        two = track_ensemble(plan, bench, "tvlqr", runs=2, workers=2)
    assert two.workers == 2 and one.workers == 1
    for a, b in zip(one.records, two.records, strict=True):
        assert a.run == b.run
        for name in ("t", "X", "X_measured", "tau_commanded", "tau_applied", "saturated"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert one.metrics == two.metrics
    # Two runs draw two plants: they are not the same run twice.
    assert one.records[0].errors != one.records[1].errors


def test_a_worker_builds_the_controller_once_per_ensemble(plan, monkeypatch):
    """Each task carries its ensemble's key; a worker builds on the first task of a key."""
    from sphere_ocp.control import OpenLoop, ensemble

    built = []

    def build(plan, scenario, compile):
        built.append(scenario.name)
        return OpenLoop(plan)

    spec = ensemble.ControllerSpec("counting", "counts its builds", build, lambda p, s: {})
    monkeypatch.setitem(ensemble.CONTROLLERS, "counting", spec)
    first = ensemble._Job("first", plan, Scenario(name="a"), "counting", True)
    second = ensemble._Job("second", plan, Scenario(name="b"), "counting", True)
    got = [ensemble._controller_for(job) for job in (first, first, first, second, second)]
    assert built == ["a", "b"]
    assert got[0] is got[1] is got[2] and got[3] is got[4] and got[0] is not got[3]


def test_bad_scenario_key_exits_2_naming_file_and_key(short_s_curve_result, tmp_path, capsys):
    bad = _write(tmp_path / "bad.yaml", {"noise": {"postion": 0.001}})
    out = tmp_path / "out"
    code = cli.main(["track", str(short_s_curve_result), "--scenario", bad, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "noise.postion" in err and "bad.yaml" in err
    assert err.count("\n") == 1 and not out.exists()


def test_bad_result_and_runs_exit_2(bench, tmp_path, capsys):
    _, track_dir = bench
    paper = tmp_path / "paper"
    paper.mkdir()
    (paper / schema.PAPER_CSV).write_text("t [s]\n0\n")
    scenario = str(SCENARIOS / "nominal.yaml")
    cases = {
        str(paper): "is a paper result",
        str(track_dir): "is a track result",
        str(tmp_path / "missing"): "result directory not found",
    }
    for where, why in cases.items():
        code = cli.main(["track", where, "--scenario", scenario, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert code == 2 and why in err and where in err and "RESULT" in err, err
    code = cli.main(["track", str(paper), "--scenario", scenario, "--workers", "0", "--out", "o"])
    assert code == 2 and "--workers" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse's usage error
        cli.main(["track", str(paper), "--scenario", scenario, "--runs", "0", "--out", "o"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--runs" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_diverging_scenario_exits_1_with_every_file_written(
    short_s_curve_result, result, tmp_path, capsys
):
    """Open loop with the platform 50 % heavier leaves a 2 mm corridor within the
    second: every run diverges, every file is written, the summary says why."""
    sc = _write(tmp_path / "heavy.yaml", {"name": "heavy", "parameters": {"m1": 0.5},
                                          "divergence": {"position": 0.002}})  # fmt: skip
    out = tmp_path / "out"
    code = cli.main(["track", str(short_s_curve_result), "--scenario", sc, "--controller",
                     "open", "--runs", "2", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1 and "diverged" in err and str(out) in err
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert summary["success"] is False and summary["diverged"] == 2
    assert summary["diverged_runs"] == [0, 1] and "every run diverged" in summary["error"]
    assert summary["peak_tau_p95_Nm"] is None and summary["headroom_ratio"] is None
    assert summary["statistics"]["position_error_max_m"]["max"] is None
    run = json.loads((out / schema.RUN_FILE).read_text())
    assert run["status"] == "failed" and "diverged" in run["error"]
    for entry in summary["per_run"]:
        assert entry["diverged"] is True and entry["reason"].startswith("position error")
        data = read_csv(out / entry["csv"])
        e = np.hypot(data["x"] - result.state("x", data["t"]),
                     data["y"] - result.state("y", data["t"]))  # fmt: skip
        # The run stops at its first sample past the threshold.
        assert e[-1] > 0.002 and np.all(e[:-1] <= 0.002) and data["t"][-1] < 1.0
    for name in (*schema.TRACK_FIGURES.values(), schema.REPORT_FILE):
        assert (out / name).is_file()


@pytest.mark.slow
def test_result_track_from_python(result, tmp_path_factory, tmp_path):
    """Open loop on a perfect plant replays the plan: within its certificate."""
    cert = result.certificate
    assert cert is not None and cert.max_dense_dev_xy_m is not None
    with _session_cache(tmp_path_factory):
        tr = result.track(Scenario(name="perfect"), controller="open", runs=2)
    assert isinstance(tr, sphere_ocp.TrackResult)
    assert tr.runs == 2 and tr.diverged == 0 and tr.success and tr.error is None
    assert all(isinstance(r, RunRecord) for r in tr.records)
    assert tr.position_error_max.max <= cert.max_dense_dev_xy_m + SLACK
    np.testing.assert_array_equal(tr.feedforward_peak_tau, np.max(np.abs(result.U), axis=0))
    # The plant received the plan's torques: its peaks are the plan's.
    np.testing.assert_allclose(tr.peak_tau_p95, tr.feedforward_peak_tau, rtol=1e-12)
    np.testing.assert_allclose(tr.headroom_ratio, 1.0, rtol=1e-12)
    fig = tr.figure("torques")
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    with pytest.raises(KeyError, match="allowed: paths, torques, errors"):
        tr.figure("bode")
    paths = tr.save(tmp_path / "saved")
    assert paths["summary"] == tmp_path / "saved" / schema.SUMMARY_FILE
    assert all(p.is_file() for p in paths.values())
    saved = json.loads(paths["summary"].read_text())
    assert saved["per_run"][1]["position_error_max_m"] == tr.metrics[1]["position_error_max_m"]
    assert saved["plan"]["result"] is None and saved["scenario_file"] is None
    with pytest.raises(ConfigError, match="controller"):
        result.track(Scenario(), controller="mpc")


def test_scenario_mapping_reads_back_equal():
    sc = Scenario(name="all", parameters=(("m1", -0.1, 0.2), ("L1", 0.05, 0.05)),
                  viscous=(0.001, 0.002, 0.003), coulomb=(0.01, 0.0, 0.02), noise_rates=0.01,
                  noise_angles=0.004, delay=2, rate_hz=50.0, push=Push(1.0, 0.1, (2.0, -1.0)),
                  seed=7, divergence_position_m=0.3, divergence_tilt_deg=45.0)  # fmt: skip
    assert scenario_from_mapping(scenario_mapping(sc)) == sc
    text = yaml.safe_dump(scenario_mapping(sc))
    assert scenario_from_mapping(yaml.safe_load(text)) == sc
    assert tuple(CONTROLLERS)[:2] == ("tvlqr", "open")


def test_ctrl_c_in_this_process_stops_the_runs(plan, tmp_path_factory):
    """SIGINT while CasADi integrates a plant is held and raised at the next control
    step: it stops the ensemble instead of failing the run it came in."""
    bench = load_scenario(SCENARIOS / "bench.yaml")
    timer = threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT))

    def progress(done, total, elapsed, eta):
        if done == 1:  # the signal comes while the second run integrates
            timer.start()

    with _session_cache(tmp_path_factory), pytest.raises(KeyboardInterrupt):
        try:
            track_ensemble(plan, bench, "tvlqr", runs=50, progress=progress)
        finally:
            timer.cancel()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.slow
def test_ctrl_c_stops_the_workers(plan, tmp_path_factory):
    """An interrupt while runs are out (here from the progress callback, in the parent):
    the workers are ended, nothing runs on."""
    before = set(multiprocessing.active_children())

    def interrupt(done, total, elapsed, eta):
        if done == 1:
            raise KeyboardInterrupt

    with _session_cache(tmp_path_factory), pytest.raises(KeyboardInterrupt):
        track_ensemble(plan, load_scenario(SCENARIOS / "bench.yaml"), runs=6, workers=2,
                       progress=interrupt)  # fmt: skip
    assert set(multiprocessing.active_children()) <= before


@pytest.mark.slow
def test_dask_gives_the_local_runs(plan, dask_scheduler, tmp_path_factory):
    bench = load_scenario(SCENARIOS / "bench.yaml")
    with _session_cache(tmp_path_factory):
        local = track_ensemble(plan, bench, runs=3)
        dask = track_ensemble(plan, bench, runs=3, scheduler=dask_scheduler)
    assert dask.scheduler == dask_scheduler and dask.workers == 2
    for a, b in zip(local.records, dask.records, strict=True):
        np.testing.assert_array_equal(a.X, b.X)
        np.testing.assert_array_equal(a.tau_applied, b.tau_applied)
