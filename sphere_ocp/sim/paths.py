"""Built-in reference paths of the shell centre: line, circle, figure-eight, lane change.

Each path is a plane curve ``P(s)`` of its travel ``s`` [m], run along a timing law
``s(t)``: the path's speed ``V``, reached from rest over ``ramp_s`` seconds with a
smooth (C2) ramp and brought back to rest the same way at the end of the horizon, or
held from the start (``start: rolling``) and to the end (``stop: rolling``). The ramp
is ``s'' = a_max * smoothstep``: the acceleration is continuous and zero at both
ends of the ramp, so the start and the stop are jerk-free in position.

Everything is written once in CasADi symbols of ``t`` (:meth:`Path.symbolic`), so the
velocity and the acceleration are exact derivatives, for the inverse-dynamics guess
(:mod:`sphere_ocp.sim.inverse`) as for the tracking cost.

Every path starts at the origin with its tangent along ``heading_deg`` (default 0:
the world's x axis), unless ``x0``/``y0`` are given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from sphere_ocp.errors import ConfigError

PATH_KINDS = ("line", "circle", "figure_eight", "lane_change")
"""The built-in reference kinds of this module."""

#: Arc length of one lap of Gerono's lemniscate x = a sin(th), y = a sin(th) cos(th),
#: in units of a (numerical quadrature, 1e-12).
_GERONO_LAP = 6.097223470105


def _smoothstep_integral(u):
    """``g(u) = u^3 - u^4 / 2`` on [0, 1]: g' is the smoothstep 3u^2 - 2u^3, g(1) = 1/2."""
    return u**3 - 0.5 * u**4


@dataclass(frozen=True)
class Timing:
    """The timing law ``s(t)`` of a path: speed, ramps and horizon.

    Parameters
    ----------
    speed : float
        Cruise speed V [m/s] along the path (> 0).
    duration : float
        Horizon T [s].
    ramp_s : float
        Length of each ramp [s]; with a rest start and a rest stop ``2 ramp_s <= T``.
    start, stop : {"rest", "rolling"}
        Start from rest (ramp up) or already rolling at V; stop at rest (ramp down)
        or still rolling at T.
    """

    speed: float
    duration: float
    ramp_s: float = 1.0
    start: str = "rest"
    stop: str = "rest"

    def __post_init__(self) -> None:
        for key in ("start", "stop"):
            if getattr(self, key) not in ("rest", "rolling"):
                raise ConfigError(
                    f"expected 'rest' or 'rolling', got {getattr(self, key)!r}", key=key
                )
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise ConfigError(f"expected a positive speed, got {self.speed!r}", key="speed")
        if not self.ramp_s > 0:
            raise ConfigError(f"expected a positive ramp, got {self.ramp_s!r}", key="ramp_s")
        ramps = (self.start == "rest") + (self.stop == "rest")
        if ramps * self.ramp_s > self.duration + 1e-12:
            raise ConfigError(
                f"{ramps} ramp(s) of {self.ramp_s:g} s do not fit in the horizon of "
                f"{self.duration:g} s",
                key="ramp_s",
            )

    @property
    def length(self) -> float:
        """Travel over the horizon [m]."""
        ramps = (self.start == "rest") + (self.stop == "rest")
        return self.speed * (self.duration - 0.5 * ramps * self.ramp_s)

    def symbolic(self, t):
        """``s(t)`` [m] (CasADi); C2, with ``s(0) = 0``."""
        V, Ta, T = self.speed, self.ramp_s, self.duration
        if self.start == "rest":
            up = V * Ta * _smoothstep_integral(ca.fmin(ca.fmax(t / Ta, 0), 1))
            s = ca.if_else(t < Ta, up, V * (t - 0.5 * Ta))
        else:
            s = V * t
        if self.stop == "rest":
            s_end = self.length
            tail = s_end - V * Ta * _smoothstep_integral(ca.fmin(ca.fmax((T - t) / Ta, 0), 1))
            s = ca.if_else(t > T - Ta, tail, s)
        return s


@dataclass(frozen=True)
class Path:
    """A built-in reference path: its kind, its sizes and its timing law.

    Parameters
    ----------
    kind : one of :data:`PATH_KINDS`
    timing : Timing
    radius : float
        ``circle``: radius [m]; ``figure_eight``: the lobe size ``a`` of Gerono's
        lemniscate ``(a sin th, a sin th cos th)`` (the eight is 2a long, a wide).
    offset : float
        ``lane_change``: lateral offset [m] (left positive).
    transition : float
        ``lane_change``: forward length [m] of the change of lane.
    at : float
        ``lane_change``: travel [m] at which the change starts.
    direction : {"left", "right"}
        ``circle``: turn to the left (counter-clockwise) or right.
    heading_deg : float
        Direction of the path's tangent at the start [deg].
    x0, y0 : float
        Start point [m].
    """

    kind: str
    timing: Timing
    radius: float = 1.0
    offset: float = 1.0
    transition: float = 2.0
    at: float = 0.5
    direction: str = "left"
    heading_deg: float = 0.0
    x0: float = 0.0
    y0: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in PATH_KINDS:
            raise ConfigError(f"expected one of {', '.join(PATH_KINDS)}, got {self.kind!r}",
                              key="kind")  # fmt: skip
        if self.direction not in ("left", "right"):
            raise ConfigError(f"expected 'left' or 'right', got {self.direction!r}",
                              key="direction")  # fmt: skip
        for key in ("radius", "transition"):
            if not getattr(self, key) > 0:
                raise ConfigError(f"expected a positive length, got {getattr(self, key)!r}",
                                  key=key)  # fmt: skip

    # ---------------------------------------------------------------- geometry
    def _local(self, s):
        """``P(s)`` in the path's own frame (start at 0, tangent along +x)."""
        if self.kind == "line":
            return s, 0 * s
        if self.kind == "circle":
            rho = self.radius
            d = 1.0 if self.direction == "left" else -1.0
            ang = s / rho
            return rho * ca.sin(ang), d * rho * (1 - ca.cos(ang))
        if self.kind == "figure_eight":
            a = self.radius
            th = 2 * math.pi * s / (_GERONO_LAP * a)
            # Gerono's lemniscate starts along (1, 1)/sqrt(2): turn it by -45 deg.
            gx, gy = a * ca.sin(th), a * ca.sin(th) * ca.cos(th)
            c = math.sqrt(0.5)
            return c * (gx + gy), c * (gy - gx)
        # lane change: forward travel s, lateral offset by a quintic smoothstep
        u = ca.fmin(ca.fmax((s - self.at) / self.transition, 0), 1)
        return s, self.offset * (10 * u**3 - 15 * u**4 + 6 * u**5)

    def symbolic(self, t):
        """``(pos, vel, acc)``: (2,) CasADi columns of t (an SX or MX scalar)."""
        s = self.timing.symbolic(t)
        lx, ly = self._local(s)
        h = math.radians(self.heading_deg)
        ch, sh = math.cos(h), math.sin(h)
        pos = ca.vertcat(self.x0 + ch * lx - sh * ly, self.y0 + sh * lx + ch * ly)
        vel = ca.jacobian(pos, t)
        acc = ca.jacobian(vel, t)
        return pos, vel, acc

    @cached_property
    def function(self) -> ca.Function:
        """``f(t) -> (pos, vel, acc)`` (SX), for numbers."""
        t = ca.SX.sym("t")
        pos, vel, acc = self.symbolic(t)
        return ca.Function(f"path_{self.kind}", [t], [pos, vel, acc], ["t"],
                           ["pos", "vel", "acc"])  # fmt: skip

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at times ``t``: three arrays (n, 2)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = self.function.map(len(t))(t[None, :])
        return tuple(np.array(o).T for o in out)  # type: ignore[return-value]

    def peak_figures(self, n: int = 2001) -> dict[str, float]:
        """Largest speed [m/s] and acceleration [m/s^2] over the horizon (sampled)."""
        t = np.linspace(0.0, self.timing.duration, n)
        _, vel, acc = self.evaluate(t)
        return {
            "max_speed_m_s": float(np.max(np.hypot(*vel.T))),
            "max_accel_m_s2": float(np.max(np.hypot(*acc.T))),
        }


def unit_gerono_lap(n: int = 200001) -> float:
    """Arc length of one lap of Gerono's lemniscate with a = 1 (check of the constant)."""
    th = np.linspace(0.0, 2 * math.pi, n)
    speed = np.hypot(np.cos(th), np.cos(2 * th))
    return float(np.trapezoid(speed, th))


def clamp_time(t, t0: float, t1: float):
    """``t`` held to ``[t0, t1]`` (CasADi), with derivative 1 on the closed interval.

    ``fmin(fmax(t, t0), t1)`` would give the derivative 1/2 at ``t0`` and ``t1`` (a
    tie's), halving a table's velocity and acceleration at both of its ends.
    """
    return ca.if_else(t < t0, t0, ca.if_else(t > t1, t1, t))


@dataclass(frozen=True)
class TablePath:
    """A tabulated path ``(t, x, y)`` as a smooth function of time, for the inverse guess.

    A cubic B-spline through the samples: its first and second derivatives are the
    velocity and the acceleration. Outside the table the time is clamped.
    """

    t: tuple[float, ...]
    x: tuple[float, ...]
    y: tuple[float, ...]

    def symbolic(self, t):
        """``(pos, vel, acc)``: (2,) CasADi columns of the MX symbol t."""
        tt = [float(v) for v in self.t]
        fx = ca.interpolant("ref_x", "bspline", [tt], [float(v) for v in self.x])
        fy = ca.interpolant("ref_y", "bspline", [tt], [float(v) for v in self.y])
        tc = clamp_time(t, tt[0], tt[-1])
        pos = ca.vertcat(fx(tc), fy(tc))
        vel = ca.jacobian(pos, t)
        acc = ca.jacobian(vel, t)
        return pos, vel, acc
