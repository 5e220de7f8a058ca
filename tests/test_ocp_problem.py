"""Problem files, validation and the collocation coefficients (no solves)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from sphere_ocp.cli import main
from sphere_ocp.errors import ConfigError
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.sections import Discretisation, Limits
from sphere_ocp.ocp.transcriptions.collocation import make_scheme

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _write(tmp_path: Path, data: dict, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _base() -> dict:
    return yaml.safe_load((PROBLEMS / "s_curve_tracking.yaml").read_text()) | {
        "robot": str(PROBLEMS / "robot_paper.yaml")
    }


@pytest.mark.parametrize(
    "name", ["s_curve_tracking", "s_curve_tracking_tight", "point_to_point_min_time"]
)
def test_problem_files_load(name):
    p = load_problem(PROBLEMS / f"{name}.yaml")
    assert p.name == name
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.name = "x"


def test_s_curve_problem_is_the_spec():
    p = load_problem(PROBLEMS / "s_curve_tracking.yaml")
    assert p.horizon.duration == 10.0 and not p.horizon.free
    assert (p.discretisation.scheme, p.discretisation.N, p.discretisation.degree) == (
        "radau",
        100,
        3,
    )
    assert (p.cost.tracking, p.cost.effort, p.limits.tau_max) == (1000.0, 0.01, 1.0)
    init = {c.name: c.lower for c in p.initial}
    assert all(c.lower == c.upper for c in p.initial) and len(init) == 18
    assert init["quat_w"] == 1.0 and init["dx"] == pytest.approx(0.2)
    assert init["dy"] == pytest.approx(0.1 * 0.4 * np.pi)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"costs": {}}, "costs"),
        ({"limits": {"tau_max": 1.0, "torque": 2}}, "limits.torque"),
        ({"initial": {"preset": "reference_start", "xx": 0.0}}, "initial.xx"),
        ({"discretisation": {"scheme": "euler"}}, "discretisation.scheme"),
        ({"discretisation": {"degree": 7}}, "discretisation.degree"),
        ({"limits": {"tau_max": -1}}, "limits.tau_max"),
        ({"reference": {"kind": "s_curve", "A3": 1}}, "reference.A3"),
        ({"horizon": {"duration": "long"}}, "horizon.duration"),
        ({"robot": {"r": 0.06, "bogus": 1}}, "robot.bogus"),
        ({"robot": "missing_robot.yaml"}, "robot"),
        ({"final": {"preset": "reference_start"}}, "final.preset"),
        ({"solver": {"nlp_solver": "snopt"}}, "solver.nlp_solver"),
    ],
)
def test_bad_keys_name_file_and_key(tmp_path, change, key):
    path = _write(tmp_path, _base() | change)
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == key
    assert str(path) in str(err.value)


def test_unknown_key_lists_allowed(tmp_path):
    path = _write(tmp_path, _base() | {"limits": {"tau_max": 1.0, "torque": 2}})
    with pytest.raises(ConfigError, match="allowed keys are: tau_max, speed_max"):
        load_problem(path)


def test_section_keys_are_the_dataclass_fields(tmp_path):
    """A section's keys are its dataclass's fields (``horizon.min`` and ``max`` the
    aliases of ``t_min`` and ``t_max``): a file key reaches its field, and an unknown
    key lists them all, in the fields' order."""
    import dataclasses

    from sphere_ocp.ocp.problem.sections import CostWeights, Horizon

    data = _base() | {"horizon": {"min": 1.0, "max": 9.0}, "cost": {"effort": 1.0, "time": 1.0}}
    data.pop("reference", None)
    data["initial"], data["final"] = {"preset": "zero"}, {"preset": "rest", "x": 1.0}
    p = load_problem(_write(tmp_path, data))
    assert (p.horizon.t_min, p.horizon.t_max) == (1.0, 9.0) and p.cost.time == 1.0
    assert [f.name for f in dataclasses.fields(Horizon)] == ["duration", "t_min", "t_max", "guess"]
    path = _write(tmp_path, _base() | {"cost": {"effrt": 1.0}})
    fields = ", ".join(f.name for f in dataclasses.fields(CostWeights))
    with pytest.raises(ConfigError, match=f"allowed keys are: {fields}"):
        load_problem(path)


def test_reference_csv(tmp_path):
    t = np.linspace(0, 10, 11)
    (tmp_path / "ref.csv").write_text(
        "t [s],x [m],y [m],q4 [rad]\n" + "\n".join(f"{a},{0.2 * a},0,0" for a in t) + "\n"
    )
    data = _base() | {
        "reference": {"kind": "csv", "file": "ref.csv"},
        "guess": {"kind": "reference"},
        "heading": {"kind": "shell_q4"},
    }
    p = load_problem(_write(tmp_path, data))
    assert p.reference.kind == "table"
    np.testing.assert_allclose(p.reference.evaluate([2.5])[0], [0.5, 0.0, 0.0])
    # a q4 column under the default heading of a CSV reference (spin) is refused
    del data["heading"]
    with pytest.raises(ConfigError) as err:
        load_problem(_write(tmp_path, data))
    assert err.value.key == "heading.kind" and "ref.csv" in str(err.value)


@pytest.mark.parametrize(
    "content",
    [
        None,
        "t [s],x [m]\n0,0\n1,1\n",
        "t [s],x [m],y [m]\n0,a,b\n",
        "t [s],x [m],y [m]\n1,0,0\n0,0,0\n",
    ],
)
def test_reference_csv_missing_or_malformed(tmp_path, content):
    if content is not None:
        (tmp_path / "ref.csv").write_text(content)
    path = _write(tmp_path, _base() | {"reference": {"kind": "csv", "file": "ref.csv"}})
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == "reference.file"


def test_cli_bad_problem_exit_2(tmp_path, capsys):
    path = _write(tmp_path, _base() | {"limits": {"tau_max": 1.0, "torque": 2}})
    rc = main(["solve", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "limits.torque" in err and str(path) in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_cli_bad_option_exit_2(tmp_path, capsys):
    rc = main(
        ["solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--out", str(tmp_path), "--N", "0"]
    )
    assert rc == 2
    assert "--N" in capsys.readouterr().err


def test_dataclass_validation():
    with pytest.raises(ConfigError):
        Discretisation(mesh=(0.0, 0.5, 1.0), N=3)
    with pytest.raises(ConfigError):
        Limits(tilt_max_deg=90.0)
    d = Discretisation(N=2, mesh=(0.0, 0.3, 1.0))
    np.testing.assert_allclose(d.fractions(), [0.0, 0.3, 1.0])


@pytest.mark.parametrize(
    ("name", "degree", "exact"),
    [("radau", 1, 0), ("radau", 2, 2), ("radau", 3, 4), ("radau", 5, 8), ("trapezoidal", 0, 1),
     ("hermite-simpson", 0, 3)],
)  # fmt: skip
def test_quadrature_order(name, degree, exact):
    """The weights integrate polynomials up to degree order - 1 exactly, and not beyond."""
    sc = make_scheme(name, degree)
    for k in range(exact + 1):
        assert sc.b @ sc.c_dyn**k == pytest.approx(1.0 / (k + 1), abs=1e-13)
    k = exact + 1
    assert abs(sc.b @ sc.c_dyn**k - 1.0 / (k + 1)) > 1e-6
    # The stage equations integrate the interpolating polynomial exactly.
    for k in range(sc.nd):
        np.testing.assert_allclose(sc.A @ sc.c_dyn**k, sc.c_state ** (k + 1) / (k + 1), atol=1e-13)
