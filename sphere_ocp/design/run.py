"""A design study, whole: the design NLP, the plans at its optimum, the snap to the
catalog and the sensitivities (:func:`design`); :func:`write_design` writes it."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sphere_ocp import schema
from sphere_ocp.io import write_csv, write_json
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.solver import solve

from .nlp import DesignNlp, phi
from .sensitivity import ScenarioSensitivity
from .spec import OBJECTIVE_TEXT, DesignSpec

log = logging.getLogger(__name__)

DESIGN_FILE = schema.SUMMARY_FILE
HISTORY_CSV = schema.DESIGN_HISTORY_CSV
SCENARIOS_DIR = schema.DESIGN_SCENARIOS_DIR
REPORT_FILE = schema.DESIGN_REPORT_FILE


@dataclass
class Plans:
    """The planner's plans of every scenario at one design, and what they ask."""

    values: dict[str, float]
    problems: list[OcpProblem]
    results: list[OcpResult]
    requirements: list[dict[str, Any]]
    terms: dict[str, float]
    objective: float

    @property
    def certified(self) -> bool:
        return all(r.certificate is not None and r.certificate.passed for r in self.results)


@dataclass
class DesignResult:
    """A design study's outcome (see :func:`design`)."""

    spec: DesignSpec
    success: bool
    status: str
    iterations: int
    t_solve_s: float
    t_build_s: float
    start: dict[str, float]
    values: dict[str, float]
    terms: dict[str, float]
    objective: float
    history: list[dict[str, float]]
    plans: Plans | None
    snapped: dict[str, Any] | None
    sensitivities: list[dict[str, Any]] = field(default_factory=list)
    scan: dict[str, list[dict[str, Any]]] = field(default_factory=dict)


def requirements_of(result: OcpResult, problem: OcpProblem) -> dict[str, Any]:
    """What a plan asks of the drive: per wheel, the peak and RMS torque at the wheel and
    at the motor's shaft (the gear's load at its efficiency), the peak wheel speed; the
    positive work, the copper loss, the horizon and the plan's own objective."""
    U = np.asarray(result.U, float)
    t = np.asarray(result.t, float)
    h = np.diff(t)
    T = float(t[-1] - t[0])
    m = problem.motor
    G, eta = (1.0, 1.0) if m is None else (m.geared.ratio, m.geared.efficiency)
    ms = (h[:, None] * U**2).sum(axis=0) / T
    X = result.sample(np.linspace(t[0], t[-1], 1001))
    speed = np.abs(X[:, 15:18]).max(axis=0)
    tau_d = result.controls(np.linspace(t[0], t[-1], 1001))
    rates = X[:, 15:18]
    work = float(np.trapezoid(np.maximum(tau_d * rates, 0).sum(axis=1),
                              np.linspace(t[0], t[-1], 1001)))  # fmt: skip
    copper = 0.0
    if m is not None:
        copper = float((h[:, None] * U**2).sum()) * m.geared.copper_coefficient
    return {
        "peak_torque_Nm": np.abs(U).max(axis=0).tolist(),
        "rms_torque_Nm": np.sqrt(ms).tolist(),
        "rms_shaft_torque_Nm": (np.sqrt(ms) / (G * eta)).tolist(),
        "peak_speed_rad_s": speed.tolist(),
        "work_J": work,
        "copper_loss_J": copper,
        "energy_J": work + copper,
        "T_s": T,
        "objective": float(result.objective),
    }


def _terms(spec: DesignSpec, reqs: list[dict[str, Any]]) -> dict[str, float]:
    """The objective's terms from the plans' requirements."""
    weights = [s.weight for s in spec.scenarios]
    out = {}
    for k in spec.objective:
        if k == "peak_torque":
            out[k] = max(max(r["peak_torque_Nm"]) for r in reqs)
        elif k == "rms_torque":
            out[k] = max(max(r["rms_shaft_torque_Nm"]) for r in reqs)
        elif k == "energy":
            out[k] = sum(w * r["energy_J"] for w, r in zip(weights, reqs, strict=True))
        else:
            out[k] = sum(
                w * r["T_s"]
                for w, r, s in zip(weights, reqs, spec.scenarios, strict=True)
                if s.problem.horizon.free
            )
    return out


def plan_at(spec: DesignSpec, values: dict[str, float], motor: Any = None) -> Plans:
    """Every scenario planned from the defaults at ``values`` (``motor``, a
    :class:`~sphere_ocp.ocp.problem.sections.MotorSpec`, replaces the design's)."""
    problems = spec.problems_at(values)
    if motor is not None:
        problems = [pb.replace(motor=motor) for pb in problems]
    results = [solve(pb, verbose=False) for pb in problems]
    reqs = [requirements_of(r, pb) for r, pb in zip(results, problems, strict=True)]
    terms = _terms(spec, reqs)
    return Plans(dict(values), problems, results, reqs, terms, phi(spec, terms))


def _history_callback(nlp: DesignNlp, history: list[dict[str, float]],
                      recording: dict[str, bool]) -> Any:  # fmt: skip
    import casadi as ca

    class _Recorder(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("design_history", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> Any:
            n = ca.nlpsol_out(i)
            if n in ("f",):
                return ca.Sparsity.dense(1)
            if n in ("x", "lam_x"):
                return ca.Sparsity.dense(nlp.nx)
            if n in ("g", "lam_g"):
                return ca.Sparsity.dense(nlp.lbg.size)
            return ca.Sparsity(0, 0)

        def eval(self, arg: Any) -> list:
            if not recording["on"]:
                return [0]
            x = np.array(arg[0]).ravel()
            row = {"iteration": float(len(history)), "objective": float(arg[1])}
            row.update(nlp.values(x))
            history.append(row)
            if len(history) % 10 == 1:
                vals = ", ".join(f"{k} {v:.5g}" for k, v in nlp.values(x).items())
                log.info("design iteration %d: objective %.6g, %s", len(history) - 1,
                         row["objective"], vals)  # fmt: skip
            return [0]

    return _Recorder()


def _wheels(result: OcpResult) -> Any:
    """A plan's wheel torques and speeds at 100 Hz, as the sizing reads them."""
    from types import SimpleNamespace

    from sphere_ocp.analysis.requirements import load_trajectory

    t = np.linspace(result.t[0], result.t[-1], max(int(100 * result.final_time), 2) + 1)
    X = result.sample(t)
    return load_trajectory(SimpleNamespace(t=t, tau=result.controls(t), wheel_speed=X[:, 15:18]))


def snap(spec: DesignSpec, values: dict[str, float], plans: Plans) -> dict[str, Any] | None:
    """The cheapest catalog motor x gearhead x listed ratio near the continuous optimum
    that drives every scenario: candidates are each gearhead's listed ratios on each
    side of the optimum's ratio, for every motor of the catalog; those the optimum's
    plans already rule out (:func:`~sphere_ocp.analysis.sizing.judge`) are dropped, the
    rest re-planned with the geometry fixed, cheapest first, until one certifies and
    fits on every scenario."""
    if spec.motor is None:
        return None
    from sphere_ocp.analysis.sizing import judge
    from sphere_ocp.ocp.problem.sections import MotorSpec

    cat = spec.motor.catalog
    G = values.get("ratio", spec.motor_ratio)
    candidates = []
    for gh in cat.gearheads:
        below = [g for g in gh.ratios if g <= G]
        above = [g for g in gh.ratios if g > G]
        near = ([max(below)] if below else []) + ([min(above)] if above else [])
        for ratio in near:
            for mo in cat.motors:
                candidates.append((mo.price + gh.price, mo, gh, ratio))
    candidates.sort(key=lambda c: (c[0], c[3]))
    tried = []
    for price, mo, gh, ratio in candidates:
        pre = [judge(_wheels(r), mo, gh, ratio) for r in plans.results]
        if not all(v.feasible for v in pre):
            reasons = sorted({f for v in pre for f in v.failed})
            tried.append({"motor": mo.name, "gearhead": gh.name, "ratio": ratio,
                          "price": price, "fits": False, "why": reasons})  # fmt: skip
            continue
        spec_m = MotorSpec(
            mo.dc.through(ratio, gh.efficiency),
            name=mo.name,
            gearhead=gh.name,
            catalog=cat.source,
            rotor_dynamics=spec.motor.rotor_dynamics,
        )
        log.info("snap: re-planning with %s through %s at %g:1", mo.name, gh.name, ratio)
        p = plan_at(spec, {**values, "ratio": ratio}, motor=spec_m)
        post = [judge(_wheels(r), mo, gh, ratio) for r in p.results]
        ok = p.certified and all(v.feasible for v in post)
        entry = {"motor": mo.name, "gearhead": gh.name, "ratio": ratio, "price": price,
                 "fits": bool(all(v.feasible for v in post)), "certified": p.certified,
                 "objective": p.objective, "terms": p.terms}  # fmt: skip
        tried.append(entry)
        if ok:
            return {**entry, "plans": p, "tried": tried}
    return {"motor": None, "tried": tried}


def near_optimum(nlp: DesignNlp, solver: Any, x_opt: np.ndarray,
                 duals: tuple[np.ndarray, np.ndarray], *, points: int = 5,
                 share: float = 0.05) -> dict[str, list[dict[str, Any]]]:  # fmt: skip
    """The design NLP re-solved with each variable moved by up to ``share`` of its range
    about the optimum (the others held at theirs), from the optimum: per variable, the
    points' value, success, design objective and requirements (largest peak wheel
    torque, largest RMS shaft torque, total energy). ``duals`` are the optimum's
    ``(lam_g, lam_x)``: every re-solve starts from the optimum, primal and dual."""
    spec = nlp.spec
    opt = nlp.values(x_opt)
    weights = [s.weight for s in spec.scenarios]
    out: dict[str, list[dict[str, Any]]] = {}
    for v in spec.variables:
        d = share * (v.upper - v.lower)
        vals = sorted({float(np.clip(opt[v.name] + f * d, v.lower, v.upper))
                       for f in np.linspace(-1, 1, points)})  # fmt: skip
        pts = []
        for val in vals:
            fixed = {**opt, v.name: val}
            lbx, ubx = nlp.bounds(fixed)
            x0 = np.clip(x_opt, lbx, ubx)
            sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg, lam_g0=duals[0],
                         lam_x0=duals[1])  # fmt: skip
            x = np.array(sol["x"]).ravel()
            m = nlp.metrics(x)
            pts.append({
                "value": val, "success": bool(solver.stats().get("success")),
                "nlp_objective": float(sol["f"]), "objective": phi(spec, nlp.terms(x)),
                "peak_torque_Nm": max(s["peak_torque"] for s in m),
                "rms_shaft_torque_Nm": max(max(s["rms_shaft"]) for s in m),
                "energy_J": sum(w * (s["work"] + s["copper"]) for w, s in zip(weights, m,
                                                                               strict=True)),
            })  # fmt: skip
        out[v.name] = pts
    return out


def design(spec: DesignSpec, *, verbose: bool = False, snapping: bool = True,
           sensitivities: bool = True, scan: bool = True) -> DesignResult:  # fmt: skip
    """Run a design study: the design NLP from the start, the scenarios planned from the
    defaults at its optimum, the catalog snap and the sensitivities there."""
    n = len(spec.scenarios)
    log.info("design %s: planning %d scenario%s at the start", spec.name, n, "" if n == 1 else "s")
    nlp = DesignNlp(spec, verbose=verbose)
    history: list[dict[str, float]] = []
    recording = {"on": True}
    cb = _history_callback(nlp, history, recording)
    solver = nlp.solver({"iteration_callback": cb})
    lam_g0, lam_x0 = nlp.start_duals()
    lbx, ubx = nlp.bounds()
    x0 = nlp.start_vector()
    log.info("design %s: one NLP of %d variables and %d rows", spec.name, nlp.nx, nlp.lbg.size)
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg, lam_g0=lam_g0,
                 lam_x0=lam_x0)  # fmt: skip
    st = solver.stats()
    x = np.array(sol["x"]).ravel()
    duals = (np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel())
    success = bool(st.get("success"))
    values = nlp.values(x)
    terms = nlp.terms(x)
    log.info("design %s: %s after %d iterations: %s", spec.name, st.get("return_status"),
             st.get("iter_count", -1),
             ", ".join(f"{k} {v:.6g}" for k, v in values.items()))  # fmt: skip
    plans = snapped = None
    sens: list[dict[str, Any]] = []
    near: dict[str, list[dict[str, Any]]] = {}
    if success:
        if scan:
            log.info("design %s: the requirements near the optimum", spec.name)
            recording["on"] = False  # the scan's iterations are not the design's
            near = near_optimum(nlp, solver, x, duals)
        plans = plan_at(spec, values)
        if snapping:
            snapped = snap(spec, values, plans)
        if sensitivities:
            for pb, planned in zip(plans.problems, plans.results, strict=True):
                log.info("sensitivities of %s", pb.name)
                try:
                    s = ScenarioSensitivity(pb, start=planned).sensitivity()
                except RuntimeError as exc:  # a solve or a linear system that fails
                    log.warning("no sensitivities of %s: %s", pb.name, str(exc)[:200])
                    sens.append({"scenario": pb.name, "error": str(exc)[:500]})
                    continue
                sens.append({"scenario": pb.name, **s.to_dict()})
    return DesignResult(
        spec=spec, success=success, status=str(st.get("return_status")),
        iterations=int(st.get("iter_count", -1)), t_solve_s=float(st.get("t_wall_total", math.nan)),
        t_build_s=nlp.t_build_s, start=spec.start, values=values, terms=terms,
        objective=phi(spec, terms), history=history, plans=plans, snapped=snapped,
        sensitivities=sens, scan=near,
    )  # fmt: skip


def summary(res: DesignResult) -> dict[str, Any]:
    """The study's ``summary.json``."""
    spec = res.spec
    out: dict[str, Any] = {
        "name": spec.name,
        "file": spec.file,
        "success": res.success,
        "status": res.status,
        "iterations": res.iterations,
        "t_build_s": res.t_build_s,
        "t_solve_s": res.t_solve_s,
        "objective": {
            "terms": dict(spec.objective),
            "meaning": {k: OBJECTIVE_TEXT[k] for k in spec.objective},
        },  # fmt: skip
        "variables": [
            {
                "name": v.name,
                "lower": v.lower,
                "upper": v.upper,
                "start": v.start,
                "optimum": res.values[v.name],
            }
            for v in spec.variables
        ],  # fmt: skip
        "design_nlp": {"terms": res.terms, "objective": res.objective},
    }
    if res.plans is not None:
        out["continuous"] = {
            "values": res.plans.values, "terms": res.plans.terms,
            "objective": res.plans.objective, "certified": res.plans.certified,
            "scenarios": [{"name": pb.name, "certified": bool(r.certificate is not None
                                                              and r.certificate.passed),
                           "status": r.status, **q}
                          for pb, r, q in zip(res.plans.problems, res.plans.results,
                                              res.plans.requirements, strict=True)],
        }  # fmt: skip
    if res.snapped is not None:
        sn = {k: v for k, v in res.snapped.items() if k != "plans"}
        out["snapped"] = sn
    if res.sensitivities:
        out["sensitivities"] = res.sensitivities
    if res.scan:
        out["near_optimum"] = res.scan
    return out


def write_design(res: DesignResult, out: Path) -> dict[str, Path]:
    """Write a study into ``out``: ``summary.json``, the history, each scenario's plan at
    the optimum (and at the snapped design) and the report."""
    from sphere_ocp.outputs.solve import write_solve_outputs

    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    if res.plans is not None:
        for pb, r in zip(res.plans.problems, res.plans.results, strict=True):
            write_solve_outputs(r, pb, out / SCENARIOS_DIR / pb.name, figures=False)
    if res.snapped is not None and "plans" in res.snapped:
        p = res.snapped["plans"]
        for pb, r in zip(p.problems, p.results, strict=True):
            write_solve_outputs(r, pb, out / SCENARIOS_DIR / "snapped" / pb.name, figures=False)
    units = {"L1": "m", "r": "m", "alpha_deg": "deg", "psi0_deg": "deg", "ratio": "-"}
    cols = [
        ("iteration", "-", np.array([r["iteration"] for r in res.history])),
        ("objective", "-", np.array([r["objective"] for r in res.history])),
    ]
    cols += [(n, units[n], np.array([r[n] for r in res.history])) for n in res.spec.names]
    paths["history"] = write_csv(out / HISTORY_CSV, cols)  # fmt: skip
    if res.scan:
        from .figure import requirements_figure

        paths["figure"] = requirements_figure(res.scan, res.values, out / schema.DESIGN_FIGURE)
    paths["design"] = write_json(out / DESIGN_FILE, summary(res))
    from .report import design_report

    paths["report"] = out / REPORT_FILE
    paths["report"].write_text(design_report(res), encoding="utf-8")
    return paths
