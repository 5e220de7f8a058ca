"""The sphere-ocp command line: commands, options and exit statuses."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest
import yaml

from sphere_ocp import cli, schema


def _run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sphere_ocp.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.slow
def test_help_lists_commands():
    proc = _run("--help")
    assert proc.returncode == 0
    for name in ("paper", "export-c", "size"):
        assert name in proc.stdout


@pytest.mark.slow
def test_unknown_option_exits_2():
    proc = _run("paper", "--out", "x", "--bogus")
    assert proc.returncode == 2 and "--bogus" in proc.stderr


# Commands that build a robot take --robot; those that compile take --no-compile.
BUILDS_ROBOT = {"paper", "inverse", "export-c", "solve", "animate", "sweep"}
COMPILES = {"paper", "inverse", "export-c", "solve", "sweep", "track"}


def test_robot_and_no_compile_options():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        opts = {o for a in p._actions for o in a.option_strings}
        if name in BUILDS_ROBOT:
            assert "--robot" in opts, name
        if name in COMPILES:
            assert "--no-compile" in opts, name
    assert BUILDS_ROBOT | COMPILES <= set(sub.choices)


@pytest.mark.slow
def test_export_c_no_compile_writes_sources(tmp_path):
    out = tmp_path / "c"
    proc = _run("export-c", "--out", str(out), "--no-compile")
    assert proc.returncode == 0, proc.stderr
    for name in ("sphere.h", "Makefile", "CMakeLists.txt", "example.c", "README.md"):
        assert (out / name).is_file()
    assert "paper" in (out / "sphere.h").read_text()
    assert not (out / "libsphere.so").exists()


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_export_c_builds_and_names_the_robot_file(tmp_path):
    import casadi as ca
    from support.paths import ROBOT_PAPER_YAML

    from sphere_ocp import SphereRobot

    out = tmp_path / "c"
    proc = _run("export-c", "--out", str(out), "--robot", str(ROBOT_PAPER_YAML))
    assert proc.returncode == 0, proc.stderr
    assert str(ROBOT_PAPER_YAML) in (out / "sphere.h").read_text()
    f = ca.external("sphere_forward_dynamics", str(out / "libsphere.so"))
    args = ([0.1, 0.2, -0.3, 0.4, 0.5], [0.3, -0.2, 0.1, 1, 2, -1], [0.1, 0.2, 0.3])
    ref = SphereRobot().forward_dynamics(*args)
    assert float(ca.norm_inf(f(*args) - ref)) <= 1e-12 * float(ca.norm_inf(ref))


@pytest.mark.slow
def test_export_c_bad_robot_exits_2(tmp_path):
    bad = tmp_path / "r.yaml"
    bad.write_text("r: 0.06\n")
    proc = _run("export-c", "--out", str(tmp_path / "c"), "--robot", str(bad))
    assert proc.returncode == 2 and str(bad) in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_solve_writes_report_and_its_problem(tmp_path):
    from support.paths import PROBLEMS

    out = tmp_path / "s"
    # N = 50: the coarsest of 20, 30, 40, 50 whose certificate passes (a failed one exits 1)
    proc = _run("solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--out", str(out), "--N", "50",
                "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    html = (out / "report.html").read_text()
    assert "certificate" in html and "data:image/png;base64," in html
    assert (out / "summary.png").is_file()
    kept = (out / "problem.yaml").read_text()
    assert kept.startswith("# The problem as solved: s_curve_tracking.yaml with --N 50.")
    saved = yaml.safe_load(kept)
    assert saved["discretisation"]["N"] == 50 and isinstance(saved["robot"], dict)
    # the files follow the result schema: CSV columns, summary keys, certificate keys
    header = (out / schema.SOLUTION_CSV).read_text().splitlines()[0].split(",")
    columns = (*schema.SOLUTION_COLUMNS, *schema.REFERENCE_COLUMNS)
    assert header == [f"{n} [{u}]" for n, u in columns]
    summary = json.loads((out / schema.SUMMARY_FILE).read_text())
    assert tuple(summary) == schema.SOLVE_SUMMARY_KEYS
    assert tuple(summary["certificate"]) == schema.CERTIFICATE_SUMMARY_KEYS
    info = json.loads((out / schema.SOLVE_INFO_FILE).read_text())
    assert info["certificate_thresholds"] == schema.CERTIFICATE_THRESHOLDS
    proc = _run("solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--out", str(tmp_path / "n"),
                "--N", "50", "--quiet", "--no-report")  # fmt: skip
    assert proc.returncode == 0 and not (tmp_path / "n" / "report.html").exists()


IMPORT_EVERYTHING = textwrap.dedent(
    """
    import importlib, pkgutil, sys
    import matplotlib
    from matplotlib import rcsetup

    calls = []
    matplotlib.use = lambda *a, **k: calls.append(a)
    import sphere_ocp

    names = [m.name for m in pkgutil.walk_packages(sphere_ocp.__path__, "sphere_ocp.")
             if not m.name.endswith("__main__")]
    for name in names:
        importlib.import_module(name)
    from sphere_ocp.plots.figures import new_figure, save

    fig = new_figure(figsize=(2, 1))
    fig.subplots().plot([0, 1], [1, 0])
    save(fig, sys.argv[1])
    assert "sphere_ocp.cli" in names and "sphere_ocp.plots.animate" in names, names
    assert calls == [], calls
    assert "matplotlib.pyplot" not in sys.modules
    assert dict.__getitem__(matplotlib.rcParams, "backend") is rcsetup._auto_backend_sentinel
    print(len(names))
    """
)


@pytest.mark.slow
def test_importing_the_library_selects_no_matplotlib_backend(tmp_path):
    """Every module imports, and a figure saves, without pyplot or a chosen backend."""
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    png = tmp_path / "f.png"
    proc = subprocess.run([sys.executable, "-c", IMPORT_EVERYTHING, str(png)], env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert int(proc.stdout.split()[-1]) > 40
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_cli_selects_agg(monkeypatch):
    import matplotlib

    chosen = []
    monkeypatch.setattr(matplotlib, "use", lambda name, *a, **k: chosen.append(name))
    assert cli.main(["export-c", "--out", "unused", "--robot", "/nonexistent.yaml"]) == 2
    assert chosen == ["Agg"]
