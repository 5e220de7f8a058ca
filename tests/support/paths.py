"""Paths of the repository's shipped files, and a loader of its scripts, for the tests."""

import importlib.util
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
ROBOT_PAPER_YAML = PROBLEMS / "robot_paper.yaml"


def load_script(path: Path, name: str) -> ModuleType:
    """Import the script at ``path`` (a benchmark, a table maker) as module ``name``."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
