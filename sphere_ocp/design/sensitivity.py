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

The active set is read from the multipliers (above :data:`ACTIVE_LAMBDA`). Where a
constraint is weakly active (at its bound with a multiplier near zero) the optimum is
not differentiable there: the derivative given is one side's, and a central difference
across it differs (docs/benchmarks.md, "Structure design").

nlpsol's own derivatives (``solver.factory(..., ["jac:x:p"])``) failed to evaluate on
these NLPs; the same KKT system is solved here, by a sparse QR.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.solver import ipopt_options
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


def _solve_checked(K: ca.DM, rhs: ca.DM, nx_primal: int | None = None) -> tuple[ca.DM, float]:
    """``K \\ rhs`` by a sparse QR (CasADi's ``qr``), which measured right on these
    systems where MUMPS through CasADi and an LU without pivoting did not; returns the
    answer and its residual relative to the right-hand side (logged above
    :data:`KKT_RESIDUAL_OK`)."""
    scale = max(float(ca.norm_inf(rhs)), 1e-300)
    try:
        out = ca.solve(K, rhs, "qr")
    except RuntimeError:
        # A rank-deficient active set (dependent active rows). The system is consistent
        # (the primal step is unique, the multipliers are not): regularise as IPOPT does
        # (+d on the primal, -d on the dual block) and refine against K itself, which
        # converges to an exact solution of the singular system.
        n = K.size1()
        d = REG_SHARE * max(float(ca.norm_inf(K)), 1.0)
        nx = nx_primal if nx_primal is not None else n
        reg = ca.DM(ca.Sparsity.diag(n), np.r_[np.full(nx, d), np.full(n - nx, -d)])
        Kr = K + reg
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
    res = float(ca.norm_inf(ca.mtimes(K, out) - rhs)) / scale
    if res > KKT_RESIDUAL_OK:
        log.warning("the KKT system is solved to a relative residual of %.2g only", res)
    return out, res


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
        active set is solved regularised and refined; a residual above
        :data:`KKT_RESIDUAL_OK` says the refinement did not converge, and the
        derivatives are then approximate.
    """

    theta: dict[str, float]
    values: dict[str, float]
    gradients: dict[str, dict[str, float]]
    kinks: dict[str, bool]
    success: bool
    status: str
    kkt_residual: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dataclasses.asdict(self)


class ScenarioSensitivity:
    """A scenario's NLP with ``theta`` as its parameter (built once; :meth:`solve` and
    :meth:`sensitivity` at any ``theta``).

    Parameters
    ----------
    problem : OcpProblem
        The scenario, its robot and motor the nominal ones.
    start : OcpResult, optional
        A plan of the same scenario to start from (any transcription or mesh: it is
        interpolated); default, the scenario planned from the defaults on its mesh.
    """

    def __init__(self, problem: OcpProblem, start: OcpResult | None = None):
        pb = problem.replace(solver=dataclasses.replace(problem.solver, transcription="lifted"))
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
        self.solver = ca.nlpsol("scenario", "ipopt", self.nlp, opts)
        R, self.req_names, self.req_kinds = self._requirements(w, theta)
        self.R = ca.Function("R", [w, th], [R])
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

    def solve(self, theta: dict[str, float], w0: np.ndarray | None = None) -> dict[str, Any]:
        """Solve at ``theta`` (names left out stay nominal); returns the nlpsol result."""
        th = np.array([float(theta.get(n, self.theta0[n])) for n in self.names])
        x0 = self.w0 if w0 is None else w0
        sol = self.solver(x0=np.clip(x0, self.tr.lbx, self.tr.ubx), p=th, lbx=self.tr.lbx,
                          ubx=self.tr.ubx, lbg=self.lbg, ubg=self.ubg)  # fmt: skip
        st = self.solver.stats()
        return {
            "x": np.array(sol["x"]).ravel(),
            "f": float(sol["f"]),
            "p": th,
            "lam_x": np.array(sol["lam_x"]).ravel(),
            "lam_g": np.array(sol["lam_g"]).ravel(),
            "success": bool(st.get("success")),
            "status": str(st.get("return_status")),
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

    def kkt_sensitivity(self, sol: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, float]:
        """``(dJ*/dtheta, dx*/dtheta)`` at a solution, from its KKT conditions with the
        active set it found (equalities; inequality rows and bounds with a multiplier
        above :data:`ACTIVE_LAMBDA`; an active bound holds its variable).

        ``dJ*/dtheta`` is the Lagrangian's derivative (the envelope theorem);
        ``dx*/dtheta`` solves ``[H A'; A 0] [dx; dlam] = -[H_xtheta; A_theta]``.
        """
        x, th, lam_g, lam_x = sol["x"], sol["p"], sol["lam_g"], sol["lam_x"]
        H, Hxp, Jg, Jgp, dLdp = self.kkt(x, th, lam_g)
        eq = self.lbg == self.ubg
        act = np.flatnonzero(eq | (np.abs(lam_g) > ACTIVE_LAMBDA))
        fixed = np.flatnonzero((np.abs(lam_x) > ACTIVE_LAMBDA) | (self.tr.lbx == self.tr.ubx))
        nx, npar = x.size, th.size
        E = ca.DM(ca.Sparsity.triplet(fixed.size, nx, list(range(fixed.size)), fixed.tolist()),
                  1.0)  # fmt: skip
        A = ca.vertcat(Jg[act.tolist(), :], E)
        Ap = ca.vertcat(Jgp[act.tolist(), :], ca.DM(fixed.size, npar))
        na = A.size1()
        K = ca.blockcat([[H, A.T], [A, ca.DM(na, na)]])
        rhs = -ca.vertcat(ca.densify(Hxp), ca.densify(Ap))
        sol_k, residual = _solve_checked(K, rhs, nx)
        dxdp = np.array(sol_k[:nx, :])
        return np.array(dLdp).ravel(), dxdp, residual

    def sensitivity(self, theta: dict[str, float] | None = None) -> Sensitivity:
        """Solve at ``theta`` (default nominal) and take every derivative there."""
        theta = dict(self.theta0 if theta is None else {**self.theta0, **theta})
        sol = self.solve(theta)
        dfdp, dxdp, residual = self.kkt_sensitivity(sol)
        R = np.array(self.R(sol["x"], sol["p"])).ravel()
        Jx, Jp = (np.array(a) for a in self.dR(sol["x"], sol["p"]))
        dR = Jx @ dxdp + Jp
        vals, active, kinks = self.reduce(R)
        values = {"objective": sol["f"], **vals}
        grads = {"objective": dict(zip(self.names, map(float, dfdp), strict=True))}
        for name, i in active.items():
            grads[name] = dict(zip(self.names, map(float, dR[i]), strict=True))
        return Sensitivity(theta, values, grads, kinks, sol["success"], sol["status"], residual)
