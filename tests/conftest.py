"""Shared fixtures (slow tests are marked where they are defined). Everything a test
writes goes under pytest's tmp_path (or, for local work, the compile cache named by
``SPHERE_OCP_TEST_CACHE``).

``pytest -m "not slow"`` is the fast subset for local work: under a minute on 2 cores
once the compile cache is warm, e.g. ``SPHERE_OCP_TEST_CACHE=~/.cache/sphere_ocp_tests pytest -m
"not slow"``. A test is marked slow where it is defined when it takes over about a
second with a warm cache (a solve, a subprocess, a compile, a fault injected into a
run). CI runs the whole suite, with a fresh cache.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from sphere_ocp import RobotParams, SphereRobot


def _cache_dir(tmp_path_factory) -> Path:
    keep = os.environ.get("SPHERE_OCP_TEST_CACHE")
    if keep:
        return Path(keep).expanduser()
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # pytest-xdist gives each worker a folder of the run's: the workers share one
        # cache (its per-key locks keep two from compiling the same library).
        base = base.parent
    return base / "sphere_ocp_cache"


@contextlib.contextmanager
def _session_cache(tmp_path_factory):
    """The session's compile cache for a fixture built before any test's (wider-scoped
    fixtures run before the per-test :func:`_isolated_cache`)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SPHERE_OCP_CACHE", str(_cache_dir(tmp_path_factory)))
        yield


def pytest_report_header(config) -> list[str]:
    """Where the compiled code goes, and how to keep it between runs."""
    keep = os.environ.get("SPHERE_OCP_TEST_CACHE")
    if keep:
        return [f"sphere_ocp compile cache: {keep} (kept between runs)"]
    return [
        "sphere_ocp compile cache: fresh for this run; keep one between runs with",
        "  SPHERE_OCP_TEST_CACHE=~/.cache/sphere_ocp_tests (then -m 'not slow' is fast)",
    ]


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Compiled code goes to one cache per test session, never the user's; set
    ``SPHERE_OCP_TEST_CACHE`` to keep one between sessions (a warm cache)."""
    monkeypatch.setenv("SPHERE_OCP_CACHE", str(_cache_dir(tmp_path_factory)))


@pytest.fixture(scope="session")
def paper_robot() -> SphereRobot:
    return SphereRobot(RobotParams.paper())


@pytest.fixture(scope="session")
def paper_run(paper_robot, tmp_path_factory):
    """The paper's run: the inverse dynamics along its S-curve, 10 s (built once)."""
    from sphere_ocp.sim import run_paper

    with _session_cache(tmp_path_factory):
        return run_paper(paper_robot, duration=10.0)


@pytest.fixture(scope="session")
def s_curve_solution(tmp_path_factory):
    """``problems/s_curve_tracking.yaml`` planned with the defaults (solved once)."""
    from support.paths import PROBLEMS

    from sphere_ocp.ocp.problem.ocp_problem import load_problem
    from sphere_ocp.ocp.solving.solver import solve

    with _session_cache(tmp_path_factory):
        return solve(load_problem(PROBLEMS / "s_curve_tracking.yaml"), verbose=False)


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


@pytest.fixture(scope="session")
def short_s_curve_result(tmp_path_factory) -> Path:
    """The first second of ``problems/s_curve_tracking.yaml`` on 10 intervals, solved once
    and written as a ``solve`` RESULT directory (without figures), for the commands that
    read a plan (``track``)."""
    from support.paths import PROBLEMS

    from sphere_ocp.api import Problem
    from sphere_ocp.outputs.solve import write_problem_file, write_solve_outputs

    out = tmp_path_factory.mktemp("short_s_curve") / "result"
    with _session_cache(tmp_path_factory):
        problem = Problem.from_yaml(PROBLEMS / "s_curve_tracking.yaml").with_horizon(1.0)
        problem = problem.with_N(10)
        result = problem.solve()
        assert result.passed, result.status
        write_solve_outputs(result.raw, problem, out, figures=False)
        write_problem_file(out, problem.to_mapping(), problem)
    return out
