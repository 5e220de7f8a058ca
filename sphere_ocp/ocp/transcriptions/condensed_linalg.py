"""The linear algebra of the condensed transcription's intervals, batched over them.

:class:`IntervalLU` solves each interval's Newton matrix ``G_Z`` block by block in its
block-triangular order (the speeds' accelerations eliminated first where they enter
linearly); :class:`Buffered` evaluates a mapped CasADi Function on numpy arrays in
place. Both serve :mod:`sphere_ocp.ocp.transcriptions.condensed` and
:mod:`sphere_ocp.ocp.transcriptions.condensed_eval`.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np


class BlockLU:
    """Batched solves with a square matrix by its block-triangular structure.

    With its rows in the order ``rows`` and its columns in the order ``cols`` (the
    Dulmage-Mendelsohn permutation, CasADi's ``Sparsity.btf``) the matrix is block
    lower triangular. The diagonal blocks are grouped by level: a block's level is one
    more than the highest level of the blocks it couples to, so the blocks of one level
    do not couple to each other and are solved together, the 1 x 1 ones by one
    division, the others densely with partial pivoting. Within a level the blocks keep
    their order, so the permuted matrix stays block lower triangular. That is the same
    solution as a dense solve. For the S-curve's interval (after
    :class:`IntervalLU`'s elimination, 54 x 54): one 27 x 27 block on level 1, and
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
                Xp[:, c:d] = lin_solve(Ap[:, c:d, c:d], rhs[:, c - a : d - a])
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
                xp[:, e:f] = lin_solve(Ap[:, e:f, e:f].transpose(0, 2, 1), rhs[:, e - a : f - a])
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
                Xp[:, c:d, :b] = lin_solve(Ap[:, c:d, c:d], rhs[:, c - a : d - a])
        return Xp


class IntervalLU:
    """Solves with the interval's Newton matrix ``G = G_Z``: the speeds' accelerations
    eliminated first where they enter linearly, then :class:`BlockLU`.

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
    nothing is eliminated and ``G`` itself goes to :class:`BlockLU`.
    """

    def __init__(self, G: ca.SX, Z: ca.SX, E: Sequence[int], D: Sequence[int]):
        n = G.size1()
        C = G[list(E), list(D)]
        self.elim = (
            len(E) == len(D) > 0 and not ca.depends_on(C, Z) and not C.sparsity().is_singular()
        )
        if not self.elim:
            self.blu = BlockLU(G.sparsity())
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
        self.blu = BlockLU(K.sparsity())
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


def lin_solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError as exc:
        raise RuntimeError(f"condensed interval: singular Newton matrix ({exc})") from exc


def dense_T(M: ca.SX) -> ca.SX:
    """The dense transpose of ``M`` (see :class:`Buffered`)."""
    return ca.densify(M.T)


class Buffered:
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
