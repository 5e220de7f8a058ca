"""The design study's report (``report.md``): the design, the plans at it, the snap and
the sensitivities as "1 cm more L1 costs X mN m"."""

from __future__ import annotations

from typing import Any

from .sensitivity import KKT_RESIDUAL_OK, one_sided_differ

#: The step each sensitivity is shown for, and its text.
STEPS = {
    "L1": (0.01, "1 cm more L1"), "r": (0.01, "1 cm more r"),
    "alpha_deg": (1.0, "1 deg more alpha"), "psi0_deg": (1.0, "1 deg more psi0"),
    "ratio": (1.0, "a ratio 1 higher"), "m1": (0.1, "100 g more payload on m1"),
    "m2": (0.1, "100 g more shell"), "m3": (0.01, "10 g more per wheel"),
}  # fmt: skip
#: The unit each parameter's reach is shown in, and its factor from SI.
UNITS = {
    "L1": ("mm", 1e3), "r": ("mm", 1e3), "alpha_deg": ("deg", 1.0), "psi0_deg": ("deg", 1.0),
    "ratio": ("", 1.0), "m1": ("g", 1e3), "m2": ("g", 1e3), "m3": ("g", 1e3),
}  # fmt: skip


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _reach(s: dict[str, Any], name: str) -> str:
    r = s.get("radius", {}).get(name, "-")
    if r == "-":
        return r
    if r is None:
        return "no change ahead"
    unit, factor = UNITS[name]
    return f"+-{_fmt(factor * r)} {unit}".rstrip()


#: A derivative that moves by more than this share of itself between the two solves of
#: a singular KKT system is marked uncertain.
SPREAD_SHOWN = 1e-4


def _requirement(s: dict[str, Any], q: str, name: str, factor: float) -> str:
    g = s["gradients"][q][name]
    spread = s.get("spread", {}).get(q, {}).get(name, 0.0)
    mark = "~" if spread > SPREAD_SHOWN * abs(g) else ""
    return mark + _fmt(factor * g)


def _objective(s: dict[str, Any], name: str, step: float) -> str:
    g = s["gradients"]["objective"][name]
    pair = s.get("one_sided", {}).get("objective", {}).get(name)
    if pair is not None:
        bw, fw = pair
        if one_sided_differ(bw, fw):
            return f"{_fmt(step * bw)} / {_fmt(step * fw)} (kink)"
    return _fmt(step * g)


def design_report(res: Any) -> str:
    """The Markdown report of a :class:`~sphere_ocp.design.run.DesignResult`."""
    spec = res.spec
    lines = [f"# Design study `{spec.name}`", ""]
    lines.append(
        f"From `{spec.file}`. The design NLP: {res.status} after {res.iterations} "
        f"IPOPT iterations, {res.t_solve_s:.2f} s (built in {res.t_build_s:.1f} s)."
    )
    lines += ["", "| variable | lower | upper | start | optimum |", "|---|---|---|---|---|"]
    for v in spec.variables:
        lines.append(
            f"| {v.name} | {_fmt(v.lower)} | {_fmt(v.upper)} | {_fmt(v.start)} | "
            f"{_fmt(res.values[v.name])} |"
        )
    lines += [
        "",
        "Objective: "
        + " + ".join(f"{w:g} x {k}" for k, w in spec.objective.items())
        + f"; in the design NLP {_fmt(res.objective)}.",
    ]
    if res.plans is not None:
        p = res.plans
        lines += [
            "",
            "## The scenarios planned from the defaults at the optimum",
            "",
            f"Objective {_fmt(p.objective)}; every plan certified: {p.certified}.",
            "",
            "| scenario | certified | peak torque [N m] | RMS shaft torque [mN m] | "
            "peak wheel speed [rad/s] | energy [J] |",
            "|---|---|---|---|---|---|",
        ]
        for pb, r, q in zip(p.problems, p.results, p.requirements, strict=True):
            ok = r.certificate is not None and r.certificate.passed
            lines.append(
                f"| {pb.name} | {ok} | {_fmt(max(q['peak_torque_Nm']))} | "
                f"{_fmt(1e3 * max(q['rms_shaft_torque_Nm']))} | "
                f"{_fmt(max(q['peak_speed_rad_s']))} | {_fmt(q['energy_J'])} |"
            )
    sn = res.snapped
    if sn is not None:
        lines += ["", "## Snapped to the catalog", ""]
        if sn.get("motor"):
            lines.append(
                f"Cheapest that works: {sn['motor']} through {sn['gearhead']} at "
                f"{sn['ratio']:g}:1 (price {sn['price']:g}); objective "
                f"{_fmt(sn['objective'])} against {_fmt(res.objective)} continuous."
            )
        else:
            lines.append("No catalog combination near the optimum drives every scenario.")
        lines += [
            "",
            "| motor | gearhead | ratio | price | fits | certified |",
            "|---|---|---|---|---|---|",
        ]
        for t in sn["tried"]:
            lines.append(
                f"| {t['motor']} | {t['gearhead']} | {t['ratio']:g} | {t['price']:g} | "
                f"{t['fits']} | {t.get('certified', '-')} |"
            )
    if res.sensitivities:
        lines += [
            "",
            "## Sensitivities at the optimum",
            "",
            "From each scenario's KKT conditions at its optimum (no finite "
            "differences). A peak marked *kink* is reached by more than one interval "
            "or wheel: the derivative is the active one's. An objective marked *kink* "
            "has different derivatives either way (less / more). *Holds for* is the "
            "change over which the plan's active set stays the same: past it, the "
            "plan's structure changes and the derivatives with it. A derivative marked "
            "~ is determined only roughly: the KKT system is singular and too large "
            "for an exact solve, and two regularisations of it give values more than "
            "1e-4 apart (`spread` in `summary.json`).",
            "",
        ]
        for s in res.sensitivities:
            if "error" in s:
                lines += [f"### {s['scenario']}", "", f"No sensitivities: {s['error']}", ""]
                continue
            lines += [f"### {s['scenario']}", ""]
            if s.get("kkt_residual", 0.0) > KKT_RESIDUAL_OK:
                lines += [
                    "*Approximate: its active set is rank-deficient, and the KKT system's "
                    f"relative residual is {s['kkt_residual']:.1e}.*",
                    "",
                ]
            lines += [
                "| change | objective | peak torque [mN m] | RMS torque [mN m] | energy [J] "
                "| holds for |",
                "|---|---|---|---|---|---|",
            ]
            g = s["gradients"]
            wheel = max(
                (k for k in s["values"] if k.startswith("peak_torque_")),
                key=lambda k: s["values"][k],
            )
            rwheel = max(
                (k for k in s["values"] if k.startswith("rms_torque_")),
                key=lambda k: s["values"][k],
            )
            kink = " (kink)" if s["kinks"].get(wheel) else ""
            for name, (step, text) in STEPS.items():
                if name not in g["objective"]:
                    continue
                lines.append(
                    f"| {text} | {_objective(s, name, step)} | "
                    f"{_requirement(s, wheel, name, 1e3 * step)}{kink} | "
                    f"{_requirement(s, rwheel, name, 1e3 * step)} | "
                    f"{_requirement(s, 'energy', name, step)} | {_reach(s, name)} |"
                )
            lines.append("")
    return "\n".join(lines) + "\n"
