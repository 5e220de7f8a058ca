"""Built-in reference paths of the shell centre: line, circle, figure-eight, lane change,
and a path through waypoints (:class:`WaypointPath`).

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
"""The built-in reference kinds of :class:`Path`."""
WAYPOINT_KIND = "waypoints"
"""The reference kind of :class:`WaypointPath`."""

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


class _Sampled:
    """Numbers from a path's ``symbolic(t)``: its Function, its values at times and its
    peaks, for :class:`Path` and :class:`WaypointPath` (each gives ``kind``,
    ``symbolic`` and ``horizon_s``)."""

    kind: str

    def symbolic(self, t):
        """``(pos, vel, acc)``: (2,) CasADi columns of t (an SX or MX scalar)."""
        raise NotImplementedError

    @property
    def horizon_s(self) -> float:
        """The duration of the path [s]."""
        raise NotImplementedError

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
        t = np.linspace(0.0, self.horizon_s, n)
        _, vel, acc = self.evaluate(t)
        return {
            "max_speed_m_s": float(np.max(np.hypot(*vel.T))),
            "max_accel_m_s2": float(np.max(np.hypot(*acc.T))),
        }


@dataclass(frozen=True)
class Path(_Sampled):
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

    @property
    def horizon_s(self) -> float:
        """The duration of the path [s] (its timing law's)."""
        return self.timing.duration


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


# ------------------------------------------------------------------------ waypoints
def _natural_spline(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Coefficients ``(a, b, c, d)`` per segment of the natural cubic spline through
    ``(u_i, y_i)``: ``y = a + b w + c w^2 + d w^3`` with ``w = u - u_i``; (n - 1, 4)."""
    n = len(u)
    h = np.diff(u)
    M = np.zeros(n)  # second derivatives; natural: zero at both ends
    if n > 2:
        A = np.zeros((n - 2, n - 2))
        rhs = 6.0 * (np.diff(y[1:]) / h[1:] - np.diff(y[:-1]) / h[:-1])
        for i in range(n - 2):
            A[i, i] = 2.0 * (h[i] + h[i + 1])
            if i > 0:
                A[i, i - 1] = h[i]
            if i < n - 3:
                A[i, i + 1] = h[i + 1]
        M[1:-1] = np.linalg.solve(A, rhs)
    a = y[:-1]
    b = np.diff(y) / h - h * (2.0 * M[:-1] + M[1:]) / 6.0
    c = M[:-1] / 2.0
    d = np.diff(M) / (6.0 * h)
    return np.column_stack([a, b, c, d])


def _segment_lengths(u: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """Arc length of each spline segment (Gauss-Legendre, 20 points: the speed is a
    smooth root of a quartic, so this is exact to rounding for these sizes)."""
    g, wg = np.polynomial.legendre.leggauss(20)
    out = np.zeros(len(u) - 1)
    for i, hi in enumerate(np.diff(u)):
        w = 0.5 * hi * (g + 1.0)
        dx = cx[i, 1] + 2 * cx[i, 2] * w + 3 * cx[i, 3] * w**2
        dy = cy[i, 1] + 2 * cy[i, 2] * w + 3 * cy[i, 3] * w**2
        out[i] = 0.5 * hi * float(np.sum(wg * np.hypot(dx, dy)))
    return out


def _hermite5(tau, u0, u1, v0h, v1h):
    """Quintic Hermite on [0, 1] with values u0, u1, slopes v0h, v1h (speed times the
    segment's duration) and zero second derivatives at both ends."""
    t3, t4, t5 = tau**3, tau**4, tau**5
    h1 = 10 * t3 - 15 * t4 + 6 * t5
    g0 = tau - 6 * t3 + 8 * t4 - 3 * t5
    g1 = -4 * t3 + 7 * t4 - 3 * t5
    return u0 + (u1 - u0) * h1 + v0h * g0 + v1h * g1


@dataclass(frozen=True)
class _Duration:
    """The horizon a waypoint path sets (what :class:`Timing` gives the other paths)."""

    duration: float


@dataclass(frozen=True)
class WaypointPath(_Sampled):
    """A smooth, time-parametrised path through waypoints ``(x, y)``.

    Geometry: the natural cubic spline (C2) through the points, in a parameter ``u``
    that is the arc length at every waypoint (the knots are set to the spline's own
    segment lengths, until they agree to 1e-13). Between the waypoints ``u`` is not exactly the
    arc length: ``|dP/du|`` varies about 1 (0.88 to 1.12 on the six points of
    ``problems/suite/waypoints.yaml``; :meth:`parameter_speed_range`), and so does
    the speed along the path about the timing's speed ``u'(t)``.

    Timing: on segment i, from waypoint i to i + 1, ``u(t)`` is the quintic Hermite
    with the waypoints' speeds ``v_i`` [m/s] and zero acceleration ``u''`` at both
    ends, so ``u''`` is continuous (zero at every waypoint) and bounded on every
    segment (:meth:`peak_figures` gives the path's largest acceleration).

    * With ``speeds`` (one per waypoint, the ends 0 for rest), segment i lasts
      ``T_i = 2 L_i / (v_i + v_{i+1})``: the speed then moves from ``v_i`` to
      ``v_{i+1}`` along a smoothstep (peak tangential acceleration
      ``1.5 |v_{i+1} - v_i| / T_i``).
    * With ``times`` (one per waypoint, from 0), the interior speeds are the harmonic
      means of the neighbouring segments' mean speeds ``L_i / T_i`` (Fritsch and
      Carlson's choice, which keeps ``u`` increasing for evenly paced times); the end
      speeds are the ones given (0 for rest).

    Parameters
    ----------
    x, y : tuple of float
        The waypoints [m] (two at least, consecutive ones apart).
    speeds : tuple of float
        Speed at each waypoint [m/s] (>= 0; interior ones > 0), or empty with ``times``.
    times : tuple of float
        Time at each waypoint [s] (0 first, increasing), or empty.
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    speeds: tuple[float, ...] = ()
    times: tuple[float, ...] = ()
    kind: str = WAYPOINT_KIND

    def __post_init__(self) -> None:
        n = len(self.x)
        if n < 2 or len(self.y) != n:
            raise ConfigError("expected two or more points (x, y)", key="points")
        xy = np.column_stack([self.x, self.y]).astype(float)
        if not np.all(np.isfinite(xy)):
            raise ConfigError("expected finite coordinates", key="points")
        gaps = np.hypot(*np.diff(xy, axis=0).T)
        if np.any(gaps <= 1e-9):
            i = int(np.argmax(gaps <= 1e-9))
            raise ConfigError(f"points {i} and {i + 1} coincide", key=f"points[{i + 1}]")
        if (
            bool(self.times) == bool(self.speeds)
            or (self.times and len(self.times) != n)
            or (self.speeds and len(self.speeds) != n)
        ):
            raise ConfigError("expected a time at every point, or a speed at every point",
                              key="points")  # fmt: skip
        if self.times:
            t = np.asarray(self.times, dtype=float)
            if abs(t[0]) > 1e-12 or not np.all(np.diff(t) > 0):
                raise ConfigError(f"expected times from 0, increasing; got {list(t)}",
                                  key="points")  # fmt: skip
        for i, v in enumerate(self.speeds):
            if not (math.isfinite(v) and v >= 0) or (0 < i < n - 1 and v <= 0):
                raise ConfigError(f"expected a speed > 0 (>= 0 at the ends), got {v!r}",
                                  key=f"points[{i}].speed")  # fmt: skip
        if self.speeds and any(
            self.speeds[i] + self.speeds[i + 1] <= 0 for i in range(n - 1)
        ):  # two points, both at rest
            raise ConfigError("a segment between two points at rest never ends", key="points")
        if self.times:
            tt, u = self.schedule
            uu = self._u_numeric(np.linspace(0.0, tt[-1], 40 * n + 1))
            if np.any(np.diff(uu) < -1e-12):
                raise ConfigError(
                    "these times make the path run backwards between points; space them "
                    "by the distances between the points, or give speeds", key="points",
                )  # fmt: skip

    # ---------------------------------------------------------------- geometry
    @cached_property
    def _spline(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knots ``u`` (the arc length at each waypoint) and the x and y coefficients."""
        x, y = np.asarray(self.x, dtype=float), np.asarray(self.y, dtype=float)
        u = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        for _ in range(100):  # a fixed point: converges linearly, ~1e-3 per round
            cx, cy = _natural_spline(u, x), _natural_spline(u, y)
            new = np.concatenate([[0.0], np.cumsum(_segment_lengths(u, cx, cy))])
            done = np.max(np.abs(new - u)) <= 1e-13 * new[-1]
            u = new
            if done:
                break
        return u, _natural_spline(u, x), _natural_spline(u, y)

    @property
    def length(self) -> float:
        """Length of the path [m] (the spline parameter at the last waypoint)."""
        return float(self._spline[0][-1])

    def parameter_speed_range(self, n: int = 2001) -> tuple[float, float]:
        """Least and largest ``|dP/du|`` along the path (1 for an exact arc length)."""
        u, cx, cy = self._spline
        s = np.linspace(0.0, u[-1], n)
        k = np.clip(np.searchsorted(u, s, side="right") - 1, 0, len(u) - 2)
        w = s - u[k]
        dx = cx[k, 1] + 2 * cx[k, 2] * w + 3 * cx[k, 3] * w**2
        dy = cy[k, 1] + 2 * cy[k, 2] * w + 3 * cy[k, 3] * w**2
        sp = np.hypot(dx, dy)
        return float(sp.min()), float(sp.max())

    # ------------------------------------------------------------------ timing
    @cached_property
    def schedule(self) -> tuple[np.ndarray, np.ndarray]:
        """Times [s] at the waypoints and their speeds [m/s] along ``u``."""
        u = self._spline[0]
        L = np.diff(u)
        if self.speeds:
            v = np.asarray(self.speeds, dtype=float)
            T = 2.0 * L / (v[:-1] + v[1:])
            return np.concatenate([[0.0], np.cumsum(T)]), v
        t = np.asarray(self.times, dtype=float)
        m = L / np.diff(t)
        v = np.zeros(len(t))
        v[1:-1] = 2.0 / (1.0 / m[:-1] + 1.0 / m[1:])
        return t, v

    @property
    def timing(self) -> _Duration:
        """The horizon the waypoints set (``timing.duration`` [s], as for a :class:`Path`)."""
        return _Duration(float(self.schedule[0][-1]))

    @property
    def duration(self) -> float:
        """The horizon the waypoints set [s]."""
        return self.timing.duration

    @property
    def horizon_s(self) -> float:
        """The duration of the path [s] (:attr:`duration`)."""
        return self.duration

    def _u_numeric(self, t: np.ndarray) -> np.ndarray:
        tt, v = self.schedule
        u = self._spline[0]
        k = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 2)
        T = tt[k + 1] - tt[k]
        tau = np.clip((t - tt[k]) / T, 0.0, 1.0)
        return _hermite5(tau, u[k], u[k + 1], v[k] * T, v[k + 1] * T)

    def _u(self, t):
        """``u(t)`` (CasADi), held at the ends outside the horizon."""
        tt, v = self.schedule
        u = self._spline[0]
        out = u[-1]
        for k in range(len(tt) - 2, -1, -1):
            T = float(tt[k + 1] - tt[k])
            tau = (t - float(tt[k])) / T
            piece = _hermite5(tau, float(u[k]), float(u[k + 1]), float(v[k] * T),
                              float(v[k + 1] * T))  # fmt: skip
            out = ca.if_else(t < float(tt[k + 1]), piece, out)
        return ca.if_else(t < 0.0, float(u[0]), out)

    def symbolic(self, t):
        """``(pos, vel, acc)``: (2,) CasADi columns of t (an SX or MX scalar)."""
        u, cx, cy = self._spline
        s = self._u(t)
        px, py = float(self.x[-1]), float(self.y[-1])
        for k in range(len(u) - 2, -1, -1):
            w = s - float(u[k])
            ex = cx[k, 0] + cx[k, 1] * w + cx[k, 2] * w**2 + cx[k, 3] * w**3
            ey = cy[k, 0] + cy[k, 1] * w + cy[k, 2] * w**2 + cy[k, 3] * w**3
            last = k == len(u) - 2
            px = ex if last else ca.if_else(s < float(u[k + 1]), ex, px)
            py = ey if last else ca.if_else(s < float(u[k + 1]), ey, py)
        pos = ca.vertcat(px, py)
        vel = ca.jacobian(pos, t)
        acc = ca.jacobian(vel, t)
        return pos, vel, acc
