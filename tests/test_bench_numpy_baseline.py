"""The NumPy oracle ``tests/numpy_model.py`` against the CasADi model.

The oracle (also the NumPy baseline of benchmarks/bench_eval.py) is a
separate implementation of docs/model.md (body-by-body Kane sums with
numerical matrices, an LU solve); the model builds the closed-form composite
symbolically and solves by LDL^T. Both are exact, so they differ only by
rounding: with cond(D) ~ 1e2-1e3 that is ~1e-13 relative, and 1e-10 leaves
room for other platforms' libm. The last test shows the comparison is sharp
enough to see a small change of one parameter.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import random_states
from support.numpy_model import numpy_forward_dynamics
from support.paths import ROOT, load_script

BENCH = ROOT / "benchmarks" / "bench_eval.py"
RTOL = 1e-10


def test_import_does_not_run_the_benchmark(capsys):
    module = load_script(BENCH, "bench_eval_import_check")
    assert capsys.readouterr().out == ""
    assert callable(module.main)
    assert callable(module.numpy_forward_dynamics)
    # The benchmark times the oracle itself, not a copy of it.
    assert module.numpy_forward_dynamics.__code__.co_filename == str(
        ROOT / "tests" / "support" / "numpy_model.py"
    )


@pytest.mark.parametrize("robot_name", ["paper_robot", "odd_robot"])
def test_numpy_baseline_matches_forward_dynamics(robot_name, request):
    robot = request.getfixturevalue(robot_name)
    q, dq, tau = random_states(20, seed=7)
    assert np.max(np.abs(q[:, [1, 4]])) < 1.2
    expected = np.array(robot.forward_dynamics.map(20)(q.T, dq.T, tau.T)).T
    got = numpy_forward_dynamics(robot.params, q, dq, tau)
    assert got.shape == (20, 6)
    scale = np.max(np.abs(expected), axis=1, keepdims=True)
    assert np.all(scale > 1e-3)  # the comparison is not against zeros
    err = np.max(np.abs(got - expected) / scale, axis=1)
    assert np.all(err < RTOL), f"relative error per state: {err}"


def test_numpy_baseline_single_state(paper_robot):
    """A single state given as 1-D arrays works and agrees too."""
    q, dq, tau = random_states(1, seed=8)
    expected = np.array(paper_robot.forward_dynamics(q[0], dq[0], tau[0])).ravel()
    got = numpy_forward_dynamics(paper_robot.params, q[0], dq[0], tau[0])
    assert got.shape == (1, 6)
    assert np.max(np.abs(got[0] - expected)) < RTOL * np.max(np.abs(expected))


def test_comparison_detects_a_small_model_change(paper_robot):
    """A 1 % change of the wheels' axial inertia is far outside the tolerance."""
    q, dq, tau = random_states(20, seed=7)
    expected = np.array(paper_robot.forward_dynamics.map(20)(q.T, dq.T, tau.T)).T
    jt, ja = paper_robot.params.J_B3
    changed = dataclasses.replace(paper_robot.params, J_B3=(jt, 1.01 * ja))
    got = numpy_forward_dynamics(changed, q, dq, tau)
    scale = np.max(np.abs(expected), axis=1, keepdims=True)
    err = np.max(np.abs(got - expected) / scale, axis=1)
    assert np.min(err) > 1e3 * RTOL, f"relative change per state: {err}"
