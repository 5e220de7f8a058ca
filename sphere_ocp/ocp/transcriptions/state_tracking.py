"""The lifted NLP with a full-state tracking cost: the receding-horizon problem of NMPC.

:class:`StateTrackingTranscription` is the lifted transcription of a problem
(:mod:`sphere_ocp.ocp.transcriptions.lifted`, its constraints and bounds unchanged)
whose cost gains a term that pulls the whole state and the torques towards a given
trajectory::

    J_track = sum_k h_k sum_l b_l e(X_kl, Xr_kl)' Q(m_kl) e(X_kl, Xr_kl)
              + sum_k h_k (tau_k - ur_k)' R (tau_k - ur_k)
              + e(X_N, Xr_N)' Q_f(m_N) e(X_N, Xr_N)

over the dynamics points ``X_kl`` of interval k (quadrature weights ``b_l``), with the
tracking error :func:`tracking_error` (12 entries): x, y, the three platform angles,
the shell's spin angle about the world vertical and the six speeds. It leaves out the
shell's tilt, which rolling ties to the position, and the wheel angles, which are cyclic.
``Q(m)`` is ``diag Q`` with its pose entries (x, y and the spin, :data:`POSE`) scaled
by the point's factor ``m`` in [0, 1]: a reference that holds a moving plan's final
state weighs its speeds there, not the place where the plan stopped.

Everything the term reads is a parameter of the NLP, after the lifted form's own
(:attr:`Transcription.nlp_parameter_values`)::

    p_track = [ Xr at the dynamics points, m_kl, ur  ((19 nd + 3), N), column by column
                Xr_N, m_N                              (19)
                diag Q, diag R, diag Q_f               (12, 3, 12) ]

so a receding horizon moves its reference, its weights and its initial state
(:meth:`retarget`) without rebuilding the NLP or its solver.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.transcriptions.layout import NU, NX
from sphere_ocp.ocp.transcriptions.lifted import Transcription
from sphere_ocp.state import PLATFORM, QUAT, SPEEDS, XY

__all__ = ["N_TRACK_ERROR", "StateTrackingTranscription", "tracking_error"]

#: Entries of :func:`tracking_error`: x, y, q1, q2, q3, spin, then the six speeds.
N_TRACK_ERROR = 12
#: The pose entries of the tracking error (x, y, spin), scaled by a point's factor.
POSE = (0, 1, 5)
_POSE_MASK = np.isin(np.arange(N_TRACK_ERROR), POSE).astype(float)


def tracking_error(X, Xr):
    """The tracking error of state ``X`` from ``Xr`` (SX or MX), (12,).

    ``(x, y, q1, q2, q3) - (x, y, q1, q2, q3)_r``, then the spin ``2 e_w e_z`` of the
    error quaternion ``e = quat (x) conj(quat_r)`` (the quaternion maps shell to world,
    so ``e`` is the error's rotation in the world frame; for a turn by ``phi`` about
    the vertical this is ``sin phi``, the same to first order as the rotation vector's
    vertical component), then the speeds' differences. Unit quaternions are assumed
    (the measured one is projected, the plan's and the collocation's keep their norm);
    neither's sign matters, and the error is a polynomial, smooth everywhere.
    """
    q, r = X[QUAT], Xr[QUAT]
    # e = q (x) conj(r): scalar part and vertical component.
    ew = q[0] * r[0] + q[1] * r[1] + q[2] * r[2] + q[3] * r[3]
    ez = -q[0] * r[3] + q[3] * r[0] - q[1] * r[2] + q[2] * r[1]
    spin = 2 * ew * ez
    return ca.vertcat(X[XY] - Xr[XY], X[PLATFORM] - Xr[PLATFORM], spin, X[SPEEDS] - Xr[SPEEDS])


def _quadratic(e, d):
    """``e' diag(d) e``."""
    return ca.dot(e * d, e)


def _scaled(d, m):
    """``d`` with its pose entries scaled by ``m``."""
    return d * (1 - _POSE_MASK + m * _POSE_MASK)


class StateTrackingTranscription(Transcription):
    """The lifted NLP of ``problem`` with the full-state tracking term (see the module).

    The problem's own cost terms stay (a receding horizon usually sets them to zero);
    its horizon must be fixed.

    Parameters
    ----------
    problem : OcpProblem
    robot : SphereRobot, optional

    Attributes
    ----------
    track_values : np.ndarray
        The value of ``p_track`` (see the module); :meth:`retarget` sets its parts.
    """

    def __init__(self, problem: OcpProblem, robot: SphereRobot | None = None):
        if problem.horizon.free:
            raise ValueError("a state-tracking transcription needs a fixed horizon")
        super().__init__(problem, robot)
        lay = self.layout
        self._ref_cols = np.zeros(((NX + 1) * lay.nd + NU, lay.N))
        self._ref_cols[NX * lay.nd : (NX + 1) * lay.nd, :] = 1.0
        self._ref_end = np.r_[np.zeros(NX), 1.0]
        self._weights = np.zeros(2 * N_TRACK_ERROR + NU)

    @property
    def track_values(self) -> np.ndarray:
        return np.r_[self._ref_cols.ravel(order="F"), self._ref_end, self._weights]

    @property
    def nlp_parameter_values(self) -> np.ndarray:
        """The lifted form's parameter values, then :attr:`track_values`."""
        return np.r_[super().nlp_parameter_values, self.track_values]

    def _build_nlp(self) -> dict[str, Any]:
        parts = super()._build_nlp()
        nlp = parts["nlp_p"]
        lay = self.layout
        N, nb, nd = lay.N, lay.nb, lay.nd
        sl = lay.slices()
        w = nlp["x"]
        W = ca.reshape(w[: N * nb], nb, N)
        XN = w[N * nb : N * nb + NX]
        ref = ca.MX.sym("track_ref", (NX + 1) * nd + NU, N)
        ref_end = ca.MX.sym("track_ref_end", NX + 1)
        Qd = ca.MX.sym("Q", N_TRACK_ERROR)
        Rd = ca.MX.sym("R", NU)
        Qf = ca.MX.sym("Q_f", N_TRACK_ERROR)
        h = self._fixed_duration() * ca.DM(self.dtau).T
        stage = self._stage_cost().map(N)
        Js = stage(W[sl["X"], :], W[sl["Xs"], :], W[sl["U"], :], ref, h, ca.repmat(Qd, 1, N),
                   ca.repmat(Rd, 1, N))  # fmt: skip
        e_end = tracking_error(XN, ref_end[:NX])
        f = nlp["f"] + ca.sum2(Js) + _quadratic(e_end, _scaled(Qf, ref_end[NX]))
        p = ca.vertcat(nlp["p"], ca.vec(ref), ref_end, Qd, Rd, Qf)
        return {"nlp_p": {"x": w, "p": p, "f": f, "g": nlp["g"]}, "nlp": None}

    @property
    def nlp(self) -> dict[str, ca.MX]:
        raise AttributeError("a state-tracking NLP is solved with its parameters (nlp_p)")

    def _stage_cost(self) -> ca.Function:
        """``(Xk, Xs, U, ref, h, Q, R) -> J`` of one interval (SX)."""
        sc = self.scheme
        Xk = ca.SX.sym("Xk", NX)
        Xs = ca.SX.sym("Xs", NX * sc.ns)
        U = ca.SX.sym("U", NU)
        nd = self.layout.nd
        ref = ca.SX.sym("ref", nd * (NX + 1) + NU)
        h = ca.SX.sym("h")
        Qd = ca.SX.sym("Q", N_TRACK_ERROR)
        Rd = ca.SX.sym("R", NU)
        xs = [Xs[NX * j : NX * (j + 1)] for j in range(sc.ns)]
        dyn = ([Xk] + xs) if sc.left_is_dyn else xs
        J = 0
        for l, Xl in enumerate(dyn):
            e = tracking_error(Xl, ref[NX * l : NX * (l + 1)])
            J += float(sc.b[l]) * _quadratic(e, _scaled(Qd, ref[NX * nd + l]))
        du = U - ref[(NX + 1) * nd :]
        J = h * (J + _quadratic(du, Rd))
        return ca.Function("state_tracking_stage", [Xk, Xs, U, ref, h, Qd, Rd], [J])

    def retarget(
        self,
        *,
        x0: np.ndarray | None = None,
        t0: float | None = None,
        states: np.ndarray | None = None,
        torques: np.ndarray | None = None,
        end_state: np.ndarray | None = None,
        pose_factors: np.ndarray | None = None,
        end_factor: float | None = None,
        weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Move the initial state, the reference and the weights (nothing is rebuilt).

        Parameters
        ----------
        x0, t0
            As :meth:`Transcription.retarget`.
        states : array (N, nd, 18), optional
            The reference states at the dynamics points (:meth:`times`' ``"dyn"``).
        torques : array (N, 3), optional
            The reference torques of the intervals.
        end_state : array (18,), optional
            The reference of the horizon's final state (the terminal cost's).
        pose_factors : array (N, nd), optional
            The pose weights' factors ``m_kl`` at the dynamics points (default 1).
        end_factor : float, optional
            The terminal cost's ``m_N`` (default 1).
        weights : (Q, R, Q_f), optional
            The diagonals, (12,), (3,), (12,), each >= 0.
        """
        super().retarget(x0=x0, t0=t0)
        lay = self.layout
        if states is not None:
            s = np.asarray(states, dtype=float).reshape(lay.N, lay.nd * NX)
            self._ref_cols[: lay.nd * NX, :] = s.T
        if pose_factors is not None:
            m = np.asarray(pose_factors, dtype=float).reshape(lay.N, lay.nd)
            self._ref_cols[NX * lay.nd : (NX + 1) * lay.nd, :] = m.T
        if torques is not None:
            u = np.asarray(torques, dtype=float).reshape(lay.N, NU)
            self._ref_cols[(NX + 1) * lay.nd :, :] = u.T
        if end_state is not None:
            self._ref_end[:NX] = np.asarray(end_state, dtype=float).reshape(NX)
        if end_factor is not None:
            self._ref_end[NX] = float(end_factor)
        if weights is not None:
            Q, R, Qf = (np.asarray(v, dtype=float).ravel() for v in weights)
            if Q.size != N_TRACK_ERROR or R.size != NU or Qf.size != N_TRACK_ERROR:
                raise ValueError(f"weights: expected sizes (12, 3, 12), got "
                                 f"({Q.size}, {R.size}, {Qf.size})")  # fmt: skip
            if min(Q.min(), R.min(), Qf.min()) < 0:
                raise ValueError("weights: expected every entry >= 0")
            self._weights = np.r_[Q, R, Qf]
