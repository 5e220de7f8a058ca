"""Direct collocation of an :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem` as an MX NLP.

Dynamics are imposed in implicit form. At every dynamics point the speed
derivatives ``dv`` (6) are variables, and the NLP requires

* ``inverse_dynamics_sf(p, v, dv) - (0, 0, 0, tau) = 0`` (6 rows), and
* the collocation defects of the full state ``X`` (18, see
  :mod:`sphere_ocp.state`), whose derivative is
  ``(x', y', dp, dquat, q7', q8', q9', dv)`` with ``(dp, dquat)`` from
  ``rates_sf``: every coordinate, angles included, is in the solution.

Controls are the wheel torques, constant on each mesh interval.

Quaternion: the exact kinematics keep ``|quat| = 1``, and the quaternion does not
enter the dynamics. The planner fixes (or, if left free, constrains) ``|quat_0|
= 1`` and lets the collocation carry it; the drift is a discretisation error,
reported by the certificate (``quat_norm_error``). Angles read from it use
formulas that do not depend on its scale.

The platform's singularity cos q2 = 0 is kept out by the bound |q2| <= 1.4 rad.

Decision vector ``w`` (the one place its order is documented). Stage-wise, for
``k = 0 .. N-1`` a block ``W_k`` of ``nb`` entries, then ``X_N``::

    W_k = [ X_k      (18)        state at mesh point k
            tau_k    (3)         wheel torques on interval k [N m]
            Xs_k     (18 * ns)   states at the scheme's state points, point-major;
                                 the last one is at the interval's end
            dv_k     (6 * nd)    speed derivatives at the dynamics points
            s_k      (3 * nd)    work slacks (only if cost.work > 0)
            T_k      (1)         horizon t_f [s] (only if free) ]
    w = [W_0, ..., W_{N-1}, X_N (18)]

A free horizon is carried as one copy ``T_k`` per stage tied by ``T_{k+1} = T_k``:
a single t_f would couple every interval and put a dense row and column in the
KKT matrix, which makes every IPOPT iteration dearer (measured: docs/benchmarks.md,
"sphere_ocp.ocp.transcriptions.lifted: one T_k per stage").

Constraints ``g``, stage-wise (stage k: columns of one mapped Function call)::

    g_k = [ X_{k+1} - Xs_k[last]         (18)      continuity
            T_{k+1} - T_k                (1)       only if free, k < N-1
            defects                      (18 * ns)
            inverse dynamics residual    (6 * nd)
            cos q2 cos q3 at [X_k, Xs_k] (1 + ns)  only with a tilt limit
            tau_j q_{6+j}' at [X_k, Xs_k] (3 (1 + ns)) only with a power limit
            s - tau_j q_{6+j}' at dyn pts (3 * nd)  only with a work cost
            (tau +- c w) / b at [X_k, Xs_k] (6 (1 + ns)) only with a motor: for each
                                 point, (tau + c w)/b (3) then (tau - c w)/b (3),
                                 in [-1, 1]; w = (q7', q8', q9')
            d_o^2 / rho_o^2 at [X_k, Xs_k] (n_o (1 + ns)) only with obstacles: for each
                                 point, one row per zone o, >= 1; d_o the distance
                                 of (x, y) to its centre, rho_o = radius + margin +
                                 allowance (constants) + l + r (from p_robot) ]
    g = [g_0, ..., g_{N-1}, |quat_0|^2 - 1 (only if quat_0 is not fixed),
         |(x, y)_k - p_v|^2 (one per via-point v, <= tol_v^2 [m^2]; k its mesh point)]

Via-points are constants of the code; the zones' number is part of
:meth:`Transcription.structure`, the key of the compiled Functions, and their centres
and radii are parameters (``p_zones``), so one compiled library serves every layout
with as many zones. See :mod:`sphere_ocp.ocp.guess.obstacles`.

Parameter ``p`` of the NLP: the numbers the compiled per-interval Function takes as
inputs (robot, drive, motor, cost weights and zones, in the order of
:mod:`~sphere_ocp.ocp.transcriptions.nlp_parameters`), so that one compiled library
serves every robot, drive and motor; ``p_values`` holds it. The NLP's own parameter
(``nlp_p["p"]``) is ``p`` followed by the reference at the dynamics points (``ref``,
(3 nd, N), column by column), so that :meth:`Transcription.retarget` can move the
reference's window, and the initial state through the bounds, without a rebuild.

With a motor, the torque bound is also ``|tau| <= G eta k_t I_max``.

Boundary conditions are bounds on ``X_0`` and ``X_N``. Except for the quaternion's
and the via-points' rows, only the continuity rows couple a stage to another.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.codegen import compile_function
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.ode import N_DV, state_rates
from sphere_ocp.model.params import N_DRIVE, N_PARAMS, PARAM_NAMES
from sphere_ocp.model.robot import parametric_functions
from sphere_ocp.ocp.guess.routes import via_mesh_indices
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, model_of
from sphere_ocp.ocp.transcriptions.collocation import Scheme, make_scheme
from sphere_ocp.ocp.transcriptions.heading import heading_value
from sphere_ocp.ocp.transcriptions.layout import NU, NX, Q2_BOUND, Layout, point_rates_p
from sphere_ocp.ocp.transcriptions.nlp_parameters import (
    N_COST,
    N_MOTOR,
    N_P,
    P_SLICES,
    parameter_vector,
)
from sphere_ocp.state import (
    INDEX,
    PLATFORM,
    Q2,
    QUAT,
    QUAT_NAMES,
    SPEEDS,
    WHEEL_RATES,
    XY,
    index,
)

log = logging.getLogger(__name__)

_P_R, _P_L = PARAM_NAMES.index("r"), PARAM_NAMES.index("l")
_Q3 = index("q3")


#: Compiled (or VM) per-interval Functions by their structure: the numbers of the
#: robot, drive, motor and cost weights are inputs, so one entry serves every robot.
_INTERVALS: dict[tuple, ca.Function] = {}
#: The same Functions as SX, before compiling: their sizes, and the condensed form's
#: pieces, need no compiled code.
_INTERVALS_SX: dict[tuple, ca.Function] = {}


class Transcription:
    """The NLP of one problem: built once, solved by :mod:`sphere_ocp.ocp.solving.solver`.

    Parameters
    ----------
    problem : OcpProblem
    robot : SphereRobot, optional
        Defaults to ``SphereRobot(problem.robot)``.

    Attributes
    ----------
    nlp_p : dict
        ``{'x': w, 'p': p, 'f': J, 'g': g}`` (MX), the numbers as the parameter ``p``
        (see the module docstring); solve with ``p=p_values``.
    nlp : dict
        ``{'x': w, 'f': J, 'g': g}``: the same with ``p = p_values`` built in.
    interval : ca.Function
        The compiled per-interval Function; with :attr:`builds_nlp` False (the
        condensed form) it, ``nlp_p`` and ``nlp`` are built when first asked for.
    p_values : np.ndarray
        The parameter vector of this problem and robot.
    lbx, ubx, lbg, ubg : np.ndarray
    layout : Layout
    scheme : Scheme
    t_build_s : float
        Wall time of the construction [s].
    """

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray

    #: Build the NLP (and compile its per-interval Function) in the constructor.
    builds_nlp = True

    def __init__(self, problem: OcpProblem, robot: SphereRobot | None = None):
        t0 = time.perf_counter()
        self.problem = problem
        self.robot = model_of(problem, robot)
        disc = problem.discretisation
        self.scheme: Scheme = make_scheme(disc.scheme, disc.degree)
        self.fractions = disc.fractions()
        self.dtau = np.diff(self.fractions)
        fixed0 = {c.name for c in problem.initial if c.lower == c.upper}
        self.quat_constraint = not set(QUAT_NAMES) <= fixed0
        self.layout = Layout(
            N=disc.N,
            ns=self.scheme.ns,
            nd=self.scheme.nd,
            work=problem.cost.work > 0,
            free_time=problem.horizon.free,
        )
        self.p_values = parameter_vector(problem, self.robot)
        self.ref = np.asarray(self.reference_values(), float)
        self._interval_key = (*self.structure(), bool(problem.solver.compile))
        sizes = self.interval_sx()
        self.n_eq_stage = NX + int(sizes.size1_out(0))
        self.n_in_stage = int(sizes.size1_out(1))
        self.via_indices = via_mesh_indices(problem, self.fractions)
        self.rates = point_rates_p()
        if self.builds_nlp:
            self._nlp_parts  # noqa: B018 - built now, so t_build_s counts it
        self._build_bounds()
        self.t_build_s = time.perf_counter() - t0
        log.info(
            "transcription %s N=%d: %d variables, %d constraints, built in %.2f s",
            self.scheme.name, disc.N, self.layout.nw, self.lbg.size, self.t_build_s,
        )  # fmt: skip

    def interval_sx(self) -> ca.Function:
        """The per-interval Function as SX (built once per structure)."""
        key = self._interval_key
        if key not in _INTERVALS_SX:
            _INTERVALS_SX[key] = self._interval_function()
        return _INTERVALS_SX[key]

    @property
    def interval(self) -> ca.Function:
        """The per-interval Function, compiled on first use (once per structure)."""
        key = self._interval_key
        if key not in _INTERVALS:
            _INTERVALS[key] = compile_function(
                self.interval_sx(),
                derivatives=2,
                compile=self.problem.solver.compile,
                fallback=True,
            )
        return _INTERVALS[key]

    @functools.cached_property
    def _nlp_parts(self) -> dict[str, Any]:
        return self._build_nlp()

    @property
    def nlp_p(self) -> dict[str, ca.MX]:
        return self._nlp_parts["nlp_p"]

    @property
    def nlp(self) -> dict[str, ca.MX]:
        return self._nlp_parts["nlp"]

    #: True where :meth:`symbolic_nlp` gives the NLP that IPOPT solves.
    has_symbolic_nlp = True

    def symbolic_nlp(self) -> dict[str, ca.MX]:
        """The NLP IPOPT solves, as CasADi expressions: ``x`` (the decision vector ``w``),
        ``p`` (the parameter vector, :mod:`~sphere_ocp.ocp.transcriptions.nlp_parameters`,
        then the reference), ``f`` and ``g``; its bounds are ``lbx``, ``ubx``, ``lbg``,
        ``ubg`` and ``p``'s value :attr:`nlp_parameter_values`. Another NLP can embed it
        (co-design)."""
        return dict(self.nlp_p)

    @property
    def nlp_parameter_values(self) -> np.ndarray:
        """The value of ``nlp_p["p"]``: ``p_values``, then the reference at the dynamics
        points (``ref``, (3 nd, N), column by column)."""
        return np.r_[self.p_values, self.ref.ravel(order="F")]

    def retarget(self, *, x0: np.ndarray | None = None, t0: float | None = None) -> None:
        """Make the next solve start from another state or track another window of the
        reference, through the NLP's bounds and parameters (nothing is rebuilt).

        Parameters
        ----------
        x0 : array (NX,), optional
            The initial state, fixed (it replaces the problem's ``initial`` section).
        t0 : float, optional
            Where the horizon starts on the reference [s]: the NLP tracks the
            reference (and the heading's) over ``[t0, t0 + T]``.
        """
        if x0 is not None:
            x = np.asarray(x0, dtype=float).reshape(NX)
            self.lbx, self.ubx = self.lbx.copy(), self.ubx.copy()
            self.lbx[:NX], self.ubx[:NX] = x, x  # X_0 leads w
        if t0 is not None:
            self.ref = np.asarray(self.reference_values(float(t0)), float)
        self._bounds_changed()

    def _bounds_changed(self) -> None:
        """Derived bounds follow ``lbx`` and ``ubx`` (none in the lifted form)."""

    def structure(self) -> tuple:
        """What the per-interval Function's code depends on (not the robot's numbers)."""
        pb, lim, cw = self.problem, self.problem.limits, self.problem.cost
        return (
            self.scheme.name, self.scheme.degree if self.scheme.name == "radau" else 0,
            lim.tilt_max_deg is not None, lim.power_max is not None, pb.motor is not None,
            cw.tracking > 0, cw.effort > 0, cw.work > 0, cw.copper_loss > 0,
            self.heading_kind, len(self.problem.obstacles),
        )  # fmt: skip

    @property
    def heading_kind(self) -> str | None:
        """The heading term's kind, None without one (or with a zero weight)."""
        hd = self.problem.heading_term
        return hd.kind if hd is not None and self.problem.heading_weight > 0 else None

    # ------------------------------------------------------------------ pieces
    def _interval_function(self) -> ca.Function:
        """One interval: defects, implicit dynamics, path constraints and cost (SX).

        The robot, drive, motor and cost numbers are inputs (``p_robot``, ``p_drive``,
        ``p_motor``, ``p_cost``), so the generated code serves every robot. They are
        marked non-differentiable: derivatives with respect to them are structurally
        zero (the NLP never asks for them; a parametric sensitivity would need them).
        """
        sc, pb, lay = self.scheme, self.problem, self.layout
        fns = parametric_functions(True)
        Xk = ca.SX.sym("Xk", NX)
        U = ca.SX.sym("U", NU)
        Xs = ca.SX.sym("Xs", NX * sc.ns)
        DV = ca.SX.sym("dv", N_DV * sc.nd)
        S = ca.SX.sym("s", 3 * sc.nd if lay.work else 0)
        h = ca.SX.sym("h")
        Rf = ca.SX.sym("ref", 3 * sc.nd)
        P = ca.SX.sym("p_robot", N_PARAMS)
        Pd = ca.SX.sym("p_drive", N_DRIVE)
        Pm = ca.SX.sym("p_motor", N_MOTOR)
        Pc = ca.SX.sym("p_cost", N_COST)
        Pz = ca.SX.sym("p_zones", 3 * len(pb.obstacles))
        xs = [Xs[NX * j : NX * (j + 1)] for j in range(sc.ns)]
        dyn_states = ([Xk] + xs) if sc.left_is_dyn else xs
        Qtau = ca.vertcat(0, 0, 0, U)
        F, ID = [], []
        for l, Xl in enumerate(dyn_states):
            dv = DV[N_DV * l : N_DV * (l + 1)]
            F.append(state_rates(Xl, dv, (P, Pd), drive=True))
            ID.append(fns["inverse_dynamics_sf"](Xl[PLATFORM], Xl[SPEEDS], dv, P, Pd) - Qtau)
        defects = []
        for j in range(sc.ns):
            acc = 0
            for l in range(sc.nd):
                if sc.A[j, l] != 0.0:
                    acc = acc + float(sc.A[j, l]) * F[l]
            defects.append(xs[j] - Xk - h * acc)
        geq = ca.vertcat(*defects, *ID)
        gin_rows: list[ca.SX] = []
        path_states = [Xk] + xs
        lim = pb.limits
        if lim.tilt_max_deg is not None:
            gin_rows += [ca.cos(Xp[Q2]) * ca.cos(Xp[_Q3]) for Xp in path_states]
        if lim.power_max is not None:
            gin_rows += [U * Xp[WHEEL_RATES] for Xp in path_states]
        if lay.work:
            gin_rows += [
                S[3 * l : 3 * (l + 1)] - U * Xl[WHEEL_RATES] for l, Xl in enumerate(dyn_states)
            ]
        if pb.motor is not None:
            # |tau| + c |w| <= b as -1 <= (tau +- c w) / b <= 1 (scaled to order one).
            c, b = Pm[0], Pm[1]
            for Xp in path_states:
                w = Xp[WHEEL_RATES]
                gin_rows += [(U + c * w) / b, (U - c * w) / b]
        if pb.obstacles:
            R = P[_P_R] + P[_P_L]
            zones = [(Pz[3 * o], Pz[3 * o + 1], Pz[3 * o + 2]) for o in range(len(pb.obstacles))]
            for Xp in path_states:
                xy = Xp[XY]
                for cx, cy, rho0 in zones:
                    gin_rows.append(((xy[0] - cx) ** 2 + (xy[1] - cy) ** 2) / (rho0 + R) ** 2)
        gin = ca.vertcat(*gin_rows) if gin_rows else ca.SX(0, 1)
        cw = pb.cost
        L = []
        for l, Xl in enumerate(dyn_states):
            term: ca.SX | int = 0
            r = Rf[3 * l : 3 * (l + 1)]
            if cw.tracking > 0:
                xy = Xl[XY]
                term += Pc[0] * ((xy[0] - r[0]) ** 2 + (xy[1] - r[1]) ** 2)
            if self.heading_kind is not None:
                term += Pc[4] * (heading_value(self.heading_kind, Xl) - r[2]) ** 2
            if cw.effort > 0:
                term += Pc[1] * ca.sumsqr(U)
            if lay.work:
                term += Pc[2] * ca.sum1(S[3 * l : 3 * (l + 1)])
            L.append(float(sc.b[l]) * term)
        J = h * sum(L)
        if cw.copper_loss > 0:
            # tau is constant on the interval: the integral is exact.
            J = J + h * Pc[3] * Pm[2] * ca.sumsqr(U)
        names = "Xk U Xs dv s h ref p_robot p_drive p_motor p_cost p_zones".split()
        return ca.Function(
            "ocp_interval",
            [Xk, U, Xs, DV, S, h, Rf, P, Pd, Pm, Pc, Pz],
            [geq, gin, J],
            names,
            ["geq", "gin", "J"],
            # The solver differentiates with respect to w only: no derivative code for the
            # numbers, which would cost compile and solve time (measured:
            # docs/benchmarks.md, "sphere_ocp.ocp.transcriptions.lifted: is_diff_in").
            {"is_diff_in": [True] * 7 + [False] * 5},
        )

    def _build_nlp(self) -> dict[str, Any]:
        """The NLP's expressions: ``nlp_p`` and ``nlp``."""
        lay, sc = self.layout, self.scheme
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        w = ca.MX.sym("w", lay.nw)
        W = ca.reshape(w[: N * nb], nb, N)
        XN = w[N * nb : N * nb + NX]
        Xk = W[sl["X"], :]
        Xs = W[sl["Xs"], :]
        T: ca.MX | float
        h: ca.MX | ca.DM
        if lay.free_time:
            Tk = W[sl["T"], :]
            T = Tk[0, N - 1]
            h = Tk * ca.DM(self.dtau).T
        else:
            T = self._fixed_duration()
            h = T * ca.DM(self.dtau).T
        ref = ca.MX.sym("ref", 3 * sc.nd, N)
        p = ca.MX.sym("p", int(self.p_values.size))
        Pr, Pd, Pm, Pc = (p[o : o + n] for o, n in P_SLICES)
        Pz = p[N_P:]
        Fm = self.interval.map(N)
        geq, gin, J = Fm(
            Xk, W[sl["U"], :], Xs, W[sl["dv"], :], W[sl["s"], :], h, ref,
            ca.repmat(Pr, 1, N), ca.repmat(Pd, 1, N), ca.repmat(Pm, 1, N), ca.repmat(Pc, 1, N),
            ca.repmat(Pz, 1, N),
        )  # fmt: skip
        Xnext = ca.horzcat(Xk[:, 1:], XN) if N > 1 else XN
        cont = Xnext - Xs[NX * (sc.ns - 1) :, :]
        if lay.free_time and N > 1:
            tcont = ca.horzcat(Tk[0, 1:] - Tk[0, : N - 1], ca.MX.zeros(1, 1))
            G = ca.vertcat(cont, tcont, geq, gin)
            # The last stage has no T_{k+1}: drop its row.
            g = [ca.vec(G[:, : N - 1]), ca.vertcat(cont[:, N - 1], geq[:, N - 1], gin[:, N - 1])]
        else:
            G = ca.vertcat(cont, geq, gin)
            g = [ca.vec(G)]
        if self.quat_constraint:
            g.append(ca.sumsqr(w[QUAT]) - 1)  # X_0 leads w
        for v, k in zip(self.problem.via, self.via_indices, strict=True):
            o = k * nb  # X_k leads W_k; X_N follows the last block
            ix, iy = o + INDEX["x"], o + INDEX["y"]
            g.append((w[ix] - v.x) ** 2 + (w[iy] - v.y) ** 2)
        f = ca.sum2(J)
        if lay.free_time and self.problem.cost.time > 0:
            f = f + self.problem.cost.time * T
        g_all = ca.vertcat(*g)
        nlp_p = {"x": w, "p": ca.vertcat(p, ca.vec(ref)), "f": f, "g": g_all}
        # The same NLP with this problem's numbers as constants (for callers that pass
        # no ``p``); the compiled per-interval code still takes them as inputs.
        fc, gc = ca.substitute([f, g_all], [p, ref], [ca.DM(self.p_values), ca.DM(self.ref)])
        return {"nlp_p": nlp_p, "nlp": {"x": w, "f": fc, "g": gc}}

    def reference_values(self, t0: float = 0.0) -> np.ndarray:
        """Reference ``(x, y, h)`` at the dynamics points, shape (3 nd, N): the path
        (zero without one) and the heading term's reference (:meth:`OcpProblem.heading_reference`;
        with a free horizon only a constant one), on the reference from ``t0`` [s]."""
        lay, sc, pb = self.layout, self.scheme, self.problem
        out = np.zeros((3 * sc.nd, lay.N))
        T = pb.horizon.initial
        tk = t0 + T * self.fractions[:-1]
        hk = T * self.dtau
        for l, c in enumerate(sc.c_dyn):
            tl = tk + c * hk
            if pb.reference is not None and not lay.free_time:
                out[3 * l : 3 * l + 2, :] = pb.reference.evaluate(tl)[:, :2].T
            out[3 * l + 2, :] = pb.heading_reference(tl)
        return out

    def _build_bounds(self) -> None:
        lay, pb = self.layout, self.problem
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        lim = pb.limits
        xlo = np.full(NX, -np.inf)
        xhi = np.full(NX, np.inf)
        xlo[Q2], xhi[Q2] = -Q2_BOUND, Q2_BOUND
        if lim.speed_max is not None:
            xlo[WHEEL_RATES], xhi[WHEEL_RATES] = -lim.speed_max, lim.speed_max
        blo = np.full(nb, -np.inf)
        bhi = np.full(nb, np.inf)
        blo[sl["X"]], bhi[sl["X"]] = xlo, xhi
        tau_max = pb.tau_bound
        blo[sl["U"]], bhi[sl["U"]] = -tau_max, tau_max
        blo[sl["Xs"]], bhi[sl["Xs"]] = np.tile(xlo, lay.ns), np.tile(xhi, lay.ns)
        blo[sl["s"]] = 0.0
        if lay.free_time:
            blo[sl["T"]], bhi[sl["T"]] = pb.horizon.t_min, pb.horizon.t_max
        lbx = np.r_[np.tile(blo, N), xlo]
        ubx = np.r_[np.tile(bhi, N), xhi]
        for c in pb.initial:
            i = INDEX[c.name]
            lbx[i], ubx[i] = max(lbx[i], c.lower), min(ubx[i], c.upper)
        off = N * nb
        for c in pb.final:
            i = off + INDEX[c.name]
            lbx[i], ubx[i] = max(lbx[i], c.lower), min(ubx[i], c.upper)
        glo, ghi = [np.zeros(self.n_eq_stage)], [np.zeros(self.n_eq_stage)]
        npath = 1 + lay.ns
        if lim.tilt_max_deg is not None:
            glo.append(np.full(npath, math.cos(math.radians(lim.tilt_max_deg))))
            ghi.append(np.full(npath, np.inf))
        if lim.power_max is not None:
            glo.append(np.full(3 * npath, -lim.power_max))
            ghi.append(np.full(3 * npath, lim.power_max))
        if lay.work:
            glo.append(np.zeros(3 * lay.nd))
            ghi.append(np.full(3 * lay.nd, np.inf))
        if pb.motor is not None:
            glo.append(np.full(6 * npath, -1.0))
            ghi.append(np.full(6 * npath, 1.0))
        if pb.obstacles:
            glo.append(np.ones(len(pb.obstacles) * npath))
            ghi.append(np.full(len(pb.obstacles) * npath, np.inf))
        lbg = np.tile(np.concatenate(glo), N)
        ubg = np.tile(np.concatenate(ghi), N)
        if lay.free_time and N > 1:
            # Stages 0 .. N-2 carry one more equality (T_{k+1} - T_k) in their
            # equality block; bounds of equalities are all zero, so it is one more zero.
            ns = len(np.concatenate(glo))
            lo_k = np.r_[0.0, np.concatenate(glo)]
            hi_k = np.r_[0.0, np.concatenate(ghi)]
            lbg = np.r_[np.tile(lo_k, N - 1), lbg[(N - 1) * ns :]]
            ubg = np.r_[np.tile(hi_k, N - 1), ubg[(N - 1) * ns :]]
        if self.quat_constraint:
            lbg, ubg = np.r_[lbg, 0.0], np.r_[ubg, 0.0]
        nv = len(pb.via)
        tol2 = [v.tolerance**2 for v in pb.via]
        lbg, ubg = np.r_[lbg, np.full(nv, -np.inf)], np.r_[ubg, tol2]
        self.lbx, self.ubx, self.lbg, self.ubg = lbx, ubx, lbg, ubg

    def _fixed_duration(self) -> float:
        """The horizon [s] of a problem whose horizon is fixed."""
        d = self.problem.horizon.duration
        if d is None:
            raise ValueError("the horizon is free: it has no fixed duration")
        return float(d)

    # ------------------------------------------------------------------ numbers in and out
    def times(self, T: float) -> dict[str, np.ndarray]:
        """Mesh times (N+1,), dynamics-point times (N, nd), state-point times (N, ns) [s]."""
        tk = T * self.fractions
        hk = T * self.dtau
        return {
            "mesh": tk,
            "dyn": tk[:-1, None] + hk[:, None] * self.scheme.c_dyn[None, :],
            "state": tk[:-1, None] + hk[:, None] * self.scheme.c_state[None, :],
        }

    def pack(self, T: float, X_of_t, U: np.ndarray, dv_of_t=None) -> np.ndarray:
        """Decision vector from a trajectory: ``X_of_t(t) -> (n, 18)``, torques ``U`` (N, 3).

        ``dv`` at the dynamics points come from ``dv_of_t`` if given, else from the
        forward dynamics under ``U``.
        """
        lay = self.layout
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        tt = self.times(T)
        Xm = X_of_t(tt["mesh"])
        Xs = X_of_t(tt["state"].ravel()).reshape(N, lay.ns, NX)
        Xd = X_of_t(tt["dyn"].ravel()).reshape(N, lay.nd, NX)
        Ud = np.repeat(U, lay.nd, axis=0)
        if dv_of_t is None:
            fd = parametric_functions(True)["forward_dynamics_sf"].map(N * lay.nd)
            Xf = Xd.reshape(-1, NX)
            pr, pd = self.p_values[:N_PARAMS], self.p_values[N_PARAMS : N_PARAMS + N_DRIVE]
            dv = np.array(fd(Xf[:, PLATFORM].T, Xf[:, SPEEDS].T, Ud.T, pr, pd)).T
        else:
            dv = dv_of_t(tt["dyn"].ravel())
        dv = dv.reshape(N, lay.nd, N_DV)
        W = np.zeros((N, nb))
        W[:, sl["X"]] = Xm[:-1]
        W[:, sl["U"]] = U
        W[:, sl["Xs"]] = Xs.reshape(N, -1)
        W[:, sl["dv"]] = dv.reshape(N, -1)
        if lay.work:
            pw = np.repeat(U[:, None, :], lay.nd, axis=1) * Xd[:, :, WHEEL_RATES]
            W[:, sl["s"]] = np.maximum(pw, 0.0).reshape(N, -1) + 1e-6
        if lay.free_time:
            W[:, sl["T"]] = T
        w0 = np.r_[W.ravel(), Xm[-1]]
        return np.clip(w0, self.lbx, self.ubx)

    def unpack(self, w: np.ndarray) -> dict[str, Any]:
        """Split a decision vector into ``X`` (N+1, 18), ``U`` (N, 3), ``Xs`` (N, ns, 18),
        ``dv`` (N, nd, 6), ``s`` (N, 3 nd) and ``T``."""
        lay = self.layout
        N, nb = lay.N, lay.nb
        sl = lay.slices()
        w = np.asarray(w, dtype=float).ravel()
        W = w[: N * nb].reshape(N, nb)
        XN = w[N * nb : N * nb + NX]
        T = float(W[-1, sl["T"]][0]) if lay.free_time else self._fixed_duration()
        return {
            "X": np.vstack([W[:, sl["X"]], XN]),
            "U": W[:, sl["U"]].copy(),
            "Xs": W[:, sl["Xs"]].reshape(N, lay.ns, NX),
            "dv": W[:, sl["dv"]].reshape(N, lay.nd, N_DV),
            "s": W[:, sl["s"]].copy(),
            "T": T,
        }

    def derivatives(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        """State derivatives at the dynamics points, (N, nd, 18), from the solution."""
        lay = self.layout
        if self.scheme.left_is_dyn:
            Xd = np.concatenate([parts["X"][:-1, None, :], parts["Xs"]], axis=1)
        else:
            Xd = parts["Xs"]
        n = lay.N * lay.nd
        pr, pd = self.p_values[:N_PARAMS], self.p_values[N_PARAMS : N_PARAMS + N_DRIVE]
        F = self.rates.map(n)(Xd.reshape(n, NX).T, parts["dv"].reshape(n, N_DV).T, pr, pd)
        return np.array(F).T.reshape(lay.N, lay.nd, NX)
