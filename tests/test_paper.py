"""The paper's section 4, reproduced: CSV, summary, figures and the energy balance."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from sphere_ocp import schema
from sphere_ocp.io import read_csv
from sphere_ocp.outputs.paper import write_paper_outputs
from sphere_ocp.sim import SCurve
from sphere_ocp.sim.paper import initial_wheel_rates


@pytest.fixture
def run(paper_run):
    return paper_run


def test_energy_balance_closes(run):
    """|Delta(T+V) - W| <= 1e-6 J over the 10 s run (the paper claims < 1e-2)."""
    assert np.max(np.abs(run.energy_residual)) <= 1e-6
    # the balance is not trivial: work and energy both change by far more
    assert np.ptp(run.work) > 1e-2 and np.ptp(run.T) > 1e-2
    assert np.max(np.abs(run.T2 - run.T)) <= 1e-6


def test_follows_the_reference_and_initial_state(run, paper_robot):
    ref = run.reference
    pos, vel, _ = ref.evaluate(run.t)
    np.testing.assert_allclose(run.q_full[:, 0], pos[0])
    np.testing.assert_allclose(run.q_full[:, 1], pos[1])
    assert np.all(run.q_full[0, 2:] == 0.0)
    np.testing.assert_allclose(run.rates[0, :3], 0.0, atol=1e-14)  # w1(0) = 0
    np.testing.assert_allclose(run.dq[0, 3:], initial_wheel_rates(paper_robot, (0.2, vel[1][0])))


def test_torques_are_of_the_expected_order(run):
    """A few tenths of a N m and under 1 W (a back-of-envelope estimate), far
    inside the paper's bounds of 20 N m and 500 W."""
    tau = np.max(np.abs(run.tau))
    power = np.max(np.abs(run.power))
    assert 0.05 < tau < 1.0
    assert 0.01 < power < 1.0


def test_torques_satisfy_the_actuated_rows(run, paper_robot):
    """Eq. 28 torques with the integrated accelerations give zero residual in all rows."""
    k = np.arange(0, len(run.t), 50)
    qk = run.q_full[k][:, [2, 3, 4, 5, 6]]
    acc = run.reference.evaluate(run.t[k])[2]
    ddq = np.column_stack([*acc, run.ddq_a[k]])
    Q = np.array(paper_robot.inverse_dynamics.map(len(k))(qk.T, run.dq[k].T, ddq.T)).T
    np.testing.assert_allclose(Q[:, :3], 0.0, atol=1e-10)
    np.testing.assert_allclose(Q[:, 3:], run.tau[k], atol=1e-10)


@pytest.mark.slow
def test_outputs(run, tmp_path):
    paths = write_paper_outputs(run, tmp_path)
    cols = read_csv(paths["csv"])
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]"
    assert "tau7 [N m]" in header and "power9 [W]" in header and "q5 [rad]" in header
    assert len(cols["t"]) == 1001 and cols["t"][-1] == 10.0
    assert np.allclose(np.diff(cols["t"]), 0.01)
    expected = (["t", "x", "y"] + [f"q{i}" for i in range(1, 10)]
                + ["dx", "dy", "dq4", "dq7", "dq8", "dq9", "ddq7", "ddq8", "ddq9"]
                + ["dq1", "dq2", "dq3", "dq5", "dq6", "tau7", "tau8", "tau9"]
                + ["power7", "power8", "power9", "T", "V", "work"])  # fmt: skip
    assert list(cols) == expected
    assert header == [f"{n} [{u}]" for n, u in schema.PAPER_COLUMNS]
    np.testing.assert_allclose(cols["tau8"], run.tau[:, 1], rtol=1e-10, atol=1e-14)
    summary = json.loads(paths["summary"].read_text())
    assert summary["success"] is True and summary["status"] == "ok"
    for key in ("max_abs_tau_Nm", "max_abs_speed_rad_s", "max_abs_power_W"):
        assert len(summary[key]) == 3
    assert summary["max_abs_tau_Nm"] == pytest.approx(np.max(np.abs(run.tau), axis=0).tolist())
    assert summary["energy_residual_J"] <= 1e-6
    assert tuple(summary)[: len(schema.PAPER_SUMMARY_KEYS)] == schema.PAPER_SUMMARY_KEYS
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 6 and all((tmp_path / p).stat().st_size > 10_000 for p in pngs)


@pytest.mark.slow
def test_cli_paper_short(tmp_path):
    out = tmp_path / "paper"
    proc = subprocess.run(
        [sys.executable, "-m", "sphere_ocp.cli", "paper", "--out", str(out), "--duration", "1.5"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    cols = read_csv(out / "paper_s_curve.csv")
    assert len(cols["t"]) == 151
    assert json.loads((out / "summary.json").read_text())["energy_residual_J"] < 1e-6


@pytest.mark.parametrize("value", ["-1", "0", "0.005", "1.234", "inf", "nan", "ten"])
@pytest.mark.slow
def test_cli_bad_duration_exits_2(tmp_path, value):
    proc = subprocess.run(
        [sys.executable, "-m", "sphere_ocp.cli", "paper", "--out", str(tmp_path), "--duration",
         value], capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "--duration" in lines[0], proc.stderr


@pytest.mark.slow
def test_cli_singular_run_writes_partial_and_exits_1(tmp_path, monkeypatch, capsys):
    """A run that reaches cos(q5) = 0 writes what it has, marked failed, and exits 1."""
    import sphere_ocp.sim.paper as paper_mod
    from sphere_ocp import cli

    @dataclasses.dataclass(frozen=True)
    class Sideways(SCurve):  # y = sin(0.5 t): cos(q5) = 0 at y = 0.49 m
        A1: float = 0.0
        A2: float = 1.0
        sigma: float = 0.0
        omega: float = 0.5

    monkeypatch.setattr(paper_mod, "SCurve", Sideways)
    rc = cli.main(["paper", "--out", str(tmp_path), "--duration", "4", "--quiet"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "cos(q5)" in err and len(err.strip().splitlines()) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success"] is False and "cos(q5)" in summary["status"]
    cols = read_csv(tmp_path / "paper_s_curve.csv")
    assert 10 < len(cols["t"]) < 401
    assert all(np.all(np.isfinite(v)) for v in cols.values())
