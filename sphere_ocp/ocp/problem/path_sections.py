"""The ``reference`` section of a built-in path, typed: ``Circle(radius=0.5, speed=0.3)``.

Each class holds the problem file's keys of one reference kind, with the file's
defaults. A problem built with one parses it as that section (the path needs the
problem's fixed horizon, which sets its timing), so a bad value gets the file's
error. :meth:`PathSection.to_mapping` gives the section.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar


@dataclass(frozen=True)
class PathSection:
    """The timing and the placement every built-in path has.

    Parameters
    ----------
    speed : float
        Cruise speed along the path [m/s].
    ramp_s : float
        Length of each ramp [s].
    start, stop : {"rest", "rolling"}
        Start from rest (ramp up) or rolling at ``speed``; stop at rest or rolling.
    heading_deg : float
        Direction of the path's tangent at the start [deg].
    x0, y0 : float
        Start point [m].
    """

    kind: ClassVar[str] = ""
    speed: float
    ramp_s: float = 1.0
    start: str = "rest"
    stop: str = "rest"
    heading_deg: float = 0.0
    x0: float = 0.0
    y0: float = 0.0

    def to_mapping(self) -> dict[str, Any]:
        """The ``reference`` section: ``kind`` and every key that differs from the
        file's default (``speed`` always)."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "speed" or value != f.default:
                out[f.name] = value
        return out


@dataclass(frozen=True)
class Line(PathSection):
    """A straight line along ``heading_deg``."""

    kind: ClassVar[str] = "line"


@dataclass(frozen=True)
class Circle(PathSection):
    """A circle of ``radius`` [m], turning ``direction`` ("left" or "right")."""

    kind: ClassVar[str] = "circle"
    radius: float = 1.0
    direction: str = "left"


@dataclass(frozen=True)
class FigureEight(PathSection):
    """Gerono's lemniscate of lobe ``size`` [m] (the eight is 2 size long)."""

    kind: ClassVar[str] = "figure_eight"
    size: float = 1.0


@dataclass(frozen=True)
class LaneChange(PathSection):
    """A lane change of ``offset`` [m] (left positive) over ``transition`` [m] of
    forward travel, starting ``at`` [m]."""

    kind: ClassVar[str] = "lane_change"
    offset: float = 1.0
    transition: float = 2.0
    at: float = 0.5
