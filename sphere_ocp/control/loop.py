"""One closed-loop run: a controller tracks a plan on a scenario's plant.

At every control sample ``t_k`` (from the plan's start at the scenario's rate; a last,
shorter step ends exactly at ``t_end``) the loop

1. measures the plant's true state (:meth:`~sphere_ocp.control.scenario.RunDraw.measure`:
   noise, the quaternion of unit norm);
2. calls the controller with ``t_k`` and the measurement;
3. queues its torques, and applies the ones computed ``delay`` samples earlier,
   saturated at the plan's ``tau_max``;
4. steps the plant to ``t_{k+1}``, and stops the run if it diverged.

Design decisions:

* **The delay's first samples.** Before the first command arrives (the first ``delay``
  steps) the plant receives the plan's own torques, switched at the plan's mesh times:
  the robot starts on its plan as if it had been tracking it before ``t0``.
* **Mesh switching.** A controller that sets ``plan_feedforward``
  (:func:`~sphere_ocp.control.base.plan_feedforward`; the open loop does, and a law
  ``u_plan + K (x - x_plan)`` should) has its command split into the plan's torque at
  ``t_k`` and a correction. The correction is held over the step; the plan's torque is
  switched at the mesh times inside it, by splitting the plant's step there (each piece
  takes the plan's torque at its midpoint, so a mesh time a rounding away from a
  sample cannot pick the wrong interval). A delayed command keeps its own timing: the
  whole torque signal is shifted by the delay. Other controllers' torques are held
  over the step.
* **Saturation** clips each wheel's torque of each piece to ``[-tau_max, tau_max]``.
* **Divergence** (the thresholds of the scenario): the shell centre further than
  ``divergence_position_m`` from the plan's at a sample, the platform tilted further
  than ``divergence_tilt_deg`` from the vertical (its body axis e3 against the world's:
  ``acos(cos q2 cos q3)`` for ``R01 = Rz(q1) Rx(q2) Ry(q3)``), the plant failing
  (CVODES, the singularity cos q2 = 0) or the controller returning non-finite torques.
  The run stops there; the record ends at the last state reached, without NaN.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sphere_ocp.control.base import Controller, Plan, SolveLog, plan_feedforward, solve_log
from sphere_ocp.control.plant import Plant
from sphere_ocp.control.scenario import Scenario
from sphere_ocp.errors import SphereOcpError
from sphere_ocp.io import Column, write_csv
from sphere_ocp.schema import TIME_COLUMN, TORQUE_COLUMNS, wheel_columns
from sphere_ocp.state import N_STATE, STATE_NAMES, STATE_UNITS, XY

__all__ = ["RunRecord", "Segments", "control_grid", "platform_tilt", "run_closed_loop"]

#: Mesh times closer than this to a piece's end [s] do not split it.
_SPLIT_TOL = 1e-9


def platform_tilt(X) -> np.ndarray:
    """The platform's tilt from the vertical [rad] of states ``X`` (..., 18): the angle
    between its axis e3 and the world's, ``acos(cos q2 cos q3)``."""
    X = np.asarray(X, dtype=float)
    c = np.cos(X[..., 3]) * np.cos(X[..., 4])
    return np.arccos(np.clip(c, -1.0, 1.0))


def control_grid(t0: float, t_end: float, rate_hz: float) -> np.ndarray:
    """The control samples ``t0 + k / rate_hz`` up to ``t_end``, which ends the grid
    (a last, shorter step if the horizon is not a whole number of periods) [s]."""
    if not t_end > t0:
        raise ValueError(f"expected t_end > t0, got {t_end} and {t0}")
    n = int(math.floor((t_end - t0) * rate_hz + 1e-9))
    grid = t0 + np.arange(n + 1) / rate_hz
    if t_end - grid[-1] > _SPLIT_TOL:
        grid = np.r_[grid, t_end]
    else:
        grid[-1] = t_end
    return grid


@dataclass
class Segments:
    """The torques the plant received, piece by piece (a piece is a control step, or
    part of one when a mesh time or the delay's start splits it).

    Attributes
    ----------
    t, dt : (m,) arrays
        Start and length of each piece [s].
    tau : (m, 3) array
        The applied (saturated) torques [N m].
    saturated : (m, 3) bool array
        Whether each wheel's torque was clipped.
    """

    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dt: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    saturated: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=bool))


@dataclass
class RunRecord:
    """One closed-loop run, sampled at the control rate (rows ``k = 0 .. n-1``).

    Attributes
    ----------
    run : int
    controller, scenario : str
        Their names.
    t : (n,) [s]
    X, X_measured, X_plan : (n, 18)
        True, measured and planned states.
    tau_commanded : (n, 3) [N m]
        The controller's torques at each sample (the last row repeats the row before).
    tau_applied : (n, 3) [N m]
        What the plant received at the start of each step (saturated, delayed; the last
        row repeats the row before). :attr:`segments` has every piece.
    saturated : (n, 3) bool
        Whether a wheel's torque was clipped during the step.
    segments : Segments
    diverged : bool
    reason : str
        Why the run diverged ("" if not).
    errors : dict
        The plant's relative parameter errors.
    tau_max : float
        The saturation [N m].
    wall_time_s : float
    solves : SolveLog, optional
        The controller's online solves (NMPC); None for a controller without.
    """

    run: int
    controller: str
    scenario: str
    t: np.ndarray
    X: np.ndarray
    X_measured: np.ndarray
    X_plan: np.ndarray
    tau_commanded: np.ndarray
    tau_applied: np.ndarray
    saturated: np.ndarray
    segments: Segments
    diverged: bool
    reason: str
    errors: dict[str, float]
    tau_max: float
    wall_time_s: float
    solves: SolveLog | None = None

    @property
    def position_error(self) -> np.ndarray:
        """Distance of the shell centre from the plan's [m], (n,)."""
        d = self.X[:, XY] - self.X_plan[:, XY]
        return np.hypot(d[:, 0], d[:, 1])

    @property
    def tilt(self) -> np.ndarray:
        """The platform's tilt from the vertical [rad], (n,)."""
        return platform_tilt(self.X)

    def columns(self) -> list[Column]:
        """The CSV's columns ``(name, unit, values)``: the time, the true states (named as
        :data:`~sphere_ocp.state.STATE_NAMES`), the measured ones (``x_meas``, ...), the
        plan's position, the applied torques (``tau7`` ...), the commanded ones
        (``tau7_cmd`` ...), the saturation flags (``sat7`` ..., 0 or 1), the position
        error and the tilt."""
        states = list(enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)))
        cols: list[Column] = [(TIME_COLUMN, "s", self.t)]
        cols += [(n, u, self.X[:, i]) for i, (n, u) in states]
        cols += [(f"{n}_meas", u, self.X_measured[:, i]) for i, (n, u) in states]
        cols += [("x_plan", "m", self.X_plan[:, 0]), ("y_plan", "m", self.X_plan[:, 1])]
        cols += [(n, "N m", self.tau_applied[:, j]) for j, n in enumerate(TORQUE_COLUMNS)]
        cols += [(f"{n}_cmd", "N m", self.tau_commanded[:, j])
                 for j, n in enumerate(TORQUE_COLUMNS)]  # fmt: skip
        cols += [(n, "1", self.saturated[:, j].astype(float))
                 for j, n in enumerate(wheel_columns("sat"))]  # fmt: skip
        cols += [("e_xy", "m", self.position_error), ("tilt", "rad", self.tilt)]
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write the run as one CSV (:meth:`columns`; ``name [unit]`` headers)."""
        return write_csv(path, self.columns())


def run_closed_loop(
    plan: Plan,
    controller: Controller,
    scenario: Scenario,
    run: int = 0,
    *,
    t_end: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    compile: bool = True,
) -> RunRecord:
    """Track ``plan`` with ``controller`` on run ``run`` of ``scenario`` (the module
    describes the loop).

    Parameters
    ----------
    t_end : float, optional
        Where the run ends [s]; default the plan's end. Past it the plan's final state
        is the reference and its torque is zero.
    rtol, atol, compile
        The plant's integration (:class:`~sphere_ocp.control.plant.Plant`).

    Raises
    ------
    ConfigError
        If the run's perturbed robot is not valid (:meth:`Scenario.draw`).
    """
    start = time.perf_counter()
    draw = scenario.draw(run, plan)
    plant = Plant.from_draw(draw, plan.problem, rtol=rtol, atol=atol, compile=compile)
    grid = control_grid(plan.t0, plan.t_end if t_end is None else float(t_end), draw.rate_hz)
    n = len(grid)
    X_plan = plan.state(grid)
    X = np.zeros((n, N_STATE))
    Xm = np.zeros((n, N_STATE))
    cmd = np.zeros((n, 3))
    app = np.zeros((n, 3))
    sat = np.zeros((n, 3), dtype=bool)
    seg: list[tuple[float, float, np.ndarray, np.ndarray]] = []
    X[0] = X_plan[0]
    ff = plan_feedforward(controller)
    tau_max = plan.tau_max
    pending: deque[tuple[float, np.ndarray]] = deque()
    reason = ""
    last = n - 1
    stopped_in_step = False  # the last row has its own torques (the step it failed)
    controller.reset()
    for k in range(n):
        Xm[k] = draw.measure(X[k])
        if k == n - 1:
            break
        u = np.asarray(controller(float(grid[k]), Xm[k].copy()), dtype=float).reshape(3)
        if not np.all(np.isfinite(u)):
            reason = (f"the controller returned non-finite torques {u.tolist()} at "
                      f"t = {grid[k]:.3f} s (recorded as 0)")  # fmt: skip
            cmd[k] = np.where(np.isfinite(u), u, 0.0)
            app[k] = app[k - 1] if k else 0.0
            last, stopped_in_step = k, True
            break
        cmd[k] = u
        pending.append((float(grid[k]), u - plan.torque(grid[k])[0] if ff else u))
        source = pending.popleft() if len(pending) > draw.delay else None
        pieces = _pieces(plan, grid[k], grid[k + 1], source, ff, tau_max)
        app[k] = pieces[0][2]
        x = X[k]
        try:
            for a, b, tau, _ in pieces:
                x = plant.step(x, tau, a, b - a)
        except SphereOcpError as exc:
            reason = f"the plant failed: {exc}"
            last, stopped_in_step = k, True
            break
        seg += [(a, b - a, tau, flags) for a, b, tau, flags in pieces]
        sat[k] = np.any([flags for *_, flags in pieces], axis=0)
        X[k + 1] = x
        reason = _divergence(scenario, grid[k + 1], x, X_plan[k + 1])
        if reason:
            Xm[k + 1] = draw.measure(x)
            last = k + 1
            break
    rows = slice(0, last + 1)
    if last > 0 and not stopped_in_step:
        cmd[last], app[last], sat[last] = cmd[last - 1], app[last - 1], sat[last - 1]
    segments = Segments(
        t=np.array([s[0] for s in seg]),
        dt=np.array([s[1] for s in seg]),
        tau=np.array([s[2] for s in seg]).reshape(-1, 3),
        saturated=np.array([s[3] for s in seg], dtype=bool).reshape(-1, 3),
    )
    return RunRecord(
        run=draw.run,
        controller=str(getattr(controller, "name", type(controller).__name__)),
        scenario=scenario.name,
        t=grid[rows].copy(),
        X=X[rows].copy(),
        X_measured=Xm[rows].copy(),
        X_plan=X_plan[rows].copy(),
        tau_commanded=cmd[rows].copy(),
        tau_applied=app[rows].copy(),
        saturated=sat[rows].copy(),
        segments=segments,
        diverged=bool(reason),
        reason=reason,
        errors=dict(draw.errors),
        tau_max=tau_max,
        wall_time_s=time.perf_counter() - start,
        solves=solve_log(controller),
    )


def _pieces(
    plan: Plan,
    t0: float,
    t1: float,
    source: tuple[float, np.ndarray] | None,
    ff: bool,
    tau_max: float,
) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """The pieces ``(a, b, tau, saturated)`` of the step ``[t0, t1]`` (real time).

    ``source`` is the command applied now, ``(its sample time, its torques)``: the
    correction to the plan's torque with ``ff``, else the torques themselves; None
    before the first command arrives (the plan's torques).
    """
    if source is not None and not ff:
        raw = [(t0, t1, source[1])]
    else:
        s0 = t0 if source is None else source[0]  # the command's own time
        corr = np.zeros(3) if source is None else source[1]
        shift = t0 - s0
        mesh = plan.mesh
        inner = mesh[(mesh > s0 + _SPLIT_TOL) & (mesh < s0 + (t1 - t0) - _SPLIT_TOL)]
        cuts = [s0, *inner.tolist(), s0 + (t1 - t0)]
        raw = []
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            tau = corr + plan.torque(0.5 * (a + b))[0]
            raw.append((a + shift, b + shift, tau))
        raw[-1] = (raw[-1][0], t1, raw[-1][2])  # the step ends exactly at t1
    out = []
    for a, b, tau in raw:
        clipped = np.clip(tau, -tau_max, tau_max)
        out.append((float(a), float(b), clipped, np.abs(tau) > tau_max))
    return out


def _divergence(scenario: Scenario, t: float, x: np.ndarray, x_plan: np.ndarray) -> str:
    """Why the state ``x`` at ``t`` counts as diverged, or ""."""
    err = float(np.hypot(*(x[XY] - x_plan[XY])))
    if err > scenario.divergence_position_m:
        return (f"position error {err:.4g} m > {scenario.divergence_position_m:g} m "
                f"at t = {t:.3f} s")  # fmt: skip
    tilt = math.degrees(float(platform_tilt(x)))
    if tilt > scenario.divergence_tilt_deg:
        return (f"platform tilt {tilt:.4g} deg > {scenario.divergence_tilt_deg:g} deg "
                f"at t = {t:.3f} s")  # fmt: skip
    return ""
