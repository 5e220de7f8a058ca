"""Every script of ``examples/`` runs at a coarse N and writes its figure, so that none
rots. Each runs as a user would run it, in its own process."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from support.paths import ROOT

pytestmark = pytest.mark.slow

EXAMPLES = ROOT / "examples"

#: Each script with its coarse arguments, and a line its output must have.
CASES = {
    "track_circle": (["--N", "40"], "Solve_Succeeded"),
    "min_time": (["--N", "20"], "t_f ="),
    "sizing_question": (["--N", "40", "--speeds", "0.3,0.5", "--runs", "2"], "answer: "),
    "c_export": (["--N", "30"], "C replay of"),
}
#: Examples run by a test of their own feature (tests/test_obstacles.py).
TESTED_ELSEWHERE = {"avoid_obstacles"}


def test_every_example_is_tested():
    """A script added to ``examples/`` gets its coarse arguments in CASES (or its own test)."""
    assert {p.stem for p in EXAMPLES.glob("*.py")} == set(CASES) | TESTED_ELSEWHERE


@pytest.mark.parametrize("name", sorted(CASES))
def test_example_writes_its_figure(tmp_path, name):
    args, expect = CASES[name]
    fig = tmp_path / f"{name}.png"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), *args, "--out", str(fig)],
                          cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert expect in proc.stdout
    assert fig.is_file() and fig.stat().st_size > 10_000
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_readme_shows_two_gallery_figures():
    text = (ROOT / "README.md").read_text()
    shown = re.findall(r"!\[[^]]*\]\((examples/figures/[^)]+\.png)\)", text)
    assert len(shown) >= 2
    assert all((ROOT / p).is_file() for p in shown)
