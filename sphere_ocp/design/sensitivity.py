"""Parametric sensitivities of a scenario's plan: how its optimal objective and the
motor's requirements move with the robot's numbers, from the NLP's own derivatives.

The scenario's lifted NLP (:class:`~sphere_ocp.design.transcription.DesignTranscription`)
is solved with ``theta`` (:data:`~sphere_ocp.design.transcription.PARAMETERS`: the
geometry, the gear ratio, the masses and inertias) as its parameter. CasADi's nlpsol
derivatives give ``dJ*/dtheta`` and ``dx*/dtheta`` at the optimum (the implicit function
theorem on its KKT conditions, with the active set it found); each requirement
``R(x, theta)`` then moves by ``dR/dx dx*/dtheta + dR/dtheta``.

Requirements, per wheel j: the peak torque ``max_k |tau_kj|``, the RMS shaft torque
``sqrt(mean_t tau_j^2) / (G eta)``, the peak wheel speed ``max |w_j|`` at the mesh and
dynamics points; and the energy, positive work plus copper loss, over the wheels.
A maximum that another interval (or point) reaches within :data:`KINK_RTOL` is a kink:
the derivative given is the active one's, and the entry says so.

The active set is read from the multipliers (above :data:`ACTIVE_LAMBDA`). The
derivatives hold while it does: :attr:`Sensitivity.radius` gives, per parameter, the
change at which (to first order) an inactive constraint reaches its bound or an active
one's multiplier reaches zero. Over a larger change the plan's structure changes, and a
difference across it is a secant of pieces, not this derivative.

Where the active rows are dependent (a rank-deficient active set: several constraints
pin the same variables, as the positive-work slacks of a coasting wheel do), the
multipliers are not unique. The objective's directional derivatives are then the
Lagrangian's derivative maximised (forward) and minimised (backward) over the multiplier
set (Gauvin and Dubeau's theorem, under Mangasarian-Fromovitz): two small LPs per
parameter (HiGHS), :attr:`Sensitivity.one_sided`. Where they differ the objective has a
kink in that parameter, and the entry says so.

nlpsol's own derivatives (``solver.factory(..., ["jac:x:p"])``) failed to evaluate on
these NLPs; the same KKT system is solved here, by a sparse QR, and where the active
rows are dependent by the SVD of those rows (the primal step is then unique, and the
dependent rows' inconsistency, the solve's tolerance, is left out).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.solver import NEARBY_WARM_START_OPTIONS, ipopt_options
from sphere_ocp.state import WHEEL_RATES, WHEELS

from .transcription import (
    PARAMETERS,
    DesignTranscription,
    current_rows,
    design_parameters,
    mesh_states,
    open_torque_bounds,
    positive_work,
    steps,
    theta_of,
    torques,
)

log = logging.getLogger(__name__)

#: Iterative refinement steps on a singular KKT system at most.
REFINE_STEPS = 50
#: The regularisation of a singular KKT system, as a share of its largest entry.
REG_SHARE = 1e-10
#: A KKT system solved to a larger relative residual gives approximate derivatives.
KKT_RESIDUAL_OK = 1e-8
#: IPOPT's ``tol`` of the solves the derivatives are taken at (or the scenario's own, if
#: tighter): dependent active rows are inconsistent by about the solve's tolerance, and
#: the derivatives are those of the optimum only as far as the solve has found it.
SENSITIVITY_TOL = 1e-12
#: A singular KKT system is solved a second time at this regularisation: the two
#: answers' difference is how well it determines each derivative.
SECOND_REG_SHARE = 1e-12
#: A singular KKT system whose active rows and variables both number at most this is
#: solved exactly, by a dense SVD of its active rows (:func:`_least_squares_step`); a
#: larger one regularised (:func:`_regularised_solve`).
DENSE_KKT_LIMIT = 10_000
#: The active rows' singular values below this share of the largest are zero: rows
#: dependent to rounding. Above it, however small, a row combination pins a direction.
RANK_RTOL = 1e-11


def _least_squares_step(
    H: ca.DM, Jg_act: ca.DM, Jgp_act: np.ndarray, Hxp: np.ndarray, fixed: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """``[H A'; A 0] [dx; dmu] = -[Hxp; Ap]`` where ``A`` (the active rows ``Jg_act``
    and the unit rows of the ``fixed`` variables) has dependent rows.

    The fixed variables do not move. The active rows on the others, ``A_f``, are split
    by their SVD: the row combinations with a singular value above :data:`RANK_RTOL`
    determine ``dx`` on their range in the least-squares sense (the dependent
    combinations, left out, are those whose right-hand side is inconsistent only by
    the solve's tolerance); the null space's part comes from the reduced Hessian
    ``Z' H Z``. The multipliers are the smallest that keep stationarity. A
    regularisation instead would bend a direction that a small singular value pins
    (docs/benchmarks.md, "Structure design").

    Returns ``dx`` (nx, npar), ``dmu`` (rows then fixed variables, npar), the rank
    and the null space's dimension.
    """
    nx = H.size1()
    free = np.setdiff1d(np.arange(nx), fixed)
    A = np.array(ca.densify(Jg_act[:, free.tolist()]))
    b = -np.asarray(Jgp_act)
    U, s, Vt = np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1])
    rank = int(np.sum(s > RANK_RTOL * s[0])) if s.size else 0
    Ur, sr, Vr, Z = U[:, :rank], s[:rank, None], Vt[:rank].T, Vt[rank:].T
    Hff = ca.DM(H)[free.tolist(), free.tolist()]
    dxf = Vr @ ((Ur.T @ b) / sr)
    if Z.shape[1]:
        HZ = np.array(ca.mtimes(Hff, ca.DM(Z)))
        reduced = Z.T @ HZ
        if np.linalg.eigvalsh(0.5 * (reduced + reduced.T))[0] <= 0:
            log.warning("the reduced Hessian is not positive definite: not a strict minimum")
        grad = np.asarray(Hxp)[free] + np.array(ca.mtimes(Hff, ca.DM(dxf)))
        # least squares: a singular reduced Hessian gives the smallest such step
        dxf = dxf - Z @ np.linalg.lstsq(reduced, Z.T @ grad, rcond=None)[0]
    dx = np.zeros((nx, b.shape[1]))
    dx[free] = dxf
    stat = np.asarray(Hxp) + np.array(ca.mtimes(ca.DM(H), ca.DM(dx)))  # + A' dmu = 0
    dmu_rows = Ur @ ((Vr.T @ -stat[free]) / sr)
    dmu_fixed = -(stat[fixed] + np.array(ca.mtimes(Jg_act[:, fixed.tolist()].T, ca.DM(dmu_rows))))
    log.info("the KKT system is singular: the active rows have rank %d of %d on %d free "
             "variables; solved by their SVD", rank, A.shape[0], free.size)  # fmt: skip
    return dx, np.vstack([dmu_rows, dmu_fixed]), rank, Z.shape[1]


def _regularised_solve(K: ca.DM, rhs: ca.DM, nx: int, share: float) -> ca.DM:
    """A singular ``K \\ rhs``: regularised as IPOPT does (+d on the primal block, -d on
    the dual one, d = ``share`` of K's largest entry) and refined against K itself."""
    n = K.size1()
    scale = max(float(ca.norm_inf(rhs)), 1e-300)
    d = share * max(float(ca.norm_inf(K)), 1.0)
    Kr = K + ca.DM(ca.Sparsity.diag(n), np.r_[np.full(nx, d), np.full(n - nx, -d)])
    ls = ca.Linsol("kkt", "qr", Kr.sparsity())
    ls.sfact(Kr)
    ls.nfact(Kr)
    out = ls.solve(Kr, rhs)
    for _ in range(REFINE_STEPS):
        r = rhs - ca.mtimes(K, out)
        if float(ca.norm_inf(r)) <= 1e-12 * scale:
            break
        out = out + ls.solve(Kr, r)
    log.info("the KKT system is singular: solved regularised by %.1e and refined", d)
    return out


def _solve_checked(
    K: ca.DM, rhs: ca.DM, nx_primal: int | None = None, second: bool = False,
    exact: Callable[[], np.ndarray] | None = None,
) -> tuple[ca.DM, float, bool, ca.DM | None]:  # fmt: skip
    """``K \\ rhs`` by a sparse QR (CasADi's ``qr``), which measured right on these
    systems where MUMPS through CasADi and an LU without pivoting did not; returns the
    answer, its residual relative to the right-hand side (logged above
    :data:`KKT_RESIDUAL_OK`), whether ``K`` was singular and, if it was and ``second``
    is set, a second answer regularised by :data:`SECOND_REG_SHARE` (else None).

    A singular ``K`` is solved by ``exact()`` if given (:func:`_least_squares_step`),
    else regularised (:func:`_regularised_solve`)."""
    scale = max(float(ca.norm_inf(rhs)), 1e-300)
    other = None
    try:
        out = ca.solve(K, rhs, "qr")
        singular = False
    except RuntimeError:
        # A rank-deficient active set (dependent active rows): the primal step is unique
        # where the system is consistent, the multipliers are not.
        singular = True
        if exact is not None:
            out = ca.DM(exact())
        else:
            nx = nx_primal if nx_primal is not None else K.size1()
            out = _regularised_solve(K, rhs, nx, REG_SHARE)
            if second:
                other = _regularised_solve(K, rhs, nx, SECOND_REG_SHARE)
    res = float(ca.norm_inf(ca.mtimes(K, out) - rhs)) / scale
    if res > KKT_RESIDUAL_OK:
        log.warning("the KKT system is solved to a relative residual of %.2g only", res)
    return out, res, singular, other


#: One-sided derivatives of the objective that differ by more than this share of their
#: size (or of :data:`SPREAD_ATOL`) are a kink.
SPREAD_RTOL = 1e-6
SPREAD_ATOL = 1e-9
#: The LPs' primal feasibility tolerance (HiGHS), on the stationarity rows.
LP_TOL = 1e-10


def one_sided_differ(backward: Any, forward: Any) -> Any:
    """Whether one-sided derivatives differ (a kink), by :data:`SPREAD_RTOL`."""
    size = np.maximum(np.abs(forward), np.abs(backward))
    return np.abs(np.asarray(forward) - backward) > SPREAD_RTOL * size + SPREAD_ATOL


def multiplier_range(
    At: ca.DM, mu: np.ndarray, sign: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(min, max)`` of ``c[:, j] . (mu + dmu)`` over the multiplier set, per column j:
    ``At dmu = 0`` (stationarity kept), ``mu + dmu`` of each inequality on its side
    (``sign`` +1: at an upper bound, >= 0; -1: at a lower bound, <= 0; 0: an equality,
    free). The set is bounded under Mangasarian-Fromovitz; a box of 1e3 times the
    largest multiplier keeps the LPs bounded regardless, and an answer on it is logged.

    An LP that HiGHS does not solve at :data:`LP_TOL` is solved again at ten and a
    hundred times it; None (logged) if it still fails.
    """
    n = mu.size
    box = 1e3 * max(1.0, float(np.max(np.abs(mu), initial=0.0)))
    lo = np.where(sign > 0, -mu, -box)
    hi = np.where(sign < 0, -mu, box)
    zero = np.zeros(At.size1())
    lps: dict[float, ca.Function] = {}

    def solve(cost: np.ndarray) -> np.ndarray | None:
        for tol in (LP_TOL, 10 * LP_TOL, 100 * LP_TOL):
            if tol not in lps:
                opts: dict[str, Any] = {"error_on_fail": False,
                        "highs": {"output_flag": False, "log_to_console": False,
                                  "primal_feasibility_tolerance": tol,
                                  "dual_feasibility_tolerance": tol}}  # fmt: skip
                lps[tol] = ca.conic("multipliers", "highs",
                                    {"a": At.sparsity(), "h": ca.Sparsity(n, n)}, opts)  # fmt: skip
            sol = lps[tol](g=cost, a=At, lba=zero, uba=zero, lbx=lo, ubx=hi)
            if lps[tol].stats().get("success"):
                return np.array(sol["x"]).ravel()
        return None

    out = np.zeros((2, c.shape[1]))
    for j in range(c.shape[1]):
        base = float(c[:, j] @ mu)
        for k, direction in enumerate((1.0, -1.0)):
            d = solve(direction * c[:, j])
            if d is None:
                log.warning("the multiplier LPs failed: no one-sided derivatives")
                return None
            if np.any(np.isclose(np.abs(d), box)):
                log.warning("the multiplier set reaches the LP's box: the range is a bound")
            out[k, j] = base + float(c[:, j] @ d)
    return out[0], out[1]


#: An inequality row or a bound whose multiplier exceeds this is active.
ACTIVE_LAMBDA = 1e-7
#: A maximum that a second entry reaches within this share of it is reported as a kink.
KINK_RTOL = 1e-6


@dataclass
class Sensitivity:
    """The sensitivities of one scenario's plan at ``theta``.

    Attributes
    ----------
    theta : dict
        The parameters' values (:data:`PARAMETERS`; ``ratio`` only with a motor).
    values : dict
        Each requirement's value (name -> float).
    gradients : dict
        Each requirement's derivative, by parameter (name -> {parameter: float}).
    kinks : dict
        For each maximum, whether another entry reaches it (name -> bool).
    success : bool
        The scenario's solve converged.
    kkt_residual : float
        The KKT system's residual, relative to its right-hand side. A rank-deficient
        active set is solved by the SVD of its active rows (least squares: the residual
        is the dependent rows' inconsistency) or, beyond :data:`DENSE_KKT_LIMIT`,
        regularised and refined; a residual above :data:`KKT_RESIDUAL_OK` says the
        derivatives are approximate.
    radius : dict
        Per parameter, the change (its units) at which the active set changes, to first
        order (None: no change ahead). The derivatives hold within it.
    one_sided : dict
        Where the multipliers are not unique: the objective's backward and forward
        derivatives, per parameter (``{"objective": {parameter: [backward, forward]}}``);
        ``kinks["objective"]`` says whether any pair differs. Empty otherwise.
    spread : dict
        Where the KKT system is singular and solved regularised (beyond
        :data:`DENSE_KKT_LIMIT`): per requirement and parameter, how much its derivative
        moves between two regularisations of the system (:data:`REG_SHARE`,
        :data:`SECOND_REG_SHARE`), how well the system determines it. Empty otherwise
        (the objective's derivative needs no solve).
    """

    theta: dict[str, float]
    values: dict[str, float]
    gradients: dict[str, dict[str, float]]
    kinks: dict[str, bool]
    success: bool
    status: str
    kkt_residual: float = 0.0
    radius: dict[str, float | None] = dataclasses.field(default_factory=dict)
    one_sided: dict[str, dict[str, list[float]]] = dataclasses.field(default_factory=dict)
    spread: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dataclasses.asdict(self)


def _reach(room_up: np.ndarray, room_down: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """Per column of ``rate`` (the rows' derivatives in one parameter), the smallest
    change of the parameter, either way, that closes a row's room to a bound (a row
    rising towards its upper bound falls towards its lower one the other way)."""
    room = np.minimum(room_up, room_down)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = room / np.abs(rate)
    return np.min(np.where(np.isnan(t), np.inf, t), axis=0, initial=np.inf)


def kkt_derivatives(
    parts: Any, x: np.ndarray, g: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray,
    g_bounds: tuple[np.ndarray, np.ndarray], x_bounds: tuple[np.ndarray, np.ndarray],
) -> dict[str, Any]:  # fmt: skip
    """The derivatives at a solution ``(x, lam_g, lam_x)`` of ``min f(x, theta)``,
    ``lbg <= g(x, theta) <= ubg``, ``lbx <= x <= ubx`` (CasADi's sign conventions), from
    its KKT conditions with the active set it found: equalities; inequality rows and
    bounds with a multiplier above :data:`ACTIVE_LAMBDA` (an active bound holds its
    variable).

    ``parts`` is ``(H, H_xtheta, g_x, g_theta, L_theta)`` of the Lagrangian
    ``L = f + lam_g' g``. ``dJ*/dtheta = L_theta`` (the envelope theorem);
    ``[dx; dmu]`` solves ``[H A'; A 0] [dx; dmu] = -[H_xtheta; A_theta]``.

    Returns ``dfdp`` (npar,), ``dxdp`` (nx, npar), ``residual``, ``radius`` (npar,:
    the parameter's change at which the active set changes, inf if none ahead) and, if
    the system is singular, ``one_sided`` (2, npar: the objective's backward and forward
    derivatives over the multiplier set), else None; and, if it is singular and larger
    than :data:`DENSE_KKT_LIMIT` (solved regularised), ``dxdp_spread`` (nx, npar: a
    second solve at :data:`SECOND_REG_SHARE` less the first), else None. A singular
    system within the limit is solved exactly (:func:`_least_squares_step`).
    """
    H, Hxp, Jg, Jgp, dLdp = parts
    lbg, ubg = g_bounds
    lbx, ubx = x_bounds
    eq = lbg == ubg
    act = np.flatnonzero(eq | (np.abs(lam_g) > ACTIVE_LAMBDA))
    fixed = np.flatnonzero((np.abs(lam_x) > ACTIVE_LAMBDA) | (lbx == ubx))
    nx, npar = x.size, Jgp.size2()
    E = ca.DM(ca.Sparsity.triplet(fixed.size, nx, list(range(fixed.size)), fixed.tolist()), 1.0)
    Jg_act = ca.DM(Jg)[act.tolist(), :]
    A = ca.vertcat(Jg_act, E)
    Jgp_act = ca.densify(ca.DM(Jgp)[act.tolist(), :])
    Ap = ca.vertcat(Jgp_act, ca.DM(fixed.size, npar))
    na = A.size1()
    K = ca.blockcat([[ca.DM(H), A.T], [A, ca.DM(na, na)]])
    rhs = -ca.vertcat(ca.densify(ca.DM(Hxp)), ca.densify(Ap))

    def exact() -> np.ndarray:
        Hxp_d = np.array(ca.densify(ca.DM(Hxp)))
        dxs, dmus, _, _ = _least_squares_step(H, Jg_act, np.array(Jgp_act), Hxp_d, fixed)
        return np.vstack([dxs, dmus])

    dense = max(na, nx) <= DENSE_KKT_LIMIT
    sol_k, residual, singular, other = _solve_checked(K, rhs, nx, second=not dense,
                                                      exact=exact if dense else None)  # fmt: skip
    step = np.array(sol_k)
    spread = None if other is None else np.array(other)[:nx, :] - step[:nx, :]
    dxdp, dmu = step[:nx, :], step[nx:, :]
    mu = np.r_[lam_g[act], lam_x[fixed]]
    ineq = np.r_[~eq[act], lbx[fixed] != ubx[fixed]]
    # The active set's reach: inactive rows and bounds to their bounds, active
    # inequalities' multipliers to zero (with dependent rows, dmu is one of many).
    dg = np.array(ca.mtimes(ca.DM(Jg), ca.DM(dxdp)) + Jgp)
    free_g = np.setdiff1d(np.arange(g.size), act)
    free_x = np.setdiff1d(np.arange(nx), fixed)
    reach = [
        _reach(ubg[free_g] - g[free_g], g[free_g] - lbg[free_g], dg[free_g]),
        _reach(ubx[free_x] - x[free_x], x[free_x] - lbx[free_x], dxdp[free_x]),
        _reach(np.abs(mu[ineq]), np.abs(mu[ineq]), dmu[ineq]),
    ]
    radius = np.min(np.vstack(reach), axis=0)
    dfdp = np.array(dLdp).ravel()
    one_sided = None
    if singular:
        sign = np.where(ineq, np.sign(mu), 0.0)
        c = np.vstack([np.array(Jgp_act), np.zeros((fixed.size, npar))])
        base = dfdp - c.T @ mu  # the multiplier-free part
        rng = multiplier_range(ca.sparsify(A.T), mu, sign, c)
        if rng is not None:
            one_sided = np.vstack([base + rng[0], base + rng[1]])
    return {"dfdp": dfdp, "dxdp": dxdp, "residual": residual, "radius": radius,
            "one_sided": one_sided, "dxdp_spread": spread}  # fmt: skip


class ScenarioSensitivity:
    """A scenario's NLP with ``theta`` as its parameter (built once; :meth:`solve` and
    :meth:`sensitivity` at any ``theta``).

    Parameters
    ----------
    problem : OcpProblem
        The scenario, its robot and motor the nominal ones. Its solves here run to
        IPOPT's ``tol`` :data:`SENSITIVITY_TOL` (its own, if tighter).
    start : OcpResult, optional
        A plan of the same scenario to start from (any transcription or mesh: it is
        interpolated); default, the scenario planned from the defaults on its mesh.
    """

    def __init__(self, problem: OcpProblem, start: OcpResult | None = None):
        tol = min(problem.solver.tol, SENSITIVITY_TOL)
        so = dataclasses.replace(problem.solver, transcription="lifted", tol=tol)
        pb = problem.replace(solver=so)
        self.problem = pb
        tr = DesignTranscription(pb)
        self.tr = tr
        geared = None if pb.motor is None else pb.motor.geared
        self.geared = geared
        self.names = tuple(n for n in PARAMETERS if n != "ratio" or geared is not None)
        self.theta0 = {k: v for k, v in theta_of(tr.robot.p_robot, geared).items()
                       if k in self.names}  # fmt: skip
        th = ca.MX.sym("theta", len(self.names))
        theta = dict(zip(self.names, ca.vertsplit(th), strict=True))
        rd = pb.motor is not None and pb.motor.rotor_dynamics
        p, limit = design_parameters(tr, theta, geared, rd)
        nlp = tr.symbolic_nlp()
        F = ca.Function("scenario", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
        w = ca.MX.sym("w", tr.layout.nw)
        f, g = F(w, p)
        lbg, ubg = [tr.lbg], [tr.ubg]
        if limit is not None:
            cr = current_rows(tr, w, limit)
            g = ca.vertcat(g, cr)
            lbg.append(-np.ones(cr.size1()))
            ubg.append(np.ones(cr.size1()))
            open_torque_bounds(tr)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.nlp = {"x": w, "p": th, "f": f, "g": g}
        opts = ipopt_options(pb, verbose=False)
        opts.pop("ipopt.mumps_pivot_order", None)
        self._options = opts
        self.solver = ca.nlpsol("scenario", "ipopt", self.nlp, opts)
        self._near_solver: Any = None
        R, self.req_names, self.req_kinds = self._requirements(w, theta)
        self.R = ca.Function("R", [w, th], [R])
        self.g = ca.Function("g", [w, th], [g])
        self.dR = ca.Function("dR", [w, th], [ca.jacobian(R, w), ca.jacobian(R, th)])
        lam_g = ca.MX.sym("lam_g", g.size1())
        lag = f + ca.dot(lam_g, g)
        grad = ca.gradient(lag, w)
        self.kkt = ca.Function(
            "kkt", [w, th, lam_g],
            [ca.hessian(lag, w)[0], ca.jacobian(grad, th), ca.jacobian(g, w), ca.jacobian(g, th),
             ca.gradient(lag, th)],
        )  # fmt: skip
        self.w0 = self._start(start)

    def _start(self, first: OcpResult | None) -> np.ndarray:
        from sphere_ocp.ocp.guess.guesses import from_result
        from sphere_ocp.ocp.solving.solver import solve

        if first is None:
            first = solve(self.problem.with_discretisation(refine=False), verbose=False)
        g = from_result(first)
        n = self.tr.layout.N
        tmid = g.T * 0.5 * (self.tr.fractions[:-1] + self.tr.fractions[1:])
        return self.tr.pack(g.T, g.X_of_t, g.tau_of_t(tmid).reshape(n, 3))

    def _requirements(self, w: Any, theta: dict[str, Any]) -> tuple[Any, list[str], list[str]]:
        """Rows: peak torque, RMS shaft torque, peak wheel speed (per wheel; the peaks
        as every candidate, reduced in :meth:`sensitivity`), energy."""
        tr = self.tr
        U = torques(tr, w)
        h, T = steps(tr, w)
        G = 1.0 if self.geared is None else theta.get("ratio", self.geared.ratio)
        eta = 1.0 if self.geared is None else self.geared.efficiency
        ms = ca.mtimes(h.T, U**2).T / T
        rms = ca.sqrt(ms + 1e-16) / (G * eta)
        X = mesh_states(tr, w)
        wr = X[:, WHEEL_RATES]
        work = positive_work(self.tr, w, U, h)
        copper = 0
        if self.geared is not None:
            m = self.geared.motor
            copper = ca.sum1(ca.mtimes(h.T, U**2).T) * m.R_m / (G * eta * m.k_t) ** 2
        rows = [ca.vec(ca.fabs(U)), rms, ca.vec(ca.fabs(wr)), work + copper]
        names = ([f"peak_torque_{j}" for j in WHEELS] + [f"rms_torque_{j}" for j in WHEELS]
                 + [f"peak_speed_{j}" for j in WHEELS] + ["energy"])  # fmt: skip
        kinds = ["peak_torque", "rms", "peak_speed", "energy"]
        return ca.vertcat(*rows), names, kinds

    def solve(self, theta: dict[str, float], w0: np.ndarray | None = None,
              near: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
        """Solve at ``theta`` (names left out stay nominal); returns the nlpsol result.

        ``w0`` starts the primal from it; ``near``, a result of :meth:`solve` at a
        nearby ``theta``, warm starts primal and dual from it
        (:data:`~sphere_ocp.ocp.solving.solver.NEARBY_WARM_START_OPTIONS`).
        """
        th = np.array([float(theta.get(n, self.theta0[n])) for n in self.names])
        x0 = self.w0 if w0 is None else w0
        solver, warm = self.solver, {}
        if near is not None:
            if self._near_solver is None:
                opts = {**self._options, **NEARBY_WARM_START_OPTIONS}
                self._near_solver = ca.nlpsol("scenario_near", "ipopt", self.nlp, opts)
            solver, x0 = self._near_solver, near["x"]
            warm = {"lam_x0": near["lam_x"], "lam_g0": near["lam_g"]}
        sol = solver(x0=np.clip(x0, self.tr.lbx, self.tr.ubx), p=th, lbx=self.tr.lbx,
                     ubx=self.tr.ubx, lbg=self.lbg, ubg=self.ubg, **warm)  # fmt: skip
        st = solver.stats()
        return {
            "x": np.array(sol["x"]).ravel(),
            "f": float(sol["f"]),
            "p": th,
            "lam_x": np.array(sol["lam_x"]).ravel(),
            "lam_g": np.array(sol["lam_g"]).ravel(),
            "success": bool(st.get("success")),
            "status": str(st.get("return_status")),
            "iterations": int(st.get("iter_count", 0)),
        }

    def reduce(self, R: np.ndarray) -> tuple[dict[str, float], dict[str, int], dict[str, bool]]:
        """Requirement values from the rows of ``R``, the active row of each, and kinks."""
        N = self.tr.layout.N
        vals: dict[str, float] = {}
        active: dict[str, int] = {}
        kinks: dict[str, bool] = {}
        o = 0
        for kind, count in (("peak_torque", N), ("rms_torque", 1), ("peak_speed", N + 1)):
            block = R[o : o + 3 * count].reshape(3, count)  # row j: wheel j (column-major vec)
            for j, wheel in enumerate(WHEELS):
                name = f"{kind}_{wheel}"
                row = block[j]
                k = int(np.argmax(row))
                vals[name] = float(row[k])
                active[name] = o + j * count + k
                if count > 1:
                    top = row[k]
                    kinks[name] = bool(np.sum(row >= top - KINK_RTOL * max(abs(top), 1e-12)) > 1)
            o += 3 * count
        vals["energy"] = float(R[o])
        active["energy"] = o
        return vals, active, kinks

    def kkt_sensitivity(self, sol: dict[str, Any]) -> dict[str, Any]:
        """:func:`kkt_derivatives` at a solution of this scenario's NLP."""
        x, th = sol["x"], sol["p"]
        return kkt_derivatives(
            self.kkt(x, th, sol["lam_g"]), x, np.array(self.g(x, th)).ravel(), sol["lam_g"],
            sol["lam_x"], (self.lbg, self.ubg), (self.tr.lbx, self.tr.ubx),
        )  # fmt: skip

    def sensitivity(self, theta: dict[str, float] | None = None) -> Sensitivity:
        """Solve at ``theta`` (default nominal) and take every derivative there."""
        theta = dict(self.theta0 if theta is None else {**self.theta0, **theta})
        sol = self.solve(theta)
        k = self.kkt_sensitivity(sol)
        R = np.array(self.R(sol["x"], sol["p"])).ravel()
        Jx, Jp = (np.array(a) for a in self.dR(sol["x"], sol["p"]))
        dR = Jx @ k["dxdp"] + Jp
        vals, active, kinks = self.reduce(R)
        values = {"objective": sol["f"], **vals}
        grads = {"objective": dict(zip(self.names, map(float, k["dfdp"]), strict=True))}
        for name, i in active.items():
            grads[name] = dict(zip(self.names, map(float, dR[i]), strict=True))
        radius = {n: (float(r) if np.isfinite(r) else None)
                  for n, r in zip(self.names, k["radius"], strict=True)}  # fmt: skip
        one_sided: dict[str, dict[str, list[float]]] = {}
        if k["one_sided"] is not None:
            bw, fw = k["one_sided"]
            pairs = zip(self.names, bw, fw, strict=True)
            one_sided["objective"] = {n: [float(b), float(f)] for n, b, f in pairs}
            kinks["objective"] = bool(np.any(one_sided_differ(bw, fw)))
        spread: dict[str, dict[str, float]] = {}
        if k["dxdp_spread"] is not None:
            dS = np.abs(Jx @ k["dxdp_spread"])
            for name, i in active.items():
                spread[name] = dict(zip(self.names, map(float, dS[i]), strict=True))
        return Sensitivity(theta, values, grads, kinks, sol["success"], sol["status"],
                           k["residual"], radius, one_sided, spread)  # fmt: skip
