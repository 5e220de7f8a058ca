"""Robot parameters: the paper's values, the YAML file and every refusal."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp import ConfigError, RobotParams
from sphere_ocp.model.params import PARAM_NAMES

ROOT = Path(__file__).resolve().parents[1]
PAPER_YAML = ROOT / "problems" / "robot_paper.yaml"


def _paper_mapping() -> dict:
    return yaml.safe_load(PAPER_YAML.read_text())


def test_yaml_loads_to_paper():
    assert RobotParams.from_yaml(PAPER_YAML) == RobotParams.paper()


def test_vector_roundtrip_and_order():
    p = RobotParams.paper()
    v = p.to_vector()
    assert len(v) == len(PARAM_NAMES) == 18
    assert v[0] == 0.06 and v[1] == 0.25 and v[2] == 0.20 and v[3] == 17.57
    assert v[6] == 0.78 and v[9] == 0.78 and v[11] == 0.78 and v[12] == 0.13
    assert (v[13], v[14]) == (0.001, 0.002)
    assert v[15] == pytest.approx(np.pi / 4) and v[17] == 9.81
    assert RobotParams.from_vector(v) == p


def _write(tmp_path, data) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


BAD_CASES = [
    ("unknown", {"mass": 3.0}, "mass", "unknown key"),
    ("missing", {"__drop__": "m2"}, "m2", "missing"),
    ("type", {"m1": "heavy"}, "m1", "expected a number"),
    ("bool", {"r": True}, "r", "expected a number"),
    ("neg mass", {"m3": -0.45}, "m3", "positive"),
    ("zero length", {"L1": 0.0}, "L1", "positive"),
    ("neg radius", {"r": -0.06}, "r", "positive"),
    ("asym J1", {"J_B1": [[0.78, 0.1, 0], [0, 0.78, 0], [0, 0, 0.78]]}, "J_B1", "symmetric"),
    ("indef J1", {"J_B1": [[0.78, 0, 0], [0, -0.1, 0], [0, 0, 0.78]]}, "J_B1", "positive definite"),
    ("aniso shell", {"J_B2": [[0.13, 0, 0], [0, 0.2, 0], [0, 0, 0.13]]}, "J_B2", "isotropic"),
    ("non-axisym wheel", {"J_B3": [0.001, 0.0015, 0.002]}, "J_B3", "axisymmetric"),
    ("L2", {"L2": 0.3}, "L2", "must equal l"),
    ("alpha 0", {"alpha_deg": 0}, "alpha_deg", "(0, 90)"),
    ("alpha 90", {"alpha_deg": 90.0}, "alpha_deg", "(0, 90)"),
    ("alpha 120", {"alpha_deg": 120.0}, "alpha_deg", "(0, 90)"),
]


@pytest.mark.parametrize("label,change,key,words", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_parameters_name_file_and_key(tmp_path, label, change, key, words):
    data = _paper_mapping()
    if "__drop__" in change:
        del data[change["__drop__"]]
    else:
        data.update(change)
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        RobotParams.from_yaml(path)
    msg = str(info.value)
    assert str(path) in msg and f"'{key}'" in msg and words in msg
    assert info.value.key == key


def test_equivalent_inertia_forms_accepted(tmp_path):
    data = _paper_mapping()
    data.update({"J_B2": [[0.13, 0, 0], [0, 0.13, 0], [0, 0, 0.13]]})
    data["J_B3"] = [0.001, 0.001, 0.002]
    data["J_B1"] = [0.78, 0.78, 0.78]
    assert RobotParams.from_yaml(_write(tmp_path, data)) == RobotParams.paper()


def test_not_a_mapping_and_missing_file(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        RobotParams.from_yaml(path)
    with pytest.raises(ConfigError, match="not found"):
        RobotParams.from_yaml(tmp_path / "nope.yaml")


@pytest.mark.slow
def test_cli_exits_2_without_traceback(tmp_path):
    data = _paper_mapping()
    data["m1"] = -1
    path = _write(tmp_path, data)
    proc = subprocess.run(
        [sys.executable, "-m", "sphere_ocp.cli", "paper", "--out", str(tmp_path / "o"),
         "--robot", str(path), "--duration", "0.1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(path) in lines[0] and "'m1'" in lines[0]
