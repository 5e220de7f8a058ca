"""The plant of a closed-loop run: the model's equations with the plant's own numbers.

A :class:`Plant` integrates the full-state ODE of :mod:`sphere_ocp.model.ode` with
CVODES, as :func:`sphere_ocp.sim.forward.simulate_sf` does (the same compiled ODE, time
scaled to [0, 1] per step), for its own robot, with two things the model does not have:

* **Wheel friction**, a torque on each wheel axis between the platform and the wheel,
  opposing the wheel's rate relative to the platform: the wheel feels
  ``tau_j - viscous_j q_{6+j}' - coulomb_j tanh(q_{6+j}' / eps)``. The smooth sign
  ``tanh(q'/eps)`` keeps the right-hand side differentiable for CVODES's Newton steps
  (``eps``: :data:`~sphere_ocp.control.scenario.COULOMB_EPS` by default).
* **A push**, a horizontal force ``F = (Fx, Fy)`` on the shell centre over a window.

How the push enters. By Kane's method a force ``F`` at a point P adds the generalised
force ``Q_i = F . dv_P/dv_i`` on each speed ``v_i``. The shell centre moves with
``(x', y', 0)`` (its height is constant), so its partial velocities are ``e_x`` for
``x'``, ``e_y`` for ``y'`` and zero for ``w2z`` and the wheel rates:
``Q_push = (Fx, Fy, 0, 0, 0, 0)``. The equations ``D(p) dv + C v + G = Q_tau + Q_push``
then give ``dv = forward_dynamics_sf(p, v, tau) + D(p)^-1 Q_push``, with ``D`` the mass
matrix of :func:`sphere_ocp.model.dynamics.sf_terms` (the one the forward dynamics
inverts). A force at the centre has no moment about it, so nothing else changes. The
tests check it two ways: the energy gained equals the force's work ``int F . (x', y')
dt``, and a short push on the robot at rest changes the generalised momentum ``D v`` by
the impulse ``(Jx, Jy, 0, 0, 0, 0)``.

A step that crosses the push's start or end is split there: each piece is integrated
with the force on or off, so the impulse is exact whatever the control rate. Pieces
without the push use an integrator without the push term (which costs a solve with
``D`` in CasADi's virtual machine), so a run without a push costs no more than the
model's own simulation.

The plant's numbers (robot, drive, friction, step length, torques, force) are the
integrator's parameters, so one integrator per setting and thread serves every plant
and every step.
"""

from __future__ import annotations

import threading
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from sphere_ocp.codegen import compile_function
from sphere_ocp.control.scenario import COULOMB_EPS, Push, RunDraw
from sphere_ocp.errors import SingularityError, SphereOcpError
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.dynamics import sf_terms, spd_solve
from sphere_ocp.model.ode import state_derivative_p
from sphere_ocp.model.params import N_DRIVE, N_PARAMS
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, model_of
from sphere_ocp.sim.checks import COS_MARGIN
from sphere_ocp.state import N_STATE, PLATFORM, Q2, SPEEDS, WHEEL_RATES

__all__ = ["Plant", "push_acceleration"]

#: Pieces shorter than this [s] are not integrated (a push edge a rounding away from a
#: step's end).
_MIN_PIECE = 1e-12

# The integrators, built once per thread and setting (a plant's numbers are their
# parameters, so every plant shares them; CVODES's memory is not shared across threads).
_INTEGRATORS = threading.local()


@lru_cache(maxsize=2)
def push_acceleration(drive: bool = False) -> ca.Function:
    """``dv_push(p, F, p_robot[, p_drive]) = D(p)^-1 (Fx, Fy, 0, 0, 0, 0)``: the speeds'
    extra rates under a horizontal force ``F`` (2,) [N] on the shell centre (the module
    says why)."""
    p = ca.SX.sym("p", 3)
    v = ca.SX.sym("v", 6)  # D does not depend on the speeds
    F = ca.SX.sym("F", 2)
    P = ca.SX.sym("p_robot", N_PARAMS)
    Pd = ca.SX.sym("p_drive", N_DRIVE) if drive else None
    D = sf_terms(p, v, P, drive=Pd)["D"]
    dv = spd_solve(D, ca.vertcat(F, ca.SX.zeros(4)))
    extra = [P, Pd] if drive else [P]
    names = ["p", "F", "p_robot", "p_drive"] if drive else ["p", "F", "p_robot"]
    return ca.Function("push_acceleration", [p, F, *extra], [ca.cse(dv)], names, ["dv"])


class Plant:
    """One run's plant: its robot (and drive), its wheel friction and its push.

    Parameters
    ----------
    robot : SphereRobot
        The plant's robot; with a drive, its rotors are simulated.
    viscous, coulomb : float or (3,)
        Wheel friction [N m s/rad], [N m] (wheels 7, 8, 9).
    coulomb_eps : float
        Width of the Coulomb friction's smooth sign [rad/s].
    push : Push or None
    rtol, atol : float
        CVODES tolerances (those of the certificate's re-simulation by default).
    compile : bool
        Evaluate the ODE as compiled C (the cached library the simulations share).
    """

    def __init__(
        self,
        robot: SphereRobot,
        *,
        viscous: ArrayLike = 0.0,
        coulomb: ArrayLike = 0.0,
        coulomb_eps: float = COULOMB_EPS,
        push: Push | None = None,
        rtol: float = 1e-10,
        atol: float = 1e-12,
        compile: bool = True,
    ):
        self.robot = robot
        self.viscous = np.broadcast_to(np.asarray(viscous, dtype=float), (3,)).copy()
        self.coulomb = np.broadcast_to(np.asarray(coulomb, dtype=float), (3,)).copy()
        self.coulomb_eps = float(coulomb_eps)
        if np.any(self.viscous < 0) or np.any(self.coulomb < 0) or not self.coulomb_eps > 0:
            raise ValueError("friction coefficients must be >= 0 and coulomb_eps > 0")
        self.push = push
        self._drive = robot.drive is not None
        p_model = [robot.p_robot] + ([robot.p_drive] if robot.p_drive is not None else [])
        self._p_tail = np.concatenate([*p_model, self.viscous, self.coulomb,
                                       [self.coulomb_eps]])  # fmt: skip
        self._setting = (self._drive, float(rtol), float(atol), bool(compile))
        self._free = _integrator(*self._setting, with_push=False)
        self._pushed: ca.Function | None = None  # taken on the first piece under the push

    @classmethod
    def from_draw(cls, draw: RunDraw, problem: OcpProblem | None = None, **options: Any) -> Plant:
        """The plant of a run's draw; ``problem`` (an OcpProblem) adds its motor's
        rotors if the plan modelled them."""
        robot = SphereRobot(draw.robot)
        if problem is not None:
            robot = model_of(problem, robot)
        return cls(robot, viscous=draw.viscous, coulomb=draw.coulomb,
                   coulomb_eps=draw.coulomb_eps, push=draw.push, **options)  # fmt: skip

    def friction_torque(self, wheel_rates) -> np.ndarray:
        """The friction on each wheel at rates ``wheel_rates`` (..., 3) [N m] (opposing)."""
        w = np.asarray(wheel_rates, dtype=float)
        return -self.viscous * w - self.coulomb * np.tanh(w / self.coulomb_eps)

    # ------------------------------------------------------------------ stepping
    def step(self, X, u, t: float, dt: float) -> np.ndarray:
        """The state ``dt`` after ``t`` from ``X`` (18,) under the torques ``u`` (3,) [N m]
        held over the step (the push on over its window; a step is split at its edges).

        Raises
        ------
        SingularityError
            The platform came near cos(q2) = 0.
        SphereOcpError
            CVODES failed, or the state is not finite.
        """
        x = np.asarray(X, dtype=float).ravel()
        u = np.asarray(u, dtype=float).ravel()
        if not (x.shape == (N_STATE,) and u.shape == (3,)):
            raise ValueError(f"expected X (18,) and u (3,), got {x.shape} and {u.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
            raise SphereOcpError(f"the plant's state or torques are not finite at t = {t:.3f} s")
        for a, b in self._pieces(t, t + dt):
            x = self._integrate(x, u, a, b)
        return x

    def _pieces(self, t0: float, t1: float) -> list[tuple[float, float]]:
        cuts = [t0, t1]
        if self.push is not None:
            cuts += [c for c in (self.push.time, self.push.t_end) if t0 < c < t1]
        cuts.sort()
        return [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b - a > _MIN_PIECE]

    def _integrate(self, x: np.ndarray, u: np.ndarray, a: float, b: float) -> np.ndarray:
        force = None if self.push is None else self.push.force_at(0.5 * (a + b))
        p = np.r_[u, b - a, self._p_tail]
        try:
            if force is not None and np.any(force):
                if self._pushed is None:
                    self._pushed = _integrator(*self._setting, with_push=True)
                res = self._pushed(x0=x, p=np.r_[p, force])
            else:
                res = self._free(x0=x, p=p)
        except RuntimeError as exc:
            c2 = float(np.cos(x[Q2]))
            if abs(c2) < 0.2:
                raise SingularityError(
                    f"the plant's integration failed at t = {a:.3f} s near cos(q2) = 0 "
                    f"(cos(q2) = {c2:.3g}): the platform has rolled about 90 deg"
                ) from None
            raise SphereOcpError(f"the plant's integration (CVODES) failed at t = {a:.3f} s: "
                                 f"{str(exc).splitlines()[0][:300]}") from None  # fmt: skip
        out = np.array(res["xf"], dtype=float).ravel()
        if not np.all(np.isfinite(out)):
            raise SphereOcpError(f"the plant's state is not finite at t = {b:.3f} s")
        c2 = float(np.cos(out[Q2]))
        if abs(c2) < COS_MARGIN:
            raise SingularityError(
                f"cos(q2) = {c2:.3g} at t = {b:.3f} s: the platform has rolled about 90 deg, "
                "where its angles are singular"
            )
        return out


def _integrator(
    drive: bool, rtol: float, atol: float, compile: bool, *, with_push: bool
) -> ca.Function:
    """The plant's CVODES integrator over a step scaled to [0, 1], parameters
    ``(u, h, p_robot[, p_drive], viscous, coulomb, eps[, F])``: built once per thread."""
    built = getattr(_INTEGRATORS, "built", None)
    if built is None:
        built = _INTEGRATORS.built = {}
    key = (drive, rtol, atol, compile, with_push)
    if key in built:
        return built[key]
    f = compile_function(state_derivative_p(drive), derivatives=1, compile=compile,
                         fallback=True)  # fmt: skip
    n_model = N_PARAMS + (N_DRIVE if drive else 0)
    X = ca.MX.sym("X", N_STATE)
    u = ca.MX.sym("u", 3)
    h = ca.MX.sym("h")
    P = ca.MX.sym("p_plant", n_model + 7)
    model = [P[:N_PARAMS], P[N_PARAMS:n_model]] if drive else [P[:N_PARAMS]]
    visc, coul, eps = P[n_model : n_model + 3], P[n_model + 3 : n_model + 6], P[n_model + 6]
    rates = X[WHEEL_RATES]
    tau = u - visc * rates - coul * ca.tanh(rates / eps)
    dX = f(X, tau, *model)
    par = [u, h, P]
    if with_push:
        F = ca.MX.sym("F", 2)
        dv = push_acceleration(drive)(X[PLATFORM], F, *model)
        dX = dX + ca.vertcat(ca.MX.zeros(SPEEDS.start), dv)
        par.append(F)
    dae = {"x": X, "p": ca.vertcat(*par), "ode": h * dX}
    name = "plant_push" if with_push else "plant"
    built[key] = ca.integrator(name, "cvodes", dae, 0.0, 1.0, {"abstol": atol, "reltol": rtol})
    return built[key]
