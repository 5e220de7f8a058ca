"""Solving a transcription with IPOPT, and the free-horizon warm start."""

from __future__ import annotations

import dataclasses
import logging
import os
from typing import Any

import numpy as np

from sphere_ocp.errors import SingularityError
from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess.guesses import Trajectory, from_result, make_guess
from sphere_ocp.ocp.guess.routes import fixed_stage_horizon
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, model_of
from sphere_ocp.ocp.problem.sections import CostWeights, Horizon
from sphere_ocp.ocp.solving.certificate import certify
from sphere_ocp.ocp.solving.min_time import (
    FIXED_STAGE_OPTIONS,
    FREE_STAGE_OPTIONS,
    SINGLE_FREE_OPTIONS,
    torque_limited_horizon,
)
from sphere_ocp.ocp.solving.result import OcpResult
from sphere_ocp.ocp.transcriptions.heading import heading_chart_error
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.ocp.transcriptions.registry import make_transcription, run_ipopt

log = logging.getLogger(__name__)

_STAT_KEYS = ("t_wall_total", "t_wall_nlp_hess_l", "t_wall_nlp_jac_g", "t_wall_nlp_grad_f",
              "t_wall_nlp_g", "t_wall_nlp_f", "n_call_nlp_hess_l", "iter_count")  # fmt: skip


#: IPOPT options of a primal-dual warm start from a solution of the same problem
#: (``guess.kind: file``): it is already optimal, so start with a tiny barrier.
WARM_START_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-7,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
}

#: Warm start from a neighbouring problem (another robot, motor, reference; the same
#: layout): its active set may differ, so the barrier starts higher (measured:
#: docs/benchmarks.md, "sphere_ocp.ocp.solving.solver.NEIGHBOUR_WARM_START_OPTIONS").
NEIGHBOUR_WARM_START_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-3,
    "ipopt.warm_start_bound_push": 1e-5,
    "ipopt.warm_start_mult_bound_push": 1e-5,
    "ipopt.warm_start_slack_bound_push": 1e-5,
}

#: Warm start from a nearby optimum of a related problem (the previous horizon of a
#: receding-horizon controller; the scenarios' own plans inside a design NLP): a small
#: barrier and close pushes, between the two above.
NEARBY_WARM_START_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-4,
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
}


def spral_env_set() -> bool:
    """True if ``OMP_CANCELLATION`` and ``OMP_PROC_BIND`` are TRUE in the environment.

    SPRAL's OpenMP build refuses to run without them. The casadi 3.8.2 wheel's IPOPT
    links SPRAL without OpenMP (no libgomp is loaded), and SPRAL solves with or without
    them, so they are not required there.
    """
    return (
        os.environ.get("OMP_CANCELLATION", "").upper() == "TRUE"
        and os.environ.get("OMP_PROC_BIND", "").upper() == "TRUE"
    )


#: MUMPS' fill-reducing ordering (ICNTL(7)) per transcription: METIS (5) on the lifted
#: form's large banded systems, QAMD (6) on the condensed one (measured:
#: docs/benchmarks.md, "Solver options").
MUMPS_PIVOT_ORDER: dict[str, int] = {"lifted": 5, "condensed": 6}


#: Minimum energy (a positive-work cost over a fixed horizon): the constraints'
#: multipliers take the step that minimises the dual infeasibility, not the primal
#: step (measured: docs/benchmarks.md, "Solver options").
ENERGY_OPTIONS: dict[str, object] = {"ipopt.alpha_for_y": "min-dual-infeas"}

#: ``solver.mu_globalization: auto``: point to point (no reference) the adaptive
#: barrier never falls back to its monotone mode; tracking keeps IPOPT's default,
#: ``obj-constr-filter`` (measured: docs/benchmarks.md, "Solver options").
AUTO_MU_GLOBALIZATION = {"point_to_point": "never-monotone-mode", "tracking": "obj-constr-filter"}


def ipopt_options(problem: OcpProblem, *, verbose: bool = True) -> dict[str, Any]:
    """The nlpsol options of a problem (IPOPT prints its log to stdout when verbose)."""
    so = problem.solver
    lin = so.linear_solver
    if lin == "spral" and not spral_env_set():
        log.debug("SPRAL without OMP_CANCELLATION/OMP_PROC_BIND (fine for a serial SPRAL)")
    opts: dict[str, Any] = {
        "print_time": False,
        "record_time": True,
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": lin,
        "ipopt.max_iter": so.max_iter,
        "ipopt.tol": so.tol,
        "ipopt.constr_viol_tol": so.tol,
        "ipopt.mu_strategy": "adaptive",
    }
    if lin == "mumps":
        opts["ipopt.mumps_pivot_order"] = MUMPS_PIVOT_ORDER[so.transcription]
    glob = so.mu_globalization
    if glob == "auto":
        kind = "tracking" if problem.reference is not None else "point_to_point"
        glob = AUTO_MU_GLOBALIZATION[kind]
    opts["ipopt.adaptive_mu_globalization"] = glob
    if problem.cost.work > 0 and not problem.horizon.free:
        opts.update(ENERGY_OPTIONS)
    return opts


def _status(stats: dict) -> str:
    """IPOPT's return status."""
    return str(stats.get("return_status", "unknown"))


def solve_transcription(
    tr: Transcription,
    guess: Trajectory,
    *,
    verbose: bool = True,
    certificate: bool = True,
    warm: OcpResult | None = None,
    warm_options: dict | None = None,
    options: dict | None = None,
) -> OcpResult:
    """Run IPOPT on a built transcription.

    The start is ``guess``; ``warm``, an earlier result of the same layout, gives
    the primal and dual starting point instead (IPOPT's warm start, with
    ``warm_options``, default :data:`WARM_START_OPTIONS`). ``options`` are further
    nlpsol options (IPOPT's, as ``"ipopt.<name>"``), applied last.
    """
    pb = tr.problem
    opts = ipopt_options(pb, verbose=verbose)
    duals = {}
    if warm is not None:
        w0 = np.clip(warm.w, tr.lbx, tr.ubx)
        duals = {"lam_x0": warm.lam_x, "lam_g0": warm.lam_g}
        opts.update(WARM_START_OPTIONS if warm_options is None else warm_options)
    else:
        n = tr.layout.N
        tmid = guess.T * 0.5 * (tr.fractions[:-1] + tr.fractions[1:])
        U0 = np.clip(guess.tau_of_t(tmid), -pb.limits.tau_max, pb.limits.tau_max).reshape(n, 3)
        w0 = tr.pack(guess.T, guess.X_of_t, U0)
    if options:
        opts.update(options)
    sol = run_ipopt(tr, w0, opts, duals)
    st, t_make, w = sol["stats"], sol["t_make"], sol["w"]
    parts = tr.unpack(w)
    F = tr.derivatives(parts)
    T = parts["T"]
    result = OcpResult(
        success=bool(st.get("success", False)),
        status=_status(st),
        iterations=int(st.get("iter_count", -1)),
        t_build_s=tr.t_build_s + t_make,
        t_solve_s=float(st.get("t_wall_total", np.nan)),
        objective=float(sol["f"]),
        t=tr.times(T)["mesh"],
        X=parts["X"],
        U=parts["U"],
        Xs=parts["Xs"],
        F=F,
        scheme=tr.scheme.name,
        degree=tr.problem.discretisation.degree if tr.scheme.name == "radau" else 0,
        w=w,
        lam_g=np.asarray(sol["lam_g"]).ravel(),
        lam_x=np.asarray(sol["lam_x"]).ravel(),
        stats={k: st[k] for k in _STAT_KEYS if k in st},
    )
    log.info(
        "%s: %s after %d iterations, objective %.6g, %.2f s", pb.name, result.status,
        result.iterations, result.objective, result.t_solve_s,
    )  # fmt: skip
    if certificate:
        result = result.with_certificate(certify(result, tr.robot, problem=pb))
    return result


def warm_startable(tr: Transcription, earlier: OcpResult) -> bool:
    """True if ``earlier`` has the layout of ``tr`` (same scheme, mesh and rows)."""
    same = (earlier.scheme, earlier.N) == (tr.scheme.name, tr.layout.N)
    return (
        same
        and earlier.w.size == tr.layout.nw
        and earlier.lam_g.size == tr.lbg.size
        and np.allclose(earlier.t, tr.times(earlier.final_time)["mesh"], rtol=1e-12, atol=1e-12)
    )


def _solve_refining(
    problem: OcpProblem,
    robot: SphereRobot | None,
    *,
    verbose: bool,
    certificate: bool,
    guess: Trajectory | None,
) -> OcpResult:
    """:func:`solve` with mesh refinement: to ``discretisation.tolerance`` if set,
    else (certified, ``discretisation.refine``) on the problem's mesh, refined only if
    the plan fails its certificate (:func:`sphere_ocp.ocp.solving.mesh.refine_uncertified`)."""
    from sphere_ocp.ocp.solving import mesh  # refines by calling this module's solves

    if problem.discretisation.tolerance is not None:
        return mesh.solve_refined(problem, robot, solve, solve_transcription, verbose=verbose,
                                  certificate=certificate, guess=guess)  # fmt: skip
    on_mesh = problem.with_discretisation(refine=False)
    first = solve(on_mesh, robot, verbose=verbose, certificate=True, guess=guess)
    return mesh.refine_uncertified(problem, robot, first, solve, solve_transcription,
                                   verbose=verbose, guess=guess)  # fmt: skip


def solve(
    problem: OcpProblem,
    robot: SphereRobot | None = None,
    *,
    verbose: bool = True,
    certificate: bool = True,
    guess: Trajectory | None = None,
) -> OcpResult:
    """Build and solve ``problem``; with a free horizon, optionally in two stages.

    With a free horizon and ``solver.warm_start_fixed_time`` (and no ``guess``), the
    effort-optimal plan at the fixed horizon ``horizon.guess`` is solved first; the
    free-horizon solve starts from it, stretched to the horizon at which its peak
    torque meets the bound (:mod:`sphere_ocp.ocp.solving.min_time`).

    With ``discretisation.tolerance``, the mesh is refined until the error estimate
    meets it (:func:`sphere_ocp.ocp.solving.mesh.solve_refined`, which calls this function
    once per mesh). Without, a certified plan that fails a deviation or the
    quaternion's norm on its mesh is refined (unless ``discretisation.refine`` is
    false; :func:`sphere_ocp.ocp.solving.mesh.refine_uncertified`).

    Parameters
    ----------
    problem : OcpProblem
    robot : SphereRobot, optional
        Replaces ``problem.robot`` (see :func:`sphere_ocp.ocp.problem.ocp_problem.model_of`);
        by default the problem defines the model (robot, and the motor's rotors).
        The compiled code does not depend on the robot's numbers: solving for
        another robot compiles nothing.
    verbose : bool
        Let IPOPT print its iteration log (stdout).
    certificate : bool
        Certify the result (:func:`sphere_ocp.ocp.solving.certificate.certify`).
    guess : Trajectory, optional
        Replaces the problem's own guess and skips the fixed-time warm start, e.g.
        :func:`sphere_ocp.ocp.guess.guesses.from_result` of a coarser mesh, or of a
        neighbouring problem of the same layout (then a primal-dual warm start).

    Returns
    -------
    OcpResult
        Also for a failed solve (``success`` False, the last iterate). After two
        stages, ``iterations`` is the total of both and ``stage_iterations`` gives
        each: ``{"fixed_time": n1, "free_horizon": n2}``; ``stats["warm_start_s"]``
        the first stage's build and solve time [s].
    """
    disc = problem.discretisation
    if disc.tolerance is not None or (certificate and disc.refine):
        return _solve_refining(problem, robot, verbose=verbose, certificate=certificate,
                               guess=guess)  # fmt: skip
    robot = model_of(problem, robot)
    given = guess is not None
    guess = make_guess(robot, problem) if guess is None else guess
    if not given and problem.reference is not None:
        # Under the paper's heading q4, a reference that rolls the shell past the gimbal
        # point makes the cost ill-posed: say so before spending the solve on it.
        chart = heading_chart_error(problem, guess.X_of_t(np.linspace(0.0, guess.T, 401)))
        if chart:
            raise SingularityError(f"the reference's guess: {chart}")
    build_extra = 0.0
    first = None
    free_options = None
    if problem.horizon.free and problem.solver.warm_start_fixed_time and not given:
        fixed = problem.replace(
            horizon=Horizon(duration=fixed_stage_horizon(problem)),
            cost=CostWeights(effort=problem.cost.effort or 1.0),
            name=problem.name + " (fixed-time warm start)",
        )
        guess = make_guess(robot, fixed)  # timed over the stage's own horizon
        first = solve_transcription(
            make_transcription(fixed, robot), guess, verbose=verbose, certificate=False,
            options=FIXED_STAGE_OPTIONS,
        )  # fmt: skip
        build_extra = first.t_build_s + first.t_solve_s
        if first.success:
            Tn = torque_limited_horizon(first, problem)
            guess = from_result(first, Tn)
            free_options = FREE_STAGE_OPTIONS
            log.info(
                "warm start at t_f = %.3f s: %s; stretched to %.3f s",
                fixed.horizon.duration, first.status, Tn,
            )  # fmt: skip
        else:
            log.info("warm start at t_f = %.3f s: %s", fixed.horizon.duration, first.status)
    if problem.horizon.free and first is None:
        free_options = SINGLE_FREE_OPTIONS  # one free-horizon solve from the guess
    tr = make_transcription(problem, robot)
    warm = None
    warm_options = None
    if given and guess.source is not None:
        earlier, warm_options = guess.source, NEIGHBOUR_WARM_START_OPTIONS
    elif problem.guess.kind == "file" and problem.guess.file is not None and not given:
        earlier = OcpResult.load(problem.guess.file)
    else:
        earlier = None
    if earlier is not None and warm_startable(tr, earlier):
        warm = earlier
        free_options = None  # a primal-dual warm start keeps its own barrier options
    result = solve_transcription(
        tr, guess, verbose=verbose, certificate=certificate, warm=warm,
        warm_options=warm_options, options=free_options,
    )  # fmt: skip
    if first is not None:
        result = dataclasses.replace(
            result,
            iterations=first.iterations + result.iterations,
            stage_iterations={"fixed_time": first.iterations, "free_horizon": result.iterations},
            stats={**result.stats, "warm_start_s": build_extra},
        )
    return result
