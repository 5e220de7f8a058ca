"""The random layouts of ``benchmarks/bench_obstacles.py --random`` and the variants of
``--variants``.

They are the obstacle planner's cases that nobody tuned it on, so the layouts must be
what the benchmark says: reproducible from the seed, 1-5 zones, the start and the
target clear of every keep-out radius by 0.1 m, and valid problems with the suite's
settings. The distances are checked here from the drawn numbers, apart from the
generator's own test. Each variant must differ from its file in what its label says
and in nothing else.
"""

from __future__ import annotations

import math

import pytest
from support.paths import ROOT, load_script

BENCH = ROOT / "benchmarks" / "bench_obstacles.py"
R_PAPER = 0.25 + 0.06  # l + r of the paper's robot [m]


def _load():
    return load_script(BENCH, "bench_obstacles_check")


@pytest.fixture(scope="module")
def bench():
    return _load()


def test_layouts_are_reproducible_and_differ_between_seeds(bench):
    a = bench.random_layouts(6, seed=11, R=R_PAPER, margin=0.01)
    assert a == bench.random_layouts(6, seed=11, R=R_PAPER, margin=0.01)
    assert a != bench.random_layouts(6, seed=12, R=R_PAPER, margin=0.01)


def test_layouts_keep_the_ends_clear_of_every_zone(bench):
    layouts = bench.random_layouts(40, seed=3, R=R_PAPER, margin=0.01)
    counts = set()
    for lay in layouts:
        tx, ty = lay["target"]
        assert 3.0 <= tx <= 4.5 and -1.0 <= ty <= 1.0
        counts.add(len(lay["obstacles"]))
        for ob in lay["obstacles"]:
            assert 0.15 <= ob["radius"] <= 0.35
            keep_out = ob["radius"] + R_PAPER + 0.01
            # rounding the drawn numbers to 1 mm moves a distance by under 2 mm
            assert math.hypot(ob["x"], ob["y"]) > keep_out + 0.1 - 2e-3
            assert math.hypot(ob["x"] - tx, ob["y"] - ty) > keep_out + 0.1 - 2e-3
    assert counts == {1, 2, 3, 4, 5}  # 40 draws reach every count


def test_random_problems_take_the_suite_settings(bench):
    problems = bench._random_problems(("energy", "time"), 2, seed=5)
    layouts = bench.random_layouts(2, seed=5, R=R_PAPER, margin=0.01)
    assert [p.name for p in problems] == [
        f"{lay['name']}_{kind}" for kind in ("energy", "time") for lay in layouts
    ]
    energy, time_ = problems[0], problems[2]
    assert not energy.horizon.free and energy.horizon.duration == 10.0
    assert energy.motor is not None and energy.cost.copper_loss == 1.0
    assert time_.horizon.free and time_.cost.time == 1.0
    for p, lay in zip(problems, layouts * 2, strict=True):
        final = {c.name: c for c in p.final}
        assert final["x"].lower == final["x"].upper == lay["target"][0]
        assert final["y"].lower == final["y"].upper == lay["target"][1]
        assert [(o.x, o.y, o.radius) for o in p.obstacles] == [
            (o["x"], o["y"], o["radius"]) for o in lay["obstacles"]
        ]
        assert p.guess_kind == "inverse"  # the default, auto, without a reference


def _differences(a, b) -> set[str]:
    """The top-level fields of two OcpProblems that differ."""
    import dataclasses

    return {f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)}


@pytest.mark.parametrize("name", ["one_zone_time", "five_field_energy"])
def test_variants_change_what_their_label_says(bench, name):
    v = bench.variants(bench.SUITE / f"{name}.yaml")
    base = v["file"]
    assert list(v) == ["file", "N+10", "N+20", "compact", "tau_max 0.35",
                       "horizon x0.75", "horizon x1.25"]  # fmt: skip
    N = base.discretisation.N
    assert v["N+10"].discretisation.N == N + 10 and v["N+20"].discretisation.N == N + 20
    assert _differences(base, v["N+10"]) == {"discretisation"}
    compact = v["compact"]
    assert _differences(base, compact) == {"robot"}
    assert compact.robot.L1 == pytest.approx(0.1) and base.robot.L1 == pytest.approx(0.2)
    assert _differences(base, v["tau_max 0.35"]) == {"limits"}
    assert v["tau_max 0.35"].limits.tau_max == 0.35
    assert v["tau_max 0.35"].limits.tilt_max_deg == base.limits.tilt_max_deg
    h = base.horizon
    for label, f in (("horizon x0.75", 0.75), ("horizon x1.25", 1.25)):
        assert _differences(base, v[label]) == {"horizon"}
        hv = v[label].horizon
        assert hv.free == h.free
        if h.free:
            assert (hv.t_min, hv.t_max) == (h.t_min, h.t_max)
            assert hv.initial == pytest.approx(f * h.initial)
        else:
            assert hv.duration == pytest.approx(f * h.duration)
