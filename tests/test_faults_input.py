"""Malformed and hostile input files: each gets one message naming the file and the key
(exit 2), in bounded time and memory.

* non-UTF-8 text, in every kind of YAML file and in a CSV;
* a key given twice (a problem's section, a robot's parameter, a catalog's motor);
* aliases that stand for gigabytes ("billion laughs"), recursive aliases, deep nesting;
* values whose repr is huge (messages quote them capped);
* reference and path tables too short for their cubic B-spline, or not covering the
  horizon (``reference.extend: hold`` opts in);
* a byte-order mark in a CSV or a YAML file;
* YAML 1.2 numbers (``1e-2``) and booleans (``yes`` is not ``true``);
* an empty problem, an integer of 400 digits, a file past the size cap.

Everything is written under ``tmp_path``; nothing here solves a plan.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from support.paths import PROBLEMS, ROBOT_PAPER_YAML, ROOT

from sphere_ocp import cli
from sphere_ocp.errors import ConfigError
from sphere_ocp.io import read_csv, write_csv
from sphere_ocp.model.catalog import load_catalog
from sphere_ocp.model.params import load_robot
from sphere_ocp.ocp.problem.inverse_source import load_inverse_source
from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.sweep.spec import load_sweep
from sphere_ocp.values import number
from sphere_ocp.yaml_io import read_yaml_mapping

TRACKING = PROBLEMS / "s_curve_tracking.yaml"
MAX_YAML_BYTES = 1024 * 1024
"""The size cap of a YAML file that docs/problem-files.md states (1 MiB)."""


def _tracking_text() -> str:
    """The shipped tracking problem, its robot named by an absolute path."""
    text = TRACKING.read_text(encoding="utf-8")
    return text.replace("robot: robot_paper.yaml", f"robot: {ROBOT_PAPER_YAML}")


def _problem(tmp_path: Path, text: str, name: str = "problem.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _with_reference(reference: str, horizon: str = "  duration: 10.0\n", cost: str = "") -> str:
    """The tracking problem with another reference section (and horizon, and cost)."""
    text = _tracking_text()
    head, rest = text.split("horizon:\n", 1)
    rest = rest.split("discretisation:", 1)[1]
    text = f"{head}horizon:\n{horizon}discretisation:{rest}"
    start, end = text.index("reference:"), text.index("cost:")
    text = text[:start] + reference + text[end:]
    if cost:
        start, end = text.index("cost:"), text.index("limits:")
        text = text[:start] + cost + text[end:]
    return text


def _table(path: Path, t: np.ndarray, bom: bool = False) -> Path:
    write_csv(path, [("t", "s", t), ("x", "m", 0.2 * t), ("y", "m", 0.0 * t)])
    if bom:
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    return path


def _sweep(tmp_path: Path, extra: str = "") -> Path:
    text = (
        f"name: s\nproblem: {PROBLEMS / 's_curve_sizing.yaml'}\n"
        "axes:\n  - name: s_curve.speed\n    values: [0.2, 0.4]\n" + extra
    )
    return _problem(tmp_path, text, "sweep.yaml")


def _one_line_exit_2(capsys, argv: list[str], *needles: str) -> str:
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err


# ------------------------------------------------------------------ 5: UTF-8 only
_LOADERS = {
    "problem": (lambda p: load_problem(p), lambda: _tracking_text()),
    "robot": (lambda p: load_robot(p), lambda: ROBOT_PAPER_YAML.read_text(encoding="utf-8")),
    "catalog": (
        lambda p: load_catalog(p),
        lambda: (PROBLEMS / "motors.yaml").read_text(encoding="utf-8"),
    ),
    "sweep": (
        lambda p: load_sweep(p),
        lambda: (
            f"name: s\nproblem: {PROBLEMS / 's_curve_sizing.yaml'}\n"
            "axes:\n  - name: s_curve.speed\n    values: [0.2, 0.4]\n"
        ),
    ),
}


@pytest.mark.parametrize("kind", sorted(_LOADERS))
def test_latin1_in_a_comment_is_refused_naming_the_file_and_line(tmp_path, kind):
    load, text = _LOADERS[kind]
    good = text()
    path = tmp_path / f"{kind}.yaml"
    path.write_bytes(good.encode("utf-8") + "# café\n".encode("latin-1"))
    with pytest.raises(ConfigError) as err:
        load(path)
    line = good.count("\n") + 1
    assert err.value.file == str(path)
    assert "not UTF-8" in str(err.value) and f"line {line}" in str(err.value)


def test_cli_latin1_problem_exits_2(tmp_path, capsys):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(_tracking_text().encode("utf-8") + b"# caf\xe9\n")
    _one_line_exit_2(capsys, ["solve", str(path), "--out", str(tmp_path / "out")],
                     str(path), "not UTF-8")  # fmt: skip
    assert not (tmp_path / "out").exists()


def test_latin1_csv_names_the_line(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_bytes(b"t [s],x [m],y [m]\n0,0,0\n1,0.2,0\n# caf\xe9\n")
    with pytest.raises(ValueError, match=r"ref\.csv: not UTF-8 text: byte 0xe9 on line 4"):
        read_csv(path)


# --------------------------------------------------------------- 6: no key twice
def test_two_cost_sections_are_refused(tmp_path, capsys):
    text = _tracking_text() + "cost:\n  tracking: 1.0\n"
    path = _problem(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if line.startswith("cost:")]
    assert err.value.key == "cost" and len(lines) == 2
    assert f"lines {lines[0]} and {lines[1]}" in err.value.reason
    _one_line_exit_2(capsys, ["solve", str(path), "--out", str(tmp_path / "out")],
                     "key 'cost'", "twice")  # fmt: skip


def test_robot_parameter_twice_is_refused(tmp_path):
    path = _problem(tmp_path, ROBOT_PAPER_YAML.read_text() + "m1: 5.0\n", "robot.yaml")
    with pytest.raises(ConfigError) as err:
        load_robot(path)
    assert err.value.key == "m1" and "twice" in err.value.reason


def test_catalog_motor_twice_is_refused(tmp_path):
    text = (PROBLEMS / "motors.yaml").read_text()
    head, rest = text.split("motors:\n", 1)
    second = (
        "  brushed_12v_10w:\n    k_t: 0.1\n    R_m: 1.0\n    V: 12.0\n    I_max: 1.0\n"
        "    continuous_torque: 0.01\n    max_speed: 100.0\n    rotor_inertia: 1.0e-7\n"
        "    price: 1\n"
    )
    path = _problem(tmp_path, f"{head}motors:\n{second}{rest}", "catalog.yaml")
    with pytest.raises(ConfigError) as err:
        load_catalog(path)
    assert err.value.key == "motors.brushed_12v_10w" and "twice" in err.value.reason


def test_catalog_names_that_become_equal_are_refused(tmp_path):
    """The keys 1 and "1" differ in YAML but name the same motor."""
    data = yaml.safe_load((PROBLEMS / "motors.yaml").read_text())
    entry = next(iter(data["motors"].values()))
    data["motors"] = {1: entry, "1": entry}
    path = _problem(tmp_path, yaml.safe_dump(data), "catalog.yaml")
    with pytest.raises(ConfigError) as err:
        load_catalog(path)
    assert err.value.key == "motors.1" and "twice" in err.value.reason


def test_a_key_twice_inside_a_list_names_its_path(tmp_path):
    text = _tracking_text() + "obstacles:\n  - {x: 1, y: 0, radius: 0.1}\n  - {x: 2, x: 3}\n"
    with pytest.raises(ConfigError) as err:
        load_problem(_problem(tmp_path, text))
    assert err.value.key == "obstacles[1].x"


def test_merge_keys_may_be_overridden(tmp_path):
    path = _problem(tmp_path, "a: &a {x: 1, y: 2}\nb:\n  <<: *a\n  x: 5\n", "m.yaml")
    assert read_yaml_mapping(path)["b"] == {"x": 5, "y": 2}
    path = _problem(tmp_path, "b:\n  x: 1\n  x: 5\n", "m.yaml")
    with pytest.raises(ConfigError, match="on lines 2 and 3"):
        read_yaml_mapping(path)


# ------------------------------------------------------------- 7: aliases bounded
def _bomb(levels: int = 9) -> str:
    """A flow list whose last item stands for 9**levels strings ("billion laughs")."""
    items = ['&a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        items.append(f"&a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "[" + ", ".join(items) + "]"


def _limit_memory() -> None:
    # The bomb expanded would take gigabytes: fail fast instead of swapping.
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


@pytest.mark.parametrize("where", ["name", "tau_max"])
@pytest.mark.slow
def test_alias_bomb_is_refused(tmp_path, where):
    text = _tracking_text()
    if where == "name":
        text = text.replace("name: s_curve_tracking", f"name: {_bomb()}")
    else:
        text = text.replace("tau_max: 1.0 ", f"tau_max: {_bomb()} ")
    path = _problem(tmp_path, text)
    assert len(text) < 2000
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    argv = [sys.executable, "-m", "sphere_ocp.cli", "solve", str(path), "--out",
            str(tmp_path / "out")]  # fmt: skip
    # A generous timeout: the refusal takes well under a second, the old hang forever.
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env,
                          preexec_fn=_limit_memory)  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "aliases repeat more than" in proc.stderr and str(path) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_aliases_are_bounded_by_what_they_repeat(tmp_path):
    path = _problem(tmp_path, f"a: {_bomb(6)}\n", "a.yaml")
    with pytest.raises(ConfigError) as err:
        read_yaml_mapping(path)
    assert "aliases repeat more than 100000 characters" in str(err.value)
    assert err.value.file == str(path) and "(line 1)" in str(err.value)
    # a few aliases of a small anchor are read
    text = "robot: &r {m1: 1.0, m2: 2.0}\nother: *r\nlist: [*r, *r]\n"
    data = read_yaml_mapping(_problem(tmp_path, text, "a.yaml"))
    assert data["other"] == data["list"][1] == {"m1": 1.0, "m2": 2.0}


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("a: &a [1, *a]\n", "inside its own anchor"),
        ("a: &a {b: *a}\n", "inside its own anchor"),
        ("a: " + "[" * 150 + "]" * 150 + "\n", "deeper than 100"),
        (
            "a: &a " + "[" * 60 + "]" * 60 + "\nb: " + "[" * 60 + "*a" + "]" * 60 + "\n",
            "deeper than 100",
        ),
        ("a: " + "9" * 5000 + "\n", "too long to read"),
        ("a: 2024-13-45\n", "month must be in 1..12"),
    ],
)
def test_recursive_deep_or_unreadable_values_are_refused(tmp_path, text, needle):
    path = _problem(tmp_path, text, "a.yaml")
    with pytest.raises(ConfigError) as err:
        read_yaml_mapping(path)
    assert needle in str(err.value) and err.value.file == str(path)
    assert "line " in str(err.value)


def test_messages_quote_values_capped():
    with pytest.raises(ConfigError) as err:
        number(["x" * 1000] * 100_000, "limits.tau_max")
    assert err.value.key == "limits.tau_max" and len(str(err.value)) < 200
    with pytest.raises(ConfigError) as err:
        number(10**5000, "limits.tau_max")
    assert "<an integer of 5001 digits>" in str(err.value)
    big = ConfigError("x" * 10**6, file="f.yaml", key="k" * 10**6)
    assert len(str(big)) < 1500 and len(big.key) <= 200


# ----------------------------------------------------- 9: tables of too few rows
@pytest.mark.parametrize("rows", [2, 3])
def test_reference_table_of_few_rows_is_refused(tmp_path, capsys, rows):
    _table(tmp_path / "ref.csv", np.linspace(0.0, 10.0, rows))
    path = _problem(tmp_path, _with_reference("reference:\n  kind: csv\n  file: ref.csv\n"))
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == "reference.file"
    assert f"at least 4 rows of t, x, y (its cubic B-spline), got {rows}" in err.value.reason
    _one_line_exit_2(capsys, ["solve", str(path), "--out", str(tmp_path / "out")],
                     "at least 4 rows")  # fmt: skip
    # four rows are enough
    _table(tmp_path / "ref.csv", np.linspace(0.0, 10.0, 4))
    p = load_problem(path)
    assert len(p.reference.t) == 4
    pos, _, acc = p.reference.motion([0.0, 5.0])
    assert np.all(np.isfinite(acc)) and pos[1, 0] == pytest.approx(1.0)


def test_path_csv_of_two_rows_is_refused(tmp_path, capsys):
    path = _table(tmp_path / "path.csv", np.array([0.0, 5.0]))
    with pytest.raises(ConfigError) as err:
        load_inverse_source(path)
    assert err.value.key == "t" and "at least 4 rows" in err.value.reason
    _one_line_exit_2(capsys, ["inverse", str(path), "--out", str(tmp_path / "out")],
                     str(path), "at least 4 rows")  # fmt: skip


# ------------------------------------------------------ 10: byte-order marks
def test_byte_order_mark_in_csv_and_yaml(tmp_path):
    t = np.linspace(0.0, 10.0, 101)
    plain = _table(tmp_path / "plain.csv", t)
    marked = _table(tmp_path / "marked.csv", t, bom=True)
    assert marked.read_bytes().startswith(b"\xef\xbb\xbf")
    cols = read_csv(marked)
    assert list(cols) == ["t", "x", "y"]
    np.testing.assert_array_equal(cols["t"], read_csv(plain)["t"])
    text = _with_reference("reference:\n  kind: csv\n  file: marked.csv\n")
    path = tmp_path / "problem.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    p = load_problem(path)
    assert p.reference.t == tuple(cols["t"]) and p.name == "s_curve_tracking"
    assert read_yaml_mapping(path) == read_yaml_mapping(_problem(tmp_path, text, "plain.yaml"))


# ------------------------------------------------ 11: YAML 1.2 numbers, booleans
def test_yaml_12_floats(tmp_path):
    text = "a: 1e-2\nb: 1e0\nc: 1E5\nd: .5\ne: -1.5e+3\nf: 1.0e5\ng: 12\nh: '1e-2'\n"
    data = read_yaml_mapping(_problem(tmp_path, text, "n.yaml"))
    assert data == {"a": 0.01, "b": 1.0, "c": 1e5, "d": 0.5, "e": -1500.0, "f": 1e5,
                    "g": 12, "h": "1e-2"}  # fmt: skip
    assert isinstance(data["g"], int) and isinstance(data["b"], float)


def test_yaml_12_floats_in_every_file(tmp_path):
    text = _tracking_text().replace("effort: 0.01", "effort: 1e-2")
    assert load_problem(_problem(tmp_path, text)).cost.effort == 0.01
    robot = ROBOT_PAPER_YAML.read_text().replace("m1: 17.57", "m1: 1.757e1")
    assert load_robot(_problem(tmp_path, robot, "robot.yaml")).m1 == pytest.approx(17.57)
    catalog = (PROBLEMS / "motors.yaml").read_text().replace("4.0e-7", "4e-7")
    cat = load_catalog(_problem(tmp_path, catalog, "catalog.yaml"))
    assert cat.motors[0].rotor_inertia == 4e-7
    path = _problem(
        tmp_path,
        f"name: s\nproblem: {PROBLEMS / 's_curve_sizing.yaml'}\n"
        "axes:\n  - name: s_curve.speed\n    values: [2e-1, 4E-1]\n",
        "sweep.yaml",
    )
    assert load_sweep(path).axes[0].values == (0.2, 0.4)


@pytest.mark.parametrize("word", ["yes", "no", "on", "off"])
@pytest.mark.parametrize(
    ("section", "key"),
    [
        ("solver", "warm_start_fixed_time"),
        ("solver", "compile"),
        ("discretisation", "refine"),
        ("motor", "rotor_dynamics"),
    ],
)
def test_yes_no_on_off_are_not_booleans(tmp_path, section, key, word):
    text = _tracking_text()
    if section == "discretisation":
        text = text.replace("  degree: 3 ", f"  degree: 3\n  {key}: {word} ")
    elif section == "motor":
        text = (PROBLEMS / "s_curve_tracking_motor.yaml").read_text()
        text = text.replace("robot: robot_paper.yaml", f"robot: {ROBOT_PAPER_YAML}")
        text = text.replace("catalog: motors.yaml", f"catalog: {PROBLEMS / 'motors.yaml'}")
        text = text.replace("rotor_dynamics: true", f"rotor_dynamics: {word}")
        assert f"rotor_dynamics: {word}" in text
    else:
        text += f"{section}:\n  {key}: {word}\n"
    path = _problem(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == f"{section}.{key}" and "expected true or false" in err.value.reason
    assert f"got {word!r}" in err.value.reason
    # neither is a string or a number; true and false (in YAML 1.2's spellings) are read
    for bad in ("'true'", "1"):
        with pytest.raises(ConfigError, match="expected true or false"):
            load_problem(_problem(tmp_path, text.replace(f"{key}: {word}", f"{key}: {bad}")))
    for ok in ("true", "False"):
        load_problem(_problem(tmp_path, text.replace(f"{key}: {word}", f"{key}: {ok}")))


def test_sweep_refine_must_be_a_boolean(tmp_path):
    path = _sweep(tmp_path, "discretisation:\n  refine: no\n")
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.key == "discretisation.refine" and err.value.file == str(path)
    assert load_sweep(_sweep(tmp_path, "discretisation:\n  refine: false\n")).overrides == (
        ("refine", False),
    )


# --------------------------------------------- 12: a reference covers the horizon
@pytest.mark.parametrize(
    ("t", "horizon"),
    [
        (np.linspace(0.0, 5.0, 51), "  duration: 10.0\n"),
        (np.linspace(0.5, 10.0, 96), "  duration: 10.0\n"),
        (np.linspace(0.0, 8.0, 81), "  min: 4.0\n  max: 9.0\n"),
    ],
)
def test_reference_must_cover_the_horizon_unless_held(tmp_path, capsys, t, horizon):
    """A free horizon (no tracking then: the reference guides the guess) up to its max."""
    _table(tmp_path / "ref.csv", t)
    ref = "reference:\n  kind: csv\n  file: ref.csv\n"
    cost = "cost:\n  time: 1.0\nfinal:\n  x: 1.0\n  y: 0.0\n" if "max" in horizon else ""
    path = _problem(tmp_path, _with_reference(ref, horizon, cost))
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.key == "reference.file" and "reference.extend: hold" in err.value.reason
    assert f"t = {t[0]:g} to {t[-1]:g} s" in err.value.reason
    _one_line_exit_2(capsys, ["solve", str(path), "--out", str(tmp_path / "out")],
                     "extend: hold")  # fmt: skip
    text = _with_reference(ref + "  extend: hold\n", horizon, cost)
    held = load_problem(_problem(tmp_path, text))
    np.testing.assert_allclose(held.reference.evaluate([t[-1] + 1.0])[0, :2], [0.2 * t[-1], 0])
    # the inverse follows the table itself: a held table does not cover its run
    if "duration" in horizon:
        path = _problem(tmp_path, _with_reference(ref + "  extend: hold\n", horizon))
        with pytest.raises(ConfigError) as err:
            load_inverse_source(path)
        assert err.value.key == "reference.file" and "planning only" in err.value.reason


def test_reference_extend_takes_hold_or_none(tmp_path):
    _table(tmp_path / "ref.csv", np.linspace(0.0, 10.0, 101))
    ref = "reference:\n  kind: csv\n  file: ref.csv\n  extend: {}\n"
    with pytest.raises(ConfigError) as err:
        load_problem(_problem(tmp_path, _with_reference(ref.format("forever"))))
    assert err.value.key == "reference.extend" and "none, hold" in err.value.reason
    for ok in ("none", "hold"):
        assert load_problem(_problem(tmp_path, _with_reference(ref.format(ok)))).reference
    # the shipped tables cover their horizons
    for name in ("random_spline", "rounded_square", "spiral"):
        p = load_problem(PROBLEMS / "suite" / f"{name}.yaml")
        assert p.reference.extend == "none" and p.reference.covers(p.horizon.duration)


# ------------------------------------------------------- 13: messages that help
@pytest.mark.parametrize("text", ["", "# only a comment\n", "\n\n"])
def test_empty_problem_says_so(tmp_path, capsys, text):
    path = _problem(tmp_path, text, "empty.yaml")
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert "no sections" in err.value.reason and "reference: {kind: s_curve}" in err.value.reason
    _one_line_exit_2(capsys, ["solve", str(path), "--out", str(tmp_path / "out")],
                     "no sections")  # fmt: skip


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("tau_max: 1.0 ", "tau_max: " + "9" * 400 + " ", "limits.tau_max"),
        ("A1: 0.2", "A1: " + "9" * 400, "reference.A1"),
        ("effort: 0.01", "effort: " + "9" * 400, "cost.effort"),
    ],
)
def test_400_digit_number_names_its_key(tmp_path, old, new, key):
    text = _tracking_text()
    assert old in text
    with pytest.raises(ConfigError) as err:
        load_problem(_problem(tmp_path, text.replace(old, new)))
    assert err.value.key == key and "finite number" in err.value.reason
    assert "<an integer of 400 digits>" in err.value.reason and len(err.value.reason) < 100


# ---------------------------------------------------------------- 16: size cap
@pytest.mark.slow
def test_yaml_past_the_size_cap_is_refused(tmp_path, capsys):
    line = "# " + "x" * 77 + "\n"
    text = _tracking_text() + line * (MAX_YAML_BYTES // len(line) + 1)
    path = _problem(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_problem(path)
    assert err.value.file == str(path) and f"more than {MAX_YAML_BYTES} bytes" in err.value.reason
    _one_line_exit_2(capsys, ["solve", str(path), "--out", str(tmp_path / "out")],
                     "1 MiB")  # fmt: skip
    # just under the cap is read
    under = _tracking_text() + line * ((MAX_YAML_BYTES - len(_tracking_text())) // len(line))
    assert load_problem(_problem(tmp_path, under)).name == "s_curve_tracking"
    from sphere_ocp import yaml_io

    assert yaml_io.MAX_YAML_BYTES == MAX_YAML_BYTES


def test_unknown_key_message_does_not_print_a_huge_key_or_value(tmp_path):
    # an explicit key ("? KEY"): a plain one may not be longer than 1024 characters
    text = _tracking_text() + "? " + "k" * 300_000 + "\n: " + "v" * 300_000 + "\n"
    with pytest.raises(ConfigError) as err:
        load_problem(_problem(tmp_path, text))
    assert "unknown key" in str(err.value) and len(str(err.value)) < 1500
    assert "vvvv" not in str(err.value)
