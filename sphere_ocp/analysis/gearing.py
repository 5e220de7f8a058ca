"""Reflecting a wheel's load through a gear of ratio G and efficiency eta to the motor.

With wheel torque tau [N m], wheel speed w [rad/s], wheel acceleration
dw/dt [rad/s^2] and wheel power P = tau w:

* motor speed ``w_m = G w``;
* load torque at the motor ``tau / (G eta)`` while driving (P >= 0; a held
  load at w = 0 counts as driving, the conservative side) and ``tau eta / G``
  while braking (P < 0: the gear's losses then help the motor);
* plus the torque that accelerates the rotor, ``J_rotor G dw/dt``.

The formulas are the motor model's (:func:`sphere_ocp.model.motor.shaft_speed`,
:func:`sphere_ocp.model.motor.shaft_torque`); this module applies them to a maneuver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphere_ocp.analysis.requirements import DriveFigures, WheelTrajectory, drive_figures
from sphere_ocp.model.motor import shaft_speed, shaft_torque


def motor_speed(speed: np.ndarray, ratio: float) -> np.ndarray:
    """Motor shaft speed G w [rad/s] (:func:`sphere_ocp.model.motor.shaft_speed`)."""
    return shaft_speed(speed, ratio)


def motor_torque(
    tau: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    ratio: float,
    efficiency: float,
    rotor_inertia: float = 0.0,
) -> np.ndarray:
    """Motor shaft torque [N m] for wheel torque ``tau``, speed ``speed``, acceleration ``accel``.

    See :func:`sphere_ocp.model.motor.shaft_torque` (the same function).

    Parameters
    ----------
    tau, speed, accel : array_like
        Wheel torque [N m], speed [rad/s] and acceleration [rad/s^2], same shape.
    ratio : float
        G > 0.
    efficiency : float
        eta in (0, 1].
    rotor_inertia : float
        J_rotor [kg m^2], >= 0.
    """
    return shaft_torque(tau, speed, accel, ratio, efficiency, rotor_inertia)


@dataclass(frozen=True, eq=False)
class ShaftProfile:
    """A maneuver seen at the motor shafts through one gear.

    Attributes
    ----------
    t : (n,) ndarray
        [s].
    speed : (n, k) ndarray
        Motor shaft speeds G w [rad/s].
    torque : (n, k) ndarray
        Motor shaft torques [N m] (load through the gear plus rotor inertia).
    wheels : tuple of int
    ratio, efficiency, rotor_inertia : float
        G, eta, J_rotor [kg m^2].
    figures : tuple of DriveFigures
        The figures at the shaft, one per wheel.
    """

    t: np.ndarray
    speed: np.ndarray
    torque: np.ndarray
    wheels: tuple[int, ...]
    ratio: float
    efficiency: float
    rotor_inertia: float
    figures: tuple[DriveFigures, ...]


def shaft_profile(
    traj: WheelTrajectory, ratio: float, efficiency: float, rotor_inertia: float = 0.0
) -> ShaftProfile:
    """The maneuver ``traj`` at the motor shafts through gear (``ratio``, ``efficiency``)."""
    w_m = shaft_speed(traj.speed, ratio)
    tau_m = shaft_torque(traj.tau, traj.speed, traj.accel, ratio, efficiency, rotor_inertia)
    figs = tuple(
        drive_figures(traj.t, tau_m[:, i], w_m[:, i], w) for i, w in enumerate(traj.wheels)
    )
    return ShaftProfile(
        t=traj.t,
        speed=w_m,
        torque=tau_m,
        wheels=traj.wheels,
        ratio=float(ratio),
        efficiency=float(efficiency),
        rotor_inertia=float(rotor_inertia),
        figures=figs,
    )
