"""The problems of ``benchmarks/bench_random.py``, drawn at random from a seed.

The benchmark is only as good as its claim that its cases are what it says they are,
so every invariant is checked here from the problems themselves, with geometry of
its own, not from the figures the generator reports: the start-goal distance, the
zones (count, radii, one keep-out circle crossing the straight segment, found as a
root of the segment's quadratic in its parameter, the others near it, the ends clear
of all), the mesh from the route's polyline, the energy horizon against the robot's
minimum-time estimate, and the tracking references' centripetal acceleration
``|v x a| / |v|`` sampled from the parsed reference (a table's from its B-spline, so
a bound holds to 2 %). Then determinism: the same seed gives the same problems, and
case k does not depend on how many are drawn. Last, one tiny run of the command line
(one tracking case, no baseline) checks the format of the lines it prints.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from support.paths import ROOT, load_script

from sphere_ocp.model.params import load_robot
from sphere_ocp.ocp.guess.routes import route
from sphere_ocp.ocp.solving.min_time import minimum_time_estimate

BENCH = ROOT / "benchmarks" / "bench_random.py"
SEEDS = (5, 11)  # never the report's seeds


def _load():
    return load_script(BENCH, "bench_random_check")


@pytest.fixture(scope="module")
def bench():
    return _load()


@pytest.fixture(scope="module")
def obstacle_cases(bench):
    return {kind: [c for s in SEEDS for c in bench.generate(s, 25, kind)]
            for kind in ("time", "energy")}  # fmt: skip


def _segment_meets_disk(a, b, c, rho) -> bool:
    """|a + s (b - a) - c| = rho for some s in [0, 1] (both ends outside the disk)."""
    d, f = b - a, a - c
    A, B, C = d @ d, 2.0 * f @ d, f @ f - rho**2
    disc = B * B - 4.0 * A * C
    if disc < 0:
        return False
    roots = ((-B - math.sqrt(disc)) / (2 * A), (-B + math.sqrt(disc)) / (2 * A))
    return any(0.0 <= s <= 1.0 for s in roots)


def _distance_to_segment(a, b, c, n: int = 20001) -> float:
    """By sampling the segment (to 1e-4 of its length)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return float(np.min(np.linalg.norm(a + s * (b - a) - c, axis=1)))


def test_obstacle_layouts_are_what_the_benchmark_says(bench, obstacle_cases):
    counts, robots = set(), set()
    for case in obstacle_cases["energy"]:
        m = case.mapping
        assert "solver" not in m and "guess" not in m  # the task only
        robot = load_robot(m["robot"])
        R = robot.l + robot.r
        margin = m["obstacle_margin"]
        assert margin == 0.01
        a, b = np.zeros(2), np.array([m["final"]["x"], m["final"]["y"]])
        assert m["initial"] == {"preset": "zero"} and m["final"]["preset"] == "rest"
        assert 2.0 <= np.linalg.norm(b) <= 6.0
        zones = m["obstacles"]
        assert 1 <= len(zones) <= 6
        counts.add(len(zones))
        robots.add(m["robot"])
        crossing = 0
        for z in zones:
            c, rho = np.array([z["x"], z["y"]]), z["radius"] + R + margin
            assert 0.15 <= z["radius"] <= 0.4
            assert np.linalg.norm(c - a) > rho and np.linalg.norm(c - b) > rho
            assert _distance_to_segment(a, b, c) <= 1.5 + 1e-3
            crossing += _segment_meets_disk(a, b, c, rho)
        assert crossing >= 1, case.name
        assert 0.3 <= m["limits"]["tau_max"] <= 0.6
        assert m["limits"]["speed_max"] == 30.0 and m["limits"]["tilt_max_deg"] == 30.0
    assert counts == {1, 2, 3, 4, 5, 6}
    assert {os.path.basename(r) for r in robots} == {"robot_paper.yaml", "robot_compact.yaml"}


@pytest.mark.slow
def test_obstacle_mesh_and_energy_horizon_follow_the_route(bench, obstacle_cases, tmp_path):
    for case in obstacle_cases["energy"]:
        p = bench.build(case, tmp_path)
        pts = route(p)
        L = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        assert p.discretisation.N == max(40, math.ceil(12.0 * L - 1e-9)), case.name
        assert not p.horizon.free
        ratio = p.horizon.duration / minimum_time_estimate(p, L)
        assert 1.5 - 1e-9 <= ratio <= 2.5 + 1e-9, case.name
        assert p.cost.work == 1.0 and p.cost.copper_loss == 1.0 and p.cost.time == 0.0
        mot = p.motor
        assert (mot.name, mot.gearhead, mot.geared.ratio, mot.rotor_dynamics) == (
            "bldc_24v_30w", "planetary_2stage", 14.0, True)  # fmt: skip


def test_time_cases_share_the_energy_layouts(bench, obstacle_cases, tmp_path):
    for t_case, e_case in zip(obstacle_cases["time"], obstacle_cases["energy"], strict=True):
        keys = ("robot", "obstacles", "final", "initial", "limits", "discretisation")
        assert {k: t_case.mapping[k] for k in keys} == {k: e_case.mapping[k] for k in keys}
        assert set(t_case.mapping["horizon"]) == {"min", "max"}  # no horizon.guess
        assert "motor" not in t_case.mapping and "guess" not in t_case.mapping
    p = bench.build(obstacle_cases["time"][0], tmp_path)
    assert p.horizon.free and (p.horizon.t_min, p.horizon.t_max) == (0.5, 60.0)
    assert (p.cost.time, p.cost.effort) == (1.0, 1e-4)


@pytest.mark.slow
def test_tracking_references_stay_within_the_robots_centripetal_bound(bench, tmp_path):
    bound = {"robot_paper.yaml": 2.0, "robot_compact.yaml": 0.8}
    seen, share = set(), {name: 0.0 for name in bound}
    for case in bench.generate(SEEDS[0], 24, "track"):
        m = case.mapping
        assert "solver" not in m and "guess" not in m
        p = bench.build(case, tmp_path)
        ref = p.reference
        T = p.horizon.duration
        t = np.linspace(0.0, T, 8001)
        _, vel, acc = ref.motion(t)
        speed = np.hypot(*vel.T)
        a_c = np.abs(vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]) / np.maximum(speed, 1e-12)
        robot = os.path.basename(m["robot"])
        peak = float(np.max(a_c[speed > 1e-6])) / bound[robot]
        assert peak <= 1.02, case.name
        share[robot] = max(share[robot], peak)
        assert p.limits.tau_max == 1.0
        assert p.discretisation.N == math.ceil(T / 0.1 - 1e-9)
        shape = "table" if ref.kind == "table" else ref.path.kind
        if shape == "circle":
            assert 0.3 <= ref.path.radius <= 1.5
        if shape == "lane_change":
            assert 0.5 <= abs(ref.path.offset) <= 1.5
        seen.add((os.path.basename(m["robot"]), shape))
    assert len(seen) == 6  # every shape on both robots
    assert min(share.values()) >= 0.75  # the speeds are drawn up to the bound


@pytest.mark.slow
def test_short_tracking_paths_are_run_slow_enough_to_fit_their_ramps(bench):
    """A path too short to reach its drawn speed within its ramps (on seed 4242 one had
    2 ramps of 4.1 s in 8.1 s, which the path refuses) is run slower, so that every
    built-in path of the report seeds builds and holds its ramps."""
    for seed in (2027, 4242):
        for case in bench.generate(seed, 50, "track"):
            ref = case.mapping["reference"]
            if ref["kind"] == "csv":
                continue
            T = case.mapping["horizon"]["duration"]
            assert 2.0 * ref["ramp_s"] <= T + 1e-9, case.name
            assert 0.05 < ref["speed"] <= bench.SPEED_CAP


@pytest.mark.parametrize("kind", ["time", "energy", "track"])
@pytest.mark.slow
def test_generation_is_deterministic_and_case_k_ignores_the_count(bench, kind):
    four = bench.generate(SEEDS[1], 4, kind)
    assert four == bench.generate(SEEDS[1], 4, kind)
    assert bench.generate(SEEDS[1], 7, kind)[:4] == four
    assert bench.generate(SEEDS[1] + 1, 4, kind) != four


@pytest.mark.slow
def test_command_line_prints_a_line_per_case_and_the_table(tmp_path):
    rows = tmp_path / "rows.json"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, str(BENCH), "--seed", "1", "--count", "1", "--no-baseline",
         "--kind", "track", "--workdir", str(tmp_path / "work"), "--json", str(rows)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    out = proc.stdout.splitlines()
    case = [line for line in out if line.startswith("[")]
    assert len(case) == 1
    m = re.fullmatch(
        r"\[  1/1\] s1_track_00_paper_circle circle +V ([\d.]+) m/s a_c ([\d.]+) m/s\^2 "
        r"T ([\d.]+) s N (\d+) \| default (\S+) cert (yes|NO) it (\d+) t_solve ([\d.]+) s "
        r"build ([\d.]+) s wall ([\d.]+) s J (\S+)",
        case[0],
    )
    assert m, case[0]
    assert float(m.group(2)) <= 2.0 and int(m.group(4)) == math.ceil(float(m.group(3)) / 0.1)
    assert math.isfinite(float(m.group(11)))
    assert re.search(r"^certified +[01]/1$", proc.stdout, re.M)
    for label in ("iterations median", "iterations p90", "iterations max",
                  "t_solve_s median", "t_solve_s p90"):  # fmt: skip
        assert re.search(rf"^{label} +[\d.]+$", proc.stdout, re.M), label
    assert "baseline" not in proc.stdout.split("defaults:", 1)[1]
    data = json.loads(rows.read_text())
    assert [r["name"] for r in data["rows"]] == ["s1_track_00_paper_circle"]
    assert data["rows"][0]["default"]["iterations"] == int(m.group(7))
    assert (tmp_path / "work").is_dir()
