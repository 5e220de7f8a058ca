"""The HTML report: sections, certificate verdict, embedded images, and a headless browser."""

from __future__ import annotations

import argparse
import base64
import json
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
from PIL import Image
from support.results import make_paper_result, make_solve_result

from sphere_ocp.cli import report as cli_report
from sphere_ocp.errors import ConfigError
from sphere_ocp.outputs import report

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

SECTIONS = ("problem", "solver", "certificate", "sizing", "summary-plot", "figures")
CHROMIUM = next(
    (
        p
        for p in (shutil.which("chromium"), shutil.which("chromium-browser"), "/usr/bin/chromium")
        if p and Path(p).is_file()
    ),
    None,
)


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory):
    return make_paper_result(tmp_path_factory.mktemp("paper"), figures=True)


@pytest.fixture(scope="module")
def solve_dir(tmp_path_factory):
    return make_solve_result(tmp_path_factory.mktemp("solve") / "result")


def _images(text: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', text)]


def _no_external_resources(text: str) -> None:
    assert not re.search(r'(src|href)="(?!data:)', text), "the page refers to another file"


def test_paper_report_embeds_every_figure_and_the_summary(paper_dir, tmp_path):
    path = report.write_report(paper_dir, tmp_path / "rep")
    text = path.read_text(encoding="utf-8")
    for sid in SECTIONS:
        assert f'<section id="{sid}">' in text
    assert 'id="certificate-verdict">NOT AVAILABLE<' in text
    assert "kind: s_curve" in text  # the paper run's reference, echoed as YAML
    figs = sorted(p.name for p in paper_dir.glob("*.png"))
    assert len(figs) == 6
    for name in figs:
        assert f"<figcaption>{name}</figcaption>" in text
    imgs = _images(text)
    assert len(imgs) == len(figs) + 1  # plus summary.png
    assert imgs[0] == (tmp_path / "rep" / "summary.png").read_bytes()
    assert all(b[:8] == b"\x89PNG\r\n\x1a\n" for b in imgs)
    _no_external_resources(text)
    with Image.open(tmp_path / "rep" / "summary.png") as im:
        assert im.size == (900, 810)


@pytest.mark.parametrize(
    "passed, verdict, inside", [(True, "PASSED", False), (False, "FAILED", True)]
)
def test_solve_report_shows_the_certificate_and_the_problem(tmp_path, passed, verdict, inside):
    res = make_solve_result(tmp_path / "res", passed=passed, problem_in_result=inside)
    text = report.write_report(res, tmp_path / "out").read_text(encoding="utf-8")
    assert "<th>limits.tau_max_Nm</th><td>0.5</td>" in text  # from solve_info.json
    assert f'id="certificate-verdict">{verdict}<' in text
    assert (
        "max deviation of (x, y) at the mesh points [m]</th><td>0.00012</td><td>0.001</td>" in text
    )
    assert "# fake planning problem" in text and "tau_max: 0.5" in text
    assert "<th>iterations</th><td>42</td>" in text
    assert "<th>t_solve_s</th><td>0.75</td>" in text
    assert "Torque limits: 0.5, 0.5, 0.5 N m" in text
    assert len(_images(text)) == 2  # summary.png and path.png
    assert "No motor catalog given" in text


def test_certificate_rows_of_a_result_before_and_after_the_dense_figures(tmp_path):
    """The fake result's summary is as results were written before the dense deviations
    (the residual with a threshold, no dense keys): its rows are the keys it has. A
    summary of today adds the dense rows, and shows the residual as a diagnostic."""
    from sphere_ocp import schema

    res = make_solve_result(tmp_path / "res")
    old = report.write_report(res, tmp_path / "old").read_text(encoding="utf-8")
    assert 'id="criterion-max_dev_xy_m"' in old and "max_dense_dev" not in old
    summary = json.loads((res / "summary.json").read_text())
    figures = {k: 1e-4 for k in schema.CERTIFICATE_FIGURES} | {"min_clearance_m": None}
    thresholds = {k: schema.CERTIFICATE_THRESHOLDS.get(k) for k in schema.CERTIFICATE_FIGURES}
    summary["certificate"] = {**figures, "thresholds": thresholds | {"min_clearance_m": None},
                              "passed": True}  # fmt: skip
    (res / "summary.json").write_text(json.dumps(summary))
    text = report.write_report(res, tmp_path / "new").read_text(encoding="utf-8")
    for k in schema.CERTIFICATE_FIGURES:
        assert f'<tr id="criterion-{k}">' in text
    row = text.split('<tr id="criterion-max_midpoint_residual">')[1].split("</tr>")[0]
    assert "(relative; a diagnostic)" in row and row.endswith('<td class="">diagnostic</td>')
    row = text.split('<tr id="criterion-max_dense_dev_xy_m">')[1].split("</tr>")[0]
    assert "between the points (100 Hz or finer) [m]" in row and ">pass</td>" in row
    assert "FAILED" not in text


def test_report_into_the_result_directory_does_not_embed_itself(solve_dir):
    report.write_report(solve_dir, solve_dir)
    text = report.write_report(solve_dir, solve_dir).read_text(encoding="utf-8")
    assert len(_images(text)) == 2


def test_sizing_section_uses_the_hook_or_says_why_not(solve_dir, tmp_path, monkeypatch):
    catalog = tmp_path / "motors.yaml"
    catalog.write_text("motors: []\n", encoding="utf-8")
    monkeypatch.setattr(report, "SIZING_HOOK", "sphere_ocp_no_such_module:f")
    text = report.write_report(solve_dir, tmp_path / "a", motors=catalog).read_text()
    assert "Sizing skipped: the sizing code is not available" in text

    calls = []

    def sizing_for_report(result_dir, motors, out_dir):
        calls.append((Path(result_dir), Path(motors), Path(out_dir)))
        return {
            "verdict": "motor M2 fits",
            "passed": True,
            "rows": [{"wheel": 7, "motor": "M2", "margin": 0.4}],
            "notes": ["rms checked"],
        }

    mod = types.ModuleType("fake_sizing")
    mod.sizing_for_report = sizing_for_report
    monkeypatch.setitem(sys.modules, "fake_sizing", mod)
    monkeypatch.setattr(report, "SIZING_HOOK", "fake_sizing:sizing_for_report")
    text = report.write_report(solve_dir, tmp_path / "b", motors=catalog).read_text()
    assert calls == [(solve_dir, catalog, tmp_path / "b")]
    assert '<span class="verdict passed">motor M2 fits</span>' in text
    assert "<td>M2</td>" in text and "rms checked" in text
    with pytest.raises(ConfigError, match="motor catalog not found"):
        report.write_report(solve_dir, tmp_path / "c", motors=tmp_path / "none.yaml")


def test_sizing_section_with_the_example_catalog(paper_dir, tmp_path):
    catalog = Path(__file__).resolve().parents[1] / "problems" / "motors.yaml"
    text = report.write_report(paper_dir, tmp_path, motors=catalog).read_text()
    section = text[text.index('<section id="sizing">') :]
    section = section[: section.index("</section>")]
    assert re.search(r'class="verdict (passed|failed)">(cheapest feasible|no feasible)', section)
    assert "<th>envelope_margin</th>" in section
    assert (tmp_path / "size_envelopes.png").is_file()
    assert section.count("data:image/png;base64,") == 1  # the envelopes, shown once


def test_cli_report(paper_dir, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    cli_report.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["report", str(paper_dir), "--out", str(tmp_path / "r")])
    assert cli_report.run(args) == 0
    assert "certificate: NOT AVAILABLE" in capsys.readouterr().out
    assert (tmp_path / "r" / "report.html").is_file()
    with pytest.raises(ConfigError, match="result directory not found"):
        cli_report.run(parser.parse_args(["report", str(tmp_path / "nope"), "--out", "x"]))


def _chromium_dom(html_path: Path, profile: Path) -> tuple[str, list[str]]:
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--dump-dom",
        html_path.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    console = [ln for ln in proc.stderr.splitlines() if ":CONSOLE" in ln]
    return proc.stdout, console


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed")
def test_report_opens_in_a_headless_browser_without_errors(paper_dir, solve_dir, tmp_path):
    # the check can fail: a page with a script error and a broken image is caught
    bad = tmp_path / "bad.html"
    bad.write_text(
        '<html><body><img src="data:image/png;base64,AAAA">'
        f"<script>{report._SCRIPT}</script><script>noSuchFunction();</script>"
        "</body></html>",
        encoding="utf-8",
    )
    dom, console = _chromium_dom(bad, tmp_path / "profile0")
    assert console and "noSuchFunction" in console[0]
    assert 'data-images-ok="0"' in dom and "1 image(s) failed to load" in dom

    for k, res in enumerate((paper_dir, solve_dir)):
        path = report.write_report(res, tmp_path / f"rep{k}")
        dom, console = _chromium_dom(path, tmp_path / f"profile{k + 1}")
        assert console == []
        total = re.search(r'data-images-total="(\d+)"', dom)
        ok = re.search(r'data-images-ok="(\d+)"', dom)
        assert total and ok and int(total.group(1)) >= 2 and ok.group(1) == total.group(1)
        for sid in SECTIONS:
            assert f'<section id="{sid}">' in dom
        assert ("NOT AVAILABLE" if k == 0 else "PASSED") in dom


def test_report_of_a_result_with_nan_still_writes_the_page(tmp_path):
    from sphere_ocp.io import read_csv, write_csv

    res = make_solve_result(tmp_path / "res", passed=False)
    cols = read_csv(res / "solution.csv")
    cols["quat_w"][7] = float("nan")  # as in the last iterate of a failed solve
    write_csv(res / "solution.csv", [(k, "-", v) for k, v in cols.items()], allow_nonfinite=True)
    summary = json.loads((res / "summary.json").read_text())
    summary["success"] = False  # a result marked failed may hold NaN; any other may not
    (res / "summary.json").write_text(json.dumps(summary))
    text = report.write_report(res, tmp_path / "out").read_text(encoding="utf-8")
    assert "No summary plot" in text and "t = 0.07 s" in text
    assert 'id="certificate-verdict">FAILED<' in text
