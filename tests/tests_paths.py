"""Paths of the repository's shipped files, for the tests."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
ROBOT_PAPER_YAML = PROBLEMS / "robot_paper.yaml"
