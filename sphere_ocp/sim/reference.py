"""Reference motions of the shell centre: the paper's S-curve and tabulated ones."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


def s_curve_motion(t, A1, A2, sigma, omega, phi, lib: Any = np):
    """``(pos, vel, acc)`` of the S-curve, each ``(x, y, q4)``, at time(s) ``t``.

    The parameters are those of :class:`SCurve`; numbers with ``lib = numpy``, or CasADi
    symbols (the curve's parameters too) with ``lib = casadi``.
    """
    e = lib.exp(-sigma * t)
    arg = omega * t + phi
    s, c = lib.sin(arg), lib.cos(arg)
    zero = 0 * t
    pos = (A1 * t, A2 * e * s, zero)
    vel = (A1 + zero, A2 * e * (omega * c - sigma * s), zero)
    acc = (zero, A2 * e * ((sigma * sigma - omega * omega) * s - 2 * sigma * omega * c), zero)
    return pos, vel, acc


@dataclass(frozen=True)
class SCurve:
    """The paper's S-curve ``x = A1 t``, ``y = A2 exp(-sigma t) sin(omega t + phi)``, ``q4 = 0``.

    Parameters
    ----------
    A1 : float
        Forward speed [m/s].
    A2 : float
        Lateral amplitude [m].
    sigma : float
        Decay rate [1/s].
    omega : float
        Angular frequency [rad/s].
    phi : float
        Phase [rad].
    """

    A1: float = 0.2
    A2: float = 0.1
    sigma: float = 0.01
    omega: float = 0.4 * math.pi
    phi: float = 0.0

    def evaluate(self, t, lib=np):
        """Return ``(pos, vel, acc)``, each a tuple ``(x, y, q4)``, at time(s) ``t``.

        ``lib`` is ``numpy`` for numbers or ``casadi`` for symbols.
        """
        return s_curve_motion(t, self.A1, self.A2, self.sigma, self.omega, self.phi, lib=lib)

    def symbolic(self, t: ca.SX):
        """The same as :meth:`evaluate` with CasADi symbols."""
        return self.evaluate(t, lib=ca)
