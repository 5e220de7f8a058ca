"""fatrop on the condensed NLP: the S-curve solved by IPOPT (lifted, condensed) and fatrop.

For the S-curve tracking problem at each N it runs, in one process:

1. IPOPT on the lifted transcription: build, solve, iterations;
2. IPOPT on the condensed transcription (:mod:`sphere_ocp.ocp.condensed`): the same;
3. fatrop (bundled with CasADi, manual structure: per stage 18 states, 3 torques and the
   condensed path rows) on the same condensed NLP, its values and exact first and second
   derivatives from the package's own evaluator (``condensed._Evaluator``) through the
   derivative hooks of CasADi Callbacks: reverse mode for the gradient and the Jacobian,
   the Jacobian of the reverse mode for the Lagrangian Hessian. Besides build, solve,
   iterations, status and the objective's relative difference from IPOPT condensed, the
   solve split into fatrop's own time (the solve minus the callbacks' time), the
   evaluator's (its Newton, derivative and Hessian timers) and the adapter's (the rest
   of the callbacks: the products with the seeds, the conversions to CasADi);
4. with ``--rootfinder``: fatrop on the same NLP written as one MX graph, the intervals
   eliminated by CasADi's ``rootfinder`` ('newton', no jit), mapped over the intervals;
   build, solve, iterations and the objective's relative difference;

and then the ratios of the solve times lifted / fatrop and condensed / fatrop. Every
solve starts from the problem's guess; the IPOPT solves follow a warm-up solve of the same
transcription (code loaded, caches filled). Solvers print nothing.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_fatrop_condensed.py [--Ns 100 400]
[--rootfinder]``.
It prints figures and asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

from sphere_ocp.config import load_problem
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.condensed import _Evaluator, make_transcription
from sphere_ocp.ocp.guess import make_guess
from sphere_ocp.ocp.solver import _status, solve_transcription
from sphere_ocp.ocp.transcription import _P_SLICES, NU, NX
from sphere_ocp.state import Q2, WHEEL_RATES

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ocp import _w0  # noqa: E402  (the same start as bench_ocp's solves)

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "s_curve_tracking.yaml"


# ------------------------------------------------------------------ the condensed NLP's start
def _start(tr, guess) -> tuple[np.ndarray, np.ndarray]:
    """IPOPT condensed's start: the guess packed as bench_ocp packs it, condensed and
    clipped, and its ``Z``."""
    x0, Z0 = tr.condense(_w0(tr, guess))
    return np.clip(x0, tr.c_lbx, tr.c_ubx), Z0


def _check_stage_form(tr) -> None:
    """fatrop's manual structure below takes stage k as (X_k, tau_k) with its rows in
    stage order: fixed horizon, no work slacks, no free initial quaternion."""
    N = tr.layout.N
    rows = np.concatenate([np.r_[tr.gi_cont[k], tr.gi_co[k]] for k in range(N)])
    staged = np.array_equal(rows, np.arange(tr.c_lbg.size))
    if tr.layout.free_time or tr.quat_constraint or tr.nv != NX + NU or not staged:
        raise ValueError("fatrop's stages here: fixed horizon, no work cost, rows stage-wise")


def _fatrop_options(tr) -> dict:
    N = tr.layout.N
    so = tr.problem.solver
    return {
        "structure_detection": "manual",
        "N": N,
        "nx": [NX] * (N + 1),
        "nu": [NU] * N + [0],
        "ng": [tr.nco] * N + [0],
        "equality": [bool(e) for e in tr.c_lbg == tr.c_ubg],
        "print_time": False,
        "record_time": True,
        "fatrop.print_level": 0,
        "fatrop.max_iter": so.max_iter,
        "fatrop.tol": so.tol,
    }


# ------------------------------------------------------------------ the evaluator as Callbacks
def _triplets(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    rows = np.array(sp.row(), int)
    cols = np.repeat(np.arange(sp.size2()), np.diff(np.array(sp.colind(), int)))
    return rows, cols


def _reorder(n_rows: int, n_cols: int, rows, cols) -> tuple[ca.Sparsity, np.ndarray]:
    """The pattern of the entries ``(rows, cols)`` and where each of its nonzeros (CCS
    order) is in the given list."""
    order = np.lexsort((rows, cols))
    sp = ca.Sparsity.triplet(n_rows, n_cols, rows[order].tolist(), cols[order].tolist())
    return sp, order


class _NlpCallback(ca.Callback):
    """(x, p) -> (f, g) of the condensed NLP; its derivatives through the reverse mode
    (:class:`_AdjointCallback`) and that one's Jacobian (:class:`_HessianCallback`).

    ``t_callbacks`` sums the wall time inside every callback of the family."""

    def __init__(self, name: str, ev: _Evaluator):
        ca.Callback.__init__(self)
        tr = ev.tr
        self.ev = ev
        self.n, self.m = tr.c_lbx.size, tr.c_lbg.size
        self.t_callbacks = 0.0
        self._children: list[ca.Callback] = []  # CasADi does not keep Python objects alive
        # fatrop wants the Hessian's full symmetric pattern and J^T: index maps from the
        # evaluator's upper triangle and Jacobian, made once
        r, c = _triplets(tr.hes_sp)
        off = r != c
        k = np.arange(r.size)
        self.hfull_sp, order = _reorder(self.n, self.n, np.r_[r, c[off]], np.r_[c, r[off]])
        self.hfull_idx = np.r_[k, k[off]][order]
        r, c = _triplets(tr.jac_sp)
        self.jT_sp, self.jT_idx = _reorder(self.n, self.m, c, r)
        self.construct(name, {})

    def timed(self, fn, arg):
        t0 = time.perf_counter()
        out = fn(arg)
        self.t_callbacks += time.perf_counter() - t0
        return out

    def keep(self, cb: ca.Callback) -> ca.Callback:
        self._children.append(cb)
        return cb

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 2

    def get_name_in(self, i: int) -> str:
        return ["x", "p"][i]

    def get_name_out(self, i: int) -> str:
        return ["f", "g"][i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity(0, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(self.m, 1)

    def has_jac_sparsity(self, oind: int, iind: int) -> bool:
        return True

    def get_jac_sparsity(self, oind: int, iind: int, symmetric: bool) -> ca.Sparsity:
        rows = 1 if oind == 0 else self.m
        if iind == 1:
            return ca.Sparsity(rows, 0)
        return ca.Sparsity.dense(1, self.n) if oind == 0 else self.ev.tr.jac_sp

    def eval(self, arg):
        def values(arg):
            self.ev.at(np.asarray(arg[0]).ravel())
            return [self.ev.f(), self.ev.g()]

        return self.timed(values, arg)

    def has_forward(self, nfwd: int) -> bool:
        return False

    def has_reverse(self, nadj: int) -> bool:
        return True

    def get_reverse(self, nadj: int, name: str, inames, onames, opts) -> ca.Function:
        return self.keep(_AdjointCallback(name, self, nadj, inames, onames, opts))


class _AdjointCallback(ca.Callback):
    """(x, p, f, g, adj_f, adj_g) -> (adj_x = grad_f adj_f + J^T adj_g, adj_p), nadj
    columns; with one column its Jacobian is the Lagrangian Hessian."""

    def __init__(self, name: str, nlp: _NlpCallback, nadj: int, inames, onames, opts):
        ca.Callback.__init__(self)
        self.nlp, self.nadj = nlp, nadj
        self.inames, self.onames = list(inames), list(onames)
        self.construct(name, dict(opts))

    def get_n_in(self) -> int:
        return 6

    def get_n_out(self) -> int:
        return 2

    def get_name_in(self, i: int) -> str:
        return self.inames[i]

    def get_name_out(self, i: int) -> str:
        return self.onames[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n, m, k = self.nlp.n, self.nlp.m, self.nadj
        return [
            ca.Sparsity.dense(n, 1), ca.Sparsity(0, 1), ca.Sparsity.dense(1, 1),
            ca.Sparsity.dense(m, 1), ca.Sparsity.dense(1, k), ca.Sparsity.dense(m, k),
        ][i]  # fmt: skip

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.nlp.n, self.nadj) if i == 0 else ca.Sparsity(0, self.nadj)

    def has_jac_sparsity(self, oind: int, iind: int) -> bool:
        return True

    def get_jac_sparsity(self, oind: int, iind: int, symmetric: bool) -> ca.Sparsity:
        nlp, k = self.nlp, self.nadj
        n, m = nlp.n, nlp.m
        cols = [n, 0, 1, m, k, m * k][iind]
        if oind == 1:
            return ca.Sparsity(0, cols)
        if k != 1:
            return ca.Sparsity.dense(n * k, cols)
        # d adj_x / d(x, p, f, g, adj_f, adj_g): Hessian, none, none, none, grad_f, J^T
        return [
            nlp.hfull_sp, ca.Sparsity(n, 0), ca.Sparsity(n, 1), ca.Sparsity(n, m),
            ca.Sparsity.dense(n, 1), nlp.jT_sp,
        ][iind]  # fmt: skip

    def eval(self, arg):
        def adjoint(arg):
            nlp, ev = self.nlp, self.nlp.ev
            ev.at(np.asarray(arg[0]).ravel())
            adj_f = np.asarray(arg[4]).reshape(1, -1)
            adj_g = np.asarray(arg[5]).reshape(nlp.m, -1)
            adj_x = np.outer(ev.grad_f(), adj_f)
            if np.any(adj_g):  # the gradient alone needs no Jacobian
                jT = ca.DM(nlp.jT_sp, ev.jac_g_values()[nlp.jT_idx])
                adj_x += np.asarray(ca.mtimes(jT, ca.DM(adj_g)))
            return [adj_x, ca.DM(0, self.nadj)]

        return self.nlp.timed(adjoint, arg)

    def has_forward(self, nfwd: int) -> bool:
        return False

    def has_reverse(self, nadj: int) -> bool:
        return False

    def has_jacobian(self) -> bool:
        return self.nadj == 1

    def get_jacobian(self, name: str, inames, onames, opts) -> ca.Function:
        return self.nlp.keep(_HessianCallback(name, self, inames, onames, opts))


class _HessianCallback(ca.Callback):
    """(x, p, f, g, adj_f, adj_g, adj_x, adj_p) -> the 12 blocks d(adj_x, adj_p) / d(x, p,
    f, g, adj_f, adj_g): the Lagrangian Hessian (weights adj_f, adj_g), grad_f and J^T."""

    def __init__(self, name: str, adj: _AdjointCallback, inames, onames, opts):
        ca.Callback.__init__(self)
        self.adj = adj
        self.inames, self.onames = list(inames), list(onames)
        self.construct(name, dict(opts))

    def get_n_in(self) -> int:
        return 8

    def get_n_out(self) -> int:
        return 12

    def get_name_in(self, i: int) -> str:
        return self.inames[i]

    def get_name_out(self, i: int) -> str:
        return self.onames[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        if i == 7:
            return ca.Sparsity(0, 1)
        return self.adj.get_sparsity_in(i) if i < 6 else ca.Sparsity.dense(self.adj.nlp.n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.adj.get_jac_sparsity(i // 6, i % 6, False)

    def eval(self, arg):
        def hessian(arg):
            nlp = self.adj.nlp
            ev, n, m = nlp.ev, nlp.n, nlp.m
            ev.at(np.asarray(arg[0]).ravel())
            hv = ev.hess_values(float(arg[4]), np.asarray(arg[5]).ravel())
            jv = ev.jac_g_values()
            d_adj_x = [
                ca.DM(nlp.hfull_sp, hv[nlp.hfull_idx]), ca.DM(n, 0), ca.DM(n, 1), ca.DM(n, m),
                ca.DM(ev.grad_f()), ca.DM(nlp.jT_sp, jv[nlp.jT_idx]),
            ]  # fmt: skip
            d_adj_p = [ca.DM(0, c) for c in (n, 0, 1, m, 1, m)]
            return d_adj_x + d_adj_p

        return self.adj.nlp.timed(hessian, arg)


# ------------------------------------------------------------------ the solves
def ipopt(base, robot, guess, transcription: str) -> dict:
    """IPOPT on one transcription: a warm-up solve, then the measured one."""
    pb = base.replace(solver=dataclasses.replace(base.solver, transcription=transcription))
    tr = make_transcription(pb, robot)
    solve_transcription(tr, guess, verbose=False, certificate=False)  # warm-up
    res = solve_transcription(tr, guess, verbose=False, certificate=False)
    return {
        "tr": tr, "build": res.t_build_s, "solve": res.t_solve_s, "iters": res.iterations,
        "status": res.status, "obj": res.objective,
    }  # fmt: skip


def fatrop_callbacks(tr, guess) -> dict:
    """fatrop on the condensed NLP of ``tr`` through the evaluator's Callbacks."""
    _check_stage_form(tr)
    x0, Z0 = _start(tr, guess)
    t0 = time.perf_counter()
    ev = _Evaluator(tr, Z0)
    nlp = _NlpCallback("cond_nlp", ev)
    solver = ca.nlpsol("fatrop_condensed", "fatrop", nlp, _fatrop_options(tr))
    build = tr.t_build_s + time.perf_counter() - t0  # as IPOPT's: with the transcription's
    nlp.t_callbacks = 0.0  # the solve's alone (should building the solver evaluate)
    t_ev0 = ev.t_newton + ev.t_derivs + ev.t_hess
    sol = solver(x0=x0, lbx=tr.c_lbx, ubx=tr.c_ubx, lbg=tr.c_lbg, ubg=tr.c_ubg)
    st = solver.stats()
    total = float(st["t_wall_total"])
    t_ev = ev.t_newton + ev.t_derivs + ev.t_hess - t_ev0
    return {
        "build": build, "solve": total, "iters": st.get("iter_count", -1),
        "status": _status(st), "obj": float(sol["f"]), "own": total - nlp.t_callbacks,
        "evaluator": t_ev, "adapter": nlp.t_callbacks - t_ev,
    }  # fmt: skip


def _rootfinder_nlp(tr, x0: np.ndarray, Z0: np.ndarray) -> dict:
    """The condensed NLP as one MX graph in stage order, ``Z_k`` of every interval from
    a rootfinder on its equality rows (started at the guess's ``Z``)."""
    sc, N = tr.scheme, tr.layout.N
    F = tr._interval_function()
    Z = ca.SX.sym("Z", tr.nz)
    y = ca.SX.sym("y", tr.ny)
    ref = ca.SX.sym("ref", 3 * sc.nd)
    p = ca.SX.sym("p", int(tr.p_values.size))
    Pr, Pd, Pm, Pc = (p[o : o + n] for o, n in _P_SLICES)
    Xs, DV = Z[: NX * sc.ns], Z[NX * sc.ns :]
    S, h = y[NX + NU : NX + NU + tr.nS], y[tr.ny - 1]
    geq, gin, J = F(y[:NX], y[NX : NX + NU], Xs, DV, S, h, ref, Pr, Pd, Pm, Pc)
    rows = [gin]
    for j in range(sc.ns - 1):  # the interior state bounds as rows, as the package has them
        Xj = Xs[NX * j : NX * (j + 1)]
        rows.append(Xj[Q2])
        if tr.speed_rows:
            rows.append(Xj[WHEEL_RATES])
    par = ca.vertcat(y, ref, p)
    G = ca.Function("G", [Z, par], [geq])
    rows_cost = ca.Function("rows_cost", [Z, par], [ca.vertcat(*rows), J])
    rf = ca.rootfinder("interval", "newton", G, {"abstol": 1e-12, "max_iter": 50})

    _, _, Y0 = tr.split(x0)
    nv = tr.nv
    x = ca.MX.sym("x", N * nv + NX)
    X = [x[k * nv : k * nv + NX] for k in range(N)] + [x[N * nv :]]
    U = [x[k * nv + NX : (k + 1) * nv] for k in range(N)]
    # fixed horizon: the steps h_k are constants of the mesh
    p_values = ca.DM(tr.p_values)
    pars = ca.horzcat(
        *[ca.vertcat(X[k], U[k], Y0[k, -1], tr.ref[:, k], p_values) for k in range(N)]
    )
    Zs = rf.map(N)(ca.DM(Z0.T), pars)
    co, Js = rows_cost.map(N)(Zs, pars)
    g = []
    for k in range(N):
        g += [X[k + 1] - Zs[NX * (sc.ns - 1) : NX * sc.ns, k], co[:, k]]
    return {"x": x, "f": ca.sum2(Js), "g": ca.vertcat(*g)}


def fatrop_rootfinder(tr, guess) -> dict:
    """fatrop on the condensed NLP of ``tr`` with the intervals eliminated by rootfinders."""
    _check_stage_form(tr)
    x0, Z0 = _start(tr, guess)
    t0 = time.perf_counter()
    nlp = _rootfinder_nlp(tr, x0, Z0)
    solver = ca.nlpsol("fatrop_rootfinder", "fatrop", nlp, _fatrop_options(tr))
    build = tr.t_build_s + time.perf_counter() - t0
    sol = solver(x0=x0, lbx=tr.c_lbx, ubx=tr.c_ubx, lbg=tr.c_lbg, ubg=tr.c_ubg)
    st = solver.stats()
    return {
        "build": build, "solve": float(st["t_wall_total"]), "iters": st.get("iter_count", -1),
        "status": _status(st), "obj": float(sol["f"]),
    }  # fmt: skip


def _row(label: str, d: dict) -> str:
    return (f"  {label:<18} build {d['build']:6.2f} s   solve {d['solve']:6.3f} s   "
            f"{d['iters']:3d} it   {d['status']}")  # fmt: skip


def run(base, robot, guess, N: int, rootfinder: bool) -> dict:
    pb = base.with_discretisation(N=N)
    print(f"\nN = {N}: {pb.name}", flush=True)
    lifted = ipopt(pb, robot, guess, "lifted")
    print(_row("IPOPT lifted", lifted), flush=True)
    cond = ipopt(pb, robot, guess, "condensed")
    print(_row("IPOPT condensed", cond), flush=True)
    fat = fatrop_callbacks(cond["tr"], guess)
    print(_row("fatrop callbacks", fat) + f"   objective rel. diff "
          f"{abs(fat['obj'] / cond['obj'] - 1):.1e}", flush=True)  # fmt: skip
    print(f"  {'':<18} split: fatrop's own {fat['own']:.3f} s, evaluator "
          f"{fat['evaluator']:.3f} s, adapter {fat['adapter']:.3f} s", flush=True)  # fmt: skip
    if rootfinder:
        rf = fatrop_rootfinder(cond["tr"], guess)
        print(_row("fatrop rootfinder", rf) + f"   objective rel. diff "
              f"{abs(rf['obj'] / cond['obj'] - 1):.1e}", flush=True)  # fmt: skip
    print(f"  ratio of the solves: lifted/fatrop {lifted['solve'] / fat['solve']:.2f}, "
          f"condensed/fatrop {cond['solve'] / fat['solve']:.2f}", flush=True)  # fmt: skip
    return {"N": N, "lifted": lifted, "condensed": cond, "fatrop": fat}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--Ns",
        type=int,
        nargs="+",
        default=[100, 400],
        help="meshes of the S-curve (default 100 400)",
    )
    ap.add_argument(
        "--rootfinder",
        action="store_true",
        help="also fatrop with the intervals eliminated by CasADi's rootfinder (slow)",
    )
    args = ap.parse_args()
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
          f"{os.cpu_count()} cores")  # fmt: skip
    base = load_problem(PROBLEM)
    robot = SphereRobot(base.robot)
    guess = make_guess(robot, base)
    rows = [run(base, robot, guess, N, args.rootfinder) for N in args.Ns]

    print("\n   N | solve: IPOPT lifted  IPOPT condensed  fatrop | lifted/fatrop  condensed/fatrop")
    for r in rows:
        a, b, c = r["lifted"]["solve"], r["condensed"]["solve"], r["fatrop"]["solve"]
        print(f"{r['N']:4d} | {a:19.3f} {b:16.3f} {c:7.3f} | {a / c:13.2f} {b / c:17.2f}")


if __name__ == "__main__":
    main()
