"""Ordinary maneuvers plan from their default guess: a fast subset of the maneuver suite
(``problems/suite``; ``benchmarks/bench_suite.py`` runs it whole), and the heading
through the shell's gimbal point q5 = 90 deg.

Each plan must converge, pass its certificate (an independent CVODES re-simulation and
the residual between collocation points) and, under the default heading ``spin`` with
reference 0, keep the shell's spin under 0.2 rad/s.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp.cli import main
from sphere_ocp.model.params import load_robot
from sphere_ocp.ocp import solve
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.reference import Heading
from sphere_ocp.ocp.problem.sections import CostWeights, Guess
from sphere_ocp.ocp.solving.sampling import tracking_errors
from sphere_ocp.ocp.transcriptions.heading import shell_angles
from sphere_ocp.state import QUAT, W2Z

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "problems" / "suite"
SPIN_MAX = 0.2  # [rad/s], the bound on the shell's spin under heading spin = 0


def _solve(name: str, N: int | None, robot=None, tilt=None):
    pb = load_problem(SUITE / f"{name}.yaml", robot=robot)
    if N is not None:
        pb = pb.with_discretisation(N=N)
    if tilt is not None:
        pb = pb.replace(limits=dataclasses.replace(pb.limits, tilt_max_deg=tilt))
    return pb, solve(pb, verbose=False)


@pytest.mark.parametrize("name", ["lane_change", "circle_r05_v04", "random_spline", "waypoints"])
def test_suite_case_plans_and_certifies(name):
    """On the suite's own 0.1 s mesh (a 0.2 s mesh leaves a residual between the
    collocation points of 0.014-0.022, past the certificate's 0.01)."""
    pb, r = _solve(name, None)
    assert pb.heading_term.kind == "spin" and r.success, r.status
    assert r.certificate.passed, r.certificate
    assert np.max(np.abs(r.X[:, W2Z])) < SPIN_MAX
    rms, _ = tracking_errors(r, pb)
    assert rms < 0.01  # the torque limit does not bind on these: they track closely
    assert r.iterations <= 50


def test_suite_case_on_the_compact_robot():
    """The second robot (shorter pendulum) with a 30 deg tilt limit."""
    robot = load_robot(ROOT / "problems" / "robot_compact.yaml")
    pb, r = _solve("figure_eight", None, robot=robot, tilt=30.0)
    assert r.success and r.certificate.passed, (r.status, r.certificate)
    tilt = np.degrees(np.arccos(np.min(np.cos(r.X[:, 3]) * np.cos(r.X[:, 4]))))
    assert tilt <= 30.0 + 1e-4
    assert np.max(np.abs(r.X[:, W2Z])) < SPIN_MAX


def _sideways(tmp_path: Path, heading: dict | None, max_iter: int | None = None) -> Path:
    """Roll 1.25 m straight along +y: with q4 = 0 that is q5 = -y / R, past -90 deg
    once y > R pi / 2 = 0.487 m."""
    data = {
        "name": "sideways",
        "robot": str(ROOT / "problems" / "robot_paper.yaml"),
        "horizon": {"duration": 6.0},
        "discretisation": {"scheme": "radau", "N": 60, "degree": 3},
        "reference": {"kind": "line", "heading_deg": 90.0, "speed": 0.25, "ramp_s": 1.0},
        "cost": {"tracking": 1000.0, "effort": 0.01},
        "limits": {"tau_max": 1.0},
        "initial": {"preset": "reference_start"},
    }
    if heading is not None:
        data["heading"] = heading
    if max_iter is not None:
        data["solver"] = {"max_iter": max_iter}
    path = tmp_path / "sideways.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_heading_is_defined_through_the_gimbal_point(tmp_path):
    """Under ``spin`` the plan rolls through q5 = -90 deg and certifies; the q4 figure of
    the certificate is undefined there and decides nothing."""
    pb = load_problem(_sideways(tmp_path, None))
    r = solve(pb, verbose=False)
    assert r.success and r.certificate.passed, (r.status, r.certificate)
    # it rolls past the gimbal point: 1.25 m = 2.6 R pi / 2, and |q5| nears 90 deg
    assert r.X[-1, 1] == pytest.approx(1.25, abs=5e-3)
    q5 = shell_angles(r.sample(np.linspace(0.0, 6.0, 601))[:, QUAT])[:, 1]
    assert np.max(np.abs(q5)) > np.radians(89.0)
    assert np.max(np.abs(r.X[:, W2Z])) < 1e-3
    assert r.certificate.max_dev_q4_rad is None


def test_shell_q4_near_the_gimbal_point_stops_naming_the_heading(tmp_path, capsys):
    """Under ``shell_q4`` the same path is refused: its guess (the shell rolling along
    the reference with q4 = 0) already passes |q5| = 80 deg, so the solve stops before
    it starts, naming the heading setting."""
    path = _sideways(tmp_path, {"kind": "shell_q4"})
    out = tmp_path / "out"
    rc = main(["solve", str(path), "--out", str(out), "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "heading" in err and "shell_q4" in err and "80 deg" in err
    assert len(err.strip().splitlines()) == 1


def test_shell_q4_plan_past_the_gimbal_point_is_refused():
    """A plan (not only a guess) past |q5| = 80 deg under shell_q4 is named too."""
    from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
    from sphere_ocp.ocp.transcriptions.heading import heading_chart_error

    ok = OcpProblem(heading=Heading("shell_q4"), guess=Guess("straight"),
                    cost=CostWeights(effort=1.0))  # fmt: skip
    X = np.zeros((3, 18))
    X[:, 5] = 1.0
    assert heading_chart_error(ok, X) == ""
    X[1, 5:9] = [np.cos(np.radians(42.5)), np.sin(np.radians(42.5)), 0.0, 0.0]  # q5 = 85 deg
    assert "85.0 deg" in heading_chart_error(ok, X)
    assert heading_chart_error(ok.replace(heading=Heading("spin")), X) == ""


def test_the_heading_changes_the_plan_not_only_its_name(tmp_path):
    """Held to a nonzero spin, the shell spins at it (and the wheels pay for it)."""
    pb = load_problem(_sideways(tmp_path, {"kind": "spin", "value": 0.5}))
    r = solve(pb, verbose=False)
    assert r.success and r.certificate.passed
    mid = slice(len(r.t) // 4, 3 * len(r.t) // 4)
    np.testing.assert_allclose(r.X[mid, W2Z], 0.5, atol=0.02)
    still = solve(pb.replace(heading=Heading("spin")), verbose=False)
    assert np.max(np.abs(still.X[:, W2Z])) < 1e-3
