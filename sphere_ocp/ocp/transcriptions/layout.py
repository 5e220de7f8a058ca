"""The lifted decision vector's sizes and the state derivative at a collocation point.

:class:`Layout` gives the sizes and the stage block's slices of the decision vector
whose order :mod:`sphere_ocp.ocp.transcriptions.lifted` documents; both
transcriptions share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from sphere_ocp.model.ode import N_DV, state_rates_p
from sphere_ocp.state import N_STATE

NX = N_STATE
NU = 3
#: Bound on |q2| [rad] that keeps the platform's Euler angles clear of cos q2 = 0.
Q2_BOUND = 1.4


def point_rates_p() -> ca.Function:
    """``F(X, dv, p_robot, p_drive) -> dX``: the state derivative, speed derivatives given
    (:func:`sphere_ocp.model.ode.state_rates_p` with the drive's parameters)."""
    return state_rates_p(drive=True)


@dataclass(frozen=True)
class Layout:
    """Sizes of the decision vector (its order: :mod:`sphere_ocp.ocp.transcriptions.lifted`)."""

    N: int
    ns: int
    nd: int
    work: bool
    free_time: bool

    @property
    def nb(self) -> int:
        """Entries of one stage block ``W_k``."""
        return (
            NX + NU + NX * self.ns + N_DV * self.nd + (3 * self.nd if self.work else 0)
            + (1 if self.free_time else 0)
        )  # fmt: skip

    @property
    def nw(self) -> int:
        """Length of ``w``."""
        return self.N * self.nb + NX

    def slices(self) -> dict[str, slice]:
        """Row slices of a stage block."""
        a = NX
        b = a + NU
        c = b + NX * self.ns
        d = c + N_DV * self.nd
        e = d + (3 * self.nd if self.work else 0)
        f = e + (1 if self.free_time else 0)
        return {"X": slice(0, a), "U": slice(a, b), "Xs": slice(b, c), "dv": slice(c, d),
                "s": slice(d, e), "T": slice(e, f)}  # fmt: skip
