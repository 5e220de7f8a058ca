"""What a plan's pictures mark on the ground: keep-out zones with their margins,
via-points with their tolerances and the waypoints of a ``waypoints`` reference.

They are read from a result's own problem file (the mapping of ``problem.yaml``,
:attr:`sphere_ocp.results.ResultFiles.problem`) by :func:`from_problem_mapping`, or
from an :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem` by :func:`from_problem`. Keys
that are absent or malformed are skipped with a log line: a picture never fails
on them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphere_ocp.ocp.guess.obstacles import DEFAULT_MARGIN_M, DEFAULT_VIA_TOLERANCE_M

log = logging.getLogger(__name__)

ZONE_COLOUR = "0.45"
VIA_COLOUR = "tab:purple"
WAYPOINT_COLOUR = "tab:orange"


@dataclass(frozen=True)
class Zone:
    """A keep-out zone: centre, radius and margin [m]."""

    x: float
    y: float
    radius: float
    margin: float


@dataclass(frozen=True)
class Via:
    """A via-point: the point, its tolerance [m] and its time [s] (None: free)."""

    x: float
    y: float
    tolerance: float
    time: float | None = None


@dataclass(frozen=True)
class Annotations:
    """Everything a plan's pictures mark; ``R`` is the shell radius ``l + r`` [m], for
    the keep-out circle of the shell centre (None: not drawn)."""

    zones: tuple[Zone, ...] = ()
    via: tuple[Via, ...] = ()
    waypoints: tuple[tuple[float, float], ...] = ()
    R: float | None = None

    def __bool__(self) -> bool:
        return bool(self.zones or self.via or self.waypoints)


def _num(v: Any) -> float | None:
    if isinstance(v, bool):
        return None
    try:
        out = float(v)
    except (TypeError, ValueError):
        return None
    return out if math.isfinite(out) else None


def _point(item: Any) -> tuple[float, float] | None:
    if isinstance(item, Mapping):
        x, y = _num(item.get("x")), _num(item.get("y"))
    elif isinstance(item, (list, tuple)) and len(item) >= 2:
        x, y = _num(item[0]), _num(item[1])
    else:
        return None
    return None if x is None or y is None else (x, y)


def from_problem_mapping(problem: Mapping[str, Any] | None, R: float | None = None) -> Annotations:
    """The marks of a problem file's mapping: ``obstacles`` (``x``, ``y``, ``radius``,
    ``margin``; the default ``obstacle_margin``), ``via`` (``x``, ``y``, ``tolerance``,
    ``time``) and, under ``reference.kind: waypoints``, its ``points`` (``[x, y, ...]``
    or mappings with ``x`` and ``y``)."""
    if not isinstance(problem, Mapping):
        return Annotations(R=R)
    default = _num(problem.get("obstacle_margin"))
    default = DEFAULT_MARGIN_M if default is None else default
    zones = []
    for item in problem.get("obstacles") or []:
        p = _point(item)
        r = _num(item.get("radius")) if isinstance(item, Mapping) else None
        if p is None or r is None:
            log.info("skipping an obstacle the picture cannot read: %r", item)
            continue
        m = _num(item.get("margin"))
        zones.append(Zone(p[0], p[1], r, default if m is None else m))
    vias = []
    for item in problem.get("via") or []:
        p = _point(item)
        if p is None or not isinstance(item, Mapping):
            log.info("skipping a via-point the picture cannot read: %r", item)
            continue
        tol = _num(item.get("tolerance"))
        tol = DEFAULT_VIA_TOLERANCE_M if tol is None else tol
        vias.append(Via(p[0], p[1], tol, _num(item.get("time"))))
    waypoints = []
    ref = problem.get("reference")
    if isinstance(ref, Mapping) and ref.get("kind") == "waypoints":
        for item in ref.get("points") or []:
            p = _point(item)
            if p is not None:
                waypoints.append(p)
    return Annotations(tuple(zones), tuple(vias), tuple(waypoints), R)


def from_problem(problem: Any) -> Annotations:
    """The marks of an :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem` (its obstacles,
    via-points and, if its reference has them, waypoints)."""
    margin = float(getattr(problem, "obstacle_margin", DEFAULT_MARGIN_M))
    zones = tuple(
        Zone(o.x, o.y, o.radius, margin if o.margin is None else float(o.margin))
        for o in getattr(problem, "obstacles", ())
    )
    vias = tuple(Via(v.x, v.y, v.tolerance, v.time) for v in getattr(problem, "via", ()))
    waypoints: tuple[tuple[float, float], ...] = ()
    ref = getattr(problem, "reference", None)
    path = getattr(ref, "path", None)
    if path is not None and getattr(path, "kind", None) == "waypoints":
        waypoints = tuple(zip(map(float, path.x), map(float, path.y), strict=True))
    robot = getattr(problem, "robot", None)
    R = None if robot is None else float(robot.l + robot.r)
    return Annotations(zones, vias, waypoints, R)


def draw_on_plan(ax, ann: Annotations) -> None:
    """Mark ``ann`` on a plan view (x, y) [m]: each zone filled, its margin dashed and
    the keep-out circle of the shell centre (radius + R + margin) dotted; via-points as
    crosses in their tolerance circles; waypoints as diamonds."""
    from matplotlib.patches import Circle

    for i, z in enumerate(ann.zones):
        first = i == 0
        ax.add_patch(Circle((z.x, z.y), z.radius, color=ZONE_COLOUR, alpha=0.5, lw=0,
                            label="obstacle" if first else None))  # fmt: skip
        if z.margin > 0:
            ax.add_patch(Circle((z.x, z.y), z.radius + z.margin, fill=False, ls="--", lw=0.8,
                                ec=ZONE_COLOUR, label="margin" if first else None))  # fmt: skip
        if ann.R is not None:
            label = "keep-out of the shell centre" if first else None
            ax.add_patch(Circle((z.x, z.y), z.radius + ann.R + z.margin, fill=False, ls=":",
                                lw=0.8, ec="k", label=label))  # fmt: skip
    for i, v in enumerate(ann.via):
        ax.add_patch(Circle((v.x, v.y), v.tolerance, fill=False, ec=VIA_COLOUR, lw=0.8))
        label = "via-point" if i == 0 else None
        ax.plot([v.x], [v.y], "x", color=VIA_COLOUR, ms=6, label=label)
        if v.time is not None:
            ax.annotate(f"{v.time:g} s", (v.x, v.y), textcoords="offset points",
                        xytext=(4, 4), fontsize=7, color=VIA_COLOUR)  # fmt: skip
    if ann.waypoints:
        w = np.asarray(ann.waypoints)
        ax.plot(w[:, 0], w[:, 1], "D", color=WAYPOINT_COLOUR, ms=4, ls="none", label="waypoints")
    if ann:
        ax.autoscale_view()


def ground_circles(ann: Annotations, n: int = 48) -> list[tuple[np.ndarray, str, str]]:
    """Closed ground polylines (n + 1, 3) for a 3-D view, with a colour and a line
    style: each zone's edge (solid) and its margin (dashed), each via-point's
    tolerance circle."""
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    ring = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    out = []
    for z in ann.zones:
        c = np.array([z.x, z.y, 0.0])
        out.append((c + z.radius * ring, ZONE_COLOUR, "-"))
        if z.margin > 0:
            out.append((c + (z.radius + z.margin) * ring, ZONE_COLOUR, "--"))
    for v in ann.via:
        out.append((np.array([v.x, v.y, 0.0]) + max(v.tolerance, 0.02) * ring, VIA_COLOUR, "-"))
    return out
