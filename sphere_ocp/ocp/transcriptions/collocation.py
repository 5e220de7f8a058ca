"""Collocation schemes in integral (Runge-Kutta) form.

Every scheme is a collocation method: on an interval ``[t_k, t_k + h]`` the
state is a polynomial ``P(s) = X_k + h sum_l F_l I_l(s)``, ``s in [0, 1]``,
where ``F_l`` is the state derivative at the dynamics points ``c_l`` and
``I_l(s) = int_0^s L_l`` integrates the Lagrange basis on those points.
Imposing ``P(c_j) = X_j`` at the state points gives the defects
``X_j - X_k - h sum_l A[j, l] F_l = 0``.

* ``radau`` (Radau IIA, degree d): dynamics and state points are the d
  Legendre-Gauss-Radau points in (0, 1]; order 2d - 1 at the mesh points.
* ``trapezoidal`` (Lobatto IIIA, 2 points): dynamics at s = 0 and 1; order 2.
* ``hermite-simpson`` (Lobatto IIIA, 3 points): dynamics at 0, 1/2, 1 (the
  separated form, with the midpoint state as a variable); order 4.

All three end at s = 1 (stiffly accurate): the last state point is the next
mesh point and the quadrature weights are the last row of ``A``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.polynomial import polynomial as npoly

#: Order of accuracy at the mesh points (for the tests and the docs).
ORDER = {"trapezoidal": 2, "hermite-simpson": 4}


@dataclass(frozen=True)
class Scheme:
    """Coefficients of one collocation scheme on [0, 1].

    Attributes
    ----------
    name : str
    degree : int
        Degree of the state polynomial.
    c_dyn : (nd,) array
        Dynamics points (where the state derivative is imposed).
    c_state : (ns,) array
        State points with their own variables (all > 0; the last is 1).
    A : (ns, nd) array
        ``A[j, l] = int_0^{c_state[j]} L_l``.
    b : (nd,) array
        Quadrature weights on the dynamics points.
    left_is_dyn : bool
        True if c_dyn[0] = 0 (Lobatto): the first dynamics point is the mesh point.
    order : int
        Order of accuracy at the mesh points.
    """

    name: str
    degree: int
    c_dyn: np.ndarray
    c_state: np.ndarray
    A: np.ndarray
    b: np.ndarray
    left_is_dyn: bool
    order: int

    @property
    def nd(self) -> int:
        """Number of dynamics points per interval."""
        return len(self.c_dyn)

    @property
    def ns(self) -> int:
        """Number of state points (with variables) per interval."""
        return len(self.c_state)

    def integrated_basis(self) -> list[np.ndarray]:
        """Power-series coefficients of ``I_l(s) = int_0^s L_l`` for each dynamics point."""
        out = []
        for l in range(self.nd):
            coef = np.array([1.0])
            for m in range(self.nd):
                if m != l:
                    coef = npoly.polymul(coef, np.array([-self.c_dyn[m], 1.0]))
                    coef = coef / (self.c_dyn[l] - self.c_dyn[m])
            out.append(npoly.polyint(coef))
        return out

    def basis(self) -> list[np.ndarray]:
        """Power-series coefficients of the Lagrange basis ``L_l(s)``."""
        return [npoly.polyder(c) for c in self.integrated_basis()]

    def midpoints(self) -> np.ndarray:
        """Points halfway between consecutive points of ``[0, c_state]``: where
        nothing is imposed, for the residual check."""
        pts = np.r_[0.0, self.c_state]
        return 0.5 * (pts[:-1] + pts[1:])


def make_scheme(name: str, degree: int = 3) -> Scheme:
    """The coefficients of ``name`` (``degree`` is used by ``radau`` only)."""
    if name == "radau":
        c = np.array(ca.collocation_points(int(degree), "radau"))
        c_dyn, c_state, left, order, deg = c, c, False, 2 * degree - 1, degree
    elif name == "trapezoidal":
        c_dyn, c_state, left, order, deg = np.array([0.0, 1.0]), np.array([1.0]), True, 2, 2
    elif name == "hermite-simpson":
        c_dyn = np.array([0.0, 0.5, 1.0])
        c_state, left, order, deg = np.array([0.5, 1.0]), True, 4, 3
    else:
        raise ValueError(f"unknown scheme {name!r}")
    proto = Scheme(name, deg, c_dyn, c_state, np.zeros((len(c_state), len(c_dyn))),
                   np.zeros(len(c_dyn)), left, order)  # fmt: skip
    ib = proto.integrated_basis()
    A = np.array([[npoly.polyval(cs, ib[l]) for l in range(len(c_dyn))] for cs in c_state])
    b = np.array([npoly.polyval(1.0, ib[l]) for l in range(len(c_dyn))])
    return Scheme(name, deg, c_dyn, c_state, A, b, left, order)
