"""Generalisation: problems drawn at random from a seed, solved from the planner's
defaults, against a baseline of the former settings in the same run.

No setting of the planner was chosen on these cases. Each problem holds only the task
(robot, ends, zones, cost, horizon, mesh, limits): no ``solver:`` section, no
``guess:`` section, no ``horizon.guess``, so every solve shows what the defaults do.

Kinds (``--kind``), each drawn by :func:`generate` from ``numpy.random.default_rng(seed)``
one case after the other, so that case k is the same whatever ``--count``:

* ``time`` and ``energy``: obstacle layouts (:func:`obstacle_case`; the two kinds draw
  the same layouts from the same seed). From rest at the origin to rest at a goal
  2-6 m away in any direction, among 1-6 circular zones of radius 0.15-0.4 m: the
  first zone's keep-out circle (radius + R + margin, R = l + r) crosses the straight
  segment from start to goal, the others' centres lie within 1.5 m of it; start and
  goal stay 0.1 m clear of every keep-out circle and the route around the zones must
  exist (else the layout is drawn again). The paper's robot for even k, the compact
  one for odd k; ``tau_max`` 0.3-0.6 N m; the obstacle files' other limits
  (``speed_max`` 30 rad/s, ``tilt_max_deg`` 30, ``obstacle_margin`` 0.01 m). Mesh:
  :func:`mesh_intervals`, 12 intervals per metre of the route around the zones
  (:func:`sphere_ocp.ocp.guess.routes.route_length`), at least 40.

  - ``time``: a free horizon in [0.5, 60] s, cost ``time: 1``, ``effort: 1e-4`` (the
    obstacle files' ``*_time.yaml``);
  - ``energy``: positive work and copper loss of the motor ``bldc_24v_30w``
    (``planetary_2stage``, 14:1, rotor dynamics; as ``one_zone_energy.yaml``) over a
    fixed horizon of 1.5-2.5 times the robot's minimum-time estimate along the route
    (:func:`sphere_ocp.ocp.solving.min_time.minimum_time_estimate`, ``max(2 sqrt(D/A),
    D/V)``).

* ``track``: tracking maneuvers (:func:`track_case`) of the suite's reference kinds, in
  turn a circle (radius 0.3-1.5 m, one lap), a lane change (offset 0.5-1.5 m to
  either side over 1.5-3 m) and a random spline (the smooth spline through 4-6 random
  points, tabulated at 100 Hz in a CSV reference written to the work dir), on the
  paper's robot (even k) and the compact one (odd k, tilt limit 30 deg as in
  ``bench_suite.py``), ``tau_max`` 1 N m, cost ``tracking: 1000``, ``effort: 0.01``,
  a 0.1 s mesh. The speed is drawn so that the reference's centripetal acceleration
  peaks at 30-100 % of what the robot can sustain, 2 m/s^2 for the paper's robot and
  0.8 m/s^2 for the compact one (:data:`CENTRIPETAL_MAX`), and at most
  :data:`SPEED_CAP`; the ramps from and to rest are long enough that their
  tangential acceleration stays within half of that bound.

Each case is solved from the defaults (:func:`sphere_ocp.ocp.solving.solver.solve`,
certificate on), then by the BASELINE: ``solver.transcription: lifted``,
``solver.warm_start_fixed_time: true``, ``solver.mu_globalization: obj-constr-filter``
(IPOPT's own default) and ``discretisation.refine: false`` (left out,
with a note, where this version has no such key), judged by the same certificate.
Where the defaults ended on a refined mesh, the baseline is solved on that final mesh
(its fractions, ``N`` and degree), so that the objectives compare on the same mesh.

It prints a line per case as it finishes, then a table: the certified count;
iterations (all stages and refinement rounds) and ``t_solve_s`` (IPOPT's wall time,
summed the same way, plus the fixed-time stage's build and solve where a two-stage
free-horizon solve reports it), as median, 90th percentile and largest; the wall time
of each case's solve; and the objective against the baseline: the share of the cases
both certify where the default is equal or better (within 1e-6 relative), the worst
difference, and every worse case.

Run (``OPENBLAS_NUM_THREADS`` is set to 1 here, before numpy is imported, so that the
figures repeat)::

    python benchmarks/bench_random.py --seed 1 --count 10 --kind time
    python benchmarks/bench_random.py --seed 1 --count 10 --kind track --no-baseline
    python benchmarks/bench_random.py --seed 1 --kind energy --only 3 --json rows.json

``--jobs J`` solves J cases at a time in a process pool (the timings are then not
comparable to a serial run's). It prints figures and never fails on them.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # before numpy: repeatable figures

import argparse
import dataclasses
import json
import logging
import math
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from sphere_ocp.api import Problem
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import write_csv
from sphere_ocp.model.params import load_robot
from sphere_ocp.ocp.guess.routes import route_length
from sphere_ocp.ocp.guess.visibility import NoPathError
from sphere_ocp.ocp.problem.sections import Discretisation, Guess, SolverOptions
from sphere_ocp.ocp.solving.min_time import minimum_time_estimate
from sphere_ocp.ocp.solving.solver import solve
from sphere_ocp.sim.paths import Path as RefPath
from sphere_ocp.sim.paths import Timing, WaypointPath

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
ROBOTS = {"paper": PROBLEMS / "robot_paper.yaml", "compact": PROBLEMS / "robot_compact.yaml"}
"""The two robots, taken in turn (case k: ``ROBOT_ORDER[k % 2]``)."""
ROBOT_ORDER = ("paper", "compact")
KINDS = ("time", "energy", "track")

# --- obstacle layouts ----------------------------------------------------------
DISTANCE_M = (2.0, 6.0)
ZONES = (1, 6)
RADIUS_M = (0.15, 0.4)
NEAR_SEGMENT_M = 1.5
"""Largest distance of a zone's centre from the start-goal segment [m]."""
END_CLEARANCE_M = 0.1
"""Start and goal stay this far outside every keep-out circle [m]."""
TAU_MAX_NM = (0.3, 0.6)
OBSTACLE_LIMITS = {"speed_max": 30.0, "tilt_max_deg": 30.0}
OBSTACLE_MARGIN_M = 0.01
INTERVALS_PER_M = 12
MIN_INTERVALS = 40
TIME_HORIZON_S = (0.5, 60.0)
HORIZON_FACTOR = (1.5, 2.5)
"""The energy horizon in units of the minimum-time estimate."""
MOTOR = {
    "catalog": str(PROBLEMS / "motors.yaml"), "name": "bldc_24v_30w",
    "gearhead": "planetary_2stage", "ratio": 14, "rotor_dynamics": True,
}  # fmt: skip

# --- tracking --------------------------------------------------------------------
SHAPES = ("circle", "lane_change", "spline")
"""The tracking shapes, taken in turn (case k: ``SHAPES[k % 3]``)."""
CENTRIPETAL_MAX = {"paper": 2.0, "compact": 0.8}
"""The largest centripetal acceleration of a reference each robot is given [m/s^2]."""
CENTRIPETAL_SHARE = (0.3, 1.0)
"""The drawn peak centripetal acceleration, as a share of :data:`CENTRIPETAL_MAX`."""
SPEED_CAP = 1.2
"""Largest cruise speed of a reference [m/s]."""
TRACK_TILT_DEG = {"paper": None, "compact": 30.0}
TRACK_MESH_S = 0.1
TABLE_HZ = 100

BASELINE_SOLVER = {"transcription": "lifted", "warm_start_fixed_time": True,
                   "mu_globalization": "obj-constr-filter"}  # fmt: skip
REL_TOL = 1e-6
"""Objectives within this relative difference count as equal."""


class Case(NamedTuple):
    """One drawn problem: ``mapping`` holds its problem file's sections (relative file
    names are relative to the work dir), ``table`` the columns ``(t, x, y)`` of a CSV
    reference to write there as ``mapping["reference"]["file"]`` (or None), ``info`` the
    drawn figures (distance, route, estimate, speed, ...)."""

    name: str
    kind: str
    index: int
    robot: str
    mapping: dict
    table: tuple | None
    info: dict


# ------------------------------------------------------------------ generation
def mesh_intervals(route_m: float) -> int:
    """The mesh of an obstacle case: ``max(40, ceil(12 * route length))``."""
    return max(MIN_INTERVALS, math.ceil(INTERVALS_PER_M * route_m - 1e-9))


def _segment_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    f = float(np.clip(np.dot(c - a, d) / np.dot(d, d), 0.0, 1.0))
    return float(np.linalg.norm(c - (a + f * d)))


def _draw_zones(rng, goal: np.ndarray, R: float) -> list[dict]:
    """The zones of one layout (see the module docstring), their numbers rounded to
    1 mm and the conditions checked on the rounded numbers."""
    start = np.zeros(2)
    D = float(np.linalg.norm(goal))
    normal = np.array([-goal[1], goal[0]]) / D
    want = int(rng.integers(ZONES[0], ZONES[1] + 1))
    zones: list[dict] = []
    while len(zones) < want:
        r = round(float(rng.uniform(*RADIUS_M)), 3)
        rho = r + R + OBSTACLE_MARGIN_M
        first = not zones
        f = rng.uniform(0.25, 0.75) if first else rng.uniform(0.0, 1.0)
        off = rng.uniform(-rho, rho) if first else rng.uniform(-NEAR_SEGMENT_M, NEAR_SEGMENT_M)
        c = np.round(f * goal + off * normal, 3)
        dist = _segment_distance(c, start, goal)
        if (first and not dist < rho) or dist > NEAR_SEGMENT_M:
            continue
        if min(np.linalg.norm(c), np.linalg.norm(c - goal)) < rho + END_CLEARANCE_M:
            continue
        zones.append({"x": float(c[0]), "y": float(c[1]), "radius": r})
    return zones


def obstacle_case(rng, seed: int, k: int, kind: str) -> Case:
    """Case ``k`` of an obstacle kind (``time`` or ``energy``), drawn from ``rng``.

    Both kinds make the same draws, so that one seed gives them the same layouts."""
    robot_name = ROBOT_ORDER[k % 2]
    robot = load_robot(ROBOTS[robot_name])
    R = robot.l + robot.r
    tau_max = round(float(rng.uniform(*TAU_MAX_NM)), 3)
    factor = round(float(rng.uniform(*HORIZON_FACTOR)), 3)
    while True:
        D = rng.uniform(*DISTANCE_M)
        th = rng.uniform(-math.pi, math.pi)
        goal = np.round([D * math.cos(th), D * math.sin(th)], 3)
        zones = _draw_zones(rng, goal, R)
        if not DISTANCE_M[0] <= float(np.linalg.norm(goal)) <= DISTANCE_M[1]:
            continue
        common = {
            "robot": str(ROBOTS[robot_name]),
            "limits": {"tau_max": tau_max, **OBSTACLE_LIMITS},
            "obstacle_margin": OBSTACLE_MARGIN_M,
            "obstacles": zones,
            "initial": {"preset": "zero"},
            "final": {"preset": "rest", "x": float(goal[0]), "y": float(goal[1])},
        }
        energy = Problem(horizon={"duration": 1.0}, cost={"work": 1.0, "copper_loss": 1.0},
                         motor=dict(MOTOR), **common)  # fmt: skip
        try:
            route_m = route_length(energy)
        except NoPathError:
            continue
        break
    estimate = minimum_time_estimate(energy, route_m)
    if kind == "time":
        own = {"horizon": {"min": TIME_HORIZON_S[0], "max": TIME_HORIZON_S[1]},
               "cost": {"time": 1.0, "effort": 1e-4}}  # fmt: skip
    else:
        own = {"horizon": {"duration": factor * estimate},
               "cost": {"work": 1.0, "copper_loss": 1.0}, "motor": dict(MOTOR)}  # fmt: skip
    name = f"s{seed}_{kind}_{k:02d}_{robot_name}"
    mapping = {"name": name, **own, "discretisation": {"N": mesh_intervals(route_m)}, **common}
    info = {
        "distance_m": float(np.linalg.norm(goal)), "route_m": route_m, "zones": len(zones),
        "tau_max": tau_max, "estimate_s": estimate, "horizon_factor": factor,
    }  # fmt: skip
    return Case(name, kind, k, robot_name, mapping, None, info)


def _centripetal(vel: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """|v x a| / |v| of sampled (n, 2) velocities and accelerations [m/s^2]."""
    speed = np.hypot(*vel.T)
    cross = np.abs(vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0])
    return np.where(speed > 1e-9, cross / np.maximum(speed, 1e-300), 0.0)


def _peak_centripetal(path, n: int = 4001) -> float:
    """The largest centripetal acceleration of a path (sampled) [m/s^2]."""
    _, vel, acc = path.evaluate(np.linspace(0.0, path.horizon_s, n))
    return float(np.max(_centripetal(vel, acc)))


def _spline_points(rng) -> tuple[list[float], list[float]]:
    """4-6 points from the origin: steps of 0.8-1.5 m, each turning by up to 70 deg."""
    n = int(rng.integers(4, 7))
    heading = rng.uniform(-math.pi, math.pi)
    xs, ys = [0.0], [0.0]
    for _ in range(n - 1):
        step = rng.uniform(0.8, 1.5)
        xs.append(round(xs[-1] + step * math.cos(heading), 3))
        ys.append(round(ys[-1] + step * math.sin(heading), 3))
        heading += rng.uniform(-math.radians(70.0), math.radians(70.0))
    return xs, ys


def track_case(rng, seed: int, k: int) -> Case:
    """Case ``k`` of the tracking kind, drawn from ``rng`` (see the module docstring).

    The peak centripetal acceleration at unit cruise speed, ``c1`` [1/m], is measured
    on the path's geometry; the speed then is ``sqrt(a_c / c1)`` for the drawn ``a_c``
    (every path here scales its accelerations with the speed squared)."""
    robot_name = ROBOT_ORDER[k % 2]
    shape = SHAPES[k % len(SHAPES)]
    a_max = CENTRIPETAL_MAX[robot_name]
    a_c = float(rng.uniform(*CENTRIPETAL_SHARE)) * a_max
    heading = round(float(rng.uniform(-180.0, 180.0)), 1)
    table = None
    if shape == "circle":
        radius = round(float(rng.uniform(0.3, 1.5)), 3)
        direction = ("left", "right")[int(rng.integers(2))]
        geometry = {"kind": "circle", "radius": radius, "direction": direction}
        c1, length = 1.0 / radius, 2.0 * math.pi * radius
    elif shape == "lane_change":
        sign = (1.0, -1.0)[int(rng.integers(2))]
        geometry = {
            "kind": "lane_change", "offset": sign * round(float(rng.uniform(0.5, 1.5)), 3),
            "transition": round(float(rng.uniform(1.5, 3.0)), 3),
            "at": round(float(rng.uniform(0.3, 0.8)), 3),
        }  # fmt: skip
        length = geometry["at"] + geometry["transition"] + round(float(rng.uniform(0.5, 1.0)), 3)
        unit = RefPath("lane_change", Timing(speed=1.0, duration=length, start="rolling",
                                             stop="rolling"),
                       offset=geometry["offset"], transition=geometry["transition"],
                       at=geometry["at"])  # fmt: skip
        c1 = _peak_centripetal(unit)
    else:
        xs, ys = _spline_points(rng)
        speeds = (0.0, *[1.0] * (len(xs) - 2), 0.0)
        c1 = _peak_centripetal(WaypointPath(x=tuple(xs), y=tuple(ys), speeds=speeds))
        length = float("nan")
    V = min(math.sqrt(a_c / c1), SPEED_CAP)
    V = math.floor(V * 1000.0) / 1000.0
    ramp = max(1.0, math.ceil(10.0 * 3.0 * V / a_max) / 10.0)
    # A built-in path covers V (T - ramp) and needs its two ramps within T: a path too
    # short to reach V within its ramps (length / V < ramp) is run slower.
    while shape != "spline" and length / V < ramp and V > 0.05:
        V = math.floor(0.9 * V * 1000.0) / 1000.0
        ramp = max(1.0, math.ceil(10.0 * 3.0 * V / a_max) / 10.0)
    name = f"s{seed}_track_{k:02d}_{robot_name}_{shape}"
    if shape == "spline":
        path = WaypointPath(x=tuple(xs), y=tuple(ys), speeds=(0.0, *[V] * (len(xs) - 2), 0.0))
        T = path.duration
        t = np.linspace(0.0, T, int(round(T * TABLE_HZ)) + 1)
        pos, _, _ = path.evaluate(t)
        table = (tuple(float(v) for v in t), tuple(float(v) for v in pos[:, 0]),
                 tuple(float(v) for v in pos[:, 1]))  # fmt: skip
        reference: dict[str, Any] = {"kind": "csv", "file": f"{name}.csv"}
        peak = _peak_centripetal(path)
        extra = {"points": [[x, y] for x, y in zip(xs, ys, strict=True)]}
    else:
        T = math.ceil(10.0 * (length / V + ramp)) / 10.0
        reference = {**geometry, "speed": V, "ramp_s": ramp, "heading_deg": heading}
        kw = {k_: v for k_, v in geometry.items() if k_ != "kind"}
        path = RefPath(shape, Timing(speed=V, duration=T, ramp_s=ramp), **kw)
        peak = _peak_centripetal(path)
        extra = {"ramp_s": ramp}
    limits: dict[str, Any] = {"tau_max": 1.0}
    if TRACK_TILT_DEG[robot_name] is not None:
        limits["tilt_max_deg"] = TRACK_TILT_DEG[robot_name]
    mapping = {
        "name": name, "robot": str(ROBOTS[robot_name]), "horizon": {"duration": T},
        "discretisation": {"N": math.ceil(T / TRACK_MESH_S - 1e-9)}, "reference": reference,
        "cost": {"tracking": 1000.0, "effort": 0.01}, "limits": limits,
        "initial": {"preset": "reference_start"},
    }  # fmt: skip
    info = {"shape": shape, "speed_m_s": V, "centripetal_m_s2": peak,
            "centripetal_drawn_m_s2": a_c, "duration_s": T, **extra}  # fmt: skip
    return Case(name, "track", k, robot_name, mapping, table, info)


def generate(seed: int, count: int, kind: str) -> list[Case]:
    """The first ``count`` cases of ``kind`` drawn from ``default_rng(seed)``."""
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    rng = np.random.default_rng(seed)
    if kind == "track":
        return [track_case(rng, seed, k) for k in range(count)]
    return [obstacle_case(rng, seed, k, kind) for k in range(count)]


def build(case: Case, workdir: str | Path, **changes: Any) -> Problem:
    """The problem of ``case`` (its CSV reference written to ``workdir``), with whole
    sections replaced by ``changes``."""
    workdir = Path(workdir)
    if case.table is not None:
        t, x, y = case.table
        write_csv(workdir / case.mapping["reference"]["file"],
                  [("t", "s", t), ("x", "m", x), ("y", "m", y)])  # fmt: skip
    return Problem(base_dir=workdir, **{**case.mapping, **changes})


# --------------------------------------------------------------------- solving
def _solve(problem: Problem) -> dict[str, Any]:
    """Solve from the problem's settings; a row of figures (an error is a row too)."""
    t0 = time.perf_counter()
    try:
        r = solve(problem, verbose=False)
    except Exception as exc:  # a case that fails is reported, and the run goes on
        return {"status": f"error {type(exc).__name__}: {exc}".replace("\n", " ")[:160],
                "success": False, "certified": False, "failed": [], "iterations": None,
                "stages": {}, "t_solve_s": None, "t_build_s": None,
                "wall_s": time.perf_counter() - t0,
                "objective": None, "t_f": None, "N": None, "degree": None,
                "fractions": None}  # fmt: skip
    cert = r.certificate
    return {
        "status": r.status,
        "success": bool(r.success),
        "certified": bool(r.success and cert is not None and cert.passed),
        "failed": [] if cert is None else list(cert.failed),
        "iterations": int(r.iterations),
        "stages": {k: int(v) for k, v in r.stage_iterations.items()},
        "t_solve_s": float(r.t_solve_s) + float(r.stats.get("warm_start_s", 0.0)),
        "t_build_s": float(r.t_build_s),
        "wall_s": time.perf_counter() - t0,
        "objective": float(r.objective),
        "t_f": r.final_time,
        "N": int(r.N),
        "degree": int(r.degree),
        "fractions": [float(v) for v in r.t / r.final_time],
    }


def _on_start_mesh(row: dict, disc: Discretisation) -> bool:
    """True if a solve ended on the mesh it started from."""
    if row["N"] is None:
        return True  # no plan: nothing to move to
    if row["N"] != disc.N or (row["degree"] and row["degree"] != disc.degree):
        return False
    return bool(np.allclose(row["fractions"], disc.fractions(), rtol=0.0, atol=1e-12))


def _baseline(case: Case, workdir: Path, default: dict) -> tuple[Problem, str, str]:
    """The baseline's problem, which mesh it is on, and a note if ``refine`` is
    unknown to this version."""
    disc = dict(case.mapping["discretisation"])
    where = "start mesh"
    first = build(case, workdir)
    if not _on_start_mesh(default, first.discretisation):
        disc.update(N=default["N"], mesh=default["fractions"], degree=default["degree"])
        where = f"default's final mesh (N {default['N']}, degree {default['degree']})"
    try:
        return build(case, workdir, solver=dict(BASELINE_SOLVER),
                     discretisation={**disc, "refine": False}), where, ""  # fmt: skip
    except ConfigError as exc:
        if "refine" not in str(exc):
            raise
    note = "discretisation.refine is not a key of this version: the baseline leaves it out"
    return build(case, workdir, solver=dict(BASELINE_SOLVER), discretisation=disc), where, note


def run_case(case: Case, workdir: str | Path, baseline: bool = True) -> dict[str, Any]:
    """Solve ``case`` from the defaults (and the baseline): its row."""
    workdir = Path(workdir)
    row: dict[str, Any] = {"name": case.name, "kind": case.kind, "index": case.index,
                           "robot": case.robot, "info": case.info}  # fmt: skip
    try:
        problem = build(case, workdir)
    except Exception as exc:  # reported as the case's error
        row["default"] = {"status": f"error {type(exc).__name__}: {exc}"[:160],
                          "certified": False, "iterations": None, "t_solve_s": None,
                          "t_build_s": None, "wall_s": 0.0, "objective": None}  # fmt: skip
        if baseline:
            row["baseline"] = {**row["default"], "mesh": "no problem"}
        return row
    row["start_N"] = problem.discretisation.N
    row["default"] = _solve(problem)
    if baseline:
        pb, where, note = _baseline(case, workdir, row["default"])
        row["baseline"] = {**_solve(pb), "mesh": where}
        row["note"] = note
        a, b = row["default"]["objective"], row["baseline"]["objective"]
        if row["default"]["certified"] and row["baseline"]["certified"]:
            row["rel_diff"] = (a - b) / max(abs(b), 1e-12)
    for side in ("default", "baseline"):
        row.get(side, {}).pop("fractions", None)
    return row


def _run(job: tuple[Case, str, bool]) -> dict[str, Any]:
    return run_case(*job)


# -------------------------------------------------------------------- printing
def _fmt(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def _side(r: dict) -> str:
    it = r["iterations"]
    stages = "+".join(str(v) for v in r.get("stages", {}).values())
    its = "n/a" if it is None else (f"{it}" if not stages else f"{it} ({stages})")
    status = r["status"][: 120 if r["status"].startswith("error") else 40]
    return (f"{status} cert {'yes' if r['certified'] else 'NO'} it {its} "
            f"t_solve {_fmt(r['t_solve_s'], '.2f')} s build {_fmt(r['t_build_s'], '.2f')} s "
            f"wall {r['wall_s']:.2f} s "
            f"J {_fmt(r['objective'], '.8g')}")  # fmt: skip


def case_line(row: dict, i: int, n: int) -> str:
    """The line printed when a case finishes."""
    info = row["info"]
    if row["kind"] == "track":
        what = (f"{info['shape']:11s} V {info['speed_m_s']:.3f} m/s a_c "
                f"{info['centripetal_m_s2']:.2f} m/s^2 T {info['duration_s']:.1f} s")  # fmt: skip
    else:
        what = (f"zones {info['zones']} D {info['distance_m']:.2f} m route "
                f"{info['route_m']:.2f} m tau_max {info['tau_max']:.3f}")  # fmt: skip
        if row["kind"] == "energy":
            what += f" T {info['horizon_factor'] * info['estimate_s']:.2f} s"
    N = row.get("start_N", "n/a")
    line = f"[{i:3d}/{n}] {row['name']} {what} N {N} | default {_side(row['default'])}"
    if "baseline" in row:
        b = row["baseline"]
        line += f" | baseline {_side(b)} on {b['mesh']}"
        d = row.get("rel_diff")
        line += f" | diff {'n/a' if d is None else format(d, '+.2e')}"
    return line


def _spread(values: list[float]) -> tuple[float, float, float] | None:
    if not values:
        return None
    v = np.asarray(values, dtype=float)
    return float(np.median(v)), float(np.percentile(v, 90)), float(np.max(v))


def summary(rows: list[dict], baseline: bool) -> list[str]:
    """The final table's lines."""
    sides = ("default", "baseline") if baseline else ("default",)
    n = len(rows)
    lines = [f"{'':28s}" + "".join(f"{s:>14s}" for s in sides)]
    certified = (f"{sum(r[s]['certified'] for r in rows)}/{n}" for s in sides)
    lines.append(f"{'certified':28s}" + "".join(f"{c:>14s}" for c in certified))
    for key, label, spec in (("iterations", "iterations", ".0f"),
                             ("t_solve_s", "t_solve_s", ".2f"),
                             ("wall_s", "wall_s", ".2f")):  # fmt: skip
        stats = [_spread([r[s][key] for r in rows if r[s][key] is not None]) for s in sides]
        names = ("median", "p90", "max") if key != "wall_s" else ("median", "p90")
        for j, q in enumerate(names):
            cells = ("n/a" if st is None else format(st[j], spec) for st in stats)
            lines.append(f"{label + ' ' + q:28s}" + "".join(f"{c:>14s}" for c in cells))
    lines.append("(iterations and times over the cases that ran, certified or not)")
    if not baseline:
        return lines
    compared = [r for r in rows if r.get("rel_diff") is not None]
    if compared:
        good = [r for r in compared if r["rel_diff"] <= REL_TOL]
        worst = max(compared, key=lambda r: r["rel_diff"])
        lines.append(
            f"objective vs baseline: default equal or better (within {REL_TOL:g} relative) on "
            f"{len(good)} of {len(compared)} cases both certify "
            f"({100.0 * len(good) / len(compared):.0f} %); worst difference "
            f"{worst['rel_diff']:+.3e} ({worst['name']})"
        )
        for r in compared:
            if r["rel_diff"] > REL_TOL:
                lines.append(f"  worse: {r['name']} {r['rel_diff']:+.3e} (default "
                             f"{r['default']['objective']:.8g}, baseline "
                             f"{r['baseline']['objective']:.8g})")  # fmt: skip
    else:
        lines.append("objective vs baseline: no case that both certify")
    for r in rows:
        if r.get("rel_diff") is None:
            d, b = r["default"], r["baseline"]
            lines.append(f"  not compared: {r['name']} (default {d['status'][:40]}, cert "
                         f"{'yes' if d['certified'] else 'NO'}; baseline {b['status'][:40]}, "
                         f"cert {'yes' if b['certified'] else 'NO'})")  # fmt: skip
    return lines


def defaults_line() -> str:
    """The defaults this run solves with (they are whatever this version's are)."""
    s = dataclasses.asdict(SolverOptions())
    d = {k: v for k, v in dataclasses.asdict(Discretisation()).items() if k not in ("mesh", "N")}
    return f"defaults: solver {s}; discretisation {d}; guess {Guess().kind}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--count", type=int, default=10, help="cases to draw (default 10)")
    ap.add_argument("--kind", choices=KINDS, required=True)
    ap.add_argument("--no-baseline", action="store_true", help="solve the defaults only")
    ap.add_argument("--only", type=int, default=None, metavar="K", help="run case K only")
    ap.add_argument("--json", metavar="FILE", help="write the per-case rows to FILE")
    ap.add_argument("--jobs", type=int, default=1, help="cases solved at a time (default 1)")
    ap.add_argument("--workdir", metavar="DIR",
                    help="where the CSV references go (default: a temporary folder)")  # fmt: skip
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    baseline = not args.no_baseline
    count = args.count if args.only is None else max(args.count, args.only + 1)
    cases = generate(args.seed, count, args.kind)
    if args.only is not None:
        cases = cases[args.only : args.only + 1]
    print(f"bench_random: kind {args.kind}, seed {args.seed}, {len(cases)} case(s)"
          f"{'' if args.only is None else f' (case {args.only})'}, jobs {args.jobs}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")  # fmt: skip
    print(defaults_line())
    if baseline:
        print(f"baseline: solver {BASELINE_SOLVER}, discretisation.refine false; on the "
              "default's final mesh where it refined")  # fmt: skip
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(args.workdir) if args.workdir else Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        jobs = [(c, str(workdir), baseline) for c in cases]
        rows = []
        if args.jobs > 1:
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                for row in pool.map(_run, jobs):
                    rows.append(row)
                    print(case_line(row, len(rows), len(cases)), flush=True)
        else:
            for job in jobs:
                rows.append(_run(job))
                print(case_line(rows[-1], len(rows), len(cases)), flush=True)
    notes = sorted({r["note"] for r in rows if r.get("note")})
    for note in notes:
        print(f"note: {note}")
    print(f"== {args.kind}, seed {args.seed}: {len(rows)} case(s) in "
          f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
    for line in summary(rows, baseline):
        print(line)
    if args.json:
        out = {"seed": args.seed, "kind": args.kind, "count": count, "only": args.only,
               "defaults": defaults_line(), "baseline": baseline and BASELINE_SOLVER,
               "notes": notes, "rows": rows}  # fmt: skip
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"rows written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
