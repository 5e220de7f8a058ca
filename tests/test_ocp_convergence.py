"""Numerics of the planner against independent references: the certificate's
convergence order, the paper's inverse dynamics, and mesh independence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sphere_ocp.ocp.guess.guesses import from_result
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, load_problem
from sphere_ocp.ocp.problem.reference import Reference, spec_initial_state
from sphere_ocp.ocp.problem.sections import (
    CostWeights,
    Discretisation,
    Horizon,
    Limits,
    SolverOptions,
    fixed,
)
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.sim import run_paper
from sphere_ocp.state import Q2, SPEEDS, STATE_NAMES, WHEEL_RATES, XY, index

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _s_curve(robot, T, N, *, scheme="radau", degree=3, tracking=1e3, effort=1e-2, tau_max=1.0,
             tol=1e-10, compile_=False) -> OcpProblem:  # fmt: skip
    ref = Reference()
    X0 = spec_initial_state(robot, ref)
    return OcpProblem(
        name="s_curve",
        robot=robot.params,
        horizon=Horizon(duration=T),
        discretisation=Discretisation(scheme=scheme, N=N, degree=degree, refine=False),
        limits=Limits(tau_max=tau_max),
        cost=CostWeights(tracking=tracking, effort=effort),
        reference=ref,
        initial=fixed(zip(STATE_NAMES, X0, strict=True)),
        solver=SolverOptions(compile=compile_, tol=tol),
    )


@pytest.mark.parametrize(
    ("scheme", "degree", "Ns", "order"),
    [
        ("trapezoidal", 3, (16, 32, 64), 2),
        ("hermite-simpson", 3, (8, 16, 32), 4),
        ("radau", 1, (16, 32, 64), 1),
        ("radau", 2, (16, 32, 64), 3),
        ("radau", 3, (8, 16, 32), 5),
    ],
)
def test_certificate_convergence_order(paper_robot, scheme, degree, Ns, order):
    """Largest state deviation plan vs CVODES at the mesh points falls as h^order.

    2 s of the S-curve; IPOPT's tol 1e-10 and CVODES' rtol 1e-10 keep both
    solvers' errors far below the smallest deviation measured (> 1e-8).
    """
    devs = []
    for N in Ns:
        res = solve(_s_curve(paper_robot, 2.0, N, scheme=scheme, degree=degree), paper_robot,
                    verbose=False)  # fmt: skip
        assert res.success
        devs.append(np.max(np.abs(res.certificate.resim_X - res.X)))
    slope = -np.polyfit(np.log(Ns), np.log(devs), 1)[0]
    assert abs(slope - order) < 0.5, (devs, slope)


def test_planner_matches_paper_inverse_dynamics(paper_robot):
    """Loose torques, heavy tracking: the plan's torques are the paper's eq. (28) torques.

    The paper's run prescribes the S-curve exactly; the planner can only track it
    with torques constant per interval, so it agrees with the paper's torques at the
    interval midpoints closely except for short transients at both ends. 1 % of the
    peak is the issue's tolerance (N = 200 over 4 s: h = 0.02 s).
    """
    T, N = 4.0, 200
    pb = _s_curve(paper_robot, T, N, tracking=1e6, effort=1e-6, tau_max=20.0, tol=1e-8)
    res = solve(pb, paper_robot, verbose=False)
    assert res.success and res.certificate.passed
    run = run_paper(paper_robot, duration=T)
    tm = 0.5 * (res.t[:-1] + res.t[1:])
    tau_paper = np.column_stack([np.interp(tm, run.t, run.tau[:, j]) for j in range(3)])
    rel = np.max(np.abs(res.U - tau_paper), axis=0) / np.max(np.abs(run.tau), axis=0)
    assert np.all(rel < 0.01), rel
    # Away from both ends (the fixed initial state, the free final state) the
    # agreement is ten times closer (measured: ~2e-4 of the peak).
    interior = np.abs(res.U - tau_paper)[5:-5]
    rel_interior = np.max(interior, axis=0) / np.max(np.abs(run.tau), axis=0)
    assert np.all(rel_interior < 1e-3), rel_interior


def test_min_time_mesh_independent():
    """Point to point in minimum time on N = 40, 80, 160 (each refined from the last).

    Final times agree within 2 % and every plan respects its limits and is certified.
    """
    base = load_problem(PROBLEMS / "point_to_point_min_time.yaml")
    lim = base.limits
    prev, times = None, []
    for N in (40, 80, 160):
        pb = base.with_discretisation(N=N)
        res = solve(pb, verbose=False, guess=None if prev is None else from_result(prev))
        assert res.success, res.status
        assert res.certificate.passed
        assert np.max(np.abs(res.U)) <= lim.tau_max * (1 + 1e-6)
        speeds = np.concatenate([res.X[:, WHEEL_RATES], res.Xs[:, :, WHEEL_RATES].reshape(-1, 3)])
        assert np.max(np.abs(speeds)) <= lim.speed_max * (1 + 1e-6)
        tilt = np.degrees(np.arccos(np.cos(res.X[:, Q2]) * np.cos(res.X[:, index("q3")])))
        assert np.max(tilt) <= lim.tilt_max_deg * (1 + 1e-6)
        np.testing.assert_allclose(res.X[-1, XY], [2.0, 1.0], atol=1e-8)
        np.testing.assert_allclose(res.X[-1, SPEEDS], 0.0, atol=1e-8)
        times.append(res.final_time)
        prev = res
    assert max(times) / min(times) - 1 < 0.02, times
