"""Geometry of the 3-D drawing of the robot: pure functions of a pose and the parameters.

Every function returns points in the world frame {0} (metres, e3 up, the
ground is z = 0) and follows the model's conventions:

* platform orientation ``R01 = Rz(q1) Rx(q2) Ry(q3)``, centre of gravity at
  ``(0, 0, -L1)`` in the platform frame {1};
* shell orientation ``R02 = Rz(q4) Rx(q5) Ry(q6)`` (or the scalar-first unit
  quaternion that rotates shell-frame vectors into the world frame), centre at
  ``(x, y, R)`` with ``R = l + r``;
* wheel j (j = 0, 1, 2 here; the paper's wheels 7, 8, 9) centred at ``l u_j``
  with spin axis ``a_j`` in {1}, turned by the angle ``q_{7+j}`` about ``a_j``.

Nothing here draws; :mod:`sphere_ocp.plots.animate` turns these points into
artists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sphere_ocp.model.kinematics import wheel_geometry
from sphere_ocp.model.params import RobotParams


def rot_x(a: float) -> np.ndarray:
    """Rotation matrix about e1 by ``a`` [rad]."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation matrix about e2 by ``a`` [rad]."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation matrix about e3 by ``a`` [rad]."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_zxy(a1: float, a2: float, a3: float) -> np.ndarray:
    """``Rz(a1) Rx(a2) Ry(a3)``: the Euler convention of the platform and of the shell."""
    return rot_z(a1) @ rot_x(a2) @ rot_y(a3)


def quat_to_rot(quat) -> np.ndarray:
    """Rotation matrix of a scalar-first quaternion ``(w, x, y, z)`` (normalised here).

    Raises
    ------
    ValueError
        If the quaternion is zero or not finite.
    """
    q = np.asarray(quat, dtype=float).ravel()
    n = float(np.linalg.norm(q))
    if q.shape != (4,) or not math.isfinite(n) or n == 0.0:
        raise ValueError(f"expected a non-zero finite quaternion (w, x, y, z), got {q}")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class Pose:
    """One instant of the motion, as the drawing needs it.

    Attributes
    ----------
    x, y : float
        Shell centre on the ground plane [m].
    R01 : (3, 3) ndarray
        Platform orientation (platform frame to world).
    R02 : (3, 3) ndarray
        Shell orientation (shell frame to world).
    wheel_angles : (3,) ndarray
        q7, q8, q9 [rad], each about its wheel's axis, relative to the platform.
    """

    x: float
    y: float
    R01: np.ndarray
    R02: np.ndarray
    wheel_angles: np.ndarray

    @classmethod
    def from_angles(
        cls,
        x: float,
        y: float,
        platform: tuple[float, float, float] = (0.0, 0.0, 0.0),
        shell: tuple[float, float, float] = (0.0, 0.0, 0.0),
        wheels: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> Pose:
        """Pose from (q1, q2, q3), (q4, q5, q6) and (q7, q8, q9) [rad]."""
        return cls(
            float(x),
            float(y),
            rot_zxy(*platform),
            rot_zxy(*shell),
            np.asarray(wheels, dtype=float).reshape(3),
        )


@lru_cache(maxsize=16)
def _wheel_rows(alpha: float, psi0: float) -> tuple[np.ndarray, np.ndarray]:
    u, a = wheel_geometry(alpha, psi0)  # CasADi DM, column j is wheel j
    rows = np.array(u, dtype=float).T, np.array(a, dtype=float).T
    for arr in rows:
        arr.flags.writeable = False  # shared by every call with these angles
    return rows


def wheel_directions(params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Wheel centre directions ``u_j`` and spin axes ``a_j`` in {1}, as rows (3, 3).

    The geometry is the model's (:func:`sphere_ocp.model.kinematics.wheel_geometry`);
    the arrays are read-only and shared between calls with the same angles.
    """
    return _wheel_rows(float(params.alpha), float(params.psi0))


def shell_centre(pose: Pose, params: RobotParams) -> np.ndarray:
    """Centre of the shell ``(x, y, R)`` [m]."""
    return np.array([pose.x, pose.y, params.R])


def _platform_to_world(pose: Pose, params: RobotParams, pts: np.ndarray) -> np.ndarray:
    return np.asarray(pts, dtype=float) @ pose.R01.T + shell_centre(pose, params)


def wheel_centres(pose: Pose, params: RobotParams) -> np.ndarray:
    """Wheel centres ``R01 (l u_j) + (x, y, R)``, rows j = 7, 8, 9 [m]."""
    u, _ = wheel_directions(params)
    return _platform_to_world(pose, params, params.l * u)


def wheel_axes(pose: Pose, params: RobotParams) -> np.ndarray:
    """Wheel spin axes ``R01 a_j`` in the world frame, rows j = 7, 8, 9 (unit vectors)."""
    _, a = wheel_directions(params)
    return a @ pose.R01.T


def platform_cog(pose: Pose, params: RobotParams) -> np.ndarray:
    """Platform centre of gravity ``R01 (0, 0, -L1) + (x, y, R)`` [m]."""
    return _platform_to_world(pose, params, np.array([0.0, 0.0, -params.L1]))


def platform_outline(pose: Pose, params: RobotParams) -> np.ndarray:
    """The platform drawn as the closed triangle through the wheel centres, (4, 3) [m]."""
    c = wheel_centres(pose, params)
    return np.vstack([c, c[:1]])


def platform_rod(pose: Pose, params: RobotParams) -> np.ndarray:
    """Rod from the platform's centre (the triangle's centroid) to its COG, (2, 3) [m]."""
    u, _ = wheel_directions(params)
    top = params.l * u.mean(axis=0)
    return _platform_to_world(pose, params, np.vstack([top, [0.0, 0.0, -params.L1]]))


def _wheel_basis(params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    # In-plane unit vectors of each wheel (plane perpendicular to a_j), in {1}:
    # e1 = u_j (towards the contact with the shell), e2 = a_j x u_j (driving direction).
    u, a = wheel_directions(params)
    return u, np.cross(a, u)


def wheel_rim(pose: Pose, params: RobotParams, j: int, n: int = 32) -> np.ndarray:
    """Rim of wheel ``j`` (0, 1, 2): circle of radius r perpendicular to a_j, (n + 1, 3) [m]."""
    u, _ = wheel_directions(params)
    e1, e2 = _wheel_basis(params)
    th = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pts = params.l * u[j] + params.r * (np.outer(np.cos(th), e1[j]) + np.outer(np.sin(th), e2[j]))
    return _platform_to_world(pose, params, pts)


def wheel_spoke(pose: Pose, params: RobotParams, j: int) -> np.ndarray:
    """Spoke of wheel ``j`` (0, 1, 2), centre to rim, turned by ``q_{7+j}`` about a_j, (2, 3).

    At angle 0 the spoke points along ``u_j`` (at the contact with the shell);
    a positive angle turns it right-handedly about ``a_j``.
    """
    u, _ = wheel_directions(params)
    e1, e2 = _wheel_basis(params)
    q = float(pose.wheel_angles[j])
    centre = params.l * u[j]
    tip = centre + params.r * (math.cos(q) * e1[j] + math.sin(q) * e2[j])
    return _platform_to_world(pose, params, np.vstack([centre, tip]))


def wheel_axis_segment(
    pose: Pose, params: RobotParams, j: int, length: float | None = None
) -> np.ndarray:
    """Segment along the spin axis of wheel ``j`` from its centre, (2, 3) [m].

    ``length`` defaults to ``1.5 r``.
    """
    length = 1.5 * params.r if length is None else float(length)
    u, a = wheel_directions(params)
    c = params.l * u[j]
    return _platform_to_world(pose, params, np.vstack([c, c + length * a[j]]))


def shell_meridians(pose: Pose, params: RobotParams, n_lines: int = 8, n: int = 41) -> np.ndarray:
    """Meridians of the shell (through its poles +-e3 in the shell frame), (n_lines, n, 3) [m].

    Meridian 0 lies in the shell frame's x-z half-plane x > 0; it is the one to mark.
    """
    th = np.linspace(0.0, math.pi, n)
    lon = np.arange(n_lines) * (2.0 * math.pi / n_lines)
    st, ct = np.sin(th), np.cos(th)
    pts = params.R * np.stack(
        [np.outer(np.cos(lon), st), np.outer(np.sin(lon), st), np.tile(ct, (n_lines, 1))], axis=-1
    )
    return pts @ pose.R02.T + shell_centre(pose, params)


def shell_parallel(pose: Pose, params: RobotParams, latitude: float = 0.0, n: int = 61):
    """A parallel of the shell at ``latitude`` [rad] in the shell frame, (n, 3) [m].

    Latitude 0 is the equator (the marked band of the drawing).
    """
    lon = np.linspace(0.0, 2.0 * math.pi, n)
    cl, sl = math.cos(latitude), math.sin(latitude)
    pts = params.R * np.column_stack([cl * np.cos(lon), cl * np.sin(lon), np.full(n, sl)])
    return pts @ pose.R02.T + shell_centre(pose, params)


def shell_pole(pose: Pose, params: RobotParams) -> np.ndarray:
    """The shell frame's +e3 pole on the surface, (3,) [m]."""
    return params.R * pose.R02[:, 2] + shell_centre(pose, params)
