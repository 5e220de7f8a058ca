"""The condensed NLP at a point, and its solve by IPOPT through callbacks.

:class:`Evaluator` solves the intervals (compiled chord Newton steps) at a point and
gives the NLP's values, exact Jacobian and Hessian by the implicit-function theorem
(:mod:`sphere_ocp.ocp.transcriptions.condensed` describes the elimination); :class:`NlpCallback`
hands each piece to IPOPT, and :func:`solve_condensed` runs the solve.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.ocp.transcriptions.condensed import NEWTON_STEPS, CondensedTranscription
from sphere_ocp.ocp.transcriptions.layout import NU, NX
from sphere_ocp.state import QUAT

log = logging.getLogger(__name__)

#: Newton on ``G(Z, y) = 0``: at most this many steps; stop when max |G| is below
#: :data:`NEWTON_TOL` (the defects are in the state's units, the inverse-dynamics
#: rows in N m).
NEWTON_MAX_STEPS = 30
NEWTON_TOL = 1e-12
#: A solve from a guess (not a warm start) gives IPOPT its first this many Hessians
#: without the interval equations' second derivatives (the adjoint term
#: ``mu^T G''``), then the exact one. Far from the solution those terms, weighted by
#: rough multipliers, make the reduced Hessian indefinite, and IPOPT's regularisation
#: of it halves steps; without them the cost's and the path rows' curvature through
#: the intervals' sensitivities remains (a Gauss-Newton model for tracking), and the
#: exact Hessian afterwards keeps the fast local convergence (measured:
#: docs/benchmarks.md, "sphere_ocp.ocp.transcriptions.condensed_eval.GAUSS_NEWTON_HESSIANS").
GAUSS_NEWTON_HESSIANS = 8


class Evaluator:
    """Values and derivatives of the condensed NLP at one point, cached by the point.

    :meth:`at` solves the intervals (compiled chord Newton steps, the matrix refreshed
    while they do not contract fast) and evaluates the rows and the cost; the first
    derivatives are evaluated when first asked for (:meth:`derivs`): a line search's
    rejected trial points never need them.
    """

    def __init__(self, tr: CondensedTranscription, Z0: np.ndarray, gauss_newton_hessians: int = 0):
        self.tr = tr
        #: the first this many Hessians leave out the interval equations' second
        #: derivatives (:data:`GAUSS_NEWTON_HESSIANS`); 0: exact from the first
        self.gauss_newton_hessians = gauss_newton_hessians
        self.n_hess = 0
        self.Z = np.array(Z0, float)  # the last solution: the next Newton start
        self.key: bytes | None = None
        N = tr.layout.N
        self.P = np.tile(tr.p_values, (N, 1))
        self.R = np.ascontiguousarray(tr.ref.T)
        self.fstep, self.fder, self.fder_chord, self.fhes = tr.kernels
        self.n_lu = tr.lu.n_mats
        self.newton_steps = 0
        #: inverse Newton matrices (N, nz, nz): the chord matrix, kept from point to
        #: point while the steps contract fast (the NLP's points are close)
        self.Ainv: np.ndarray | None = None
        self._have_derivs = False
        #: (Y, Z, S) of the last point whose derivatives were evaluated
        self._S_at: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.n_newton_calls = 0
        self.n_refresh = 0
        self.t_newton = 0.0
        self.t_derivs = 0.0
        self.t_hess = 0.0

    def _inv_at(self, Y: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """The inverse permuted Newton matrices (N, nz, nz) at ``(Y, Z)``."""
        return self.tr.lu.inverse(self.fder_chord(Z, Y, self.R, self.P)[: self.n_lu])

    def at(self, x: np.ndarray) -> None:
        """Solve the intervals at ``x`` and evaluate the rows and the cost (unless cached).

        Raises
        ------
        RuntimeError
            When Newton's method does not reach max |G| <= 1e-8 in
            :data:`NEWTON_MAX_STEPS` steps, or meets a non-finite value.
        """
        x = np.asarray(x, float).ravel()
        key = x.tobytes()
        if key == self.key:
            return
        t0 = time.perf_counter()
        tr = self.tr
        V, XN, Y = tr.split(x)
        try:
            self._newton(x, V, XN, Y, self._predicted(Y))
        except RuntimeError:
            if self._S_at is None:
                raise
            log.debug("condensed: Newton from the predicted start failed; from the last Z")
            self._newton(x, V, XN, Y, self.Z)
        self.t_newton += time.perf_counter() - t0

    def _predicted(self, Y: np.ndarray) -> np.ndarray:
        """The Newton start: the last solution moved along ``dZ/dy`` of the last point
        with derivatives (a first-order prediction; the last ``Z`` without one)."""
        if self._S_at is None:
            return self.Z
        Y0, Z0, S = self._S_at
        return Z0 + np.einsum("nzy,ny->nz", S, Y - Y0)

    def _newton(self, x: np.ndarray, V: np.ndarray, XN: np.ndarray, Y: np.ndarray,
                Z: np.ndarray) -> None:  # fmt: skip
        """Newton's method on every interval from ``Z``; the point's state on success."""
        key = x.tobytes()
        if self.Ainv is None:
            self.Ainv = self._inv_at(Y, Z)
            self.n_refresh += 1
        Ainv = self.Ainv
        steps = 0
        while True:
            Zn, err0, err, co, J = self.fstep(Z, Y, self.R, self.P, Ainv)
            steps += NEWTON_STEPS
            err0, err = err0.ravel(), err.ravel()
            Z = Zn.copy()
            e = float(np.max(err))
            if not np.isfinite(e):
                raise RuntimeError("condensed interval: Newton met a non-finite value")
            if e <= NEWTON_TOL or steps >= NEWTON_MAX_STEPS:
                break
            slow = (err > NEWTON_TOL) & ~(err <= 0.1**NEWTON_STEPS * err0)
            if np.any(slow):  # slow contraction somewhere: the exact matrix at the new Z
                Ainv = self._inv_at(Y, Z)
                self.n_refresh += 1
        if e > 1e-8:
            raise RuntimeError(f"condensed interval: Newton did not converge (max |G| = {e:.1e})")
        self.Ainv = Ainv
        self.newton_steps += steps
        self.n_newton_calls += 1
        self.x, self.V, self.XN, self.Y, self.Z = x, V, XN, Y, Z
        self.co, self.J = co.copy(), J.ravel().copy()
        self.key = key
        self._have_derivs = False

    def derivs(self) -> None:
        """First derivatives at the current point: ``S = dZ/dy = -G_Z^{-1} G_y`` and the
        rows' and the cost's partial derivatives (once per point)."""
        if self._have_derivs:
            return
        t0 = time.perf_counter()
        ny = self.tr.ny
        # Views of the buffers, valid until the next point's derivatives.
        *lu_out, Jco, gJ = self.fder(self.Z, self.Y, self.R, self.P)
        self.lu_mats = lu_out[: self.n_lu]
        # Solved block by block, not through an inverse: a batched ``inv`` costs more
        # than a ``solve`` (measured: docs/benchmarks.md,
        # "sphere_ocp.ocp.transcriptions.condensed.Evaluator").
        self.S = self.tr.lu.sens(lu_out)
        self._S_at = (self.Y, self.Z, self.S)
        self.Jco_y, self.Jco_Z = Jco[:, :, :ny], Jco[:, :, ny:]
        self.gJ_y, self.gJ_Z = gJ[:, :ny], gJ[:, ny:]
        self._have_derivs = True
        self.t_derivs += time.perf_counter() - t0

    # ------------------------------------------------------------ to the stage variables
    def _to_v(self, M: np.ndarray) -> np.ndarray:
        """Columns over y (..., ny) to columns over v (..., nv): h = T dtau or constant."""
        tr = self.tr
        n0 = NX + NU + tr.nS
        if tr.layout.free_time:
            out = M[..., : tr.nv].copy()
            out[..., -1] = M[..., -1] * tr.dtau.reshape((-1,) + (1,) * (M.ndim - 2))
            return out
        return M[..., :n0]

    def f(self) -> float:
        tr = self.tr
        val = float(np.sum(self.J))
        if tr.layout.free_time and tr.problem.cost.time > 0:
            val += tr.problem.cost.time * float(self.V[-1, -1])
        return val

    def g(self) -> np.ndarray:
        tr = self.tr
        ns = tr.ns
        out = np.empty(tr.c_lbg.size)
        out[tr.gi_cont[:-1]] = self.V[1:, :NX] - self.Z[:-1, NX * (ns - 1) : NX * ns]
        out[tr.gi_cont[-1]] = self.XN - self.Z[-1, NX * (ns - 1) : NX * ns]
        if tr.gi_T.size:
            out[tr.gi_T] = self.V[1:, -1] - self.V[:-1, -1]
        out[tr.gi_co] = self.co
        if tr.quat_constraint:
            out[tr.gi_quat] = float(np.sum(self.x[QUAT] ** 2)) - 1.0
        if tr.gi_via.size:
            out[tr.gi_via] = np.sum((self.x[tr.via_cols] - tr.via_xy) ** 2, axis=1)
        return out

    def grad_f(self) -> np.ndarray:
        tr = self.tr
        self.derivs()
        gy = self.gJ_y + np.einsum("nzy,nz->ny", self.S, self.gJ_Z)
        gv = self._to_v(gy)
        out = np.r_[gv.ravel(), np.zeros(NX)]
        if tr.layout.free_time and tr.problem.cost.time > 0:
            out[(tr.layout.N - 1) * tr.nv + tr.nv - 1] += tr.problem.cost.time
        return out

    def jac_g_values(self) -> np.ndarray:
        """Nonzeros in the CCS order of :attr:`CondensedTranscription.jac_sp`."""
        tr = self.tr
        ns = tr.ns
        N = tr.layout.N
        self.derivs()
        dxl = self._to_v(self.S[:, NX * (ns - 1) : NX * ns, :])  # (N, 18, nv)
        dco = self._to_v(self.Jco_y + self.Jco_Z @ self.S)  # (N, nco, nv)
        out = tr.jac_template.copy()
        out[tr.ji_dxl] = -dxl.reshape(N, -1)
        out[tr.ji_dco] = dco.reshape(N, -1)
        if tr.quat_constraint:
            out[tr.ji_quat] = 2.0 * self.x[QUAT]
        if tr.gi_via.size:
            out[tr.ji_via] = 2.0 * (self.x[tr.via_cols] - tr.via_xy)
        return out

    def adjoint(
        self, sigma: float, lam_g: np.ndarray, dynamics: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(lam_co (N, nco), mu (N, nz))`` of the weights (sigma, lam_g); ``mu`` is zero
        without ``dynamics`` (a Gauss-Newton Hessian, see :data:`GAUSS_NEWTON_HESSIANS`)."""
        tr = self.tr
        ns = tr.ns
        self.derivs()
        lam_c = lam_g[tr.gi_cont]
        lam_co = lam_g[tr.gi_co]
        if not dynamics:
            return lam_co, np.zeros((tr.layout.N, tr.nz))
        rhs = sigma * self.gJ_Z + np.einsum("ncz,nc->nz", self.Jco_Z, lam_co)
        rhs[:, NX * (ns - 1) : NX * ns] -= lam_c
        mu = -self.tr.lu.solve_T(self.lu_mats, rhs)
        return lam_co, mu

    def hess_values(self, sigma: float, lam_g: np.ndarray) -> np.ndarray:
        tr = self.tr
        t0 = time.perf_counter()
        ny = tr.ny
        self.n_hess += 1
        exact = self.n_hess > self.gauss_newton_hessians
        lam_co, mu = self.adjoint(sigma, lam_g, dynamics=exact)
        N = tr.layout.N
        (H,) = self.fhes(self.Z, self.Y, self.R, self.P, lam_co, np.full(N, sigma), mu)
        Hyy, HyZ, HZZ = H[:, :ny, :ny], H[:, :ny, ny:], H[:, ny:, ny:]
        S = self.S
        HS = HyZ @ S
        Hr = Hyy + HS + HS.transpose(0, 2, 1) + S.transpose(0, 2, 1) @ (HZZ @ S)
        Hv = self._to_v(self._to_v(Hr).transpose(0, 2, 1)).transpose(0, 2, 1)
        vals = np.r_[Hv[:, tr.hes_iu, tr.hes_ju].ravel(), np.zeros(tr.n_hes_end)]
        if tr.quat_constraint:
            vals[tr.hes_quat] += 2.0 * lam_g[tr.gi_quat[0]]
        if tr.gi_via.size:
            np.add.at(vals, tr.hes_via, 2.0 * lam_g[tr.gi_via][:, None])
        self.t_hess += time.perf_counter() - t0
        return vals[tr.hes_order]


class NlpCallback(ca.Callback):
    """One NLP function of the condensed form (IPOPT's oracle pieces) as a Callback."""

    def __init__(self, name: str, ev: Evaluator, kind: str):
        ca.Callback.__init__(self)
        self.ev, self.kind = ev, kind
        self.grad_cb: ca.Function | None = None  # the nlp's adjoint uses these two
        self.jac_cb: ca.Function | None = None
        tr = ev.tr
        self.nx = tr.c_lbx.size
        self.ng = tr.c_lbg.size
        self.construct(name, {})

    def get_n_in(self) -> int:
        return 4 if self.kind == "hess" else 2

    def get_n_out(self) -> int:
        return 1 if self.kind == "hess" else 2

    def get_name_in(self, i: int) -> str:
        return ["x", "p", "lam_f", "lam_g"][i]

    def get_name_out(self, i: int) -> str:
        return {
            "nlp": ["f", "g"], "grad_f": ["f", "grad_f_x"], "jac_g": ["g", "jac_g_x"],
            "hess": ["triu_hess_gamma_x_x"],
        }[self.kind][i]  # fmt: skip

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return [
            ca.Sparsity.dense(self.nx, 1), ca.Sparsity(0, 1), ca.Sparsity.dense(1, 1),
            ca.Sparsity.dense(self.ng, 1),
        ][i]  # fmt: skip

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        tr = self.ev.tr
        if self.kind == "nlp":
            return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(self.ng, 1)
        if self.kind == "grad_f":
            return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(self.nx, 1)
        if self.kind == "jac_g":
            return ca.Sparsity.dense(self.ng, 1) if i == 0 else tr.jac_sp
        return tr.hes_sp

    def has_reverse(self, nadj: int) -> bool:
        return self.kind == "nlp"

    def get_reverse(
        self, nadj: int, name: str, inames: Sequence[str], onames: Sequence[str], opts: Mapping
    ) -> ca.Function:
        """Adjoint of (f, g) from the gradient and Jacobian callbacks (CasADi builds
        ``nlp_grad`` from it; the solve itself does not use it)."""
        x = ca.MX.sym("x", self.nx)
        p = ca.MX.sym("p", 0, 1)
        of, og = ca.MX.sym("f", 1, 1), ca.MX.sym("g", self.ng, 1)
        af, ag = ca.MX.sym("af", 1, nadj), ca.MX.sym("ag", self.ng, nadj)
        assert self.grad_cb is not None and self.jac_cb is not None
        grad = self.grad_cb(x, p)[1]
        jac = self.jac_cb(x, p)[1]
        ax = ca.mtimes(grad, af) + ca.mtimes(jac.T, ag)
        return ca.Function(name, [x, p, of, og, af, ag], [ax, ca.MX(0, nadj)], inames, onames)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: Sequence[memoryview], res: Sequence[memoryview]) -> int:
        """Write the outputs into CasADi's buffers (no matrices built); an output not
        asked for is not computed. A point where an interval's Newton solve fails is an
        evaluation error (1), which IPOPT answers by a shorter step."""
        ev = self.ev
        try:
            ev.at(np.frombuffer(arg[0], dtype=float))
        except RuntimeError as exc:
            log.debug("condensed: no interval solution at this point (%s)", exc)
            return 1
        want = [r is not None and len(r) > 0 for r in res]
        outs: list = []
        if self.kind == "nlp":
            outs = [ev.f if want[0] else None, ev.g if want[1] else None]
        elif self.kind == "grad_f":
            outs = [ev.f if want[0] else None, ev.grad_f if want[1] else None]
        elif self.kind == "jac_g":
            outs = [ev.g if want[0] else None, ev.jac_g_values if want[1] else None]
        else:
            sigma = float(np.frombuffer(arg[2], dtype=float)[0])
            lam = np.frombuffer(arg[3], dtype=float)
            outs = [lambda: ev.hess_values(sigma, lam)]
        for r, fn in zip(res, outs, strict=True):
            if fn is not None and r is not None and len(r) > 0:
                np.frombuffer(r, dtype=float)[:] = fn()
        return 0

    def eval(self, arg: Sequence[ca.DM]) -> list:
        ev = self.ev
        ev.at(np.asarray(arg[0]).ravel())
        if self.kind == "nlp":
            return [ev.f(), ev.g()]
        if self.kind == "grad_f":
            return [ev.f(), ev.grad_f()]
        if self.kind == "jac_g":
            return [ev.g(), ca.DM(ev.tr.jac_sp, ev.jac_g_values())]
        sigma = float(arg[2])
        lam = np.asarray(arg[3]).ravel()
        return [ca.DM(ev.tr.hes_sp, ev.hess_values(sigma, lam))]


def solve_condensed(
    tr: CondensedTranscription,
    w0: np.ndarray,
    opts: dict[str, Any],
    duals: dict[str, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Run IPOPT on the condensed NLP from the lifted start ``w0`` (and lifted ``duals``).

    Returns ``{"x", "w", "lam_g", "lam_x", "f", "stats", "t_make"}`` with ``w``,
    ``lam_g``, ``lam_x`` in the lifted layout (see the module docstring).
    """
    x0, Z0 = tr.condense(w0)
    ev = Evaluator(tr, Z0, 0 if duals else GAUSS_NEWTON_HESSIANS)
    t0 = time.perf_counter()
    cbs = [NlpCallback(f"cond_{k}", ev, k) for k in ("nlp", "grad_f", "jac_g", "hess")]
    cbs[0].grad_cb, cbs[0].jac_cb = cbs[1], cbs[2]
    o = dict(opts)
    o.update({"grad_f": cbs[1], "jac_g": cbs[2], "hess_lag": cbs[3], "calc_lam_p": False})
    solver = ca.nlpsol("planner_condensed", "ipopt", cbs[0], o)
    t_make = time.perf_counter() - t0
    extra = {}
    if duals:
        lg, lx = tr.condense_duals(duals["lam_g0"], duals["lam_x0"])
        extra = {"lam_g0": lg, "lam_x0": lx}
    x0 = np.clip(x0, tr.c_lbx, tr.c_ubx)
    sol = solver(x0=x0, lbx=tr.c_lbx, ubx=tr.c_ubx, lbg=tr.c_lbg, ubg=tr.c_ubg, **extra)
    st = dict(solver.stats())
    x = np.array(sol["x"]).ravel()
    lam_g = np.array(sol["lam_g"]).ravel()
    lam_x = np.array(sol["lam_x"]).ravel()
    try:
        ev.at(x)
    except RuntimeError as exc:
        # The intervals cannot be solved at IPOPT's last point (e.g. at the start): the
        # solve failed; return the lifted start, marked failed, rather than nothing.
        log.warning("condensed: %s at the returned point; the solve failed", exc)
        st.update({"success": False, "return_status": f"Condensed_Newton_Failed ({exc})"})
        return {
            "x": x, "w": np.clip(w0, tr.lbx, tr.ubx), "lam_g": np.zeros(tr.lbg.size),
            "lam_x": np.zeros(tr.lbx.size), "f": float("nan"), "stats": st, "t_make": t_make,
        }  # fmt: skip
    _, mu = ev.adjoint(1.0, lam_g)
    lg_l, lx_l = tr.lift_duals(lam_g, lam_x, mu)
    st.update({
        "condensed_newton_steps": ev.newton_steps, "condensed_newton_calls": ev.n_newton_calls,
        "condensed_t_newton": ev.t_newton, "condensed_t_derivs": ev.t_derivs,
        "condensed_t_hess": ev.t_hess, "condensed_refresh": ev.n_refresh,
        "condensed_gauss_newton_hessians": min(ev.n_hess, ev.gauss_newton_hessians),
    })  # fmt: skip
    return {
        "x": x, "w": tr.lift(x, ev.Z), "lam_g": lg_l, "lam_x": lx_l, "f": float(sol["f"]),
        "stats": st, "t_make": t_make,
    }  # fmt: skip


__all__ = ["Evaluator", "NlpCallback", "solve_condensed"]
