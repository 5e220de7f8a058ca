"""Refinement by default: a converged plan that fails its certificate's deviations (or the
quaternion's norm) on a mesh the problem did not ask to refine is refined, in the CLI, the
Python API and sweeps; ``--no-refine`` and ``discretisation.refine: false`` keep the mesh.

The case is the lane change (``problems/suite/lane_change.yaml``) on 20 intervals of
0.4 s: its re-simulation leaves the plan's platform angles by about 2 mrad, twice the
certificate's 1 mrad (the test checks it on the unrefined plan, so that it can fail).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from support.paths import PROBLEMS

from sphere_ocp import schema
from sphere_ocp.cli import main
from sphere_ocp.ocp import solve
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.solving.mesh import AUTO_TOLERANCE_SHARE, REFINE_CRITERIA, refine_uncertified
from sphere_ocp.ocp.solving.result import Certificate

pytestmark = pytest.mark.slow

LANE = PROBLEMS / "suite" / "lane_change.yaml"
N = 20
THRESHOLD = schema.CERTIFICATE_THRESHOLDS["max_dev_platform_rad"]


@pytest.fixture(scope="module")
def lane():
    return load_problem(LANE).with_discretisation(N=N)


@pytest.fixture(scope="module")
def uniform(lane):
    """The lane change on its uniform mesh, refinement off."""
    return solve(lane.with_discretisation(refine=False), verbose=False)


@pytest.fixture(scope="module")
def refined(lane):
    return solve(lane, verbose=False)


def _lane_file(tmp_path: Path, **disc) -> Path:
    data = yaml.safe_load(LANE.read_text())
    data["robot"] = str(PROBLEMS / "robot_paper.yaml")
    data["discretisation"] = {**data["discretisation"], "N": N, **disc}
    path = tmp_path / "lane.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _run(tmp_path: Path, capsys, problem: Path, *extra: str):
    out = tmp_path / "out"
    rc = main(["solve", str(problem), "--out", str(out), "--quiet", *extra])
    io = capsys.readouterr()
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    return rc, io, out, summary


# ----------------------------------------------------------------------- the library
def test_the_uniform_mesh_fails_and_the_refined_one_certifies(uniform, refined):
    # the case: converged, but off its own re-simulation by more than the threshold
    assert uniform.success and uniform.N == N and uniform.mesh_refinement == {}
    assert uniform.certificate.max_dev_platform_rad > THRESHOLD
    assert "max_dev_platform_rad" in uniform.certificate.failed
    # by default: refined from that plan, and certified
    mr = refined.mesh_refinement
    assert refined.success and refined.certificate.passed, refined.certificate.failure_messages()
    assert mr["automatic"] is True and "max_dev_platform_rad" in mr["triggers"]
    assert set(mr["triggers"]) <= set(REFINE_CRITERIA)
    assert mr["mesh_rounds"] >= 2 and mr["final_N"] == refined.N > N
    assert mr["history"][0]["N"] == N  # the first round is the uniform mesh's plan
    assert mr["history"][0]["iterations"] == uniform.iterations
    # the tolerance is a share of the failed criteria's threshold; the rounds stop at
    # the first plan that certifies (the last round is that one, the others are not)
    assert mr["tolerance"] == pytest.approx(AUTO_TOLERANCE_SHARE * THRESHOLD)
    assert mr["history"][-1].get("certified") is True
    assert not any(h.get("certified") for h in mr["history"][:-1])
    for k in ("max_dev_xy_m", "max_dev_platform_rad", "max_dev_shell_rad",
              *schema.DENSE_DEVIATION_CRITERIA):  # fmt: skip
        assert refined.certificate.figure(k) <= refined.certificate.threshold(k), k


def test_no_refinement_without_a_certificate_or_when_it_passes(lane, uniform):
    # inner solves (certificate=False) keep their mesh
    inner = solve(lane, verbose=False, certificate=False)
    assert inner.N == N and inner.mesh_refinement == {} and inner.certificate is None

    def never(*args, **kwargs):
        raise AssertionError("no solve expected")

    fine = {k: 0.0 for k in schema.CERTIFICATE_THRESHOLDS}
    passed = uniform.with_certificate(Certificate(**fine))
    assert refine_uncertified(lane, None, passed, never, never) is passed
    # a failed clearance is not a discretisation error: no refinement either
    off = Certificate(**{**fine, "min_clearance_m": -0.1})
    assert off.failed == ("min_clearance_m",)
    keep = uniform.with_certificate(off)
    assert refine_uncertified(lane, None, keep, never, never) is keep
    # nor is a solve that did not converge
    import dataclasses

    failed = dataclasses.replace(uniform, success=False)
    assert refine_uncertified(lane, None, failed, never, never) is failed


def test_the_api_takes_refine(lane):
    from sphere_ocp import api

    r = api.solve(lane, refine=False)
    assert r.N == N and r.mesh_refinement == {} and not r.passed
    assert r.problem.discretisation.refine is False


# --------------------------------------------------------------------------- the CLI
def test_cli_refines_by_default_and_certifies(tmp_path, capsys):
    rc, io, out, s = _run(tmp_path, capsys, LANE, "--N", str(N), "--no-report")
    assert rc == 0, io.err
    assert s["certificate"]["passed"] is True and s["mesh_rounds"] >= 1
    assert s["final_N"] == len(s["mesh"]) - 1 > N
    assert "mesh refined in" in io.out and "--no-refine keeps it" in io.out
    info = json.loads((out / schema.SOLVE_INFO_FILE).read_text())
    assert info["mesh_refinement"]["automatic"] is True
    disc = yaml.safe_load((out / schema.PROBLEM_FILE).read_text())["discretisation"]
    assert disc["N"] == N and "refine" not in disc and "tolerance" not in disc


@pytest.mark.parametrize("how", ["--no-refine", "refine: false"])
def test_without_refinement_the_cli_exits_1_with_every_file(tmp_path, capsys, how):
    if how == "--no-refine":
        rc, io, out, s = _run(tmp_path, capsys, LANE, "--N", str(N), "--no-refine")
    else:
        rc, io, out, s = _run(tmp_path, capsys, _lane_file(tmp_path, refine=False))
    assert rc == 1
    assert "certificate NOT passed: max_dev_platform_rad" in io.err
    assert s["success"] is True and s["certificate"]["passed"] is False
    assert s["mesh_rounds"] is None and s["final_N"] is None
    for name in (schema.SOLUTION_CSV, schema.SOLUTION_NPZ, schema.SOLVE_INFO_FILE,
                 schema.PROBLEM_FILE, schema.REPORT_FILE):  # fmt: skip
        assert (out / name).is_file(), name
    saved = (out / schema.PROBLEM_FILE).read_text()
    assert yaml.safe_load(saved)["discretisation"]["refine"] is False
    assert load_problem(out / schema.PROBLEM_FILE).discretisation.refine is False
    if how == "--no-refine":
        assert "--no-refine" in saved.splitlines()[0]


def _fake(certified: bool, automatic: bool):
    """A converged result whose mesh refinement did not meet its tolerance."""
    fine = {k: 0.0 for k in schema.CERTIFICATE_THRESHOLDS} | {"max_dev_q4_rad": None}
    cert = Certificate(**(fine if certified else fine | {"max_dev_xy_m": 1.0}))
    mr = {"mesh_rounds": 2, "final_N": 30, "max_error_estimate": 2e-4, "tolerance": 1e-4,
          "mesh": None, "tolerance_met": False}  # fmt: skip
    if automatic:
        mr |= {"automatic": True, "triggers": ["max_dev_xy_m"]}
    return cert, mr


@pytest.mark.parametrize(
    "automatic, certified, rc",
    [(True, True, 0), (True, False, 1), (False, True, 1), (False, False, 1)],
)
def test_only_the_certificate_sets_the_exit_code_under_refinement_by_default(
    uniform, lane, tmp_path, capsys, monkeypatch, automatic, certified, rc
):
    """A tolerance the problem set keeps its rule (not met: exit 1, though the plan
    certifies); under the refinement by default the certificate alone decides."""
    import dataclasses

    cert, mr = _fake(certified, automatic)
    mr["mesh"] = [float(v) for v in uniform.t]
    result = dataclasses.replace(uniform, mesh_refinement=mr).with_certificate(cert)
    monkeypatch.setattr("sphere_ocp.ocp.solving.solver.solve", lambda *a, **k: result)
    got, io, _, s = _run(tmp_path, capsys, LANE, "--N", str(N), "--no-report")
    assert got == rc, io.err
    assert s["tolerance_met"] is False and s["certificate"]["passed"] is certified
    assert ("without meeting the tolerance" in io.err) is (not automatic and certified)


# ---------------------------------------------------------------------------- sweeps
def test_a_sweep_point_is_refined_and_its_row_says_so():
    from sphere_ocp.sweep.points import make_payload, solve_point
    from sphere_ocp.sweep.spec import SweepPoint

    point = SweepPoint(index=0, chain=0, position=0, values=())
    payload = make_payload(LANE, None, (("N", N),))
    row, result = solve_point(payload, point, None)
    assert row["success"] and row["certificate_passed"] is True
    assert row["mesh_rounds"] >= 2 and row["final_N"] == result.N > N
    off = make_payload(LANE, None, (("N", N), ("refine", False)))
    row, result = solve_point(off, point, None)
    assert row["certificate_passed"] is False and row["mesh_rounds"] is None
    assert result.N == N and "max_dev_platform_rad" in row["failed_criteria"]
