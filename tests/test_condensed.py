"""The condensed transcription against the lifted one.

Both discretise the same equations, so they have the same optimum: every expected
value here comes from solving the lifted NLP, an independent computation (its
derivatives are CasADi's AD of the whole collocation; the condensed ones are the
implicit-function theorem's, checked against finite differences below).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.paths import PROBLEMS

from sphere_ocp.errors import ConfigError
from sphere_ocp.ocp.guess.guesses import make_guess
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.sections import Guess, SolverOptions
from sphere_ocp.ocp.solving.solver import solve, solve_transcription
from sphere_ocp.ocp.transcriptions.condensed import CondensedTranscription
from sphere_ocp.ocp.transcriptions.condensed_eval import Evaluator
from sphere_ocp.ocp.transcriptions.registry import make_transcription

RTOL_OBJ = 1e-7  # IPOPT's tol is 1e-8; the two NLPs' iterates differ in rounding only


def _with(pb, transcription: str):
    return pb.replace(solver=dataclasses.replace(pb.solver, transcription=transcription))


def _both(pb):
    """Both forms on the problem's own mesh (no refinement: the same NLP, compared)."""
    pb = pb.with_discretisation(refine=False)
    return solve(_with(pb, "lifted"), verbose=False), solve(_with(pb, "condensed"), verbose=False)


def _limited_circle(N: int):
    """A suite circle with every row kind: tilt, power and speed limits and a work cost."""
    pb = load_problem(PROBLEMS / "suite" / "circle_r05_v04.yaml").with_discretisation(N=N)
    return pb.replace(
        limits=dataclasses.replace(pb.limits, tilt_max_deg=40.0, power_max=2.0, speed_max=30.0),
        cost=dataclasses.replace(pb.cost, work=0.05),
    )


def test_unknown_transcription_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match="lifted, condensed") as e:
        SolverOptions(transcription="shooting")
    assert "solver.transcription" in str(e.value)


def _guess_start(tr: CondensedTranscription) -> tuple[np.ndarray, np.ndarray]:
    """The condensed point and inner states of the problem's default guess (torques
    clipped to 0.5 N m)."""
    pb = tr.problem
    g0 = make_guess(tr.robot, pb)
    U0 = np.clip(g0.tau_of_t(g0.T * tr.fractions[:-1]), -0.5, 0.5).reshape(tr.layout.N, 3)
    return tr.condense(tr.pack(g0.T, g0.X_of_t, U0))


def _fd_check(pb, seed: int, columns=()) -> CondensedTranscription:
    """Central differences of g, grad f and the Lagrangian's gradient against the
    condensed Jacobian and Hessian, in 12 random columns and ``columns``."""
    tr = CondensedTranscription(pb)
    x0, Z0 = _guess_start(tr)
    rng = np.random.default_rng(seed)
    x0 = x0 + 1e-3 * rng.standard_normal(x0.size)  # away from any special point
    lam = rng.standard_normal(tr.c_lbg.size)
    sigma = 0.7
    ev = Evaluator(tr, Z0)

    ev.at(x0)
    Zstar, Ainv = ev.Z.copy(), ev.Ainv.copy()

    def at(x):
        # The same Newton start each time: intervals that x does not move stay where
        # they are, so the differences hold no Newton rounding noise.
        ev.Z, ev.Ainv, ev.key, ev._S_at = Zstar.copy(), Ainv.copy(), None, None
        ev.at(x)
        return ev.f(), ev.g(), ev.grad_f()

    Jd = np.zeros((tr.c_lbg.size, x0.size))
    r, c = tr.jac_sp.get_triplet()
    Jd[r, c] = ev.jac_g_values()
    Hd = np.zeros((x0.size, x0.size))
    r, c = tr.hes_sp.get_triplet()
    Hd[r, c] = ev.hess_values(sigma, lam)
    Hd = np.triu(Hd) + np.triu(Hd, 1).T
    gf = ev.grad_f()
    eps = 1e-5
    for i in np.r_[rng.choice(x0.size, size=12, replace=False), np.asarray(columns, int)]:
        e = np.zeros(x0.size)
        e[i] = eps
        fp, gp, dp = at(x0 + e)
        fm, gm, dm = at(x0 - e)
        Jp = np.zeros_like(Jd)
        # the Lagrangian's gradient at x0 +- e: sigma grad f + J^T lam
        at(x0 + e)
        Jp[tr.jac_sp.get_triplet()] = ev.jac_g_values()
        Lp = sigma * dp + Jp.T @ lam
        at(x0 - e)
        Jp[tr.jac_sp.get_triplet()] = ev.jac_g_values()
        Lm = sigma * dm + Jp.T @ lam
        # central differences: truncation O(eps^2), rounding O(1e-12 / eps)
        scale_j = 1e-6 * max(1.0, np.max(np.abs(Jd)))
        scale_h = 1e-5 * max(1.0, np.max(np.abs(Hd[:, i])))
        np.testing.assert_allclose(Jd[:, i], (gp - gm) / (2 * eps), rtol=1e-5, atol=scale_j)
        scale_f = 1e-5 * max(1.0, np.max(np.abs(gf)))
        np.testing.assert_allclose(gf[i], (fp - fm) / (2 * eps), rtol=1e-5, atol=scale_f)
        np.testing.assert_allclose(Hd[:, i], (Lp - Lm) / (2 * eps), rtol=1e-4, atol=scale_h)
    return tr


@pytest.mark.slow
def test_jacobian_and_hessian_match_finite_differences_with_every_row_kind():
    _fd_check(_limited_circle(3), seed=1)


@pytest.mark.slow
def test_jacobian_and_hessian_match_finite_differences_free_horizon():
    # The straight guess at 8 s, set here (not the file's defaults): on N = 3 intervals
    # of 1.5 s from the inverse guess at the 4.5 s horizon derived from the route,
    # Newton does not converge in the intervals at all.
    pb = load_problem(PROBLEMS / "point_to_point_min_time.yaml").with_discretisation(N=3)
    pb = pb.replace(guess=Guess(kind="straight"),
                    horizon=dataclasses.replace(pb.horizon, guess=8.0))  # fmt: skip
    _fd_check(pb, seed=2)


def test_jacobian_and_hessian_match_finite_differences_with_via_points():
    """A timed via-point, an untimed one and one at the S-curve's end, whose mesh
    point is the last, X_N: the columns of their (x, y) are all checked."""
    from sphere_ocp.ocp.guess.obstacles import ViaPoint

    pb = load_problem(PROBLEMS / "s_curve_tracking.yaml").with_discretisation(N=3)
    via = (
        ViaPoint(x=1.0, y=0.05, tolerance=0.01, time=5.0),
        ViaPoint(x=0.6, y=0.0, tolerance=0.02),
        ViaPoint(x=2.0, y=0.03, tolerance=0.01),
    )
    pb = _with(pb.replace(via=via), "condensed")
    probe = CondensedTranscription(pb)
    assert probe.via_indices[-1] == probe.layout.N
    tr = _fd_check(pb, seed=4, columns=probe.via_cols.ravel())
    # the rows are the squared distances, after the quaternion's row (as in the lifted g)
    assert tr.c_lbg.size == tr.gi_via[-1] + 1
    np.testing.assert_array_equal(tr.c_ubg[tr.gi_via], [v.tolerance**2 for v in via])


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scheme", "degree", "eliminated"),
    [("radau", 3, True), ("radau", 5, True), ("radau", 1, True), ("hermite-simpson", 3, False)],
)
def test_newton_matrix_solves_match_a_dense_solve(scheme, degree, eliminated):
    """The structured solves with G_Z (the speeds' accelerations eliminated, then the
    block-triangular order) against numpy's dense LU of G_Z from CasADi's Jacobian of
    the interval Function, at a random point: dZ/dy = -G^{-1} G_y, G X = B, G^T x = b
    and G^{-1}."""
    import casadi as ca

    from sphere_ocp.ocp.transcriptions.layout import NU, NX
    from sphere_ocp.ocp.transcriptions.nlp_parameters import N_P, P_SLICES

    pb = load_problem(PROBLEMS / "s_curve_tracking_motor.yaml").with_discretisation(N=6)
    pb = pb.replace(
        discretisation=dataclasses.replace(pb.discretisation, scheme=scheme, degree=degree)
    )
    tr = make_transcription(_with(pb, "condensed"))
    assert isinstance(tr, CondensedTranscription)
    assert tr.lu.elim is eliminated
    rng = np.random.default_rng(3)
    x0, Z0 = tr.condense(0.1 * rng.standard_normal(tr.lbx.size))
    Z0 = Z0 + 0.1 * rng.standard_normal(Z0.shape)
    ev = Evaluator(tr, Z0)
    _, _, Y = tr.split(x0)
    Y = Y.copy()
    Y[:, -1] = 0.05  # h
    out = ev.fder(Z0, Y, ev.R, ev.P)
    mats = out[: ev.n_lu]

    sc = tr.scheme
    F = tr._interval_function()
    Zs, Ys = ca.SX.sym("Z", tr.nz), ca.SX.sym("y", tr.ny)
    Ps, Rs = ca.SX.sym("p", tr.p_values.size), ca.SX.sym("r", 3 * sc.nd)
    Pr, Pd, Pm, Pc = (Ps[o : o + n] for o, n in P_SLICES)
    geq = F(Ys[:NX], Ys[NX : NX + NU], Zs[: NX * sc.ns], Zs[NX * sc.ns :],
            Ys[NX + NU : NX + NU + tr.nS], Ys[-1], Rs, Pr, Pd, Pm, Pc, Ps[N_P:])[0]  # fmt: skip
    fG = ca.Function("G", [Zs, Ys, Rs, Ps], [ca.densify(ca.jacobian(geq, Zs))])
    fB = ca.Function("B", [Zs, Ys, Rs, Ps], [ca.densify(ca.jacobian(geq, Ys))])
    G = np.stack([np.array(fG(Z0[k], Y[k], ev.R[k], ev.P[k])) for k in range(Z0.shape[0])])
    B = np.stack([np.array(fB(Z0[k], Y[k], ev.R[k], ev.P[k])) for k in range(Z0.shape[0])])

    X = np.linalg.solve(G, B)  # dZ/dy = -X
    S = tr.lu.sens(out[: tr.lu.n_out])
    np.testing.assert_allclose(S, -X, rtol=0, atol=1e-10 * np.abs(X).max())
    np.testing.assert_allclose(tr.lu.solve(mats, B), X, rtol=0, atol=1e-10 * np.abs(X).max())
    b = rng.standard_normal(G.shape[:2])
    x = np.linalg.solve(G.transpose(0, 2, 1), b[:, :, None])[:, :, 0]
    np.testing.assert_allclose(tr.lu.solve_T(mats, b), x, rtol=0, atol=1e-10 * np.abs(x).max())
    Gp = G[:, tr.lu.rows][:, :, tr.lu.cols]
    np.testing.assert_allclose(tr.lu.inverse(mats) @ Gp, np.broadcast_to(np.eye(tr.nz), G.shape),
                               rtol=0, atol=1e-9)  # fmt: skip


def _same(a, b) -> None:
    assert a.success and b.success, (a.status, b.status)
    np.testing.assert_allclose(b.objective, a.objective, rtol=RTOL_OBJ)
    # IPOPT's tol 1e-8 on two NLPs: the wheel rates (a few rad/s) agree to ~5e-6 relative
    np.testing.assert_allclose(b.X, a.X, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(b.U, a.U, atol=1e-4)
    np.testing.assert_allclose(b.Xs, a.Xs, rtol=1e-5, atol=1e-5)
    # The same plan, so the same certificate (the coarse meshes here may fail it both ways).
    assert b.certificate.passed == a.certificate.passed, (a.certificate, b.certificate)
    for k, v in dataclasses.asdict(a.certificate).items():
        if isinstance(v, float) and v > 1e-12:
            assert 0.5 * v <= getattr(b.certificate, k) <= 2 * v, k
    assert b.w.size == a.w.size and b.lam_g.size == a.lam_g.size


@pytest.mark.slow
def test_s_curve_same_optimum_and_certificate():
    a, b = _both(load_problem(PROBLEMS / "s_curve_tracking.yaml"))
    _same(a, b)
    assert b.certificate.passed, b.certificate


@pytest.mark.slow
def test_s_curve_with_motor_same_optimum():
    pb = load_problem(PROBLEMS / "s_curve_tracking_motor.yaml").with_discretisation(N=30)
    _same(*_both(pb))


@pytest.mark.slow
def test_suite_circle_same_optimum():
    pb = load_problem(PROBLEMS / "suite" / "circle_r05_v04.yaml").with_discretisation(N=40)
    _same(*_both(pb))


@pytest.mark.slow
def test_lifted_optimum_with_every_row_kind_is_the_condensed_optimum():
    """With tilt, power and speed limits and a work cost the problem has several local
    minima (from the default start the two NLPs may end in different ones), so the
    check is that the lifted optimum solves the condensed NLP: started there (primal
    and dual, converted), condensed IPOPT stops at once, at the same objective."""
    pb = _limited_circle(40)
    a = solve(_with(pb, "lifted"), verbose=False, certificate=False)
    assert a.success, a.status
    tr = make_transcription(_with(pb, "condensed"))
    b = solve_transcription(tr, make_guess(tr.robot, pb), verbose=False, warm=a)
    assert b.success, b.status
    assert b.iterations <= 2
    np.testing.assert_allclose(b.objective, a.objective, rtol=RTOL_OBJ)
    np.testing.assert_allclose(b.lam_g, a.lam_g, atol=1e-4 * max(1.0, np.max(np.abs(a.lam_g))))


@pytest.mark.slow
def test_free_horizon_same_optimum():
    pb = load_problem(PROBLEMS / "point_to_point_min_time.yaml").with_discretisation(N=20)
    a, b = _both(pb)
    assert a.success and b.success, (a.status, b.status)
    np.testing.assert_allclose(b.final_time, a.final_time, rtol=1e-6)
    np.testing.assert_allclose(b.objective, a.objective, rtol=1e-6)
    assert b.certificate.passed == a.certificate.passed, (a.certificate, b.certificate)


@pytest.mark.slow
def test_condensed_warm_start_from_a_lifted_result():
    """The stored multipliers are the lifted NLP's: a condensed solve started from a
    lifted optimum is already there."""
    pb = load_problem(PROBLEMS / "s_curve_tracking.yaml").with_discretisation(N=30)
    a = solve(_with(pb, "lifted"), verbose=False, certificate=False)
    tr = make_transcription(_with(pb, "condensed"))
    g = make_guess(tr.robot, pb)
    b = solve_transcription(tr, g, verbose=False, certificate=False, warm=a)
    assert b.success, b.status
    assert b.iterations <= 3
    np.testing.assert_allclose(b.objective, a.objective, rtol=RTOL_OBJ)


@pytest.mark.slow
def test_first_hessians_of_a_cold_start_leave_out_the_dynamics_curvature(monkeypatch):
    """From a guess the first GAUSS_NEWTON_HESSIANS Hessians have no adjoint term (the
    adjoint is not even solved for), the later ones are exact; a warm start is exact
    from its first. Either way the optimum is the lifted NLP's."""
    from sphere_ocp.ocp.transcriptions import condensed_eval as condensed

    pb = _limited_circle(20)
    lifted = solve(_with(pb, "lifted"), verbose=False, certificate=False)
    tr = make_transcription(_with(pb, "condensed"))
    g = make_guess(tr.robot, pb)
    calls: list[bool] = []
    real = condensed.Evaluator.adjoint

    def spy(self, sigma, lam_g, dynamics=True):
        calls.append(dynamics)
        return real(self, sigma, lam_g, dynamics)

    monkeypatch.setattr(condensed.Evaluator, "adjoint", spy)
    cold = solve_transcription(tr, g, verbose=False, certificate=False)
    assert cold.success, cold.status
    n = condensed.GAUSS_NEWTON_HESSIANS
    hess = calls[:-1]  # the last call lifts the multipliers of the result
    assert len(hess) > n, "the case must go past the Gauss-Newton Hessians"
    assert hess == [False] * n + [True] * (len(hess) - n)
    assert calls[-1] is True
    np.testing.assert_allclose(cold.objective, lifted.objective, rtol=RTOL_OBJ)
    calls.clear()
    warm = solve_transcription(tr, g, verbose=False, certificate=False, warm=lifted)
    assert warm.success and all(calls), (warm.status, calls)
    np.testing.assert_allclose(warm.objective, lifted.objective, rtol=RTOL_OBJ)


def test_an_interval_newton_does_not_converge_on_is_refused(monkeypatch):
    """The convergence check: with too few Newton steps for the guess's intervals the
    evaluation raises instead of returning unconverged inner states."""
    import sphere_ocp.ocp.transcriptions.condensed_eval as cond

    pb = _limited_circle(3)
    tr = CondensedTranscription(pb)
    x0, Z0 = _guess_start(tr)
    monkeypatch.setattr(cond, "NEWTON_MAX_STEPS", 1)
    with pytest.raises(RuntimeError, match="did not converge"):
        Evaluator(tr, Z0).at(x0)
    monkeypatch.undo()
    ev = Evaluator(tr, Z0)
    ev.at(x0)  # with the default budget the same point converges
    err0 = ev.fstep(ev.Z, ev.Y, ev.R, ev.P, ev.Ainv)[1]  # max |G| at the accepted Z
    assert np.max(err0) <= 1e-8


def test_a_point_without_interval_solutions_is_an_evaluation_error_and_the_next_is_not(
    monkeypatch,
):
    """Where an interval's Newton solve fails, the NLP callback answers with CasADi's
    evaluation-error flag (IPOPT then takes a shorter step), with no exception through
    CasADi; the next point is evaluated afresh."""
    from sphere_ocp.ocp.transcriptions.condensed_eval import NlpCallback

    pb = _limited_circle(3)
    tr = CondensedTranscription(pb)
    x0, Z0 = _guess_start(tr)
    ev = Evaluator(tr, Z0)
    cb = NlpCallback("cond_nlp_check", ev, "nlp")
    f = np.zeros(1)
    g = np.zeros(tr.c_lbg.size)
    newton = Evaluator._newton

    def fail(self, *args, **kwargs):
        raise RuntimeError("condensed interval: Newton met a non-finite value")

    monkeypatch.setattr(Evaluator, "_newton", fail)
    assert cb.eval_buffer([memoryview(x0), None], [memoryview(f), memoryview(g)]) == 1
    monkeypatch.setattr(Evaluator, "_newton", newton)
    assert cb.eval_buffer([memoryview(x0), None], [memoryview(f), memoryview(g)]) == 0
    np.testing.assert_array_equal(f, [ev.f()])
    np.testing.assert_array_equal(g, ev.g())
    assert np.all(np.isfinite(g)) and np.isfinite(f[0])


@pytest.mark.slow
def test_intervals_that_cannot_be_solved_give_a_failed_result_not_a_traceback(monkeypatch):
    # Newton fails everywhere: IPOPT cannot evaluate its start; the result is the start,
    # marked failed, with a status that says why (what the CLI then writes, exit 1).
    def fail(self, *args, **kwargs):
        raise RuntimeError("condensed interval: Newton did not converge (forced)")

    monkeypatch.setattr(Evaluator, "_newton", fail)
    pb = _with(load_problem(PROBLEMS / "s_curve_tracking.yaml").with_discretisation(N=10),
               "condensed")  # fmt: skip
    r = solve(pb, verbose=False)
    assert not r.success and "Condensed_Newton_Failed" in r.status
    assert np.all(np.isfinite(r.X)) and r.X.shape == (11, 18)
