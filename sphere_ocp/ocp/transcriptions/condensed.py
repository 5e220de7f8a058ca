"""The condensed transcription: multiple shooting with an implicit Radau integrator.

The discretisation is the lifted one of :mod:`sphere_ocp.ocp.transcriptions.lifted`, the
same equations; only the NLP differs. Its variables are, per stage ``k``, the
block ``v_k = [X_k (18), tau_k (3), s_k (3 nd, only with a work cost), T_k (1,
only with a free horizon)]`` and then ``X_N``. The interval's inner unknowns
``Z_k = (Xs_k, dv_k)`` are eliminated: for given ``y_k = (X_k, tau_k, s_k, h_k)``
Newton's method solves the interval Function's equality rows (defects and
inverse dynamics) ``G(Z, y) = 0``, and the implicit-function theorem gives the
exact first and second derivatives of ``Z(y)``:

* ``S = dZ/dy = -G_Z^{-1} G_y``;
* for a constraint or cost ``c(y, Z(y))`` weighted by ``lambda``, with the adjoint
  ``mu = -G_Z^{-T} (dc/dZ)^T lambda``, the Hessian of ``lambda^T c`` is
  ``[I; S]^T H [I; S]`` where ``H`` is the Hessian of
  ``lambda^T c + mu^T G`` with respect to ``(y, Z)``.

The multiplier ``mu`` is the lifted NLP's multiplier of the equality rows ``G``,
so a result is stored in the lifted layout (``w``, ``lam_g``, ``lam_x``) and every
consumer of a result (warm starts, the certificate, guesses, files) is unchanged.

Constraints, per stage: ``X_{k+1} - Xs_k[last]`` (18), ``T_{k+1} - T_k`` (free
horizon, k < N - 1), the interval Function's path rows ``gin`` at every state
point (interior ones included), and the state bounds at the interior state points
(``q2``, and the wheel rates under ``speed_max``) as rows: the lifted
transcription has them as bounds on ``Xs``. Then ``|quat_0|^2 - 1`` when the
initial quaternion is free, and the via-points' rows ``|(x, y)_k - p_v|^2 <= tol_v^2``
(k the via-point's mesh point), as in the lifted ``g``: they read mesh states only,
which are variables here too, so their Jacobian and Hessian are exact and direct.

The per-interval pieces are three small compiled SX Functions, mapped over the
intervals: ``cond_step``, one chord Newton step ``Z <- Z - G_Z^{-1} G`` with the
residual before and after it and, at the new ``Z``, the path rows and the cost (the
whole of a point's function values in one call); ``cond_der``, the Jacobians of the
residual, the rows and the cost; ``cond_hes``, the Hessian of the weighted sum. The
chord matrix ``G_Z^{-1}`` is kept from point to point and refreshed at the current
``Z`` while the steps do not contract by 10x; the first derivatives are evaluated
only where they are asked for (a line search's rejected trial points need none).
The linear algebra of the elimination is batched over the intervals in numpy, on
the structure of the ``nz x nz`` Jacobian ``G_Z`` (``nz = 18 ns + 6 nd``): the
speeds' accelerations are eliminated in the compiled code, and the rest is solved
block by block in its block-triangular order (:class:`IntervalLU`). The mapped
pieces and their buffers are built once per transcription.
IPOPT is given the NLP as callbacks with its exact Jacobian and Hessian.
"""

from __future__ import annotations

import logging
import time

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.ode import N_DV
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.transcriptions.condensed_linalg import Buffered, IntervalLU, dense_T
from sphere_ocp.ocp.transcriptions.layout import NU, NX, Q2_BOUND
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.ocp.transcriptions.nlp_parameters import N_P, P_SLICES
from sphere_ocp.state import INDEX, Q2, QUAT, SPEEDS, WHEEL_RATES

log = logging.getLogger(__name__)

#: Chord Newton steps per call of the compiled step Function (``cond_step``).
NEWTON_STEPS = 1

#: Compiled per-interval pieces by structure (see :meth:`Transcription.structure`).
_PIECES: dict[tuple, tuple[ca.Function, ca.Function, ca.Function, IntervalLU]] = {}


class CondensedTranscription(Transcription):
    """The condensed NLP of one problem (see the module docstring).

    It is a :class:`~sphere_ocp.ocp.transcriptions.lifted.Transcription` (``layout``,
    ``pack``, ``unpack``, ``lbx`` ... describe the lifted vectors a result stores);
    the condensed NLP has its own bounds ``c_lbx, c_ubx, c_lbg, c_ubg``.
    """

    def __init__(self, problem: OcpProblem, robot: SphereRobot | None = None):
        t0 = time.perf_counter()
        super().__init__(problem, robot)
        lay, sc = self.layout, self.scheme
        self.ns, self.nd = sc.ns, sc.nd
        self.nz = NX * sc.ns + N_DV * sc.nd
        self.nS = 3 * sc.nd if lay.work else 0
        self.ny = NX + NU + self.nS + 1  # (X, U, s, h)
        self.nv = NX + NU + self.nS + (1 if lay.free_time else 0)
        self.speed_rows = problem.limits.speed_max is not None
        key = (*self.structure(), self.speed_rows, bool(problem.solver.compile))
        if key not in _PIECES:
            *fs, blu = self._pieces()
            _PIECES[key] = (
                *(
                    compile_function(
                        f, derivatives=0, compile=problem.solver.compile, fallback=True
                    )
                    for f in fs
                ),
                blu,
            )  # type: ignore[assignment]
        self.fstep_1, self.fder_1, self.fhes_1, self.lu = _PIECES[key]
        N = lay.N
        self.nco = int(self.fstep_1.size1_out(3))
        self.n_gin = self.n_in_stage
        self._build_condensed_bounds()
        self._build_patterns()
        # The pieces mapped over the intervals, with their buffers; one solve at a time
        # uses them. The chord matrix's refresh has its own ``cond_der`` buffers, so
        # the derivatives' stay valid.
        self.kernels = tuple(
            Buffered(f, N) for f in (self.fstep_1, self.fder_1, self.fder_1, self.fhes_1)
        )
        self.t_build_s = time.perf_counter() - t0
        log.info(
            "condensed transcription N=%d: %d variables, %d constraints, built in %.2f s",
            N, self.c_lbx.size, self.c_lbg.size, self.t_build_s,
        )  # fmt: skip

    # ------------------------------------------------------------------ pieces
    has_symbolic_nlp = False
    #: IPOPT sees the condensed NLP through callbacks: the lifted one (and its compiled
    #: per-interval Function) is built only if someone asks for it.
    builds_nlp = False

    def symbolic_nlp(self) -> dict[str, ca.MX]:
        """Not available: this NLP is given to IPOPT through callbacks (the intervals'
        states are solved by Newton's method inside them), so there are no expressions
        to embed. Raises NotImplementedError naming the transcription that has them."""
        raise NotImplementedError(
            "the condensed transcription is evaluated through callbacks and has no symbolic "
            "NLP; solver.transcription: lifted gives one (Transcription.symbolic_nlp)"
        )

    def _pieces(self) -> tuple[ca.Function, ca.Function, ca.Function, IntervalLU]:
        """``fstep``: (Z, y, ref, p, Ainv_T) -> (Z, err, co, J), :data:`NEWTON_STEPS`
        chord Newton steps ``Z <- Z - Ainv G(Z)`` and, at the last ``Z``, ``max |G|``
        (``err``), the constraint rows and the cost; ``fder``: (Z, y, ref, p) -> (G_Z
        and G_y as the pieces of :class:`IntervalLU`, dco/d(y,Z), dJ/d(y,Z));
        ``fhes``: (Z, y, ref, p, lam_co, sigma, mu) -> Hessian (y, Z); and the
        :class:`IntervalLU` of ``G_Z``. ``Ainv`` is its :meth:`IntervalLU.inverse`
        (rows and columns in its order)."""
        sc = self.scheme
        F = self.interval_sx()
        Z = ca.SX.sym("Z", self.nz)
        Y = ca.SX.sym("y", self.ny)
        Rf = ca.SX.sym("ref", 3 * sc.nd)
        P = ca.SX.sym("p", int(self.p_values.size))
        Xk, U = Y[:NX], Y[NX : NX + NU]
        S, h = Y[NX + NU : NX + NU + self.nS], Y[self.ny - 1]
        Pr, Pd, Pm, Pc = (P[o : o + n] for o, n in P_SLICES)
        Pz = P[N_P:]

        def interval(Zv: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
            Xs, DV = Zv[: NX * sc.ns], Zv[NX * sc.ns :]
            geq, gin, J = F(Xk, U, Xs, DV, S, h, Rf, Pr, Pd, Pm, Pc, Pz)
            rows = [gin]
            for j in range(sc.ns - 1):  # interior state points: the bounds of X as rows
                Xj = Xs[NX * j : NX * (j + 1)]
                rows.append(Xj[Q2])
                if self.speed_rows:
                    rows.append(Xj[WHEEL_RATES])
            return geq, ca.vertcat(*rows), J

        geq, co, J = interval(Z)
        yz = ca.vertcat(Y, Z)
        ins, names = [Z, Y, Rf, P], ["Z", "y", "ref", "p"]
        # The Newton matrix leaves as IntervalLU's pieces; the chord matrix comes back
        # in its order.
        speeds = [NX * j + i for j in range(sc.ns) for i in range(SPEEDS.start, SPEEDS.stop)]
        lu = IntervalLU(ca.jacobian(geq, Z), Z, speeds, list(range(NX * sc.ns, self.nz)))
        rp = list(map(int, lu.rows))
        back = list(map(int, np.argsort(lu.cols)))
        # The chord steps: Ainv comes in as numpy's row-major (N, nz, nz), which is the
        # column-major transpose; the residual is evaluated once per step.
        AiT = ca.SX.sym("Ainv_T", self.nz, self.nz)
        Ai = AiT.T

        def chord(Zv: ca.SX, g: ca.SX) -> ca.SX:
            return Zv - ca.mtimes(Ai, g[rp])[back]

        Zk = chord(Z, geq)
        for _ in range(NEWTON_STEPS - 1):
            Zk = chord(Zk, interval(Zk)[0])
        gK, coK, JK = interval(Zk)
        fstep = ca.Function(
            "cond_step", [*ins, AiT], [Zk, ca.norm_inf(geq), ca.norm_inf(gK), coK, JK],
            [*names, "Ainv_T"], ["Z_out", "err0", "err", "co", "J"],
        )  # fmt: skip
        # Matrices leave as the dense transpose ("_T"): its column-major storage is the
        # row-major matrix, which numpy reads without a copy.
        fder = ca.Function(
            "cond_der", ins,
            [*map(dense_T, lu.outputs + lu.rhs_outputs(ca.jacobian(geq, Y))),
             dense_T(ca.jacobian(co, yz)), ca.gradient(J, yz)],
            names, [*(f"lu{i}_T" for i in range(lu.n_out)), "jac_co_T", "grad_J"],
        )  # fmt: skip
        lam = ca.SX.sym("lam_co", co.size1())
        sig = ca.SX.sym("sigma")
        mu = ca.SX.sym("mu", self.nz)
        Lg = ca.dot(lam, co) + sig * J + ca.dot(mu, geq)
        H, _ = ca.hessian(Lg, yz)
        fhes = ca.Function(
            "cond_hes", [*ins, lam, sig, mu], [H], [*names, "lam_co", "sigma", "mu"],
            ["H"],
        )  # fmt: skip
        return fstep, fder, fhes, lu

    # ------------------------------------------------------------------ bounds, patterns
    def _build_condensed_bounds(self) -> None:
        lay, pb = self.layout, self.problem
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        W = self.lbx[: N * nb].reshape(N, nb), self.ubx[: N * nb].reshape(N, nb)
        cols = np.r_[
            np.arange(nb)[sl["X"]], np.arange(nb)[sl["U"]], np.arange(nb)[sl["s"]],
            np.arange(nb)[sl["T"]],
        ]  # fmt: skip
        self.c_lbx = np.r_[W[0][:, cols].ravel(), self.lbx[N * nb :]]
        self.c_ubx = np.r_[W[1][:, cols].ravel(), self.ubx[N * nb :]]
        # gin bounds: the last stage's block of the lifted bounds (no T row there),
        # which the quaternion's and the via-points' rows follow.
        n_tail = (1 if self.quat_constraint else 0) + len(pb.via)
        end = self.lbg.size - n_tail
        gin_lo = self.lbg[end - self.n_in_stage : end]
        gin_hi = self.ubg[end - self.n_in_stage : end]
        nxb = self.ns - 1
        xb_lo, xb_hi = [], []
        for _ in range(nxb):
            xb_lo.append([-Q2_BOUND])
            xb_hi.append([Q2_BOUND])
            if self.speed_rows:
                sm = float(pb.limits.speed_max)  # type: ignore[arg-type]
                xb_lo.append([-sm] * 3)
                xb_hi.append([sm] * 3)
        co_lo = np.r_[gin_lo, np.concatenate(xb_lo)] if xb_lo else gin_lo
        co_hi = np.r_[gin_hi, np.concatenate(xb_hi)] if xb_hi else gin_hi
        lo, hi = [], []
        for k in range(N):
            t = 1 if (lay.free_time and k < N - 1) else 0
            lo.append(np.r_[np.zeros(NX + t), co_lo])
            hi.append(np.r_[np.zeros(NX + t), co_hi])
        # the quaternion's and the via-points' rows: the lifted bounds as they are
        lo.append(self.lbg[end:])
        hi.append(self.ubg[end:])
        self.c_lbg, self.c_ubg = np.concatenate(lo), np.concatenate(hi)
        self.co_lo = co_lo

    def _bounds_changed(self) -> None:
        """The condensed bounds follow the lifted ones (:meth:`retarget`)."""
        self._build_condensed_bounds()

    def _build_patterns(self) -> None:
        """Row/column indices of the Jacobian's and the Hessian's nonzeros, in the order
        the values are produced; their CCS order and sparsity."""
        lay = self.layout
        N, nv, nco = lay.N, self.nv, self.co_lo.size
        free = lay.free_time
        rows, cols = [], []
        self.g_off = np.zeros(N, dtype=int)
        r = 0
        for k in range(N):
            self.g_off[k] = r
            c0 = k * nv
            # continuity: +I on X_{k+1}, dense -dXlast/dv_k
            rr = r + np.arange(NX)
            rows.append(rr)
            cols.append((k + 1) * nv + np.arange(NX))
            rows.append(np.repeat(rr, nv))
            cols.append(np.tile(c0 + np.arange(nv), NX))
            r += NX
            if free and k < N - 1:
                rows.append(np.array([r, r]))
                cols.append(np.array([(k + 1) * nv + nv - 1, c0 + nv - 1]))
                r += 1
            rr = r + np.arange(nco)
            rows.append(np.repeat(rr, nv))
            cols.append(np.tile(c0 + np.arange(nv), nco))
            r += nco
        self.gi_quat = np.arange(r, r + (1 if self.quat_constraint else 0))
        if self.quat_constraint:
            rows.append(np.full(4, r))
            cols.append(np.arange(QUAT.start, QUAT.stop))
            r += 1
        # via-points: the row of via-point v reads (x, y) of X_k, which leads V_k (X_N
        # follows the last block, at N nv)
        nvia = len(self.via_indices)
        self.via_cols = (
            np.asarray(self.via_indices, int)[:, None] * nv + np.array([INDEX["x"], INDEX["y"]])
        ).reshape(nvia, 2)
        self.via_xy = np.array([(v.x, v.y) for v in self.problem.via], float).reshape(nvia, 2)
        self.gi_via = r + np.arange(nvia)
        for v in range(nvia):
            rows.append(np.full(2, r))
            cols.append(self.via_cols[v])
            r += 1
        rj, cj = np.concatenate(rows), np.concatenate(cols)
        self.jac_order = np.lexsort((rj, cj))
        self._build_scatter(rows)
        self.jac_sp = ca.Sparsity.triplet(r, N * nv + NX, rj[self.jac_order].tolist(),
                                          cj[self.jac_order].tolist())  # fmt: skip
        # Hessian: the upper triangle of each stage's dense block, then the diagonal of
        # X_N's (x, y) when a via-point is at the last mesh point (nothing else puts
        # curvature on X_N).
        iu, ju = np.triu_indices(nv)
        self.hes_iu, self.hes_ju = iu, ju
        n = N * nv + NX
        end_cols = np.unique(self.via_cols[self.via_cols >= N * nv])
        rh = np.r_[(np.arange(N)[:, None] * nv + iu[None, :]).ravel(), end_cols]
        ch = np.r_[(np.arange(N)[:, None] * nv + ju[None, :]).ravel(), end_cols]
        self.hes_order = np.lexsort((rh, ch))
        self.hes_sp = ca.Sparsity.triplet(n, n, rh[self.hes_order].tolist(),
                                          ch[self.hes_order].tolist())  # fmt: skip
        diag = np.flatnonzero(iu == ju)  # diag[i]: (i, i) in a stage's upper triangle
        # Where the quaternion's Hessian (2 lam I) lands in stage 0's upper triangle.
        self.hes_quat = diag[np.arange(QUAT.start, QUAT.stop)]
        # Where each via-point's Hessian (2 lam on x and y) lands in the values as
        # produced (the stages' triangles, row-major, then X_N's entries).
        nt = iu.size
        self.hes_via = np.empty((nvia, 2), int)
        for v, (k, c) in enumerate(zip(self.via_indices, self.via_cols, strict=True)):
            if k < N:
                self.hes_via[v] = k * nt + diag[c - k * nv]
            else:
                self.hes_via[v] = N * nt + np.searchsorted(end_cols, c)
        self.n_hes_end = end_cols.size

    def _build_scatter(self, jac_rows: list[np.ndarray]) -> None:
        """Where each stage's values go in ``g`` and in the Jacobian's CCS nonzeros."""
        lay = self.layout
        N, nco, free = lay.N, self.co_lo.size, lay.free_time
        nt = N - 1 if free else 0
        # g rows (and the multipliers' positions in lam_g)
        self.gi_cont = self.g_off[:, None] + np.arange(NX)[None, :]
        self.gi_T = self.g_off[:nt] + NX
        tk = np.array([1 if (free and k < N - 1) else 0 for k in range(N)])
        self.gi_co = (self.g_off + NX + tk)[:, None] + np.arange(nco)[None, :]
        # Jacobian nonzeros: the producing order of _build_patterns, then CCS
        pos = np.empty(self.jac_order.size, dtype=int)
        pos[self.jac_order] = np.arange(self.jac_order.size)
        sizes = [r.size for r in jac_rows]
        offs = np.r_[0, np.cumsum(sizes)]
        per = 3 + tk  # pieces per stage: ones, dxl, [T pair], dco
        first = np.r_[0, np.cumsum(per)][:N]
        blk = [np.arange(offs[i], offs[i + 1]) for i in range(len(sizes))]
        self.ji_dxl = pos[np.stack([blk[first[k] + 1] for k in range(N)])]
        self.ji_dco = pos[np.stack([blk[first[k] + 2 + tk[k]] for k in range(N)])]
        n_stage = int(np.sum(per))
        self.ji_quat = pos[blk[n_stage]] if self.quat_constraint else np.zeros(0, int)
        first_via = n_stage + (1 if self.quat_constraint else 0)
        self.ji_via = np.array(
            [pos[blk[first_via + v]] for v in range(self.gi_via.size)], int
        ).reshape(-1, 2)
        tmpl = np.zeros(self.jac_order.size)
        for k in range(N):
            tmpl[pos[blk[first[k]]]] = 1.0
            if tk[k]:
                tmpl[pos[blk[first[k] + 2]]] = [1.0, -1.0]
        self.jac_template = tmpl

    # ------------------------------------------------------------------ vectors
    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stage blocks ``V`` (N, nv), ``X_N`` and the inputs ``y`` (N, ny) of a condensed x."""
        N, nv = self.layout.N, self.nv
        x = np.asarray(x, float).ravel()
        V = x[: N * nv].reshape(N, nv)
        XN = x[N * nv :]
        Y = np.empty((N, self.ny))
        Y[:, : NX + NU + self.nS] = V[:, : NX + NU + self.nS]
        if self.layout.free_time:
            Y[:, -1] = V[:, -1] * self.dtau
        else:
            Y[:, -1] = self._fixed_duration() * self.dtau
        return V, XN, Y

    def condense(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A lifted vector ``w`` as the condensed ``x`` and its inner unknowns ``Z`` (N, nz)."""
        lay = self.layout
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        W = np.asarray(w, float)[: N * nb].reshape(N, nb)
        V = np.hstack([W[:, sl["X"]], W[:, sl["U"]], W[:, sl["s"]], W[:, sl["T"]]])
        x = np.r_[V.ravel(), np.asarray(w, float)[N * nb :]]
        Z = np.hstack([W[:, sl["Xs"]], W[:, sl["dv"]]])
        return x, Z

    def lift(self, x: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """The lifted vector ``w`` of a condensed ``x`` and its ``Z``."""
        lay = self.layout
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        V, XN, _ = self.split(x)
        W = np.zeros((N, nb))
        W[:, sl["X"]] = V[:, :NX]
        W[:, sl["U"]] = V[:, NX : NX + NU]
        W[:, sl["s"]] = V[:, NX + NU : NX + NU + self.nS]
        W[:, sl["T"]] = V[:, NX + NU + self.nS :]
        W[:, sl["Xs"]] = Z[:, : NX * self.ns]
        W[:, sl["dv"]] = Z[:, NX * self.ns :]
        return np.r_[W.ravel(), XN]

    def _xb_index(self) -> np.ndarray:
        """Entries of ``Xs_k`` (flattened, NX * ns) that the interior-bound rows are."""
        idx: list[np.ndarray] = []
        wr = np.arange(WHEEL_RATES.start, WHEEL_RATES.stop)
        for j in range(self.ns - 1):
            idx.append(np.array([NX * j + Q2]))
            if self.speed_rows:
                idx.append(NX * j + wr)
        return np.concatenate(idx).astype(int) if idx else np.zeros(0, int)

    def lift_duals(self, lam_g: np.ndarray, lam_x: np.ndarray, mu: np.ndarray) -> tuple:
        """Lifted ``(lam_g, lam_x)`` from the condensed multipliers and the adjoint ``mu``."""
        lay = self.layout
        N, nb, nv = lay.N, lay.nb, self.nv
        sl = lay.slices()
        free = lay.free_time
        out_g = []
        xb_l = np.zeros((N, NX * self.ns))
        xbi = self._xb_index()
        for k in range(N):
            r = self.g_off[k]
            t = 1 if (free and k < N - 1) else 0
            cont = lam_g[r : r + NX + t]
            co = lam_g[r + NX + t : r + NX + t + self.nco]
            out_g.append(np.r_[cont, mu[k], co[: self.n_gin]])
            xb_l[k, xbi] = co[self.n_gin :]
        out_g.append(lam_g[self.gi_quat])
        out_g.append(lam_g[self.gi_via])
        V = lam_x[: N * nv].reshape(N, nv)
        W = np.zeros((N, nb))
        W[:, sl["X"]] = V[:, :NX]
        W[:, sl["U"]] = V[:, NX : NX + NU]
        W[:, sl["s"]] = V[:, NX + NU : NX + NU + self.nS]
        W[:, sl["T"]] = V[:, NX + NU + self.nS :]
        W[:, sl["Xs"]] = xb_l
        return np.concatenate(out_g), np.r_[W.ravel(), lam_x[N * nv :]]

    def condense_duals(self, lam_g: np.ndarray, lam_x: np.ndarray) -> tuple:
        """Condensed ``(lam_g, lam_x)`` of lifted multipliers (for a warm start)."""
        lay = self.layout
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        free = lay.free_time
        neq = self.n_eq_stage
        out = []
        r = 0
        W = np.asarray(lam_x, float)[: N * nb].reshape(N, nb)
        xbi = self._xb_index()
        for k in range(N):
            t = 1 if (free and k < N - 1) else 0
            blk = lam_g[r : r + neq + t + self.n_gin]
            out.append(np.r_[blk[: NX + t], blk[neq + t :], W[k, sl["Xs"]][xbi]])
            r += neq + t + self.n_gin
        out.append(np.asarray(lam_g[r:], float))  # the quaternion's and the via-points'
        V = np.hstack([W[:, sl["X"]], W[:, sl["U"]], W[:, sl["s"]], W[:, sl["T"]]])
        return np.concatenate(out), np.r_[V.ravel(), np.asarray(lam_x, float)[N * nb :]]


__all__ = ["CondensedTranscription"]
