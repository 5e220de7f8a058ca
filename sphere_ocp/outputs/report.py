"""``sphere-ocp report RESULT --out DIR``: one self-contained HTML page and ``summary.png``.

The page (``DIR/report.html``) holds, in sections with stable ids:

* ``problem``: the problem YAML, echoed: one in RESULT, else the ``problem_file``
  named by ``solve_info.json`` if it still exists (for a paper run: its reference);
* ``solver``: success, status, iterations, times, objective and the other
  scalar entries of ``summary.json`` (and of ``solve_info.json``, if present);
* ``certificate``: the certificate's verdict (PASSED / FAILED / not available),
  then every criterion with its figure, its threshold and whether it passed, failed
  or was not applied (see :func:`criterion_verdicts`), and the failed ones named;
* ``sizing``: the motor-sizing verdict when a catalog is given (see
  :data:`SIZING_HOOK`);
* ``summary-plot``: ``summary.png``, the multi-panel summary written beside it;
* ``figures``: every image found in RESULT.

Every image is embedded as a base64 ``data:`` URI, so the page needs no other file.
"""

from __future__ import annotations

import base64
import html
import importlib
import logging
import math
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.outputs.animate import load_trajectory, robot_for_result
from sphere_ocp.outputs.staging import write_text_atomic
from sphere_ocp.plots.animate import WHEEL_COLOURS
from sphere_ocp.plots.annotations import draw_on_plan, from_problem_mapping
from sphere_ocp.plots.figures import new_figure, save
from sphere_ocp.results import ResultFiles, load_result, reference_path, torque_limits
from sphere_ocp.state import WHEELS

log = logging.getLogger(__name__)

REPORT_NAME = schema.REPORT_FILE
SUMMARY_PNG = "summary.png"
SIZE_PNG = "size_envelopes.png"  # written by the sizing section; shown there, not twice

#: Where the sizing section comes from: ``module:function``. The function is called as
#: ``function(result_dir: Path, catalog: Path, out_dir: Path)`` and returns a mapping
#: with at least ``verdict`` (str); optional ``passed`` (bool), ``rows`` (list of
#: mappings, shown as a table), ``notes`` (list of str) and ``figures`` (list of image
#: paths, embedded). If it raises ImportError (the sizing code is not installed) the
#: section says so and the report goes on. The default is :func:`sizing_for_report`.
SIZING_HOOK = "sphere_ocp.outputs.report:sizing_for_report"

_SIZING_COLUMNS = (
    "motor",
    "gearhead",
    "ratio",
    "feasible",
    "envelope_margin",
    "rms_ratio",
    "speed_ratio",
    "price",
    "why",
)

# The solver's table: a solve summary's scalar keys in the schema's order, then the
# per-wheel peaks; the certificate has a section of its own, the mesh is on torques.png.
_APART = (*schema.WHEEL_PEAK_KEYS, "certificate", "mesh")
_SOLVER_KEYS: tuple[str, ...] = (
    *(k for k in schema.SOLVE_SUMMARY_KEYS if k not in _APART),
    *schema.WHEEL_PEAK_KEYS,
)

_CERT_LABELS = {
    "max_dev_xy_m": "max deviation of (x, y) at the mesh points [m]",
    "max_dev_q4_rad": "max deviation of q4 at the mesh points [rad]",
    "max_dev_platform_rad": "max deviation of the platform angles at the mesh points [rad]",
    "quat_norm_error": "max | |quat| - 1 |",
    "max_dev_shell_rad": "max rotation between planned and re-simulated shell at the mesh "
    "points [rad]",
    "max_dense_dev_xy_m": "max deviation of (x, y) between the points (100 Hz or finer) [m]",
    "max_dense_dev_platform_rad": "max deviation of the platform angles between the points "
    "(100 Hz or finer) [rad]",
    "max_dense_dev_shell_rad": "max rotation between planned and re-simulated shell between "
    "the points (100 Hz or finer) [rad]",
    "max_midpoint_residual": "max midpoint residual (relative; a diagnostic)",
    "min_clearance_m": "min clearance to the obstacles' keep-out radii, 100 Hz or finer [m] "
    "(at least 0)",
}
"""Labels of the certificate's figures (any other key is shown by its name)."""
_CERT_KEYS = tuple((k, _CERT_LABELS.get(k, k)) for k in schema.CERTIFICATE_FIGURES)

_CSS = """
body { font-family: sans-serif; max-width: 1100px; margin: 1em auto; padding: 0 1em;
       color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: left; font-size: 0.9em; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
figure { margin: 1em 0; } figcaption { font-size: 0.85em; color: #555; }
img { max-width: 100%; border: 1px solid #ddd; }
.verdict { font-weight: bold; padding: 2px 8px; border-radius: 3px; }
.passed { background: #d4f4d4; color: #135e13; } .failed { background: #f8d4d4; color: #8a1010; }
.unknown { background: #eee; color: #555; } .note { color: #666; font-style: italic; }
"""

# Marks the page once loaded: how many images decoded. A broken image shows a warning.
_SCRIPT = """
window.addEventListener("load", function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) { ok++; }
  }
  var body = document.body;
  body.setAttribute("data-images-total", String(imgs.length));
  body.setAttribute("data-images-ok", String(ok));
  if (ok < imgs.length) {
    var p = document.createElement("p");
    p.className = "verdict failed";
    p.textContent = (imgs.length - ok) + " image(s) failed to load";
    body.insertBefore(p, body.firstChild);
  }
});
"""


# ---------------------------------------------------------------------- helpers
def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def _img_tag(path: Path, alt: str) -> str:
    mime = {
        ".png": "image/png",
        ".jpg": "image/jpeg",
        ".jpeg": "image/jpeg",
        ".gif": "image/gif",
        ".svg": "image/svg+xml",
    }.get(path.suffix.lower(), "application/octet-stream")
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:{mime};base64,{data}" alt="{_esc(alt)}">'


def _figure(path: Path, caption: str | None = None) -> str:
    cap = caption or path.name
    return f"<figure>{_img_tag(path, cap)}<figcaption>{_esc(cap)}</figcaption></figure>"


def _table(rows: list[tuple[str, Any]]) -> str:
    body = "".join(f"<tr><th>{_esc(k)}</th><td>{_esc(_fmt(v))}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def _section(sid: str, title: str, body: str) -> str:
    return f'<section id="{sid}"><h2>{_esc(title)}</h2>\n{body}\n</section>\n'


# ---------------------------------------------------------------------- sections
def _problem_section(res: ResultFiles) -> str:
    if res.problem_path is not None:
        text = res.problem_path.read_text(encoding="utf-8")
        body = f"<p>{_esc(res.problem_path.name)}:</p><pre>{_esc(text)}</pre>"
    elif isinstance(res.summary.get("reference"), Mapping):
        import yaml

        ref = yaml.safe_dump({"reference": res.summary["reference"]}, sort_keys=False)
        body = (
            '<p class="note">No problem file in this result (a paper run); '
            "its reference:</p>"
            f"<pre>{_esc(ref)}</pre>"
        )
    else:
        body = '<p class="note">No problem file in this result.</p>'
    robot = res.summary.get("robot")
    if isinstance(robot, Mapping):
        import yaml

        body += f"<p>Robot:</p><pre>{_esc(yaml.safe_dump(dict(robot), sort_keys=False))}</pre>"
    return _section("problem", "Problem", body)


def _solver_section(res: ResultFiles) -> str:
    s = res.summary
    if not s:
        return _section("solver", "Solver", '<p class="note">No summary.json in this result.</p>')
    rows = [(k, s[k]) for k in _SOLVER_KEYS if k in s]
    others = [
        (k, v)
        for k, v in s.items()
        if k not in _SOLVER_KEYS and not isinstance(v, (Mapping, list)) and k != "robot"
    ]
    ok = s.get("success")
    cls = "passed" if ok is True else ("failed" if ok is False else "unknown")
    word = "success" if ok is True else ("failed" if ok is False else "unknown")
    head = (
        f'<p>Run: <span class="verdict {cls}">{word}</span> '
        f"(status: {_esc(s.get('status', 'n/a'))}; kind: {_esc(res.kind)})</p>"
    )
    body = head + _table(rows + others)
    if res.info:
        info = res.info
        irows = [(k, v) for k, v in info.items() if not isinstance(v, (Mapping, list))]
        for group in ("limits", "cost"):
            if isinstance(info.get(group), Mapping):
                irows += [(f"{group}.{k}", v) for k, v in info[group].items()]
        body += "<p>From solve_info.json:</p>" + _table(irows)
    return _section("solver", "Solver", body)


def certificate_verdict(summary: Mapping[str, Any]) -> str:
    """``"PASSED"``, ``"FAILED"`` or ``"NOT AVAILABLE"`` from a summary's ``certificate``."""
    cert = summary.get("certificate")
    if not isinstance(cert, Mapping) or cert.get("passed") is None:
        return "NOT AVAILABLE"
    return "PASSED" if bool(cert["passed"]) else "FAILED"


def _cert_thresholds(cert: Mapping[str, Any], fallback: Any) -> Mapping[str, Any]:
    own = cert.get("thresholds")
    if isinstance(own, Mapping):
        return own
    return fallback if isinstance(fallback, Mapping) else {}


def criterion_verdicts(
    cert: Mapping[str, Any], thresholds: Mapping[str, Any] | None = None
) -> dict[str, str]:
    """Each figure of a summary's ``certificate`` entry -> ``"pass"``, ``"FAILED"``,
    ``"not applied"``, ``"diagnostic"`` or ``""`` (no threshold known).

    The thresholds are the entry's own ``thresholds`` (a result written before it had
    them: ``thresholds``, from ``solve_info.json``). A null threshold means the figure
    decided nothing: ``"diagnostic"`` for the diagnostics (``max_midpoint_residual``),
    ``"not applied"`` for a criterion that did not apply (``max_dev_q4_rad`` past the
    gimbal limit, ``min_clearance_m`` without obstacles). A result written while the
    residual was a criterion gives it a threshold, and it is shown as judged then.
    ``min_clearance_m`` passes at or above its threshold, every other figure at or
    below; a null figure under a threshold
    means it could not be measured (a failed re-simulation writes inf, which JSON
    stores as null), which fails.
    """
    thr = _cert_thresholds(cert, thresholds)
    keys = [k for k in schema.CERTIFICATE_FIGURES if k in cert]
    keys += [k for k in cert if k not in keys and k not in ("thresholds", "passed")]
    out = {}
    for k in keys:
        value, limit = cert.get(k), thr.get(k, "")
        if limit is None:
            out[k] = "diagnostic" if k in schema.CERTIFICATE_DIAGNOSTICS else "not applied"
        elif not isinstance(limit, (int, float)) or isinstance(limit, bool):
            out[k] = ""
        elif (
            isinstance(value, (int, float))
            and math.isfinite(value)
            and (value >= limit if k in schema.CERTIFICATE_LOWER_BOUNDS else value <= limit)
        ):
            out[k] = "pass"
        else:
            out[k] = "FAILED"
    return out


def _certificate_section(res: ResultFiles) -> str:
    verdict = certificate_verdict(res.summary)
    cls = {"PASSED": "passed", "FAILED": "failed"}.get(verdict, "unknown")
    body = (
        f'<p>Certificate: <span class="verdict {cls}" id="certificate-verdict">{verdict}</span></p>'
    )
    cert = res.summary.get("certificate")
    if isinstance(cert, Mapping):
        thr = _cert_thresholds(cert, res.info.get("certificate_thresholds"))
        verdicts = criterion_verdicts(cert, thr)
        labels = dict(_CERT_KEYS)
        head = "<tr><th>criterion</th><th>value</th><th>threshold</th><th>verdict</th></tr>"
        lines = "".join(
            f'<tr id="criterion-{_esc(k)}"><th>{_esc(labels.get(k, k))}</th>'
            f"<td>{_esc(_fmt(cert.get(k)))}</td><td>{_esc(_fmt(thr.get(k)))}</td>"
            f'<td class="{"failed" if v == "FAILED" else ""}">{_esc(v)}</td></tr>'
            for k, v in verdicts.items()
        )
        body += f"<table>{head}{lines}</table>"
        failed = [k for k, v in verdicts.items() if v == "FAILED"]
        if failed:
            body += f'<p id="certificate-failed">Failed: {_esc(", ".join(failed))}</p>'
        if verdicts.get("max_dev_q4_rad") == "not applied":
            body += (
                f'<p class="note">max_dev_q4_rad is not applied: the plan\'s |q5| exceeds '
                f"{schema.CERTIFICATE_Q4_MAX_Q5_DEG:g} deg, where the Euler heading q4 is "
                "ill-defined; the shell's rotation angle covers its orientation.</p>"
            )
        if res.info.get("certificate_error"):
            body += f"<p>Certificate error: {_esc(res.info['certificate_error'])}</p>"
        body += (
            '<p class="note">One re-simulation of the full model under the planned torques, '
            "on a grid of at least 100 Hz that holds the mesh points: its deviations from the "
            "plan at the mesh points, and from the collocation polynomial (what solution.csv "
            "holds) on the whole grid. The collocation residual halfway between collocation "
            "points is a diagnostic: it decides nothing.</p>"
        )
    else:
        why = {
            "paper": " (a paper run: prescribed motion, inverse dynamics)",
            "inverse": " (an inverse run: prescribed motion, inverse dynamics)",
        }.get(res.kind, "")
        body += f'<p class="note">This result carries no certificate{why}.</p>'
    return _section("certificate", "Certificate", body)


def sizing_for_report(result_dir: Path, catalog: Path, out_dir: Path) -> dict[str, Any]:
    """The sizing verdict of a RESULT against a motor catalog, for the report.

    Uses the ``size`` command's library (:mod:`sphere_ocp.analysis` and
    :mod:`sphere_ocp.outputs.size`) and writes its envelope figure into ``out_dir``.

    Raises
    ------
    ImportError
        If the sizing code is not available.
    ConfigError
        On a bad catalog or a RESULT without the wheel columns.
    """
    from sphere_ocp.analysis.requirements import load_trajectory as load_wheel_trajectory
    from sphere_ocp.analysis.sizing import size_motors
    from sphere_ocp.model.catalog import load_catalog
    from sphere_ocp.outputs.size import PNG_NAME, sizing_summary

    result = size_motors(load_wheel_trajectory(result_dir), load_catalog(catalog))
    doc = sizing_summary(result)
    best = doc.get("cheapest_feasible")
    if best:
        verdict = (
            f"cheapest feasible: {best['motor']} with {best['gearhead']} at ratio "
            f"{best['ratio']:g} (price {best['price']:g})"
        )
    else:
        verdict = "no feasible motor x gear ratio in the catalog"
    rows = [{k: row.get(k) for k in _SIZING_COLUMNS} for row in doc.get("verdicts", [])]
    for row in rows:
        if isinstance(row["why"], list):
            row["why"] = "; ".join(row["why"]) or "feasible"
    notes = [
        f"{doc.get('n_feasible', 0)} of {doc.get('n_combinations', len(rows))} "
        "motor x gear ratio combinations are feasible."
    ]
    notes += [f"{k}: {v}" for k, v in (doc.get("definitions") or {}).items()]
    figures = []
    try:
        from sphere_ocp.plots.size import envelope_figure
    except ImportError:
        pass
    else:
        figures.append(envelope_figure(result, Path(out_dir) / PNG_NAME))
    return {"verdict": verdict, "passed": best is not None, "rows": rows, "notes": notes,
            "figures": figures}  # fmt: skip


def _sizing_section(res: ResultFiles, motors: Path | None, out_dir: Path) -> str:
    if motors is None:
        body = '<p class="note">No motor catalog given (use --motors CATALOG).</p>'
        return _section("sizing", "Motor sizing", body)
    mod_name, func_name = SIZING_HOOK.split(":")
    try:
        func = getattr(importlib.import_module(mod_name), func_name)
        out = func(res.root, motors, out_dir)
    except ImportError as exc:
        log.warning("sizing section skipped: %s", exc)
        body = (
            f'<p class="note">Sizing skipped: the sizing code is not available ({_esc(exc)}).</p>'
        )
        return _section("sizing", "Motor sizing", body)
    if not isinstance(out, Mapping):
        raise TypeError(f"{SIZING_HOOK} returned {type(out).__name__}, expected a mapping")
    passed = out.get("passed")
    cls = "passed" if passed is True else ("failed" if passed is False else "unknown")
    body = f'<p>Sizing: <span class="verdict {cls}">{_esc(out.get("verdict", "n/a"))}</span></p>'
    body += f"<p>Catalog: {_esc(motors)}</p>"
    rows = out.get("rows") or []
    if rows:
        cols = list(dict.fromkeys(k for r in rows for k in r))
        head = "".join(f"<th>{_esc(c)}</th>" for c in cols)
        lines = "".join(
            "<tr>" + "".join(f"<td>{_esc(_fmt(r.get(c)))}</td>" for c in cols) + "</tr>"
            for r in rows
        )
        body += f"<table><tr>{head}</tr>{lines}</table>"
    for note in out.get("notes") or []:
        body += f"<p>{_esc(note)}</p>"
    for fig in out.get("figures") or []:
        body += _figure(Path(fig))
    return _section("sizing", "Motor sizing", body)


# ---------------------------------------------------------------------- summary.png
def _series(cols: Mapping[str, np.ndarray], names: tuple[str, ...]) -> np.ndarray | None:
    if all(n in cols for n in names):
        return np.column_stack([np.asarray(cols[n], dtype=float) for n in names])
    return None


def _shell_radius(res: ResultFiles) -> float | None:
    """``R = l + r`` of the result's robot [m], None if it cannot be read."""
    try:
        return float(robot_for_result(res).R)
    except (ConfigError, OSError, ValueError):
        return None


def summary_figure(res: ResultFiles, out_path: str | Path, *, dpi: float = 90.0) -> Path:
    """Write the multi-panel summary: path, torques, wheel speeds, platform angles, power.

    Wheel speeds are ``dq7..dq9`` if present, else the time derivative of
    ``q7..q9``; powers are ``power7..power9`` if present, else ``tau * speed``.
    """
    traj = load_trajectory(res)
    cols, t = res.columns, traj.t
    speed = _series(cols, schema.WHEEL_RATE_COLUMNS)
    if speed is None:
        speed = np.gradient(traj.wheels, t, axis=0)
    power = _series(cols, schema.POWER_COLUMNS)
    if power is None and traj.tau is not None:
        power = traj.tau * speed
    fig = new_figure(figsize=(10, 9))
    axs = fig.subplots(3, 2)
    ax = axs[0, 0]
    ax.plot(traj.x, traj.y, label="path")
    if traj.reference is not None:
        ax.plot(traj.reference[:, 0], traj.reference[:, 1], "--", label="reference")
    ax.plot(traj.x[:1], traj.y[:1], "go", ms=4, label="start")
    draw_on_plan(ax, from_problem_mapping(res.problem, _shell_radius(res)))
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Path of the shell centre")
    ax.axis("equal")
    ax.legend(fontsize=7)

    def per_wheel(ax, data, title, ylabel, prefix):
        if data is None:
            ax.text(
                0.5, 0.5, "not in this result", ha="center", va="center", transform=ax.transAxes
            )
        else:
            for i, j in enumerate(WHEELS):
                ax.plot(t, data[:, i], color=WHEEL_COLOURS[i], label=f"{prefix}{j}")
            ax.legend(fontsize=7)
        ax.set(xlabel="t [s]", ylabel=ylabel, title=title)

    per_wheel(axs[0, 1], traj.tau, "Wheel torques", "[N m]", "tau")
    if traj.tau_limit is not None:
        for s in (-1, 1):
            axs[0, 1].axhline(s * float(np.max(traj.tau_limit)), color="k", ls="--", lw=0.8)
    per_wheel(axs[1, 0], speed, "Wheel speeds", "[rad/s]", "dq")
    ax = axs[1, 1]
    for i in range(3):
        ax.plot(t, traj.platform[:, i], label=f"q{i + 1}")
    ax.set(xlabel="t [s]", ylabel="[rad]", title="Platform angles")
    ax.legend(fontsize=7)
    per_wheel(axs[2, 0], power, "Wheel powers", "[W]", "P")
    ax = axs[2, 1]
    if traj.reference is not None and len(traj.reference) == len(t):
        err = np.hypot(traj.x - traj.reference[:, 0], traj.y - traj.reference[:, 1])
        ax.plot(t, err)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set(xlabel="t [s]", ylabel="[m]", title="Distance to the reference")
    else:
        ax.plot(t, traj.x, label="x")
        ax.plot(t, traj.y, label="y")
        ax.set(xlabel="t [s]", ylabel="[m]", title="x and y against time")
        ax.legend(fontsize=7)
    for a in axs.flat:
        a.grid(True, lw=0.4)
    fig.suptitle(f"{res.root.name}: {res.kind} result", fontsize=11)
    return save(fig, out_path, dpi=dpi)


# ---------------------------------------------------------------------- the page
def write_report(
    result_dir: str | Path,
    out_dir: str | Path,
    motors: str | Path | None = None,
    *,
    shown_as: str | Path | None = None,
) -> Path:
    """Write ``out_dir/report.html`` (self-contained) and ``out_dir/summary.png``.

    Parameters
    ----------
    result_dir : path
        Output directory of ``paper``, ``solve`` or ``inverse``.
    out_dir : path
        Where to write; created if needed (it may be ``result_dir`` itself).
    motors : path, optional
        A motor catalog for the sizing section (see :data:`SIZING_HOOK`).
    shown_as : path, optional
        The result's place as the page names it, when ``result_dir`` is a staging
        directory that moves there (:mod:`sphere_ocp.outputs.staging`).

    Returns
    -------
    Path
        The HTML file.

    Raises
    ------
    ConfigError
        If RESULT is missing or unreadable, or the catalog file does not exist.
    """
    res = load_result(result_dir)
    motors_path = None if motors is None else Path(motors)
    if motors_path is not None and not motors_path.is_file():
        raise ConfigError("motor catalog not found", file=str(motors_path))
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot make the output directory ({exc})", file=str(out)) from None
    skip = {SUMMARY_PNG} | ({SIZE_PNG} if motors_path is not None else set())
    figures = [p for p in res.figures if p.name not in skip]
    try:
        summary_png = summary_figure(res, out / SUMMARY_PNG)
        summary_body = _figure(
            summary_png, "summary.png: path, torques, wheel speeds, platform angles, power"
        )
    except ConfigError as exc:  # e.g. the last iterate of a failed solve holds NaN
        log.warning("no summary plot: %s", exc)
        summary_body = f'<p class="note">No summary plot: {_esc(exc)}</p>'

    lim = torque_limits(res)
    shown = Path(shown_as).resolve() if shown_as is not None else res.root.resolve()
    title = f"sphere_ocp report: {shown.name}"
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_esc(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{_esc(title)}</h1>",
        f"<p>Result: {_esc(shown)} ({_esc(res.csv_path.name)}, "
        f"{len(res.columns[schema.TIME_COLUMN])} rows); written {stamp}.</p>",
        _problem_section(res),
        _solver_section(res),
        _certificate_section(res),
        _sizing_section(res, motors_path, out),
        _section(
            "summary-plot",
            "Summary",
            summary_body
            + (f"<p>Torque limits: {_esc(_fmt(lim.tolist()))} N m</p>" if lim is not None else "")
            + ("<p>Reference: the paper's S-curve.</p>" if reference_path(res) is not None else ""),
        ),
        _section(
            "figures",
            f"Figures in the result ({len(figures)})",
            "".join(_figure(p) for p in figures)
            or '<p class="note">No figures in this result.</p>',
        ),
        f"<script>{_SCRIPT}</script>",
        "</body></html>",
    ]
    path = write_text_atomic(out / REPORT_NAME, "\n".join(parts) + "\n")
    log.info("wrote %s (%d figures embedded)", path, len(figures) + 1)
    return path
