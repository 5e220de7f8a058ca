"""A built transcription solved again from another state, over another window of the
reference (what a receding-horizon controller does), through its bounds and
parameters: the same NLP as one built for that state and window, and nothing rebuilt."""

from __future__ import annotations

import numpy as np
import pytest
from support.paths import PROBLEMS

from sphere_ocp.ocp.guess.guesses import make_guess
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.sections import fixed
from sphere_ocp.ocp.solving.solver import solve_transcription
from sphere_ocp.ocp.transcriptions import condensed, lifted
from sphere_ocp.ocp.transcriptions.registry import make_transcription
from sphere_ocp.state import INDEX, QUAT, STATE_NAMES

FORMS = ("lifted", "condensed")


def _problem(form: str):
    pb = load_problem(PROBLEMS / "s_curve_tracking.yaml").with_N(30)
    return pb.with_horizon(3.0).with_solver(transcription=form)


def _forbid_building(monkeypatch):
    """Any construction or compilation from here on fails the test."""

    def refuse(*args, **kwargs):
        raise AssertionError("rebuilt")

    for mod in (lifted, condensed):
        monkeypatch.setattr(mod, "compile_function", refuse)
    monkeypatch.setattr(lifted.Transcription, "__init__", refuse)


@pytest.mark.parametrize("form", FORMS)
def test_the_reference_window_moves_with_t0(form):
    tr = make_transcription(_problem(form))
    base = tr.ref.copy()
    tr.retarget(t0=1.5)
    # the reference (x, y) at the dynamics points, evaluated on its own at t0 + t
    sc, T = tr.scheme, tr.problem.horizon.initial
    tk = 1.5 + T * tr.fractions[:-1]
    for l, c in enumerate(sc.c_dyn):
        xy = tr.problem.reference.evaluate(tk + c * T * tr.dtau)[:, :2].T
        np.testing.assert_allclose(tr.ref[3 * l : 3 * l + 2], xy, rtol=0, atol=1e-15)
    assert np.max(np.abs(tr.ref - base)) > 0.05
    tr.retarget(t0=0.0)
    np.testing.assert_array_equal(tr.ref, base)


@pytest.mark.slow
@pytest.mark.parametrize("form", FORMS)
def test_a_new_initial_state_is_the_problem_built_for_it(monkeypatch, form):
    pb = _problem(form)
    tr = make_transcription(pb)
    guess = make_guess(tr.robot, pb)
    x0 = np.array(tr.lbx[: len(STATE_NAMES)])
    x0[INDEX["y"]] += 0.02
    x0[INDEX["q2"]] += 0.05
    x0[INDEX["dx"]] += 0.03
    # the problem built for that start: every state of X_0 fixed to x0
    fresh_pb = pb.replace(initial=fixed(zip(STATE_NAMES, x0, strict=True)))
    fresh = solve_transcription(make_transcription(fresh_pb), guess, verbose=False,
                                certificate=False)  # fmt: skip
    _forbid_building(monkeypatch)
    tr.retarget(x0=x0)
    again = solve_transcription(tr, guess, verbose=False, certificate=False)
    assert fresh.success and again.success
    assert again.iterations == fresh.iterations
    assert again.objective == pytest.approx(fresh.objective, rel=1e-10)
    np.testing.assert_allclose(again.X, fresh.X, rtol=0, atol=1e-9)
    np.testing.assert_allclose(again.X[0], x0, rtol=0, atol=0)


@pytest.mark.slow
def test_both_forms_track_the_moved_window_to_one_optimum(monkeypatch):
    """The lifted form reads the reference through the NLP's parameter, the condensed
    one through its intervals' inputs: moved alike, they reach the same plan."""
    trs = {form: make_transcription(_problem(form)) for form in FORMS}
    guess = make_guess(trs["lifted"].robot, trs["lifted"].problem)
    start = solve_transcription(trs["lifted"], guess, verbose=False, certificate=False)
    x1 = start.sample([1.0])[0]  # where the plan is at 1 s: the next window's start
    x1[QUAT] /= np.linalg.norm(x1[QUAT])
    _forbid_building(monkeypatch)
    out = {}
    for form, tr in trs.items():
        tr.retarget(x0=x1, t0=1.0)
        out[form] = solve_transcription(tr, guess, verbose=False, certificate=False)
        assert out[form].success, out[form].status
    a, b = out["lifted"], out["condensed"]
    assert a.objective == pytest.approx(b.objective, rel=1e-7)
    np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-5)
    # the moved plan follows the reference from 1 s on, not from 0
    ref = trs["lifted"].problem.reference.evaluate(1.0 + a.t)[:, :2]
    assert np.max(np.hypot(*(a.X[:, :2] - ref).T)) < 0.02
