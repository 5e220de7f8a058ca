"""Coordinate singularities are detected and reported, never turned into inf/NaN."""

from __future__ import annotations

import numpy as np
import pytest

from sphere_ocp import SingularityError
from sphere_ocp.sim import SCurve, run_paper
from sphere_ocp.sim.forward import simulate_sf
from sphere_ocp.state import Q2, QUAT, SPEEDS, index


def test_paper_run_stops_before_cos_q5_zero(paper_robot):
    # Sideways rolling: q5' = -y'/R while q4 = 0, so y = R*pi/2 = 0.49 m reaches c5 = 0.
    ref = SCurve(A1=0.0, A2=1.0, sigma=0.0, omega=0.5, phi=0.0)  # y = sin(0.5 t)
    with pytest.raises(SingularityError, match=r"cos\(q5\)") as info:
        run_paper(paper_robot, duration=4.0, reference=ref)
    partial = info.value.partial
    assert len(partial.t) > 10
    assert np.all(np.isfinite(partial.tau)) and np.all(np.isfinite(partial.q_full))
    assert np.min(np.abs(np.cos(partial.q_full[:, 6]))) > 0.0
    assert partial.t[-1] < 4.0


def test_sf_simulation_crosses_shell_singularity(paper_robot):
    """The same sideways motion is fine in the singularity-free variant."""
    X0 = np.zeros(18)
    X0[QUAT] = [1.0, 0.0, 0.0, 0.0]
    X0[index("dy")] = 0.5  # y' = 0.5 m/s: the shell rolls past 90 deg about x within 2 s
    t = np.linspace(0, 2.0, 41)
    sim = simulate_sf(paper_robot, X0, t)
    assert np.all(np.isfinite(sim.X))
    # the shell quaternion rotated by more than 90 degrees about world x
    angle = 2 * np.arccos(np.clip(sim.X[-1, index("quat_w")], -1, 1))
    assert angle > np.pi / 2


def test_sf_simulation_stops_near_cos_q2_zero(paper_robot):
    X0 = np.zeros(18)
    X0[QUAT] = [1.0, 0.0, 0.0, 0.0]
    X0[Q2] = 1.45  # platform rolled almost 90 deg and falling further
    X0[SPEEDS] = [0, 0, 0, 20.0, -10.0, -10.0]
    t = np.linspace(0, 2.0, 201)
    with pytest.raises(SingularityError, match=r"cos\(q2\)"):
        simulate_sf(paper_robot, X0, t, tau=np.array([3.0, -1.5, -1.5]))
