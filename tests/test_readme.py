"""The README's quick start is run as written, so it cannot rot."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def quickstart_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start.*?```(?:bash|sh)\n(.*?)```", text, re.S)
    assert block, "README has no quick-start code block"
    cmds = [ln.strip() for ln in block.group(1).splitlines()
            if ln.strip() and not ln.strip().startswith("#")]  # fmt: skip
    return cmds


def test_quickstart_is_two_commands():
    cmds = quickstart_commands()
    assert len(cmds) == 2
    assert "pip install" in cmds[0] and "sphere-ocp" in cmds[0]
    assert "pip install" in cmds[1] and "pytest" in cmds[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    assert quickstart_commands()[1] in ci


def _copy_tracked(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if files.returncode != 0:
        shutil.copytree(ROOT, dst, ignore=shutil.ignore_patterns(".venv", ".git", "out"))
        return
    for rel in files.stdout.splitlines():
        src = ROOT / rel
        if src.is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)


@pytest.mark.slow
def test_first_quickstart_command_in_fresh_venv(tmp_path):
    """Copy the project into tmp_path and run the README's first command there verbatim."""
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    src = tmp_path / "src"
    src.mkdir()
    _copy_tracked(src)
    cmd = quickstart_commands()[0]
    proc = subprocess.run(["bash", "-c", cmd], cwd=src, capture_output=True, text=True,
                          timeout=1200)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out_dirs = [p.parent for p in src.rglob("summary.json")]
    assert out_dirs, "the main job wrote no summary.json"
    summary = json.loads((out_dirs[0] / "summary.json").read_text())
    assert summary["success"] is True
