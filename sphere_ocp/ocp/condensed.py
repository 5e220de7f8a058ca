"""The condensed transcription: multiple shooting with an implicit Radau integrator.

The discretisation is the lifted one of :mod:`sphere_ocp.ocp.transcription`, the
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
block by block in its block-triangular order (:class:`_IntervalLU`). The mapped
pieces and their buffers are built once per transcription.
IPOPT is given the NLP as callbacks with its exact Jacobian and Hessian.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.ode import N_DV
from sphere_ocp.ocp.problem import OcpProblem
from sphere_ocp.ocp.transcription import _P_SLICES, N_P, NU, NX, Q2_BOUND, Transcription
from sphere_ocp.state import INDEX, Q2, QUAT, SPEEDS, WHEEL_RATES

log = logging.getLogger(__name__)

#: Newton on ``G(Z, y) = 0``: at most this many steps; stop when max |G| is below
#: :data:`NEWTON_TOL` (the defects are in the state's units, the inverse-dynamics
#: rows in N m).
NEWTON_MAX_STEPS = 30
NEWTON_TOL = 1e-12
#: Chord Newton steps per call of the compiled step Function (``cond_step``).
NEWTON_STEPS = 1
#: A solve from a guess (not a warm start) gives IPOPT its first this many Hessians
#: without the interval equations' second derivatives (the adjoint term
#: ``mu^T G''``), then the exact one. Far from the solution those terms, weighted by
#: rough multipliers, make the reduced Hessian indefinite, and IPOPT's regularisation
#: of it halves steps; without them the cost's and the path rows' curvature through
#: the intervals' sensitivities remains (a Gauss-Newton model for tracking), and the
#: exact Hessian afterwards keeps the fast local convergence (measured:
#: docs/benchmarks.md, "sphere_ocp.ocp.condensed.GAUSS_NEWTON_HESSIANS").
GAUSS_NEWTON_HESSIANS = 8


class _BlockLU:
    """Batched solves with a square matrix by its block-triangular structure.

    With its rows in the order ``rows`` and its columns in the order ``cols`` (the
    Dulmage-Mendelsohn permutation, CasADi's ``Sparsity.btf``) the matrix is block
    lower triangular. The diagonal blocks are grouped by level: a block's level is one
    more than the highest level of the blocks it couples to, so the blocks of one level
    do not couple to each other and are solved together, the 1 x 1 ones by one
    division, the others densely with partial pivoting. Within a level the blocks keep
    their order, so the permuted matrix stays block lower triangular. That is the same
    solution as a dense solve. For the S-curve's interval (after
    :class:`_IntervalLU`'s elimination, 54 x 54): one 27 x 27 block on level 1, and
    on level 2 one of 12 and 15 of 1, all coupled only to the first.

    Matrices come in permuted, ``Ap = A[rows][:, cols]`` (the compiled ``cond_der``
    writes them so), as (N, n, n) arrays.
    """

    def __init__(self, sp: ca.Sparsity):
        nb, rows_l, cols_l, rowblock, colblock, _, _ = sp.btf()
        if list(rowblock) != list(colblock):
            raise ValueError("the interval's Newton matrix is structurally singular")
        self.n = n = int(sp.size1())
        rows, cols = np.asarray(rows_l, int), np.asarray(cols_l, int)
        r, c = (np.asarray(v, int) for v in sp.get_triplet())
        pattern = np.zeros((n, n), bool)
        pattern[np.argsort(rows)[r], np.argsort(cols)[c]] = True  # the permuted pattern
        spans = [(int(rowblock[k]), int(rowblock[k + 1])) for k in range(nb)]
        level: list[int] = []
        for k, (a, b) in enumerate(spans):
            deps = [level[j] for j in range(k) if pattern[a:b, spans[j][0] : spans[j][1]].any()]
            level.append(1 + max(deps, default=0))
        order = sorted(range(nb), key=lambda k: level[k])  # stable: topological still
        perm = np.concatenate([np.arange(*spans[k]) for k in order])
        self.rows, self.cols = rows[perm], cols[perm]
        #: per level: its span (a, b), its 1 x 1 blocks (positions) and its larger ones
        self.levels: list[tuple[int, int, np.ndarray, list[tuple[int, int]]]] = []
        pos = 0
        for lv in sorted(set(level)):
            a = pos
            ones, big = [], []
            for k in (k for k in order if level[k] == lv):
                size = spans[k][1] - spans[k][0]
                if size == 1:
                    ones.append(pos)
                else:
                    big.append((pos, pos + size))
                pos += size
            self.levels.append((a, pos, np.asarray(ones, int), big))

    @staticmethod
    def _diag(Ap: np.ndarray, ones: np.ndarray) -> np.ndarray:
        d = Ap[:, ones, ones]
        if not np.all(d):
            raise RuntimeError("condensed interval: singular Newton matrix (a zero pivot)")
        return d

    def solve(self, Ap: np.ndarray, B: np.ndarray, permuted: bool = False) -> np.ndarray:
        """``X`` with ``A X = B``, for ``B`` (N, n, m) in natural row order (in the order
        ``rows`` if ``permuted``); ``X`` in natural order."""
        Bp = B if permuted else B[:, self.rows]
        Xp = np.empty_like(Bp)
        for a, b, ones, big in self.levels:
            rhs = Bp[:, a:b]
            if a:
                rhs = rhs - Ap[:, a:b, :a] @ Xp[:, :a]
            if ones.size:
                Xp[:, ones] = rhs[:, ones - a] / self._diag(Ap, ones)[:, :, None]
            for c, d in big:
                Xp[:, c:d] = _lin_solve(Ap[:, c:d, c:d], rhs[:, c - a : d - a])
        X = np.empty_like(Xp)
        X[:, self.cols] = Xp
        return X

    def solve_T(self, Ap: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``x`` with ``A^T x = b``, for ``b`` (N, n) in natural order."""
        bp = b[:, self.cols, None]
        xp = np.empty_like(bp)
        n = self.n
        for a, c, ones, big in reversed(self.levels):
            rhs = bp[:, a:c]
            if c < n:
                rhs = rhs - Ap[:, c:, a:c].transpose(0, 2, 1) @ xp[:, c:]
            if ones.size:
                xp[:, ones] = rhs[:, ones - a] / self._diag(Ap, ones)[:, :, None]
            for e, f in big:
                xp[:, e:f] = _lin_solve(Ap[:, e:f, e:f].transpose(0, 2, 1), rhs[:, e - a : f - a])
        x = np.empty_like(xp[:, :, 0])
        x[:, self.rows] = xp[:, :, 0]
        return x

    def inverse(self, Ap: np.ndarray) -> np.ndarray:
        """The inverse of the permuted matrix, ``Ap^{-1}`` (N, n, n), block lower
        triangular as ``Ap`` is."""
        Xp = np.zeros_like(Ap)
        for a, b, ones, big in self.levels:
            rhs = np.zeros((Ap.shape[0], b - a, b))
            rhs[:, :, a:b] = np.eye(b - a)
            if a:
                rhs[:, :, :a] -= Ap[:, a:b, :a] @ Xp[:, :a, :a]
            if ones.size:
                Xp[:, ones, :b] = rhs[:, ones - a] / self._diag(Ap, ones)[:, :, None]
            for c, d in big:
                Xp[:, c:d, :b] = _lin_solve(Ap[:, c:d, c:d], rhs[:, c - a : d - a])
        return Xp


class _IntervalLU:
    """Solves with the interval's Newton matrix ``G = G_Z``: the speeds' accelerations
    eliminated first where they enter linearly, then :class:`_BlockLU`.

    With the Radau scheme, the defect rows of the speeds (``E``) read
    ``V_j - V_k - h sum_l A_jl dv_l``: their block on the accelerations ``dv``
    (columns ``D``), ``C = G[E, D] = -h (A kron I)``, does not depend on ``Z`` and
    is inverted in the compiled code (six 3 x 3 blocks). What is left for numpy is the
    Schur complement on the other rows ``F`` and columns ``W``,
    ``K = G[F, W] - G[F, D] C^{-1} G[E, W]`` (54 x 54, whose largest diagonal block is
    27 x 27 where ``G``'s is 45 x 45). The compiled ``cond_der`` writes ``K`` (in its
    block order), ``P1 = G[F, D] C^{-1}``, ``P2 = C^{-1}`` and
    ``P3 = C^{-1} G[E, W]``; then ``G x = r`` is ``K x_W = r_F - P1 r_E``,
    ``x_D = P2 r_E - P3 x_W``. Where ``C`` depends on ``Z`` or is singular (the schemes
    with the dynamics at the interval's left end, whose ``dv_0`` belongs to ``X_k``),
    nothing is eliminated and ``G`` itself goes to :class:`_BlockLU`.
    """

    def __init__(self, G: ca.SX, Z: ca.SX, E: Sequence[int], D: Sequence[int]):
        n = G.size1()
        C = G[list(E), list(D)]
        self.elim = (
            len(E) == len(D) > 0 and not ca.depends_on(C, Z) and not C.sparsity().is_singular()
        )
        if not self.elim:
            self.blu = _BlockLU(G.sparsity())
            self.rows, self.cols = self.blu.rows, self.blu.cols
            self.outputs = [G[self.rows.tolist(), self.cols.tolist()]]
            self.n_mats = 1
            self.n_out = 2  # and the right-hand sides B
            return
        self.E, self.D = np.asarray(E, int), np.asarray(D, int)
        self.F = np.setdiff1d(np.arange(n), self.E)
        self.W = np.setdiff1d(np.arange(n), self.D)
        F, W, Ei, Di = (list(map(int, v)) for v in (self.F, self.W, self.E, self.D))
        Cinv = ca.solve(C, ca.SX.eye(len(E)))
        P3 = ca.mtimes(Cinv, G[Ei, W])
        P1 = ca.mtimes(G[F, Di], Cinv)
        K = G[F, W] - ca.mtimes(G[F, Di], P3)
        self.blu = _BlockLU(K.sparsity())
        kr, kc = self.blu.rows.tolist(), self.blu.cols.tolist()
        self.outputs = [K[kr, kc], P1, Cinv, P3]
        #: how many of ``cond_der``'s outputs are the matrices, and with the
        #: right-hand sides' pieces (:meth:`rhs_outputs`)
        self.n_mats = 4
        self.n_out = 6
        self._P1, self._Cinv, self._kr = P1, Cinv, kr
        # the chord matrix's order: rows F (K's order) then E, columns W (K's) then D
        self.rows = np.r_[self.F[self.blu.rows], self.E]
        self.cols = np.r_[self.W[self.blu.cols], self.D]

    def rhs_outputs(self, B: ca.SX) -> list[ca.SX]:
        """What ``cond_der`` writes of the right-hand sides ``B`` for :meth:`sens`:
        ``B`` itself, or ``(B_F - P1 B_E)`` in ``K``'s row order and ``P2 B_E`` (cheap
        in the compiled code: ``B_E`` is sparse)."""
        if not self.elim:
            return [B]
        BE = B[list(map(int, self.E)), :]
        BF = B[list(map(int, self.F)), :]
        return [(BF - ca.mtimes(self._P1, BE))[self._kr, :], ca.mtimes(self._Cinv, BE)]

    def sens(self, mats: Sequence[np.ndarray]) -> np.ndarray:
        """``-G^{-1} B`` from ``cond_der``'s outputs (``mats`` and :meth:`rhs_outputs`)."""
        if not self.elim:
            return -self.blu.solve(mats[0], mats[1])
        Kp, _, _, P3, Rp, Q = mats
        XW = self.blu.solve(Kp, Rp, permuted=True)
        X = np.empty((Kp.shape[0], self.rows.size, Rp.shape[2]))
        X[:, self.W] = -XW
        X[:, self.D] = P3 @ XW - Q
        return X

    def solve(self, mats: Sequence[np.ndarray], B: np.ndarray) -> np.ndarray:
        """``X`` with ``G X = B`` for ``B`` (N, n, m); ``mats`` are ``cond_der``'s."""
        if not self.elim:
            return self.blu.solve(mats[0], B)
        Kp, P1, P2, P3 = mats
        rE = B[:, self.E]
        XW = self.blu.solve(Kp, B[:, self.F] - P1 @ rE)
        X = np.empty_like(B)
        X[:, self.W] = XW
        X[:, self.D] = P2 @ rE - P3 @ XW
        return X

    def solve_T(self, mats: Sequence[np.ndarray], b: np.ndarray) -> np.ndarray:
        """``x`` with ``G^T x = b`` for ``b`` (N, n)."""
        if not self.elim:
            return self.blu.solve_T(mats[0], b)
        Kp, P1, P2, P3 = mats
        bD = b[:, self.D, None]
        mF = self.blu.solve_T(Kp, b[:, self.W] - (P3.transpose(0, 2, 1) @ bD)[:, :, 0])
        x = np.empty_like(b)
        x[:, self.F] = mF
        x[:, self.E] = (P2.transpose(0, 2, 1) @ bD - P1.transpose(0, 2, 1) @ mF[:, :, None])[
            :, :, 0
        ]
        return x

    def inverse(self, mats: Sequence[np.ndarray]) -> np.ndarray:
        """``G^{-1}`` with its rows in the order ``cols`` and its columns in the order
        ``rows`` (N, n, n): ``x[cols] = inverse @ r[rows]``."""
        if not self.elim:
            return self.blu.inverse(mats[0])
        Kp, P1, P2, P3 = mats
        Ki = self.blu.inverse(Kp)
        P1p, P3p = P1[:, self.blu.rows], P3[:, :, self.blu.cols]
        nw = Ki.shape[1]
        out = np.empty((Kp.shape[0], self.rows.size, self.rows.size))
        KiP1 = Ki @ P1p
        out[:, :nw, :nw] = Ki
        out[:, :nw, nw:] = -KiP1
        out[:, nw:, :nw] = -P3p @ Ki
        out[:, nw:, nw:] = P2 + P3p @ KiP1
        return out


def _lin_solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError as exc:
        raise RuntimeError(f"condensed interval: singular Newton matrix ({exc})") from exc


#: Compiled per-interval pieces by structure (see :meth:`Transcription.structure`).
_PIECES: dict[tuple, tuple[ca.Function, ca.Function, ca.Function, _IntervalLU]] = {}


class CondensedTranscription(Transcription):
    """The condensed NLP of one problem (see the module docstring).

    It is a :class:`~sphere_ocp.ocp.transcription.Transcription` (``layout``,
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
        self.ref = np.asarray(self.reference_values(), float)
        # The pieces mapped over the intervals, with their buffers; one solve at a time
        # uses them. The chord matrix's refresh has its own ``cond_der`` buffers, so
        # the derivatives' stay valid.
        self.kernels = tuple(
            _Buffered(f, N) for f in (self.fstep_1, self.fder_1, self.fder_1, self.fhes_1)
        )
        self.t_build_s = time.perf_counter() - t0
        log.info(
            "condensed transcription N=%d: %d variables, %d constraints, built in %.2f s",
            N, self.c_lbx.size, self.c_lbg.size, self.t_build_s,
        )  # fmt: skip

    # ------------------------------------------------------------------ pieces
    def _pieces(self) -> tuple[ca.Function, ca.Function, ca.Function, _IntervalLU]:
        """``fstep``: (Z, y, ref, p, Ainv_T) -> (Z, err, co, J), :data:`NEWTON_STEPS`
        chord Newton steps ``Z <- Z - Ainv G(Z)`` and, at the last ``Z``, ``max |G|``
        (``err``), the constraint rows and the cost; ``fder``: (Z, y, ref, p) -> (G_Z
        and G_y as the pieces of :class:`_IntervalLU`, dco/d(y,Z), dJ/d(y,Z));
        ``fhes``: (Z, y, ref, p, lam_co, sigma, mu) -> Hessian (y, Z); and the
        :class:`_IntervalLU` of ``G_Z``. ``Ainv`` is its :meth:`_IntervalLU.inverse`
        (rows and columns in its order)."""
        sc = self.scheme
        F = self._interval_function()
        Z = ca.SX.sym("Z", self.nz)
        Y = ca.SX.sym("y", self.ny)
        Rf = ca.SX.sym("ref", 3 * sc.nd)
        P = ca.SX.sym("p", int(self.p_values.size))
        Xk, U = Y[:NX], Y[NX : NX + NU]
        S, h = Y[NX + NU : NX + NU + self.nS], Y[self.ny - 1]
        Pr, Pd, Pm, Pc = (P[o : o + n] for o, n in _P_SLICES)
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
        # The Newton matrix leaves as _IntervalLU's pieces; the chord matrix comes back
        # in its order.
        speeds = [NX * j + i for j in range(sc.ns) for i in range(SPEEDS.start, SPEEDS.stop)]
        lu = _IntervalLU(ca.jacobian(geq, Z), Z, speeds, list(range(NX * sc.ns, self.nz)))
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
            [*map(_T, lu.outputs + lu.rhs_outputs(ca.jacobian(geq, Y))),
             _T(ca.jacobian(co, yz)), ca.gradient(J, yz)],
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


def _T(M: ca.SX) -> ca.SX:
    """The dense transpose of ``M`` (see :class:`_Buffered`)."""
    return ca.densify(M.T)


def make_transcription(problem: OcpProblem, robot: SphereRobot | None = None) -> Transcription:
    """The transcription ``problem.solver.transcription`` names (lifted or condensed)."""
    if problem.solver.transcription == "condensed":
        return CondensedTranscription(problem, robot)
    return Transcription(problem, robot)


class _Buffered:
    """A mapped Function evaluated on numpy arrays in place (CasADi's ``buffer``).

    Inputs are (N, n) arrays, one row an interval; each output comes back as a dense
    (N, rows, cols) array (or (N, rows) for a column); an output named ``*_T`` is the
    dense transpose of a matrix, which comes back as that matrix (N, cols_T, rows_T),
    a view of the output buffer (valid until the next call).
    """

    def __init__(self, f: ca.Function, N: int):
        self.fm = f.map(N)
        self.buf, self.run = self.fm.buffer()
        self.N = N
        self.out: list[np.ndarray] = [np.zeros(self.fm.nnz_out(i)) for i in range(f.n_out())]
        for i, o in enumerate(self.out):
            self.buf.set_res(i, memoryview(o))  # type: ignore[call-arg, arg-type]
        self.shape = [(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        self.pattern = [f.sparsity_out(i).get_triplet() for i in range(f.n_out())]
        self.dense = [f.sparsity_out(i).is_dense() for i in range(f.n_out())]
        self.rowmajor = [f.name_out(i).endswith("_T") for i in range(f.n_out())]
        # A sparse output is scattered into its own dense array, whose other entries
        # stay zero from call to call.
        self.scatter: list[np.ndarray | None] = [
            None if d else np.zeros((N, *(self.shape[i][::-1] if t else self.shape[i])))
            for i, (d, t) in enumerate(zip(self.dense, self.rowmajor, strict=True))
        ]
        # Written once here, so that the pages are mapped at build and not in the solve.
        for a in (*self.out, *(m for m in self.scatter if m is not None)):
            a.fill(0.0)
        self._args: list[np.ndarray] = []

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        self._args = [np.ascontiguousarray(a, dtype=float) for a in args]
        for i, a in enumerate(self._args):
            self.buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        self.run()
        res = []
        for o, (n1, n2), (r, c), t, M in zip(
            self.out, self.shape, self.pattern, self.rowmajor, self.scatter, strict=True
        ):
            v = o.reshape(self.N, -1)
            if M is not None:  # sparse: row-major "_T" transposes, as below
                if t:
                    M[:, np.asarray(c, int), np.asarray(r, int)] = v
                    res.append(M)
                    continue
                M[:, np.asarray(r, int), np.asarray(c, int)] = v
            elif t:  # the dense transpose of the matrix: row-major, as numpy reads it
                res.append(v.reshape(self.N, n2, n1))
                continue
            else:
                M = v.reshape(self.N, n2, n1).transpose(0, 2, 1)
            res.append(M[:, :, 0].copy() if n2 == 1 else M)
        return res


class _Evaluator:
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
        # "sphere_ocp.ocp.condensed._Evaluator").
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


class _Cb(ca.Callback):
    """One NLP function of the condensed form (IPOPT's oracle pieces) as a Callback."""

    def __init__(self, name: str, ev: _Evaluator, kind: str):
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
    ev = _Evaluator(tr, Z0, 0 if duals else GAUSS_NEWTON_HESSIANS)
    t0 = time.perf_counter()
    cbs = [_Cb(f"cond_{k}", ev, k) for k in ("nlp", "grad_f", "jac_g", "hess")]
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


__all__ = ["CondensedTranscription", "make_transcription", "solve_condensed"]
