"""Shared fixtures, and the slow tests. Everything a test writes goes under pytest's
tmp_path (or, for local work, the compile cache named by ``SPHERE_OCP_TEST_CACHE``).

``pytest -m "not slow"`` is the fast subset for local work: under a minute once the
compile cache is warm, e.g. ``SPHERE_OCP_TEST_CACHE=~/.cache/sphere_ocp_tests pytest -m
"not slow"``. CI runs the whole suite, with a fresh cache.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from sphere_ocp import RobotParams, SphereRobot

#: Modules whose tests solve full plans, run sweeps, build whole exports or install the
#: project (each takes seconds): all of them are ``slow``.
SLOW_MODULES = frozenset({
    "test_suite.py", "test_ocp_convergence.py", "test_readme.py", "test_certificate.py",
    "test_sweep.py", "test_ocp_motor.py", "test_ocp_solve.py", "test_sweep_engine.py",
    "test_report.py", "test_export.py", "test_inverse_cli.py", "test_min_time.py",
})  # fmt: skip
#: Single slow tests in otherwise fast modules (a solve, a browser, a build).
SLOW_TESTS = frozenset({
    "test_plan_csv_carries_the_matching_reference_column",
    "test_heading_section_sets_kind_weight_value",
    "test_solve_writes_report_and_its_problem",
    "test_export_c_builds_and_names_the_robot_file",
    "test_cli_paper_short",
    "test_outputs",
    "test_cli_singular_run_writes_partial_and_exits_1",
    "test_csv_heading_column_must_match_the_kind",
    "test_solve_no_report_leaves_no_older_report",
    "test_cvodes_messages_go_to_the_log",
    "test_saved_problem_solves_again_to_the_same_objective",
    "test_failed_paper_run_keeps_its_rows_and_prints_one_line",
    "test_rerun_replaces_the_result_whole",
    "test_cli_shows_the_compile_progress_unless_quiet",
    "test_sweep_whose_points_all_fail_recommends_nothing",
    "test_reader_never_sees_half_written_library",
    "test_passive_energy_conservation",
})  # fmt: skip


def pytest_collection_modifyitems(config, items):
    """Mark the slow modules' tests and the slow tests listed above as ``slow``."""
    for item in items:
        name = getattr(item, "originalname", None) or item.name
        if Path(str(item.fspath)).name in SLOW_MODULES or name in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Compiled code goes to one cache per test session, never the user's; set
    ``SPHERE_OCP_TEST_CACHE`` to keep one between sessions (a warm cache)."""
    keep = os.environ.get("SPHERE_OCP_TEST_CACHE")
    cache = Path(keep).expanduser() if keep else tmp_path_factory.getbasetemp() / "sphere_ocp_cache"
    monkeypatch.setenv("SPHERE_OCP_CACHE", str(cache))


@pytest.fixture(scope="session")
def paper_robot() -> SphereRobot:
    return SphereRobot(RobotParams.paper())


@pytest.fixture(scope="session")
def odd_robot() -> SphereRobot:
    """An asymmetric robot: full J_B1, other wheel elevation and azimuth."""
    p = dataclasses.replace(
        RobotParams.paper(),
        J_B1=((0.5, 0.04, -0.03), (0.04, 0.7, 0.02), (-0.03, 0.02, 0.9)),
        alpha_deg=30.0,
        psi0_deg=17.0,
        L1=0.15,
        m3=0.8,
    )
    return SphereRobot(p)


@pytest.fixture
def dask_scheduler():
    """A two-worker Dask cluster on loopback; yields its scheduler's address."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=40,
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def random_states(n: int, seed: int = 0):
    """Random (q, dq, tau) clear of the coordinate singularities."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, 5))
    q[:, [0, 3]] = rng.uniform(-np.pi, np.pi, (n, 2))
    dq = rng.uniform(-1.0, 1.0, (n, 6))
    dq[:, 3:] *= 5.0
    tau = rng.uniform(-1.0, 1.0, (n, 3))
    return q, dq, tau
