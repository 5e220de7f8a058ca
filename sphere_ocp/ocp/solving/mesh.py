"""Mesh refinement driven by an a-posteriori error estimate (``discretisation.tolerance``).

The estimate (Patterson and Rao)
--------------------------------
On interval ``k`` the plan is the collocation polynomial ``P`` of degree ``d`` under
the constant torque ``tau_k``; its defect ``eps(s) = P'(s) - f(P(s), tau_k)`` vanishes
at the ``nd`` collocation points only. Patterson and Rao (GPOPS-II, ACM TOMS 41(1),
2014, section 4.1; Patterson, Hager and Rao, OCAM 36, 2015, eq. 20) integrate the
dynamics once more with a quadrature one degree higher: at the ``nd + 1``
Legendre-Gauss-Radau points ``s_j`` of the interval,

    X_hat(s_j) = X_k + h sum_l A'[j, l] f(P(s_l), tau_k)     (A': Radau IIA, nd + 1 points)

so ``X_hat(s_j) - P(s_j) = -h sum_l A'[j, l] eps(s_l)``, the defect integrated, and the
local error of interval ``k`` is the largest ``|X_hat - P|`` over the points and the
configuration's components::

    e_k = max_{j, i in C} |X_hat_i(s_j) - P_i(s_j)|     [m, rad]

``C`` is the configuration the certificate's re-simulation compares (x, y, the
platform angles q1..q3, the quaternion); their paper divides by ``1 + max |x_i|``, a
relative error. Kept absolute here, so the tolerance is in m and rad, the units of the
certificate's deviations. The speeds enter through the configuration they move.
The wheel angles are left out: nothing depends on them.

All intervals are evaluated in one mapped call of the dynamics. With ``nd``
collocation points ``eps = O(h^nd)`` on a smooth plan, so ``e_k = O(h^(nd + 1))``
(Radau degree 3: halving ``h`` divides ``e_k`` by 16; measured: docs/benchmarks.md,
"sphere_ocp.ocp.solving.mesh: the estimate's order").

The estimate is taken at the quadrature's points; the certificate also holds the plan
between them, where a user reads it (``max_dense_dev_*``: the collocation polynomial
against the re-simulation on a grid of at least 100 Hz). So an interval is also
refined where its own dense deviation ``d_k`` exceeds the tolerance: the interval
re-simulated alone from the plan's state at its start, against the polynomial, at
dense points of the interval (:func:`~sphere_ocp.ocp.solving.certificate.interval_deviations`:
x, y [m], the platform angles and the shell's rotation angle [rad]; one mapped CVODES
call for all intervals). It is in the units of ``e_k``, and measures between the points
what the estimate extrapolates from its own. Started from the plan's state, it leaves
out what the intervals before left: a deviation of the whole run inherited from an
earlier interval would mark every later one.

Refinement (ph)
---------------
An interval over either bound (``ratio = max(e_k, d_k) / tol > 1``) is refined:

* p, when the error is spread (at least :data:`P_SPREAD` of the intervals are over)
  and the Radau degree is below 5: the degree of the whole mesh is raised by
  Patterson and Rao's ``P = ceil(log(ratio_max) / log(nd))`` (to at most 5). The
  transcription maps one interval Function of one degree, so the degree is raised
  everywhere, not per interval.
* h otherwise: each interval over is split into ``ceil(ratio^(1 / (nd + 1)))`` equal
  parts (2 to :data:`MAX_SPLIT`), which brings it under if ``e_k`` scales as
  ``h^(nd + 1)``; the others stay.

On a smooth plan p reaches a tolerance with fewer collocation points than h alone;
where a torque limit binds, h puts the intervals at the switches
(``docs/mesh_refinement.png``; measured: docs/benchmarks.md,
"sphere_ocp.ocp.solving.mesh: p and h refinement").

The torques are constant per interval, and their resolution is a discretisation of
its own that the estimate does not see (it measures the dynamics under the plan's
torques): where the torque steps by more than :data:`JUMP_SHARE` of its bound between
neighbouring intervals (a switch of a bang-bang arc, a limit that starts to bind),
both intervals are halved, down to a quarter of the first mesh's smallest interval
(:data:`JUMP_LEVELS`). Without it a minimum-time plan's t_f stays above its fine-mesh
value (measured: docs/benchmarks.md, "sphere_ocp.ocp.solving.mesh.JUMP_SHARE").

The estimate is local: the errors the intervals leave add up along the plan (and the
motion can amplify them: on a tight circle a heading error becomes a position error
that grows with the distance rolled). So when every interval is within, the
certificate's deviations from the plan (x, y, platform angles, shell orientation, at
the mesh points and on the dense grid) are compared with the tolerance and, if they
exceed it, the intervals' tolerance is set to ``min(it, the largest of e_k and d_k)``
times ``min(0.5, 0.8 tol / deviation)`` and refinement goes on.
The tolerance is thus a bound on the certificate's deviations, at the mesh points and
between them; ``max_error_estimate`` reports the local estimate. Without this step a
plan can meet the tolerance in the local estimate and still lie farther than the
tolerance from its re-simulation (measured: docs/benchmarks.md,
"sphere_ocp.ocp.solving.mesh: the deviations' tolerance").

Refinement by default
---------------------
A converged plan on a mesh the problem did not ask to refine (no
``discretisation.tolerance``) whose certificate fails a deviation or the quaternion's
norm (:data:`REFINE_CRITERIA`) is refined by the same rounds
(:func:`refine_uncertified`, unless ``discretisation.refine`` is false), from that plan,
to :data:`AUTO_TOLERANCE_SHARE` of the smallest threshold among the failed criteria:
half of it, so that the refined plan's figures, which the rounds bound by the
tolerance, are within the threshold with room for what the bound leaves out
(``max_dev_q4_rad``, and the norm of a quaternion within the tolerance).
The rounds stop at the first plan that passes its certificate (its aim), or when the
tolerance is met. The certificate alone then says whether the plan is good;
``mesh_refinement`` has ``automatic`` true and the criteria that set it off.

Each round solves again from the previous plan's collocation polynomial sampled on the
new mesh (:func:`sphere_ocp.ocp.guess.guesses.from_result`), a primal start with the
problem's IPOPT options (:data:`REFINE_OPTIONS`, none): a lower initial barrier makes
no difference under the adaptive barrier (measured: docs/benchmarks.md,
"sphere_ocp.ocp.solving.mesh.REFINE_OPTIONS"). Duals are not carried over: their rows change
with the mesh (not measured).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly

from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.guess.guesses import Trajectory, from_result
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem, model_of
from sphere_ocp.ocp.solving.certificate import certify, interval_deviations
from sphere_ocp.ocp.solving.result import Certificate, OcpResult
from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.ocp.transcriptions.registry import make_transcription
from sphere_ocp.schema import DENSE_DEVIATION_CRITERIA, DEVIATION_CRITERIA
from sphere_ocp.sim.forward import state_derivative
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, XY

log = logging.getLogger(__name__)

#: Raise the degree (p) when at least this share of the intervals is over.
P_SPREAD = 0.5
#: The highest Radau degree p refinement goes to (the problem file's limit).
MAX_DEGREE = 5
#: An interval whose torque steps by more than this share of the bound to a neighbour
#: is halved (the torques are constant per interval: a step is the control's own
#: discretisation, e.g. a switch of a bang-bang arc, which the estimate does not see) ...
JUMP_SHARE = 0.5
#: ... down to the first mesh's smallest interval halved this many times.
JUMP_LEVELS = 2
#: The most parts one interval is split into in one round.
MAX_SPLIT = 4
#: The certificate's deviations the tolerance bounds (at the mesh points and between).
TOLERANCE_CRITERIA = (
    "max_dev_xy_m", "max_dev_platform_rad", "max_dev_shell_rad", *DENSE_DEVIATION_CRITERIA,
)  # fmt: skip
#: The certificate's criteria whose failure on a converged plan refines its mesh by
#: default (:func:`refine_uncertified`): the deviations and the quaternion's norm.
REFINE_CRITERIA = (*DEVIATION_CRITERIA, *DENSE_DEVIATION_CRITERIA, "quat_norm_error")
#: The tolerance of a refinement by default, as a share of the smallest threshold among
#: the failed criteria (see the module docstring).
AUTO_TOLERANCE_SHARE = 0.5
#: The most intervals a refined mesh may have.
MAX_INTERVALS = 4000
#: Further IPOPT options of a round started from the previous round's plan (see the
#: module docstring: a lower initial barrier makes no difference).
REFINE_OPTIONS: dict[str, Any] = {}
#: The configuration components of the estimate: x, y, q1..q3, the quaternion.
_IDX = np.arange(N_STATE)
CONFIGURATION = np.r_[_IDX[XY], _IDX[PLATFORM], _IDX[QUAT]]


@dataclasses.dataclass(frozen=True)
class ErrorEstimate:
    """The error estimate of a plan, per interval (see the module docstring).

    Attributes
    ----------
    error : (N,) array
        ``e_k``, the local error of each interval [m, rad].
    order : int
        The order of ``e_k`` in ``h`` on a smooth plan (``nd + 1``).
    nd : int
        Collocation points per interval.
    """

    error: np.ndarray
    order: int
    nd: int

    @property
    def max_error(self) -> float:
        """The largest ``e_k``."""
        return float(np.max(self.error)) if self.error.size else 0.0


def error_estimate(result: OcpResult, robot: SphereRobot) -> ErrorEstimate:
    """The per-interval error estimate of ``result`` (see the module docstring).

    Parameters
    ----------
    result : OcpResult
    robot : SphereRobot
        The model the plan was solved for (:func:`~sphere_ocp.ocp.problem.ocp_problem.model_of`).

    Returns
    -------
    ErrorEstimate
    """
    sc = make_scheme(result.scheme, result.degree)
    hi = make_scheme("radau", sc.nd + 1)  # the higher-degree quadrature
    N = result.N
    h = np.diff(result.t)
    s = hi.c_dyn  # P&R's points
    # Each interval's own polynomial, also at its right end s = 1 (where the next
    # interval's would be sampled): P = X_k + h sum_l I_l(s) F_kl, P' = sum_l L_l(s) F_kl
    Ib = np.array([npoly.polyval(s, c) for c in sc.integrated_basis()])  # (nd, ns)
    Lb = np.array([npoly.polyval(s, c) for c in sc.basis()])
    P = result.X[:-1, None, :] + h[:, None, None] * np.einsum("ls,kli->ksi", Ib, result.F)
    dP = np.einsum("ls,kli->ksi", Lb, result.F)
    n = N * len(s)
    U = np.repeat(result.U, len(s), axis=0)
    fx = np.array(state_derivative(robot).map(n)(P.reshape(n, N_STATE).T, U.T)).T
    eps = dP - fx.reshape(N, len(s), N_STATE)
    # X_hat(s_j) - P(s_j) = -h sum_l A'[j, l] eps(s_l)
    diff = h[:, None, None] * np.einsum("jl,kli->kji", hi.A, eps[:, :, CONFIGURATION])
    error = np.max(np.abs(diff), axis=(1, 2))
    return ErrorEstimate(error=error, order=sc.nd + 1, nd=sc.nd)


def _ratio(est: ErrorEstimate, tolerance: float, deviation: np.ndarray | None) -> np.ndarray:
    """``max(e_k, d_k) / tol`` per interval (non-finite: infinite)."""
    worst = est.error if deviation is None else np.maximum(est.error, deviation)
    r = worst / tolerance
    return np.where(np.isfinite(r), r, np.inf)


def torque_jumps(result: OcpResult, tau_bound: float) -> np.ndarray:
    """Per interval, the largest torque step to a neighbouring interval relative to the
    bound, ``max_j |tau_{k+-1, j} - tau_{k, j}| / tau_bound``, (N,)."""
    U = np.asarray(result.U, dtype=float)
    if len(U) < 2:
        return np.zeros(len(U))
    step = np.max(np.abs(np.diff(U, axis=0)), axis=1) / tau_bound
    return np.maximum(np.r_[step, 0.0], np.r_[0.0, step])


def next_mesh(
    fractions: np.ndarray,
    scheme: str,
    degree: int,
    est: ErrorEstimate,
    tolerance: float,
    *,
    deviation: np.ndarray | None = None,
    strategy: str = "ph",
    halve: np.ndarray | None = None,
) -> tuple[np.ndarray, int] | None:
    """The next mesh and Radau degree, or None if every interval is within.

    ``deviation`` (N,) is each interval's own dense deviation ``d_k`` [m, rad]
    (:func:`~sphere_ocp.ocp.solving.certificate.interval_deviations`), held to ``tolerance``
    as the estimate is; None: the estimate alone. ``strategy`` ``"ph"`` raises the
    degree where the error is spread (module docstring), ``"h"`` only splits intervals.
    ``halve`` (N,) marks intervals to split in two in any case (a torque step to
    resolve).
    """
    if strategy not in ("ph", "h"):
        raise ValueError(f"unknown refinement strategy {strategy!r}; expected 'ph' or 'h'")
    ratio = _ratio(est, tolerance, deviation)
    over = ratio > 1.0
    halve = np.zeros(len(ratio), bool) if halve is None else np.asarray(halve, bool)
    if not np.any(over) and not np.any(halve):
        return None
    spread = np.mean(over) >= P_SPREAD
    if strategy == "ph" and scheme == "radau" and degree < MAX_DEGREE and spread:
        worst = float(np.minimum(np.max(ratio), 1e300))
        raise_by = max(1, math.ceil(math.log(worst) / math.log(max(est.nd, 2))))
        parts = np.where(halve, 2, 1)
        return _split(fractions, parts), min(MAX_DEGREE, degree + raise_by)
    parts = np.ceil(np.minimum(ratio, 1e300) ** (1.0 / est.order))
    parts = np.where(over, np.clip(parts, 2, MAX_SPLIT), 1)
    return _split(fractions, np.maximum(parts, np.where(halve, 2, 1)).astype(int)), degree


def _split(fractions: np.ndarray, parts: np.ndarray) -> np.ndarray:
    pieces = [
        np.linspace(a, b, n + 1)[:-1]
        for a, b, n in zip(fractions[:-1], fractions[1:], parts, strict=True)
    ]
    return np.r_[np.concatenate(pieces), 1.0]


def refinement_summary(
    rounds: int, est: ErrorEstimate | None, result: OcpResult, tolerance: float
) -> dict[str, Any]:
    """What a refined solve reports (``OcpResult.mesh_refinement``): the summary's
    ``mesh_rounds``, ``final_N``, ``max_error_estimate`` and ``mesh`` (the mesh
    times [s]), and the ``tolerance``."""
    return {
        "mesh_rounds": int(rounds),
        "final_N": int(result.N),
        "max_error_estimate": None if est is None else est.max_error,
        "mesh": [float(v) for v in result.t],
        "tolerance": float(tolerance),
    }


def solve_refined(
    problem: OcpProblem,
    robot: SphereRobot | None,
    solve_one: Callable[..., OcpResult],
    solve_mesh: Callable[..., OcpResult],
    *,
    verbose: bool = True,
    certificate: bool = True,
    guess: Trajectory | None = None,
    strategy: str = "ph",
    first: OcpResult | None = None,
    until_certified: bool = False,
) -> OcpResult:
    """Solve ``problem`` and refine its mesh until the estimate meets its tolerance.

    ``problem.discretisation.tolerance`` is the tolerance, ``max_rounds`` the most
    re-solves. The first mesh is the problem's, or, when ``guess`` comes from a plan of
    the same fixed horizon and scheme (a sweep's neighbour), that plan's mesh and
    degree, so that its primal and dual solution start the solve as they are.

    Parameters
    ----------
    problem : OcpProblem
        With ``discretisation.tolerance`` set.
    robot : SphereRobot, optional
    solve_one : callable
        The one-mesh solve, :func:`sphere_ocp.ocp.solving.solver.solve` (same arguments), for
        the first mesh.
    solve_mesh : callable
        :func:`sphere_ocp.ocp.solving.solver.solve_transcription`, for the later rounds (passed
        in, as ``solve_one``, so that this module does not import the solver's).
    verbose, certificate, guess
        As for :func:`sphere_ocp.ocp.solving.solver.solve`.
    strategy : {"ph", "h"}
        Raise the degree where the error is spread, or split intervals only.
    first : OcpResult, optional
        The first round's plan, already solved on the problem's mesh (and certified or
        not): it is not solved again.
    until_certified : bool
        Also stop at the first later round whose plan passes its certificate (the
        refinement by default, :func:`refine_uncertified`, whose aim is that).

    Returns
    -------
    OcpResult
        The last round's plan (certified if asked); ``iterations``, ``t_build_s`` and
        ``t_solve_s`` summed over the rounds; ``stage_iterations`` with the later
        rounds' iterations as ``"refinement"``; ``mesh_refinement``
        (:func:`refinement_summary`, each round's ``N``, ``degree``, estimate, largest
        interval deviation and iterations in ``history``).
    """
    disc = problem.discretisation
    tol = disc.tolerance
    if tol is None:
        raise ValueError("solve_refined needs discretisation.tolerance")
    model = model_of(problem, robot)
    base = problem.replace(discretisation=dataclasses.replace(disc, tolerance=None))
    src = None if guess is None else guess.source
    if (
        first is None and src is not None and guess is not None and not problem.horizon.free
        and src.scheme == disc.scheme and abs(src.final_time - guess.T) < 1e-12
    ):  # fmt: skip
        fr = src.t / src.final_time
        deg = src.degree if src.scheme == "radau" else disc.degree
        base = base.with_discretisation(N=len(fr) - 1, mesh=tuple(fr), degree=deg)
    h_min = float(np.min(np.diff(base.discretisation.fractions()))) / 2**JUMP_LEVELS
    tau_bound = problem.tau_bound
    t0 = time.perf_counter()
    if first is None:
        result = solve_one(base, model, verbose=verbose, certificate=False, guess=guess)
    else:
        result = first
    cert = result.certificate  # always the certificate of ``result`` (None: not yet)
    first_stages = dict(result.stage_iterations)
    first_iterations = result.iterations
    history: list[dict[str, Any]] = []
    degree = base.discretisation.degree
    est: ErrorEstimate | None = None
    totals = [result.t_build_s, result.t_solve_s]
    local_tol = tol
    while True:
        est = error_estimate(result, model) if np.all(np.isfinite(result.w)) else None
        dev_k = interval_deviations(result, model) if est is not None else None
        history.append({
            "N": result.N, "degree": degree, "iterations": result.iterations,
            "status": result.status,
            "max_error_estimate": None if est is None else est.max_error,
            "max_interval_deviation": None if dev_k is None else float(np.max(dev_k)),
        })  # fmt: skip
        log.info(
            "mesh round %d: N = %d, degree %d, %s, largest estimate %.3g, largest dense "
            "deviation %.3g (tolerance %.3g)", len(history), result.N, degree, result.status,
            np.nan if est is None else est.max_error,
            np.nan if dev_k is None else np.max(dev_k), tol,
        )  # fmt: skip
        if est is None or not result.success or len(history) > disc.max_rounds:
            break
        if until_certified and len(history) > 1:
            cert = cert if cert is not None else certify(result, model, problem=problem)
            if cert.passed:
                history[-1]["certified"] = True
                break
        fr = result.t / result.final_time
        halve = (torque_jumps(result, tau_bound) > JUMP_SHARE) & (np.diff(fr) > 1.01 * h_min)
        step = next_mesh(fr, disc.scheme, degree, est, local_tol, deviation=dev_k,
                         strategy=strategy, halve=halve)  # fmt: skip
        if step is None:
            # Every interval is within: the errors they leave add up along the plan, so
            # check the whole against the re-simulation, and tighten if it is over.
            cert = cert if cert is not None else certify(result, model, problem=problem)
            dev = configuration_deviation(cert)
            history[-1]["resim_deviation"] = dev
            if not math.isfinite(dev) or dev <= tol:
                break
            worst = est.max_error if dev_k is None else max(est.max_error, float(np.max(dev_k)))
            local_tol = min(local_tol, worst) * min(0.5, 0.8 * tol / dev)
            step = next_mesh(fr, disc.scheme, degree, est, local_tol, deviation=dev_k,
                             strategy=strategy, halve=halve)  # fmt: skip
        if step is None or len(step[0]) - 1 > MAX_INTERVALS:
            break
        fr, new_degree = step
        pb = base.with_discretisation(N=len(fr) - 1, mesh=tuple(fr), degree=new_degree)
        new = solve_mesh(
            make_transcription(pb, model), from_result(result), verbose=verbose,
            certificate=False, options=REFINE_OPTIONS or None,
        )  # fmt: skip
        totals[0] += new.t_build_s
        totals[1] += new.t_solve_s
        if not new.success:
            # Keep the last converged plan: a round that fails loses nothing.
            history.append({
                "N": new.N, "degree": new_degree, "iterations": new.iterations,
                "status": new.status, "max_error_estimate": None,
                "max_interval_deviation": None, "discarded": True,
            })  # fmt: skip
            log.warning(
                "mesh round %d failed (%s); keeping the plan of round %d",
                len(history), new.status, len(history) - 1,
            )  # fmt: skip
            break
        result, degree, cert = new, new_degree, None
    rounds = len(history)
    later = sum(h["iterations"] for h in history[1:])
    stages = {**first_stages, "refinement": later} if rounds > 1 else first_stages
    info = refinement_summary(rounds, est, result, tol)
    info["degree"] = degree
    info["local_tolerance"] = local_tol
    info["history"] = history
    info["wall_s"] = time.perf_counter() - t0
    result = dataclasses.replace(
        result,
        iterations=first_iterations + later,
        stage_iterations=stages,
        t_build_s=totals[0],
        t_solve_s=totals[1],
        mesh_refinement=info,
        certificate=None,
    )
    if cert is None and (certificate or est is not None):
        cert = certify(result, model, problem=problem)
    met = (
        est is not None and est.max_error <= tol
        and cert is not None and configuration_deviation(cert) <= tol
    )  # fmt: skip
    result.mesh_refinement["tolerance_met"] = bool(met)
    if not met:
        # Both must be within: the intervals' estimate and the whole plan's deviation
        # from its re-simulation (the local errors add up along the plan).
        resim = None if cert is None else configuration_deviation(cert)
        log.warning(
            "mesh refinement stopped after %d rounds without meeting the tolerance %.3g "
            "(largest interval estimate %s, deviation from the re-simulation %s)", rounds,
            tol, "n/a" if est is None else f"{est.max_error:.3g}",
            "n/a" if resim is None else f"{resim:.3g}",
        )  # fmt: skip
    if certificate and cert is not None:
        result = result.with_certificate(cert)
    return result


def refine_triggers(result: OcpResult) -> tuple[str, ...]:
    """The criteria of :data:`REFINE_CRITERIA` that the certificate of a converged
    ``result`` fails, in order (empty: no refinement by default)."""
    cert = result.certificate
    if not result.success or cert is None:
        return ()
    return tuple(k for k in cert.failed if k in REFINE_CRITERIA)


def refine_uncertified(
    problem: OcpProblem,
    robot: SphereRobot | None,
    first: OcpResult,
    solve_one: Callable[..., OcpResult],
    solve_mesh: Callable[..., OcpResult],
    *,
    verbose: bool = True,
    guess: Trajectory | None = None,
) -> OcpResult:
    """Refinement by default: ``first``, solved and certified on the mesh of
    ``problem`` (which sets no tolerance), as it is if it converged and certifies (or
    fails none of :data:`REFINE_CRITERIA`); otherwise refined from it
    (:func:`solve_refined`) to :data:`AUTO_TOLERANCE_SHARE` of the smallest threshold
    among the criteria it fails.

    The refined result's ``mesh_refinement`` also has ``automatic`` (true) and
    ``triggers`` (the failed criteria). Its certificate alone says whether the plan is
    good (its ``tolerance_met`` is the rounds' own account).
    """
    failed = refine_triggers(first)
    if not failed or first.certificate is None:
        return first
    limits = [v for v in map(first.certificate.threshold, failed) if v is not None and v > 0]
    if not limits:
        return first
    tol = AUTO_TOLERANCE_SHARE * min(limits)
    log.info(
        "the plan on %d intervals fails %s: refining its mesh to %.2g (m, rad; "
        "discretisation.refine: false or --no-refine keeps the mesh)",
        first.N, ", ".join(failed), tol,
    )  # fmt: skip
    pb = problem.with_discretisation(tolerance=tol)
    result = solve_refined(pb, robot, solve_one, solve_mesh, verbose=verbose,
                           certificate=True, guess=guess, first=first,
                           until_certified=True)  # fmt: skip
    result.mesh_refinement.update(automatic=True, triggers=list(failed))
    return result


def configuration_deviation(cert: Certificate) -> float:
    """The largest of the re-simulation's deviations of x, y [m], the platform angles
    and the shell's orientation [rad], at the mesh points and on the dense grid (what
    the tolerance bounds)."""
    return max(float(cert.figure(k) or 0.0) for k in TOLERANCE_CRITERIA)
