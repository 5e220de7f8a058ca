"""``benchmarks/bench_condensed_floor.py`` runs against today's condensed evaluator.

The floor benchmark reaches into
:class:`sphere_ocp.ocp.transcriptions.condensed_eval.Evaluator` to time its kernels
alone; this runs it on a coarse S-curve so that a change of the evaluator that the
benchmark no longer matches fails here, not in a measurement run. It checks
that every figure the floor is built from is printed and finite; times are never
asserted.
"""

from __future__ import annotations

import math
import re

import pytest
from support.paths import ROOT, load_script

BENCH = ROOT / "benchmarks" / "bench_condensed_floor.py"


def _load():
    return load_script(BENCH, "bench_condensed_floor_check")


@pytest.mark.slow
def test_floor_benchmark_runs_on_a_coarse_mesh(capsys):
    module = _load()
    assert capsys.readouterr().out == ""  # importing it runs nothing
    module.run(module.PROBLEM, 20, repeats=1)
    out = capsys.readouterr().out
    assert "N = 20: s_curve_tracking" in out
    m = re.search(r"floor = IPOPT's own ([\d.]+) \+ kernels ([\d.]+) = ([\d.]+) s; "
                  r"with dense solves: ([\d.]+) \+ ([\d.]+) = ([\d.]+) s",
                  out)  # fmt: skip
    assert m, out
    own, kern, floor, own2, kern2, floor2 = (float(g) for g in m.groups())
    assert all(math.isfinite(v) and v > 0 for v in (own, kern, floor, kern2, floor2))
    assert own2 == own
    assert abs(floor - (own + kern)) <= 2e-3 and abs(floor2 - (own2 + kern2)) <= 2e-3
    for kernel in ("solve dZ/dy", "solve adjoint", "inverse (refresh)", "Hessian products"):
        assert re.search(rf"{re.escape(kernel)}\s+[\d.]+ us \|\s+[\d.]+ us", out), kernel
    counts = r"counts: \d+ Newton steps, \d+ refreshes, \d+ derivative and \d+ Hessian"
    assert re.search(counts, out)
