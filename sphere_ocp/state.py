"""The one owner of the planner's state layout (the shell-singularity-free variant).

The state ``X`` has 18 entries, the same in the simulations, the planner, the
results and the exported RK4 step::

    index  name                                  unit
    0-1    x, y          shell centre            m
    2-4    q1, q2, q3    platform Euler angles   rad
    5-8    quat_w..z     shell quaternion        1    (scalar first, shell -> world)
    9-11   q7, q8, q9    wheel angles            rad
    12-13  dx, dy        shell centre velocity   m/s
    14     w2z           shell spin (world e3)   rad/s
    15-17  dq7..dq9      wheel rates             rad/s

The speeds ``v = X[SPEEDS]`` are the model's ``(x', y', w2z, q7', q8', q9')``.
Everything that needs a part of the state takes its slice from here; no other
module spells an index.

Wheels are numbered 7, 8, 9 as in the paper (:data:`WHEELS`).
"""

from __future__ import annotations

import casadi as ca

WHEELS: tuple[int, int, int] = (7, 8, 9)
"""The wheels' numbers, as in the paper: wheel j is driven by ``tau_j``."""

STATE_NAMES: tuple[str, ...] = (
    "x", "y", "q1", "q2", "q3", "quat_w", "quat_x", "quat_y", "quat_z",
    "q7", "q8", "q9", "dx", "dy", "w2z", "dq7", "dq8", "dq9",
)  # fmt: skip
"""Names of the 18 state entries, in order."""

STATE_UNITS: tuple[str, ...] = (
    "m", "m", "rad", "rad", "rad", "1", "1", "1", "1",
    "rad", "rad", "rad", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "rad/s",
)  # fmt: skip
"""Units of the 18 state entries, in the order of :data:`STATE_NAMES`."""

N_STATE: int = len(STATE_NAMES)

XY = slice(0, 2)
"""Shell centre (x, y) [m]."""
PLATFORM = slice(2, 5)
"""Platform angles p = (q1, q2, q3) [rad]."""
QUAT = slice(5, 9)
"""Shell quaternion (w, x, y, z)."""
WHEEL_ANGLES = slice(9, 12)
"""Wheel angles (q7, q8, q9) [rad]."""
SPEEDS = slice(12, 18)
"""Speeds v = (x', y' [m/s], w2z, q7', q8', q9' [rad/s])."""
XY_RATES = slice(12, 14)
"""Shell centre velocity (x', y') [m/s]."""
W2Z = 14
"""Shell spin about the world vertical, w2z [rad/s]."""
WHEEL_RATES = slice(15, 18)
"""Wheel rates (q7', q8', q9') [rad/s]."""
Q2 = 3
"""The platform's roll angle q2 [rad]; cos(q2) = 0 is the variant's only singularity."""

# Within the speeds v (6): the same parts, relative to SPEEDS.
V_XY = slice(0, 2)
V_W2Z = 2
V_WHEELS = slice(3, 6)

INDEX: dict[str, int] = {n: i for i, n in enumerate(STATE_NAMES)}
"""Position of each state name in ``X``."""


def index(name: str) -> int:
    """Position of state ``name`` in ``X`` (a ``KeyError`` names the allowed ones)."""
    try:
        return INDEX[name]
    except KeyError:
        raise KeyError(f"unknown state {name!r}; allowed: {', '.join(STATE_NAMES)}") from None


def assemble_derivative(v, dp, dquat, dv):
    """``dX`` from its parts, in the order of :data:`STATE_NAMES`.

    Parameters
    ----------
    v : (6,) speeds ``X[SPEEDS]``; they are the rates of x, y and the wheel angles.
    dp : (3,) platform angle rates [rad/s].
    dquat : (4,) quaternion rate [1/s].
    dv : (6,) speed derivatives.

    Works on CasADi symbols and numbers alike (the result is a CasADi column).
    """
    return ca.vertcat(v[V_XY], dp, dquat, v[V_WHEELS], dv)


QUAT_NAMES: tuple[str, ...] = STATE_NAMES[QUAT]
"""Names of the quaternion's entries, ``("quat_w", "quat_x", "quat_y", "quat_z")``."""
