"""The result of one solve: numbers, timings, and the collocation polynomial."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly

from sphere_ocp.ocp.transcriptions.collocation import make_scheme
from sphere_ocp.schema import (
    CERTIFICATE_CRITERIA,
    CERTIFICATE_FIGURES,
    CERTIFICATE_LOWER_BOUNDS,
    CERTIFICATE_SUMMARY_KEYS,
    CERTIFICATE_THRESHOLDS,
)
from sphere_ocp.state import N_STATE


@functools.cache
def _bases(scheme: str, degree: int) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The integrated Lagrange basis and the basis of a scheme (computed once)."""
    sc = make_scheme(scheme, degree)
    return tuple(sc.integrated_basis()), tuple(sc.basis())


def _sci(x: float) -> str:
    """``x`` in the shortest of 1-3 significant digits that reads back within 0.1 %."""
    if not math.isfinite(x):
        return str(x)
    for d in range(3):
        text = f"{x:.{d}e}"
        if abs(float(text) - x) <= 1e-3 * abs(x):
            return text
    return f"{x:.2e}"


def _nan_if_none(v: float | None) -> float:
    return math.nan if v is None else v


@dataclass(frozen=True)
class Certificate:
    """A-posteriori check of a plan (:func:`sphere_ocp.ocp.solving.certificate.certify`).

    Its figures are :data:`sphere_ocp.schema.CERTIFICATE_FIGURES`; each is a field here.
    A criterion (:data:`~sphere_ocp.schema.CERTIFICATE_CRITERIA`) decides :attr:`passed`
    when its figure and its threshold are not None: then it passes when the figure is
    finite and at most its threshold (at least, for
    :data:`~sphere_ocp.schema.CERTIFICATE_LOWER_BOUNDS`). The diagnostics
    (:data:`~sphere_ocp.schema.CERTIFICATE_DIAGNOSTICS`) decide nothing.

    Attributes
    ----------
    max_dev_xy_m : float
        Largest distance between the plan's (x, y) and a CVODES re-simulation under
        the plan's torques, at the mesh points [m].
    max_dev_q4_rad : float or None
        The same for the shell's Euler heading q4 [rad]; None (deciding nothing)
        where the plan's |q5| exceeds
        :data:`~sphere_ocp.schema.CERTIFICATE_Q4_MAX_Q5_DEG` anywhere, since q4 is
        undefined at |q5| = 90 deg.
    max_dev_platform_rad : float
        The same for the platform angles q1, q2, q3 (largest of the three) [rad].
    quat_norm_error : float
        Largest ``| |quat| - 1 |`` at the plan's mesh points.
    max_dev_shell_rad : float
        Largest rotation angle between the plan's and the re-simulation's shell
        orientations at the mesh points, ``2 atan2(|vec(q1^-1 q2)|, |w(q1^-1 q2)|)``
        [rad]; defined for every orientation.
    max_dense_dev_xy_m, max_dense_dev_platform_rad, max_dense_dev_shell_rad : float or None
        The same three between the collocation polynomial (what
        :meth:`OcpResult.sample` and ``solution.csv`` give) and the re-simulation on the
        dense grid (at least 100 Hz, the mesh points included) [m, rad]. None in a
        certificate read from a result written before they existed (deciding nothing).
    max_midpoint_residual : float or None
        Diagnostic: the largest ``|P'(t) - f(P(t), tau)|`` of the collocation
        polynomial ``P`` halfway between consecutive collocation points, over all 18
        components, each relative to its largest ``|f_i|`` along the plan
        (dimensionless). It decides nothing.
    min_clearance_m : float or None
        Smallest distance of the re-simulated shell centre (on the dense grid) to an
        obstacle's keep-out radius ``radius + R + margin`` [m]; it must be >= its
        threshold (0). None (deciding nothing) without obstacles.
    thresholds : mapping of str to float or None
        Each criterion's threshold (default
        :data:`sphere_ocp.schema.CERTIFICATE_THRESHOLDS`), every criterion's key
        needed; None decides nothing.
    resim_X : (N+1, 18) array
        The re-simulated states at the mesh points (empty if it failed).
    dense_t : (n,) array
        The dense grid [s] (empty if the re-simulation failed or is not kept).
    dense_X : (n, 18) array
        The re-simulated states on it.
    error : str
        Why the re-simulation failed, or "" (the deviations are then infinite).
    """

    max_dev_xy_m: float
    max_dev_q4_rad: float | None
    max_dev_platform_rad: float
    quat_norm_error: float
    max_dev_shell_rad: float
    max_dense_dev_xy_m: float | None = None
    max_dense_dev_platform_rad: float | None = None
    max_dense_dev_shell_rad: float | None = None
    max_midpoint_residual: float | None = None
    min_clearance_m: float | None = None
    thresholds: Mapping[str, float | None] = field(
        default_factory=lambda: dict(CERTIFICATE_THRESHOLDS)
    )
    resim_X: np.ndarray = field(default_factory=lambda: np.zeros((0, N_STATE)), repr=False)
    dense_t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    dense_X: np.ndarray = field(default_factory=lambda: np.zeros((0, N_STATE)), repr=False)
    error: str = ""

    def __post_init__(self) -> None:
        missing = [k for k in CERTIFICATE_CRITERIA if k not in self.thresholds]
        if missing:
            raise ValueError(
                f"certificate thresholds lack {', '.join(missing)} (None: decides nothing)"
            )

    def figure(self, name: str) -> float | None:
        """The figure ``name`` (None where it does not apply)."""
        if name not in CERTIFICATE_FIGURES:
            raise KeyError(f"{name!r} is not a certificate figure {CERTIFICATE_FIGURES}")
        value = getattr(self, name)
        return None if value is None else float(value)

    def threshold(self, name: str) -> float | None:
        """The threshold of figure ``name`` as given (None: it decides nothing)."""
        value = self.thresholds.get(name) if name in CERTIFICATE_CRITERIA else None
        return None if value is None else float(value)

    def applied_thresholds(self) -> dict[str, float | None]:
        """Figure -> threshold, in the figures' order; None for a figure that decides
        nothing (a diagnostic, or a criterion whose figure is None)."""
        return {
            k: None if self.figure(k) is None else self.threshold(k) for k in CERTIFICATE_FIGURES
        }

    @property
    def failed(self) -> tuple[str, ...]:
        """The criteria that failed, in order (empty when the certificate passed). A
        non-finite figure (a failed re-simulation) fails."""
        out = []
        for k, thr in self.applied_thresholds().items():
            v = self.figure(k)
            if v is None or thr is None:
                continue
            within = v >= thr if k in CERTIFICATE_LOWER_BOUNDS else v <= thr
            if not (math.isfinite(v) and within):
                out.append(k)
        return tuple(out)

    @property
    def passed(self) -> bool:
        """Every criterion that applies is within its threshold."""
        return not self.failed

    def failure_messages(self) -> tuple[str, ...]:
        """One line per failed criterion, e.g. ``"quat_norm_error 2.3e-04 > 1e-04"``,
        then ``"re-simulation failed: ..."`` if it did."""
        lines = [
            f"{k} {_sci(_nan_if_none(self.figure(k)))} "
            f"{'<' if k in CERTIFICATE_LOWER_BOUNDS else '>'} "
            f"{_sci(_nan_if_none(self.threshold(k)))}"
            for k in self.failed
        ]
        if self.error:
            lines.append(f"re-simulation failed: {self.error}")
        return tuple(lines)

    def summary(self) -> dict[str, Any]:
        """The ``certificate`` entry of ``summary.json``: the keys
        :data:`sphere_ocp.schema.CERTIFICATE_SUMMARY_KEYS`, in that order."""
        out: dict[str, Any] = {k: self.figure(k) for k in CERTIFICATE_FIGURES}
        out["thresholds"] = self.applied_thresholds()
        out["passed"] = self.passed
        return {k: out[k] for k in CERTIFICATE_SUMMARY_KEYS}

    @classmethod
    def from_summary(cls, entry: Mapping[str, Any]) -> Certificate:
        """The certificate of a ``summary.json``'s ``certificate`` entry.

        A figure the entry lacks (a result written before it existed, such as the
        ``max_dense_dev_*`` keys) reads as None and decides nothing. A null figure under
        a non-null threshold of the entry's own ``thresholds`` could not be measured
        (JSON holds a failed re-simulation's infinite deviations as null): it reads as
        infinite, so it fails. The entry's own thresholds are kept (the schema's where it
        has none); ``passed`` is not read but follows from them under today's criteria
        (``max_midpoint_residual``, a criterion once, decides nothing).
        """
        own = entry.get("thresholds")
        given = own if isinstance(own, Mapping) else CERTIFICATE_THRESHOLDS
        thresholds = {k: given.get(k) if k in entry else None for k in CERTIFICATE_CRITERIA}
        figures: dict[str, float | None] = {}
        for k in CERTIFICATE_FIGURES:
            v = entry.get(k)
            if v is None and isinstance(own, Mapping) and own.get(k) is not None:
                v = -math.inf if k in CERTIFICATE_LOWER_BOUNDS else math.inf
            figures[k] = None if v is None else float(v)
        return cls(**figures, thresholds=thresholds)  # type: ignore[arg-type]


@dataclass(frozen=True)
class OcpResult:
    """One solve.

    Attributes
    ----------
    success : bool
    status : str
        IPOPT's return status.
    iterations : int
        IPOPT iterations; of all stages together for a staged solve.
    t_build_s, t_solve_s : float
        Wall time of building the NLP and of IPOPT [s].
    objective : float
    t : (N+1,) mesh times [s]
    X : (N+1, 18) states at the mesh points (order: ``STATE_NAMES``)
    U : (N, 3) torques, constant on each interval [N m]
    Xs : (N, ns, 18) states at the scheme's state points
    F : (N, nd, 18) state derivatives at the dynamics points
    scheme, degree : the collocation scheme
    w, lam_g, lam_x : the solver's primal and dual vectors (for a warm start)
    stats : dict
        A subset of ``solver.stats()``.
    certificate : Certificate or None
    stage_iterations : dict
        Iterations of each stage of a staged solve (``{"fixed_time": n1,
        "free_horizon": n2}`` for a free horizon started from a fixed-time plan;
        their sum is ``iterations``); empty for a single solve.
    mesh_refinement : dict
        What a refined solve reports (:mod:`sphere_ocp.ocp.solving.mesh`): ``mesh_rounds``,
        ``final_N``, ``max_error_estimate``, ``mesh`` [s], ``tolerance``, ``history``,
        ``tolerance_met``; after a refinement by default also ``automatic`` (true) and
        ``triggers`` (the certificate's failed criteria that set it off); empty when
        the mesh was not refined.
    """

    success: bool
    status: str
    iterations: int
    t_build_s: float
    t_solve_s: float
    objective: float
    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    Xs: np.ndarray
    F: np.ndarray
    scheme: str
    degree: int
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    stats: dict = field(default_factory=dict)
    certificate: Certificate | None = None
    stage_iterations: dict = field(default_factory=dict)
    mesh_refinement: dict = field(default_factory=dict)

    @property
    def final_time(self) -> float:
        """Horizon of the plan [s]."""
        return float(self.t[-1])

    @property
    def N(self) -> int:
        """Number of mesh intervals."""
        return len(self.U)

    def _interval(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.N - 1)
        h = self.t[k + 1] - self.t[k]
        return k, (t - self.t[k]) / h

    def sample(self, t) -> np.ndarray:
        """States at any times ``t`` [s] from the collocation polynomial, (n, 18).

        ``P(s) = X_k + h sum_l F_l I_l(s)`` on interval k (see
        :mod:`sphere_ocp.ocp.transcriptions.collocation`); times outside the horizon are clamped.
        """
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s = self._interval(t)
        h = self.t[k + 1] - self.t[k]
        ib = _bases(self.scheme, self.degree)[0]
        out = self.X[k].copy()
        for l, coef in enumerate(ib):
            out += (h * npoly.polyval(s, coef))[:, None] * self.F[k, l, :]
        return out

    def sample_derivative(self, t) -> np.ndarray:
        """``P'(t)``, (n, 18)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s = self._interval(t)
        basis = _bases(self.scheme, self.degree)[1]
        out = np.zeros((len(t), N_STATE))
        for l, coef in enumerate(basis):
            out += npoly.polyval(s, coef)[:, None] * self.F[k, l, :]
        return out

    def controls(self, t) -> np.ndarray:
        """Torques at times ``t`` (right-continuous; the last interval's at t_f), (n, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k, _ = self._interval(np.clip(t, self.t[0], self.t[-1]))
        return self.U[k]

    def with_certificate(self, cert: Certificate) -> OcpResult:
        """A copy carrying ``cert``."""
        import dataclasses

        return dataclasses.replace(self, certificate=cert)

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write everything needed to sample or restart into an ``.npz`` file."""
        path = Path(path)
        np.savez(
            path,
            success=self.success, status=self.status, iterations=self.iterations,
            t_build_s=self.t_build_s, t_solve_s=self.t_solve_s, objective=self.objective,
            t=self.t, X=self.X, U=self.U, Xs=self.Xs, F=self.F, scheme=self.scheme,
            degree=self.degree, w=self.w, lam_g=self.lam_g, lam_x=self.lam_x,
        )  # fmt: skip
        return path

    @classmethod
    def load(cls, path: str | Path) -> OcpResult:
        """Read a file written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as z:
            return cls(
                success=bool(z["success"]), status=str(z["status"]),
                iterations=int(z["iterations"]), t_build_s=float(z["t_build_s"]),
                t_solve_s=float(z["t_solve_s"]), objective=float(z["objective"]),
                t=z["t"], X=z["X"], U=z["U"], Xs=z["Xs"], F=z["F"], scheme=str(z["scheme"]),
                degree=int(z["degree"]), w=z["w"], lam_g=z["lam_g"], lam_x=z["lam_x"],
            )  # fmt: skip
