"""One NLP over every scenario of a design, the design variables shared.

Decision vector ``x = [u, e, w_1, ..., w_S]``:

* ``u`` the design variables, each scaled to [0, 1] over its bounds;
* ``e`` the epigraph variables of the objective's maxima: the largest wheel torque
  ``t_peak`` (with ``peak_torque``), the largest RMS shaft torque ``t_rms`` (with
  ``rms_torque``);
* ``w_s`` the lifted decision vector of scenario s (:class:`DesignTranscription`),
  its robot, drive and motor numbers functions of ``u``
  (:func:`~sphere_ocp.design.transcription.design_parameters`).

Objective: ``sum_s weight_s J_s + sum_terms weight_term Phi_term``, where ``J_s`` is the
scenario's own objective (a tracking scenario still tracks, a point-to-point move
still ends where it should) and the terms are those of
:data:`~sphere_ocp.design.spec.OBJECTIVES`:

* ``peak_torque``: ``t_peak >= |tau_kj|`` for every torque of every scenario;
* ``rms_torque``: ``t_rms >= sqrt(mean_t tau_j^2) / (G eta)`` for every wheel and
  scenario: the motor's shaft torque (the gear's load at its efficiency; without a
  motor, G eta = 1: the wheel's);
* ``energy``: ``sum_s weight_s (W_s + C_s)``, the positive work of the wheels (the
  quadrature of the scenario's work slacks, which the design NLP always has with this
  term) and the copper loss ``int R_m (tau / (G eta k_t))^2 dt`` (exact: the torques
  are constant on each interval);
* ``time``: ``sum_s weight_s T_s`` over the free-horizon scenarios.

Constraints: each scenario's own (its dynamics, limits, motor envelope with the
current limit as rows), and the robot's geometric validity (the checks of a robot
file, kept 1 mm clear) where a variable enters them.

At a fixed design (:meth:`DesignNlp.solve` with ``fixed``) the NLP is the scenarios'
problems with the design's terms added; a grid or a scan solves exactly that.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.solver import (
    NEARBY_WARM_START_OPTIONS,
    ipopt_options,
    solve,
    solve_transcription,
)
from sphere_ocp.ocp.transcriptions.nlp_parameters import COST_WEIGHTS, N_P

from .spec import DesignSpec
from .transcription import (
    DesignTranscription,
    current_rows,
    design_parameters,
    open_torque_bounds,
    positive_work,
    steps,
    torques,
)

log = logging.getLogger(__name__)

#: Clearance kept on the robot's geometric checks inside the design NLP [m].
GEOMETRY_CLEARANCE_M = 1e-3
#: The work weight a scenario's own objective gets when the energy term needs its work
#: slacks and the scenario has none (small against any weight a problem would give).
_WORK_FLOOR = 1e-9
_COST_AT = {name: i for i, name in enumerate(COST_WEIGHTS)}


@dataclass
class ScenarioPart:
    """One scenario inside the design NLP."""

    problem: OcpProblem
    weight: float
    tr: DesignTranscription
    start: OcpResult
    start_limit: float | None = None  # the current-limit torque at the start design
    offset: int = 0  # where w_s starts in x
    rows: dict[str, slice] = field(default_factory=dict)


def _start_plan(problem: OcpProblem, tr: DesignTranscription, verbose: bool) -> OcpResult:
    """The scenario's plan at the start design on ``tr``'s mesh: the planner's plan,
    then the same on ``tr`` (a few iterations), for its multipliers."""
    from sphere_ocp.ocp.guess.guesses import from_result

    first = solve(problem.with_discretisation(refine=False), verbose=False)
    res = solve_transcription(tr, from_result(first), verbose=verbose, certificate=False)
    if not res.success:
        log.warning("%s: the start plan did not converge (%s)", problem.name, res.status)
    return res


class DesignNlp:
    """The design NLP of ``spec`` (see the module docstring), built once.

    Parameters
    ----------
    spec : DesignSpec
    verbose : bool
        Print IPOPT's log.
    """

    def __init__(self, spec: DesignSpec, *, verbose: bool = False):
        t0 = time.perf_counter()
        self.spec = spec
        self.verbose = verbose
        start = spec.start
        problems = spec.problems_at(start)
        if "energy" in spec.objective:
            problems = [
                pb if pb.cost.work > 0
                else pb.replace(cost=dataclasses.replace(pb.cost, work=_WORK_FLOOR))
                for pb in problems
            ]  # fmt: skip
        self.parts: list[ScenarioPart] = []
        for pb, sc in zip(problems, spec.scenarios, strict=True):
            pb = pb.replace(solver=dataclasses.replace(pb.solver, transcription="lifted"))
            tr = DesignTranscription(pb)
            plan = _start_plan(pb, tr, verbose=False)
            open_torque_bounds(tr)
            limit = None if pb.motor is None else pb.motor.geared.current_limit_torque
            self.parts.append(ScenarioPart(pb, sc.weight, tr, plan, limit))
        self._build()
        self.t_build_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        spec = self.spec
        nv = len(spec.variables)
        u = ca.MX.sym("u", nv)
        theta = {v.name: v.unscaled(u[i]) for i, v in enumerate(spec.variables)}
        self.epigraphs = [k for k in ("peak_torque", "rms_torque") if k in spec.objective]
        e = ca.MX.sym("e", len(self.epigraphs))
        E = dict(zip(self.epigraphs, ca.vertsplit(e), strict=True)) if self.epigraphs else {}
        motor = spec.motor
        # The motor at the start ratio: its constants (the ratio itself is theta's).
        geared = None if motor is None else motor.geared(spec.start.get("ratio", spec.motor_ratio))
        rd = motor is not None and motor.rotor_dynamics
        g_parts: list[Any] = []
        lbg: list[np.ndarray] = []
        ubg: list[np.ndarray] = []
        ws: list[Any] = []
        f: Any = 0
        terms: dict[str, Any] = {k: 0 for k in spec.objective}
        metrics: list[dict[str, Any]] = []
        row = 0
        offset = nv + len(self.epigraphs)
        for part in self.parts:
            tr = part.tr
            w = ca.MX.sym("w", tr.layout.nw)
            ws.append(w)
            part.offset = offset
            offset += tr.layout.nw
            nlp = tr.symbolic_nlp()
            F = ca.Function("scenario", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
            p, limit = design_parameters(tr, theta, geared, rd)
            fs, gs = F(w, p)
            n = tr.lbg.size
            g_parts.append(gs)
            lbg.append(tr.lbg)
            ubg.append(tr.ubg)
            part.rows = {"scenario": slice(row, row + n)}
            row += n
            U = torques(tr, w)
            h, T = steps(tr, w)
            if limit is not None:
                cr = current_rows(tr, w, limit)
                g_parts.append(cr)
                lbg.append(-np.ones(cr.size1()))
                ubg.append(np.ones(cr.size1()))
                part.rows["current"] = slice(row, row + cr.size1())
                row += cr.size1()
            f = f + part.weight * fs
            G = 1.0 if geared is None else theta.get("ratio", geared.ratio)
            eta = 1.0 if geared is None else geared.efficiency
            ms = ca.mtimes(h.T, U**2).T / T  # (3,): mean square of each wheel's torque
            rms_shaft = ca.sqrt(ms + 1e-16) / (G * eta)
            copper = 0
            if geared is not None:
                m = geared.motor
                copper = ca.sum1(ca.mtimes(h.T, U**2).T) * m.R_m / (G * eta * m.k_t) ** 2
            work: Any = 0
            if tr.layout.work:
                cw = [0.0] * len(COST_WEIGHTS)
                cw[_COST_AT["work"]] = 1.0
                o = N_P - len(COST_WEIGHTS)
                pw = ca.vertcat(p[:o], ca.DM(cw), p[N_P:])
                work = F(w, pw)[0]
                if tr.layout.free_time and tr.problem.cost.time > 0:
                    work = work - tr.problem.cost.time * T
            metrics.append({"rms_shaft": rms_shaft, "copper": copper, "T": T,
                            "work": positive_work(tr, w, U, h),
                            "U": U, "own": fs})  # fmt: skip
            if "peak_torque" in E:
                tp = E["peak_torque"]
                pk = ca.vertcat(ca.vec(U) - tp, -ca.vec(U) - tp)
                g_parts.append(pk)
                lbg.append(np.full(pk.size1(), -np.inf))
                ubg.append(np.zeros(pk.size1()))
                row += pk.size1()
            if "rms_torque" in E:
                rr = rms_shaft - E["rms_torque"]
                g_parts.append(rr)
                lbg.append(np.full(3, -np.inf))
                ubg.append(np.zeros(3))
                row += 3
            if "energy" in terms:
                terms["energy"] = terms["energy"] + part.weight * (work + copper)
            if "time" in terms and tr.layout.free_time:
                terms["time"] = terms["time"] + part.weight * T
        for k in self.epigraphs:
            terms[k] = E[k]
        geo = self._geometry_rows(theta)
        if geo is not None:
            g_parts.append(geo)
            lbg.append(np.full(geo.size1(), GEOMETRY_CLEARANCE_M))
            ubg.append(np.full(geo.size1(), np.inf))
            row += geo.size1()
        phi = sum(spec.objective[k] * terms[k] for k in spec.objective)
        f = f + phi
        x = ca.vertcat(u, e, *ws)
        g = ca.vertcat(*g_parts)
        self.x, self.f, self.g = x, f, g
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.nx = int(x.size1())
        self.nv = nv
        self.terms_fn = ca.Function(
            "terms", [x], [ca.vertcat(*[terms[k] + 0 for k in spec.objective])]
        )
        self.metrics_fn = ca.Function(
            "metrics", [x],
            [ca.vertcat(*[ca.vertcat(m["rms_shaft"], ca.mmax(ca.fabs(m["U"])), m["work"] + 0,
                                     m["copper"] + 0, m["T"] + 0, m["own"]) for m in metrics])],
        )  # fmt: skip
        self.theta_fn = ca.Function(
            "theta", [u], [ca.vertcat(*theta.values())] if theta else [ca.DM(0, 1)]
        )

    def _geometry_rows(self, theta: Mapping[str, Any]) -> Any:
        """The robot file's checks, as rows >= clearance, where a variable enters."""
        rb = self.spec.robot
        if not set(theta) & {"L1", "r", "alpha_deg"}:
            return None
        L1 = theta.get("L1", rb.L1)
        r = theta.get("r", rb.r)
        alpha = theta.get("alpha_deg", rb.alpha_deg)
        rows = []
        if {"L1", "r"} & set(theta):
            rows.append(rb.l + r - L1)  # the platform's centre of gravity inside the shell
        if "r" in theta:
            rows.append(rb.l - r)  # a wheel does not reach past the shell's centre
        if {"r", "alpha_deg"} & set(theta):
            rows.append(math.sqrt(3.0) * rb.l * ca.cos(alpha * math.pi / 180.0) - 2 * r)
        return ca.vertcat(*rows)

    # ------------------------------------------------------------------ solving
    def bounds(self, fixed: Mapping[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(lbx, ubx)``, the design variables fixed at ``fixed`` where given."""
        lbx = [np.zeros(self.nv), np.zeros(len(self.epigraphs))]
        ubx = [np.ones(self.nv), np.full(len(self.epigraphs), np.inf)]
        for i, v in enumerate(self.spec.variables):
            if fixed is not None and v.name in fixed:
                lbx[0][i] = ubx[0][i] = v.scaled(float(fixed[v.name]))
        for part in self.parts:
            lbx.append(part.tr.lbx)
            ubx.append(part.tr.ubx)
        return np.concatenate(lbx), np.concatenate(ubx)

    def start_vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """The start: the variables at ``values`` (default their starts), each scenario's
        start plan, the epigraphs at their values there."""
        values = self.spec.start if values is None else values
        u0 = np.array([v.scaled(values.get(v.name, v.start)) for v in self.spec.variables])
        x = np.concatenate(
            [u0, np.zeros(len(self.epigraphs))]
            + [np.clip(p.start.w, p.tr.lbx, p.tr.ubx) for p in self.parts]
        )
        if self.epigraphs:
            m = self.metrics(x)
            for i, k in enumerate(self.epigraphs):
                key = "peak_torque" if k == "peak_torque" else "rms_torque"
                x[self.nv + i] = max(s[key] if key == "peak_torque" else max(s["rms_shaft"])
                                     for s in m) * 1.01  # fmt: skip
        return x

    def start_duals(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lam_g0, lam_x0)``: each scenario's multipliers at its start plan (a torque
        bound at the current limit moves to its current row); zero elsewhere."""
        lam_g = np.zeros(self.lbg.size)
        lam_x = np.zeros(self.nx)
        for part in self.parts:
            tr, st = part.tr, part.start
            n = tr.layout.nw
            lx = np.asarray(st.lam_x, float).copy()
            lam_g[part.rows["scenario"]] = st.lam_g[: tr.lbg.size]
            if "current" in part.rows:
                lay = tr.layout
                sl = lay.slices()["U"]
                idx = np.array([k * lay.nb + j for k in range(lay.N)
                                for j in range(sl.start, sl.stop)])  # fmt: skip
                limit = part.start_limit
                moved = np.abs(lx[idx]) > 0
                if limit is not None and limit < tr.problem.limits.tau_max:
                    cur = np.zeros(idx.size)
                    cur[moved] = lx[idx][moved] * limit
                    # idx runs interval by interval; the rows are vec(U), wheel by wheel
                    lam_g[part.rows["current"]] = cur.reshape(lay.N, 3).T.ravel()
                    lx[idx] = 0.0
            lam_x[part.offset : part.offset + n] = lx
        return lam_g, lam_x

    def solver(self, options: Mapping[str, Any] | None = None) -> ca.Function:
        """IPOPT on the design NLP (the first scenario's options, then ``options``)."""
        opts = ipopt_options(self.parts[0].problem, verbose=self.verbose)
        opts.update({"ipopt.max_iter": 1000})
        opts.update(NEARBY_WARM_START_OPTIONS)  # from the scenarios' own optima
        opts.update(options or {})
        return ca.nlpsol("design", "ipopt", {"x": self.x, "f": self.f, "g": self.g}, opts)

    def metrics(self, x: np.ndarray) -> list[dict[str, Any]]:
        """Per scenario: ``rms_shaft`` (3,), ``peak_torque``, ``work``, ``copper``, ``T``,
        ``own`` (its own objective) at ``x``."""
        v = np.array(self.metrics_fn(x)).ravel().reshape(len(self.parts), 8)
        return [
            {
                "rms_shaft": r[:3].tolist(),
                "peak_torque": float(r[3]),
                "work": float(r[4]),
                "copper": float(r[5]),
                "T": float(r[6]),
                "own": float(r[7]),
            }
            for r in v
        ]

    def values(self, x: np.ndarray) -> dict[str, float]:
        """The design variables at ``x``, by name, in their units."""
        return {v.name: float(v.unscaled(x[i])) for i, v in enumerate(self.spec.variables)}

    def terms(self, x: np.ndarray) -> dict[str, float]:
        """The objective's terms (unweighted) at ``x``."""
        vals = np.array(self.terms_fn(x)).ravel()
        return dict(zip(self.spec.objective, map(float, vals), strict=True))

    def split(self, x: np.ndarray) -> list[np.ndarray]:
        """Each scenario's lifted decision vector in ``x``."""
        return [x[p.offset : p.offset + p.tr.layout.nw] for p in self.parts]


def phi(spec: DesignSpec, terms: Mapping[str, float]) -> float:
    """The design objective: the weighted terms (without the scenarios' own objectives)."""
    return float(sum(spec.objective[k] * terms[k] for k in spec.objective))
