"""The result of one solve: numbers, timings, and the collocation polynomial."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.polynomial import polynomial as npoly

from sphere_ocp.ocp.collocation import make_scheme
from sphere_ocp.schema import CERTIFICATE_SUMMARY_KEYS
from sphere_ocp.state import N_STATE


@dataclass(frozen=True)
class Certificate:
    """A-posteriori check of a plan.

    Attributes
    ----------
    max_dev_xy_m : float
        Largest distance between the plan's (x, y) and a CVODES re-simulation under
        the plan's torques, at the mesh points [m].
    max_dev_q4_rad : float
        The same for the shell heading q4 [rad].
    max_dev_platform_rad : float
        The same for the platform angles q1, q2, q3 (largest of the three) [rad].
    max_midpoint_residual : float
        Largest ``|P'(t) - f(P(t), tau)|`` of the collocation polynomial ``P``
        halfway between consecutive collocation points, over all 18 components,
        each relative to its largest ``|f_i|`` along the plan (dimensionless).
    quat_norm_error : float
        Largest ``| |quat| - 1 |`` at the plan's mesh points.
    passed : bool
        Every criterion within its threshold (:data:`sphere_ocp.schema.CERTIFICATE_THRESHOLDS`).
    resim_X : (N+1, 18) array
        The re-simulated states at the mesh points (empty if it failed).
    error : str
        Why the re-simulation failed, or "".
    """

    max_dev_xy_m: float
    max_dev_q4_rad: float
    max_dev_platform_rad: float
    max_midpoint_residual: float
    quat_norm_error: float
    passed: bool
    resim_X: np.ndarray = field(default_factory=lambda: np.zeros((0, N_STATE)), repr=False)
    error: str = ""

    def summary(self) -> dict[str, float | bool]:
        """The ``certificate`` entry of ``summary.json``: the keys
        :data:`sphere_ocp.schema.CERTIFICATE_SUMMARY_KEYS`, in that order."""
        out: dict[str, float | bool] = {k: getattr(self, k) for k in CERTIFICATE_SUMMARY_KEYS}
        out["passed"] = bool(self.passed)
        return out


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
        :mod:`sphere_ocp.ocp.collocation`); times outside the horizon are clamped.
        """
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s = self._interval(t)
        h = self.t[k + 1] - self.t[k]
        ib = make_scheme(self.scheme, self.degree).integrated_basis()
        out = self.X[k].copy()
        for l, coef in enumerate(ib):
            out += (h * npoly.polyval(s, coef))[:, None] * self.F[k, l, :]
        return out

    def sample_derivative(self, t) -> np.ndarray:
        """``P'(t)``, (n, 18)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        k, s = self._interval(t)
        basis = make_scheme(self.scheme, self.degree).basis()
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
