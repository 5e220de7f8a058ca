"""Regenerate the suite's tabulated references (CSV, 100 Hz): spiral, rounded square and a
random smooth spline with a fixed seed.

Run from the repository root::

    python problems/suite/make_tables.py

Each path is a plane curve parametrised by arc length, run along the same timing law
as the built-in paths (:class:`sphere_ocp.sim.paths.Timing`: smooth start from rest,
cruise, smooth stop), and written with the ``t [s], x [m], y [m]`` header of a
reference file. The tests regenerate them and compare, so the files cannot drift.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np

from sphere_ocp.io import write_csv
from sphere_ocp.sim.paths import Timing

HERE = Path(__file__).resolve().parent


def _by_arc_length(pts: np.ndarray):
    """``P(s)`` by linear interpolation of a dense polyline (n, 2) in its arc length."""
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.r_[0.0, np.cumsum(seg)]
    return s[-1], lambda q: np.column_stack([np.interp(q, s, pts[:, i]) for i in (0, 1)])


def spiral(turns: float = 1.25, r0: float = 0.3, r1: float = 1.2) -> np.ndarray:
    """Archimedean spiral from radius r0 to r1, starting at the origin along +x."""
    th = np.linspace(0.0, 2 * math.pi * turns, 20001)
    r = r0 + (r1 - r0) * th / th[-1]
    # centre at (0, r0) so that the start is the origin with the tangent along +x
    return np.column_stack([r * np.sin(th), r0 - r * np.cos(th)])


def from_curvature(s: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """The plane curve (n, 2) from the origin along +x with curvature ``kappa(s)`` [1/m]."""
    ds = np.diff(s)
    heading = np.r_[0.0, np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)]
    mid = 0.5 * (heading[1:] + heading[:-1])
    return np.column_stack(
        [np.r_[0.0, np.cumsum(np.cos(mid) * ds)], np.r_[0.0, np.cumsum(np.sin(mid) * ds)]]
    )


def rounded_square(side: float = 1.6, corner: float = 1.0, laps: float = 1.0) -> np.ndarray:
    """A square with rounded corners, counter-clockwise from the origin.

    Each corner turns by 90 degrees over ``corner`` metres of arc with a raised-cosine
    curvature (peak pi / corner), so the curvature, and with it the lateral
    acceleration, is continuous.
    """
    per_side = side
    s = np.linspace(0.0, 4 * per_side * laps, 40001)
    kappa = np.zeros_like(s)
    for k in range(int(round(4 * laps))):
        c = (k + 0.5) * per_side
        u = (s - c) / corner
        bump = np.where(np.abs(u) < 0.5, np.cos(np.pi * u) ** 2, 0.0)
        kappa += (np.pi / corner) * bump
    return from_curvature(s, kappa)


def random_spline(seed: int = 7, length: float = 6.0, kappa_max: float = 1.2) -> np.ndarray:
    """A smooth random path: curvature a sum of four random sine modes (fixed seed)."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, length, 20001)
    kappa = np.zeros_like(s)
    for k in range(1, 5):
        amp, phase = rng.normal(0.0, 1.0 / k), rng.uniform(0, 2 * math.pi)
        kappa += amp * np.sin(2 * math.pi * k * s / length + phase)
    kappa *= kappa_max / np.max(np.abs(kappa))
    return from_curvature(s, kappa)


def table(pts: np.ndarray, timing: Timing) -> list[tuple[str, str, np.ndarray]]:
    """Columns of a reference CSV: the curve run along the timing law at 100 Hz."""
    total, P = _by_arc_length(pts)
    if timing.length > total + 1e-9:
        raise ValueError(f"the timing travels {timing.length:.3f} m, the curve has {total:.3f} m")
    t = np.linspace(0.0, timing.duration, int(round(timing.duration * 100)) + 1)
    ts = ca.SX.sym("t")
    s = np.array(ca.Function("s", [ts], [timing.symbolic(ts)]).map(len(t))(t[None, :])).ravel()
    xy = P(s)
    return [("t", "s", t), ("x", "m", xy[:, 0]), ("y", "m", xy[:, 1])]


TABLES = {
    "spiral.csv": (spiral, Timing(speed=0.3, duration=16.0, ramp_s=1.5)),
    "rounded_square.csv": (rounded_square, Timing(speed=0.35, duration=16.0, ramp_s=1.5)),
    "random_spline.csv": (random_spline, Timing(speed=0.4, duration=14.0, ramp_s=1.5)),
}


def main(out_dir: Path = HERE) -> list[Path]:
    """Write every table into ``out_dir``; return the paths."""
    paths = []
    for name, (curve, timing) in TABLES.items():
        paths.append(write_csv(Path(out_dir) / name, table(curve(), timing)))
    return paths


if __name__ == "__main__":
    for p in main():
        print(p)
