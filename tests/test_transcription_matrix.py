"""Every feature of the planner on both transcriptions, lifted and condensed.

The two NLPs discretise the same equations (:mod:`sphere_ocp.ocp.transcriptions.condensed`), so
where a problem has one optimum near the common start both must reach it: the lifted
NLP, CasADi's AD of the whole collocation, is the independent computation the
condensed one (Newton per interval and the implicit-function theorem's derivatives)
is checked against. IPOPT stops at a scaled KKT error of ``tol = 1e-8``; the
objectives then agree to a few times that in relative terms (measured: 1e-14 to
1e-10), so :data:`RTOL_OBJ` = 1e-6 leaves a wide margin yet catches a missing or
wrong row, whose optimum moves by far more. The horizons of the free-horizon
problems are held to the same tolerance, the mesh states to :data:`ATOL_X`.

Every case passes ``solver.transcription`` explicitly (both arms), and its guess and
the free horizons' start, so the file does not depend on the defaults. The problems
are the shipped files on coarse meshes, written to ``tmp_path`` with their changes
and read back as a planner reads them. They are evaluated by CasADi's virtual machine
(``solver.compile: false``): the compiled code is the same Functions (checked against
them in ``test_codegen.py``), and without a compile per structure (every scheme and
degree, every row kind) the file's time is its solves'.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from support.paths import PROBLEMS

from sphere_ocp.ocp.guess.guesses import from_result, make_guess
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, load_problem
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.solving.solver import solve, solve_transcription
from sphere_ocp.ocp.transcriptions.condensed import CondensedTranscription
from sphere_ocp.ocp.transcriptions.registry import make_transcription
from sphere_ocp.state import XY

pytestmark = pytest.mark.slow  # every case solves plans (about 90 s in all on 2 cores)

#: Relative objective agreement of the two forms (IPOPT's tol 1e-8; see the docstring).
RTOL_OBJ = 1e-6
#: Mesh states of the two forms' plans, relative and absolute [m, rad, m/s, rad/s]:
#: at a KKT error of 1e-8 the states agree to about 1e-6 (measured: up to 2e-6, and
#: 1.2e-4 on a wheel angle of 12.5 rad); another local optimum or a wrong row moves
#: them by centimetres and tenths of a radian.
TOL_X = 1e-4

FORMS = ("lifted", "condensed")

#: The motor of the motor case: problems/s_curve_tracking_motor.yaml's.
MOTOR_12V = {"catalog": "motors.yaml", "name": "brushed_12v_10w",
             "gearhead": "planetary_1stage", "ratio": 5.2, "rotor_dynamics": True}  # fmt: skip
#: The motor of the minimum-energy cases: problems/obstacles/one_zone_energy.yaml's.
MOTOR_24V = {"catalog": "motors.yaml", "name": "bldc_24v_30w",
             "gearhead": "planetary_2stage", "ratio": 14, "rotor_dynamics": True}  # fmt: skip


#: What each file's cases fix that would otherwise be the planner's defaults: the
#: guess (the under-actuated inverse along a reference; a straight roll, or the inverse
#: dynamics along the route around the zones, between two points), and a free
#: horizon's guess and start (the cases of :func:`test_minimum_time` set the start).
PINNED: dict[str, dict[str, Any]] = {
    "s_curve_tracking.yaml": {"guess": {"kind": "reference"}},
    "s_curve_tracking_motor.yaml": {"guess": {"kind": "reference"}},
    "suite/waypoints.yaml": {"guess": {"kind": "reference"}},
    "point_to_point_min_energy.yaml": {"guess": {"kind": "straight"}},
    "point_to_point_min_time.yaml": {"guess": {"kind": "straight"}, "horizon": {"guess": 8.0}},
    "obstacles/one_zone_time.yaml": {
        "guess": {"kind": "inverse"},
        "horizon": {"guess": 8.0},
        "solver": {"warm_start_fixed_time": False},
    },
    "obstacles/one_zone_energy.yaml": {"guess": {"kind": "inverse"}},
}


def _merge(base: dict, changes: dict) -> dict:
    """``base`` with ``changes`` merged section by section; a None value drops a key."""
    out = copy.deepcopy(base)
    for k, v in changes.items():
        if v is None:
            out.pop(k, None)
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def problem_file(folder: Path, base: str, form: str, **changes: Any) -> Path:
    """The shipped problem ``base`` (relative to ``problems/``) with its
    :data:`PINNED` settings, ``changes``, ``solver.transcription: form`` and
    ``solver.compile: false``, written to ``folder``; its robot and motor catalog are
    named by absolute paths."""
    src = PROBLEMS / base
    data = yaml.safe_load(src.read_text())
    data = _merge(_merge(data, PINNED[base]), changes)
    if isinstance(data.get("robot"), str):
        data["robot"] = str((src.parent / data["robot"]).resolve())
    motor = data.get("motor")
    if isinstance(motor, dict) and isinstance(motor.get("catalog"), str):
        motor["catalog"] = str((PROBLEMS / Path(motor["catalog"]).name).resolve())
    data["solver"] = {**(data.get("solver") or {}), "transcription": form, "compile": False}
    path = folder / f"{Path(base).stem}_{form}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def problems(folder: Path, base: str, **changes: Any) -> dict[str, OcpProblem]:
    """The problem on each form (:func:`problem_file`), by form."""
    return {f: load_problem(problem_file(folder, base, f, **changes)) for f in FORMS}


def solve_both(folder: Path, base: str, **changes: Any) -> dict[str, OcpResult]:
    """Solves of the problem on each form (uncertified), by form."""
    return {f: solve(p, verbose=False, certificate=False)
            for f, p in problems(folder, base, **changes).items()}  # fmt: skip


def assert_same_optimum(res: dict[str, OcpResult]) -> None:
    a, b = res["lifted"], res["condensed"]
    assert a.success and b.success, (a.status, b.status)
    np.testing.assert_allclose(b.objective, a.objective, rtol=RTOL_OBJ)
    np.testing.assert_allclose(b.final_time, a.final_time, rtol=RTOL_OBJ)
    assert b.X.shape == a.X.shape and b.lam_g.size == a.lam_g.size
    np.testing.assert_allclose(b.X, a.X, rtol=TOL_X, atol=TOL_X)


def assert_optima_shared(pbs: dict[str, OcpProblem], res: dict[str, OcpResult]) -> None:
    """Each form's optimum is one of the other's: warm-started there (primal and dual,
    in the lifted layout a result stores), the other form stops within 3 iterations at
    the same objective and final time. For problems with several local minima, where
    the two forms' iterates from a guess may end in different ones."""
    for src, dst in (("lifted", "condensed"), ("condensed", "lifted")):
        assert res[src].success, (src, res[src].status)
        tr = make_transcription(pbs[dst])
        r = solve_transcription(tr, make_guess(tr.robot, pbs[dst]), verbose=False,
                                certificate=False, warm=res[src])  # fmt: skip
        assert r.success and r.iterations <= 3, (src, dst, r.status, r.iterations)
        np.testing.assert_allclose(r.objective, res[src].objective, rtol=RTOL_OBJ)
        np.testing.assert_allclose(r.final_time, res[src].final_time, rtol=RTOL_OBJ)


def assert_via_points_met(pb: OcpProblem, r: OcpResult) -> None:
    """Each via-point within its tolerance at one of the plan's mesh points (its
    tolerance plus the solver's constraint tolerance, on the squared distance)."""
    for v in pb.via:
        d2 = np.min((r.X[:, XY][:, 0] - v.x) ** 2 + (r.X[:, XY][:, 1] - v.y) ** 2)
        assert d2 <= v.tolerance**2 + 1e-8, (v, np.sqrt(d2))


S_CURVE = "s_curve_tracking.yaml"


# ----------------------------------------------------------------------- schemes
@pytest.mark.parametrize(
    ("scheme", "degree"),
    [("radau", 1), ("radau", 2), ("radau", 3), ("radau", 4), ("radau", 5),
     ("trapezoidal", 3), ("hermite-simpson", 3)],
)  # fmt: skip
def test_tracking_every_scheme_and_degree(tmp_path, scheme, degree):
    res = solve_both(tmp_path, S_CURVE,
                     discretisation={"N": 20, "scheme": scheme, "degree": degree})  # fmt: skip
    assert_same_optimum(res)


# ----------------------------------------------------------------------- via-points
#: A timed via-point 5 cm off the S-curve at t = 5 s (its reference point is (1, 0)),
#: and an untimed one 5 cm off it near x = 1.6 m, whose mesh point the reference
#: chooses (where it passes closest); both rows bind. The last is at the reference's
#: end point (2, 0): its mesh point is the last one, X_N.
VIA_TRACKING = [{"x": 1.0, "y": 0.05, "tolerance": 0.01, "time": 5.0},
                {"x": 1.6, "y": -0.1, "tolerance": 0.02},
                {"x": 2.0, "y": 0.03, "tolerance": 0.01}]  # fmt: skip


@pytest.mark.parametrize(
    ("via", "scheme"),
    [(VIA_TRACKING[:1], "radau"), (VIA_TRACKING[1:], "radau"),
     (VIA_TRACKING, "hermite-simpson")],
    ids=["timed", "untimed", "both-hermite-simpson"],
)  # fmt: skip
def test_tracking_via_points(tmp_path, via, scheme):
    pbs = problems(tmp_path, S_CURVE, discretisation={"N": 20, "scheme": scheme}, via=via)
    res = {f: solve(p, verbose=False, certificate=False) for f, p in pbs.items()}
    assert_same_optimum(res)
    tr = make_transcription(pbs["condensed"])
    assert isinstance(tr, CondensedTranscription)
    assert tr.via_indices == make_transcription(pbs["lifted"]).via_indices
    if len(via) == 3:
        assert tr.via_indices[-1] == tr.layout.N  # the last via-point is at X_N
    for f in FORMS:
        assert_via_points_met(pbs[f], res[f])
        # the rows bind: their multipliers (the last rows of g) are not zero
        assert np.all(np.abs(res[f].lam_g[-len(via) :]) > 1e-3), res[f].lam_g[-len(via) :]
    np.testing.assert_allclose(res["condensed"].lam_g[-len(via) :],
                               res["lifted"].lam_g[-len(via) :], rtol=1e-4)  # fmt: skip
    assert_optima_shared(pbs, res)  # the via-points' multipliers carried across forms


def test_point_to_point_via_point_on_the_route(tmp_path):
    """An untimed via-point without a reference: its mesh point is where the guess's
    route reaches it. The minimum-effort problem is smooth and near convex."""
    res = solve_both(
        tmp_path, "point_to_point_min_energy.yaml", discretisation={"N": 24},
        cost={"work": None, "effort": 1.0}, via=[{"x": 0.75, "y": 0.35, "tolerance": 0.02}],
    )  # fmt: skip
    assert_same_optimum(res)


# ----------------------------------------------------------------------- free horizon
@pytest.mark.parametrize("two_stages", [True, False], ids=["fixed-time-stage", "one-stage"])
def test_minimum_time(tmp_path, two_stages):
    """Minimum time from rest to rest has several local minima: at N = 20, from the
    straight guess in one stage, the lifted iterates end at t_f = 4.585 s and the
    condensed ones at 4.452 s (measured; N = 24 and other starts move either form from
    one to the other). So the check is that each form's optimum is the other's
    (:func:`assert_optima_shared`), final time included."""
    pbs = problems(tmp_path, "point_to_point_min_time.yaml", discretisation={"N": 20},
                   solver={"warm_start_fixed_time": two_stages})  # fmt: skip
    res = {f: solve(p, verbose=False, certificate=False) for f, p in pbs.items()}
    assert_optima_shared(pbs, res)
    for r in res.values():
        assert r.final_time < 8.0  # faster than the guess
        assert bool(r.stage_iterations) is two_stages, r.stage_iterations


# ----------------------------------------------------------------------- obstacles
@pytest.mark.parametrize("kind", ["time", "energy"])
def test_one_zone(tmp_path, kind):
    """Around one zone (the minimum-time case over a free horizon, the minimum-energy
    one with the work's slacks and the copper loss with a motor). The side of the zone
    is a choice of local optimum; from the same guess (the inverse dynamics along the
    shortest route) both forms go by the same side. In energy they reach the same
    optimum; in minimum time, under the non-monotone barrier, the two forms' iterates
    may settle in different local minima of t_f, so each form's optimum must be one of
    the other's (:func:`assert_optima_shared`)."""
    pbs = problems(tmp_path, f"obstacles/one_zone_{kind}.yaml", discretisation={"N": 30})
    res = {f: solve(p, verbose=False, certificate=False) for f, p in pbs.items()}
    if kind == "energy":
        assert_same_optimum(res)
    else:
        assert_optima_shared(pbs, res)


# ----------------------------------------------------------------------- motor, energy
def test_motor_envelope(tmp_path):
    res = solve_both(tmp_path, "s_curve_tracking_motor.yaml", discretisation={"N": 20})
    assert_same_optimum(res)


def test_minimum_energy_with_motor(tmp_path):
    """Positive work and copper loss with a motor, no zones."""
    res = solve_both(tmp_path, "point_to_point_min_energy.yaml", discretisation={"N": 30},
                     motor=MOTOR_24V, cost={"copper_loss": 1.0})  # fmt: skip
    assert_same_optimum(res)


# ----------------------------------------------------------------------- waypoints
def test_waypoints_reference(tmp_path):
    res = solve_both(tmp_path, "suite/waypoints.yaml", discretisation={"N": 40})
    assert_same_optimum(res)


# ----------------------------------------------------------------------- mesh refinement
def test_mesh_refinement(tmp_path):
    res = solve_both(tmp_path, S_CURVE,
                     discretisation={"N": 12, "tolerance": 1e-3, "max_rounds": 3})  # fmt: skip
    a, b = res["lifted"], res["condensed"]
    assert a.mesh_refinement is not None and b.mesh_refinement is not None
    ha, hb = a.mesh_refinement["history"], b.mesh_refinement["history"]
    assert len(ha) > 1, "the case must refine"
    # the same meshes round by round (both refine on the same estimates) ...
    assert [(h["N"], h["degree"]) for h in hb] == [(h["N"], h["degree"]) for h in ha]
    # ... and the same optimum on the last
    assert_same_optimum(res)


# ----------------------------------------------------------------------- warm starts
def test_warm_starts_across_forms_and_to_a_neighbour(tmp_path):
    """A result is stored in the lifted layout, so it warm-starts either form: from
    either form's optimum, the other stops at once at the same objective. A sweep's
    neighbour (another A2 of the S-curve, the same layout) warm-started from a result
    (``from_result``, as the sweeps do) reaches the neighbour's own optimum, on each
    form, from a result of either form."""
    base = {"discretisation": {"N": 20}}
    pbs = problems(tmp_path, S_CURVE, **base)
    res = {f: solve(p, verbose=False, certificate=False) for f, p in pbs.items()}
    assert_same_optimum(res)
    assert_optima_shared(pbs, res)
    sub = tmp_path / "neighbour"
    sub.mkdir()
    nb = problems(sub, S_CURVE, reference={"A2": 0.12}, **base)
    cold = {f: solve(p, verbose=False, certificate=False) for f, p in nb.items()}
    assert_same_optimum(cold)
    for src in FORMS:
        for dst in FORMS:
            guess = from_result(res[src], nb[dst].horizon.duration)
            assert guess.source is res[src]  # unstretched: a primal-dual warm start
            r = solve(nb[dst], verbose=False, certificate=False, guess=guess)
            assert r.success, (src, dst, r.status)
            np.testing.assert_allclose(r.objective, cold[dst].objective, rtol=RTOL_OBJ)
            assert r.iterations <= cold[dst].iterations, (src, dst)


@pytest.mark.slow
def test_a_transcription_says_whether_it_has_a_symbolic_nlp():
    """The lifted NLP is there as CasADi expressions (what co-design embeds), and its
    objective at a point is the one IPOPT's NLP gives; the condensed one says plainly
    that it has none."""
    import casadi as ca

    pb = load_problem(PROBLEMS / "s_curve_tracking.yaml").with_discretisation(N=10)
    solver = dataclasses.replace(pb.solver, transcription="lifted")
    lifted = make_transcription(pb.replace(solver=solver))
    assert lifted.has_symbolic_nlp
    nlp = lifted.symbolic_nlp()
    assert set(nlp) == {"x", "p", "f", "g"}
    assert nlp["x"].size1() == lifted.lbx.size and nlp["g"].size1() == lifted.lbg.size
    g0 = make_guess(lifted.robot, pb)
    w0 = lifted.pack(g0.T, g0.X_of_t, g0.tau_of_t(g0.T * lifted.fractions[:-1]).reshape(10, 3))
    f = ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])
    fc = ca.Function("fc", [lifted.nlp["x"]], [lifted.nlp["f"]])
    assert float(f(w0, lifted.nlp_parameter_values)) == pytest.approx(float(fc(w0)), rel=1e-12)
    condensed = make_transcription(pb)
    assert not condensed.has_symbolic_nlp
    with pytest.raises(NotImplementedError, match="solver.transcription: lifted"):
        condensed.symbolic_nlp()
