"""Rotations, wheel geometry and velocity kinematics (symbolic, CasADi SX).

Conventions (see docs/model.md):

* World {0}: e3 up, gravity (0, 0, -g).
* Platform {1}: R01 = Rz(q1) Rx(q2) Ry(q3).
* Shell: R02 = Rz(q4) Rx(q5) Ry(q6).
* Wheel j (j = 1, 2, 3; the paper's wheels 7, 8, 9) has its centre at l*u_j
  and its spin axis a_j in {1}, with psi_j = psi0 + (j - 1) * 120 deg.
"""

from __future__ import annotations

import math

import casadi as ca


def rot_x(a):
    """Rotation about e1 by ``a`` [rad]."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(a):
    """Rotation about e2 by ``a`` [rad]."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(a):
    """Rotation about e3 by ``a`` [rad]."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def rot_zxy(a1, a2, a3):
    """Rz(a1) Rx(a2) Ry(a3): the Euler convention of both the platform and the shell."""
    return ca.mtimes([rot_z(a1), rot_x(a2), rot_y(a3)])


def skew(v):
    """Cross-product matrix: ``skew(v) @ w == cross(v, w)``."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0)
    )


def wheel_geometry(alpha, psi0):
    """Wheel centre directions ``u`` and spin axes ``a`` (3x3, column j is wheel j), in {1}.

    ``u_j = (cos(alpha) cos(psi_j), cos(alpha) sin(psi_j), sin(alpha))`` and
    ``a_j = (-sin(alpha) cos(psi_j), -sin(alpha) sin(psi_j), cos(alpha))``.
    """
    ca_, sa = ca.cos(alpha), ca.sin(alpha)
    us, axes = [], []
    for j in range(3):
        psi = psi0 + j * (2.0 * math.pi / 3.0)
        cp, sp = ca.cos(psi), ca.sin(psi)
        us.append(ca.vertcat(ca_ * cp, ca_ * sp, sa))
        axes.append(ca.vertcat(-sa * cp, -sa * sp, ca_))
    return ca.horzcat(*us), ca.horzcat(*axes)


def euler_rates_from_body_rate(ang, w):
    """Invert the paper's eq. (1): body angular velocity ``w`` in {1} -> (a1', a2', a3').

    ``w = (c3 a2' - c2 s3 a1', s2 a1' + a3', c2 c3 a1' + s3 a2')``. Singular at cos(a2) = 0.
    """
    s2, c2 = ca.sin(ang[1]), ca.cos(ang[1])
    s3, c3 = ca.sin(ang[2]), ca.cos(ang[2])
    d1 = (c3 * w[2] - s3 * w[0]) / c2
    d2 = c3 * w[0] + s3 * w[2]
    d3 = w[1] - s2 * d1
    return ca.vertcat(d1, d2, d3)


def quat_rate(quat, w_world):
    """Time derivative of a scalar-first unit quaternion rotating body to world.

    ``quat' = 1/2 (0, w) (x) quat`` with ``w`` the angular velocity in the world frame.
    """
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    wx, wy, wz = w_world[0], w_world[1], w_world[2]
    return 0.5 * ca.vertcat(
        -wx * qx - wy * qy - wz * qz,
        wx * qw + wy * qz - wz * qy,
        -wx * qz + wy * qw + wz * qx,
        wx * qy - wy * qx + wz * qw,
    )


def quat_to_rot(quat):
    """Rotation matrix of a scalar-first unit quaternion."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
