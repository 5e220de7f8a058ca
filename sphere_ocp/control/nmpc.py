"""Nonlinear MPC around a plan: the project's planner on a receding horizon.

Every ``1 / rate_hz`` seconds (20 Hz by default) the controller solves the plan's
problem again over a short horizon (``intervals`` mesh intervals of ``interval_s``
seconds: 15 of 0.1 s by default) from the measured state, and holds the first
interval's torques until the next solve. The horizon's problem is the plan's robot,
limits and motor, on the lifted transcription with the full-state tracking cost of
:mod:`sphere_ocp.ocp.transcriptions.state_tracking`:

* the reference is the plan itself, sampled at the horizon's dynamics points, and its
  torques. Past the plan's end the reference holds its final state with zero torque,
  and there only the speeds and the platform angles are weighed, not the pose (x, y,
  spin; :data:`~sphere_ocp.ocp.transcriptions.state_tracking.POSE`): a plan that ends
  in motion would otherwise pull the robot back towards its end point before it gets
  there, and one that ends at rest is held at rest. The weights are
  those of the TVLQR by default (Bryson's rule, :func:`~sphere_ocp.control.tvlqr.bryson_weights`),
  with a terminal weight of ``terminal_s`` seconds of the stage weight;
* the plan's path cost, its obstacles and via-points are left out: the reference
  already keeps to them, and a hard keep-out row could make a disturbed horizon
  infeasible;
* the measured quaternion is projected back to unit norm, and is the fixed initial
  state with the rest of the measurement (:meth:`StateTrackingTranscription.retarget`:
  the NLP and its IPOPT instance are built once, only their parameters and bounds move);
* each solve starts from the previous one shifted by the time elapsed (states
  interpolated on its points, torques on its intervals, the horizon's new tail from
  the plan), with the previous multipliers; the first from the plan itself;
* no certificate and no mesh refinement inside a step; a solve that stops on its
  iteration cap still gives its last iterate, a solve that fails outright keeps the
  previous solution's torques for the time elapsed (both are counted).

Every solve's wall time, IPOPT iteration count and status are recorded
(:attr:`NMPC.solves`, a :class:`~sphere_ocp.control.base.SolveLog`);
:func:`~sphere_ocp.control.metrics.real_time_summary` compares their median and 99th
percentile with the period.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.control.base import Plan, SolveLog
from sphere_ocp.control.linearise import N_ERROR
from sphere_ocp.control.tvlqr import bryson_weights
from sphere_ocp.ocp.problem.sections import (
    CostWeights,
    Discretisation,
    Guess,
    Horizon,
    fixed,
)
from sphere_ocp.ocp.solving.solver import NEARBY_WARM_START_OPTIONS, ipopt_options
from sphere_ocp.ocp.transcriptions.state_tracking import StateTrackingTranscription
from sphere_ocp.state import QUAT, SPEEDS, STATE_NAMES

__all__ = [
    "DEFAULT_INTERVALS",
    "DEFAULT_INTERVAL_S",
    "DEFAULT_MAX_ITER",
    "DEFAULT_RATE_HZ",
    "DEFAULT_SCHEME",
    "DEFAULT_TERMINAL_S",
    "NMPC",
]

DEFAULT_INTERVALS = 15
DEFAULT_INTERVAL_S = 0.1
DEFAULT_RATE_HZ = 20.0
DEFAULT_SCHEME = "trapezoidal"
#: The terminal weight is this many seconds of the stage weight.
DEFAULT_TERMINAL_S = 1.0
#: IPOPT's iteration cap per solve; the last iterate is used if it is reached.
DEFAULT_MAX_ITER = 30

#: IPOPT's options of a solve warm-started from the previous one. MUMPS orders the
#: horizon's small KKT system by QAMD, not the lifted form's METIS (measured:
#: docs/benchmarks.md, "Closed loop: NMPC").
WARM_OPTIONS: dict[str, Any] = {"ipopt.mumps_pivot_order": 6, **NEARBY_WARM_START_OPTIONS}

_T_EPS = 1e-9
#: The horizon problem's own effort weight [1 / (N m)^2 s].
_EFFORT_FLOOR = 1e-9


class NMPC:
    """Receding-horizon tracking of a plan (a :class:`~sphere_ocp.control.base.Controller`).

    Parameters
    ----------
    plan : Plan
    rate_hz : float
        Solves per second; the torque is held between them.
    intervals, interval_s : int, float
        The horizon's mesh: ``intervals`` intervals of ``interval_s`` seconds.
    tolerances : mapping, optional
        Bryson's rule's acceptable errors (:data:`~sphere_ocp.control.tvlqr.TOLERANCE_KEYS`).
    terminal_s : float
        The terminal weight, in seconds of the stage weight.
    scheme, degree : str, int
        The horizon's collocation (``degree`` for Radau only). The trapezoidal rule by
        default: on 0.1 s intervals it tracks as closely as Radau IIA, with fewer
        unknowns and faster solves (measured: docs/benchmarks.md, "Closed loop: NMPC").
    max_iter : int
        IPOPT's iteration cap per solve.
    compile : bool
        Evaluate the per-interval Function as compiled C.

    Attributes
    ----------
    transcription : StateTrackingTranscription
    solves : SolveLog
        This run's solves (:meth:`reset` starts a new one).
    """

    name = "nmpc"
    plan_feedforward = False

    def __init__(
        self,
        plan: Plan,
        *,
        rate_hz: float = DEFAULT_RATE_HZ,
        intervals: int = DEFAULT_INTERVALS,
        interval_s: float = DEFAULT_INTERVAL_S,
        tolerances=None,
        terminal_s: float = DEFAULT_TERMINAL_S,
        scheme: str = DEFAULT_SCHEME,
        degree: int = 3,
        max_iter: int = DEFAULT_MAX_ITER,
        compile: bool = True,
    ):
        for key, value in (("rate_hz", rate_hz), ("interval_s", interval_s)):
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a positive number; got {value}")
        if not (isinstance(intervals, int) and intervals >= 1):
            raise ValueError(f"intervals must be a whole number >= 1; got {intervals}")
        if not terminal_s >= 0.0:
            raise ValueError(f"terminal_s must be >= 0; got {terminal_s}")
        self.plan = plan
        self.period = 1.0 / float(rate_hz)
        self.horizon_s = intervals * float(interval_s)
        pb = plan.problem
        x0 = plan.state(plan.t0)[0]
        self.problem = pb.replace(
            name=f"{pb.name} (NMPC horizon)",
            horizon=Horizon(duration=self.horizon_s),
            discretisation=Discretisation(
                scheme=scheme, N=intervals, degree=degree, refine=False
            ),  # fmt: skip
            # A problem needs one nonzero weight of its own; the tracking term is the
            # controller's cost, and this one is negligible beside it.
            cost=CostWeights(effort=_EFFORT_FLOOR),
            reference=None,
            heading=None,
            initial=fixed(zip(STATE_NAMES, x0, strict=True)),
            final=(),
            obstacles=(),
            via=(),
            guess=Guess(),
        ).with_solver(transcription="lifted", compile=bool(compile), max_iter=int(max_iter))
        robot = plan.robot()
        self.transcription = tr = StateTrackingTranscription(self.problem, robot)
        Q, R = bryson_weights(plan.tau_max, robot.R, robot.params.r, tolerances)
        self.Q, self.R = np.diag(Q).copy(), np.diag(R).copy()
        self.Qf = self.Q * float(terminal_s)
        tr.retarget(weights=(self.Q, self.R, self.Qf))
        assert self.Q.size == N_ERROR
        self._times = tr.times(self.horizon_s)
        opts = ipopt_options(self.problem, verbose=False)
        opts.update(WARM_OPTIONS)
        self._cold_options = {**opts, "ipopt.warm_start_init_point": "no"}
        self._solver = ca.nlpsol("nmpc", "ipopt", tr.nlp_p, opts)
        self._solver_cold = ca.nlpsol("nmpc_first", "ipopt", tr.nlp_p, self._cold_options)
        self.solves = SolveLog(self.period)
        self.reset()

    # ------------------------------------------------------------------ the law
    def reset(self) -> None:
        """Forget the previous solve: the next call solves from the plan."""
        self.solves = SolveLog(self.period)
        self._next = -math.inf
        self._u = np.zeros(3)
        self._last: dict[str, Any] | None = None

    def __call__(self, t: float, x_measured: np.ndarray) -> np.ndarray:
        t = float(t)
        if t + _T_EPS >= self._next:
            self._u = self.solve(t, x_measured)
            self._next = t + self.period
        return self._u.copy()

    def solve(self, t: float, x_measured: np.ndarray) -> np.ndarray:
        """One receding-horizon solve from ``x_measured`` at ``t``: the first interval's
        torques, (3,) [N m]."""
        start = time.perf_counter()
        tr = self.transcription
        x = np.asarray(x_measured, dtype=float).reshape(-1).copy()
        x[QUAT] /= np.linalg.norm(x[QUAT])
        dyn = t + self._times["dyn"]
        mid = t + 0.5 * (self._times["mesh"][:-1] + self._times["mesh"][1:])
        t_end = self.plan.t_end + _T_EPS
        tr.retarget(
            x0=x,
            states=self.plan.state(dyn.ravel()).reshape(*dyn.shape, -1),
            pose_factors=(dyn <= t_end).astype(float),
            torques=self.plan.torque(mid),
            end_state=self.plan.state(t + self.horizon_s)[0],
            end_factor=float(t + self.horizon_s <= t_end),
        )
        w0, duals = self._start(t, x)
        solver = self._solver if duals else self._solver_cold
        sol = solver(x0=w0, p=tr.nlp_parameter_values, lbx=tr.lbx, ubx=tr.ubx,
                     lbg=tr.lbg, ubg=tr.ubg, **duals)  # fmt: skip
        stats = solver.stats()
        status = str(stats.get("return_status", ""))
        w = np.array(sol["x"]).ravel()
        usable = bool(np.all(np.isfinite(w))) and status not in _FAILED
        if usable:
            self._last = {
                "t": t,
                "w": w,
                "lam_x": np.array(sol["lam_x"]).ravel(),
                "lam_g": np.array(sol["lam_g"]).ravel(),
            }
            u = tr.unpack(w)["U"][0].copy()
        elif self._last is None:
            u = self.plan.torque(t)[0]
        else:
            u = self._shifted_torques(t)[0]
        wall = time.perf_counter() - start
        self.solves.add(t, wall, int(stats.get("iter_count", 0)), status, usable)
        return u

    # ------------------------------------------------------------------ warm starts
    def _start(self, t: float, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The starting point: the previous solve shifted by the time elapsed, with its
        multipliers; or, first, the plan from ``t`` on (no multipliers)."""
        if self._last is None:
            return self._plan_start(t, x), {}
        return self._shifted_start(t, x)

    def _plan_start(self, t: float, x: np.ndarray) -> np.ndarray:
        """The plan from ``t`` on (at rest past its end), from the measured state."""
        tr, plan = self.transcription, self.plan

        def states(tt):
            out = plan.state(t + tt)
            past = (t + tt > plan.t_end)[:, None]
            out[:, SPEEDS] = np.where(past, 0.0, out[:, SPEEDS])
            return out

        def rates(tt):
            return plan.result.sample_derivative(t + tt)[:, SPEEDS]

        mesh = self._times["mesh"]
        w0 = tr.pack(self.horizon_s, states, plan.torque(t + 0.5 * (mesh[:-1] + mesh[1:])), rates)
        w0[: x.size] = np.clip(x, tr.lbx[: x.size], tr.ubx[: x.size])
        return w0

    def _shifted_start(self, t: float, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The last solve shifted to ``t`` (its states interpolated on its points, its
        speed derivatives on its dynamics points, the plan past its horizon), from the
        measured state, with the last solve's multipliers."""
        tr, last = self.transcription, self._last
        assert last is not None
        shift = t - last["t"]
        parts = tr.unpack(last["w"])
        pts_t, pts_X = self._points(parts)
        dyn_t = self._times["dyn"].ravel()
        dyn_v = parts["dv"].reshape(dyn_t.size, -1)

        def states(tt):
            tq = np.asarray(tt, dtype=float) + shift
            out = _interp(tq, pts_t, pts_X)
            past = tq > pts_t[-1]
            if np.any(past):  # the new tail: the plan
                out[past] = self.plan.state(t + np.asarray(tt)[past])
            return out

        def rates(tt):
            return _interp(np.asarray(tt, dtype=float) + shift, dyn_t, dyn_v)

        w0 = tr.pack(self.horizon_s, states, self._shifted_torques(t), rates)
        w0[: x.size] = x
        return np.clip(w0, tr.lbx, tr.ubx), {"lam_x0": last["lam_x"], "lam_g0": last["lam_g"]}

    def _points(self, parts: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Times (from the solve's start) and states of every point of a solution
        (:meth:`StateTrackingTranscription.unpack`'s parts)."""
        tt = np.r_[self._times["mesh"], self._times["state"].ravel()]
        XX = np.vstack([parts["X"], parts["Xs"].reshape(-1, parts["X"].shape[1])])
        order = np.argsort(tt, kind="stable")
        tt, XX = tt[order], XX[order]
        keep = np.r_[True, np.diff(tt) > 1e-12]
        return tt[keep], XX[keep]

    def _shifted_torques(self, t: float) -> np.ndarray:
        """The previous solve's torques on this horizon's intervals (each interval's at
        its start), the plan's past the previous horizon."""
        last = self._last
        assert last is not None
        U_old = self.transcription.unpack(last["w"])["U"]
        starts = t + self._times["mesh"][:-1] - last["t"]
        mesh = self._times["mesh"]
        k = np.searchsorted(mesh, starts + _T_EPS, side="right") - 1
        U = np.empty((len(starts), 3))
        inside = k < len(U_old)
        U[inside] = U_old[k[inside]]
        if np.any(~inside):
            U[~inside] = self.plan.torque(t + mesh[:-1][~inside])
        return U

    def solve_log(self) -> SolveLog:
        """This run's solves (the loop keeps them in the run's record)."""
        return self.solves


def _interp(t: np.ndarray, tp: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Each column of ``Y`` (at the increasing times ``tp``) linearly interpolated at
    ``t``, held outside."""
    return np.column_stack([np.interp(t, tp, Y[:, i]) for i in range(Y.shape[1])])


#: IPOPT statuses whose iterate is not used.
_FAILED = {
    "Infeasible_Problem_Detected",
    "Invalid_Number_Detected",
    "Restoration_Failed",
    "Error_In_Step_Computation",
    "Not_Enough_Degrees_Of_Freedom",
    "Invalid_Problem_Definition",
    "Unrecoverable_Exception",
    "NonIpopt_Exception_Thrown",
    "Insufficient_Memory",
    "Internal_Error",
}
