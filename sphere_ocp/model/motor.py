"""The motor's physics: a DC motor's torque-speed envelope, through a gear to the wheel.

A DC motor (brushed, or brushless driven as one) with torque constant ``k_t``
[N m/A], terminal resistance ``R_m`` [ohm], supply ``V`` [V] and current limit
``I_max`` [A] can give, at shaft speed ``w_m`` [rad/s],

    |tau_m| <= k_t min(I_max, (V - k_e |w_m|) / R_m),   k_e = k_t [V s/rad] (SI).

Through a gear of ratio ``G`` (motor speed = G * wheel speed) and efficiency
``eta``, the wheel sees, at wheel speed ``w`` [rad/s],

    |tau| <= G eta k_t min(I_max, (V - k_e G |w|) / R_m).

The voltage bound is the one of the driving quadrants; it is applied to every
point (in the braking quadrants the real bound is looser, so it is conservative
there). The rotor's axial inertia ``J_rotor`` [kg m^2] turns at G times the wheel.

The same names mean the same quantity at each level, measured at that level's
output (the shaft for :class:`DcMotor`, the wheel for :class:`GearedMotor`):

=========================  ===============================================  =========
name                       meaning                                          unit
=========================  ===============================================  =========
``current_limit_torque``   torque at the current limit                      N m
``stall_torque``           the voltage line at zero speed (no current cap)  N m
``no_load_speed``          where the voltage line reaches zero torque       rad/s
``peak_torque``            the envelope's top, ``min`` of the two above     N m
``torque_limit(w)``        the envelope at output speed ``w``               N m
``torque_margin(w, tau)``  ``torque_limit(w) - |tau|``, >= 0 inside         N m
=========================  ===============================================  =========

:class:`~sphere_ocp.model.catalog.Motor` (a catalog entry) and
:class:`~sphere_ocp.ocp.problem.sections.MotorSpec` (a problem's motor) build on these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import DriveParams
from sphere_ocp.values import number


@dataclass(frozen=True)
class DcMotor:
    """A DC motor at its shaft (SI units).

    Parameters
    ----------
    k_t : float
        Torque constant [N m/A] (> 0); the back-EMF constant k_e [V s/rad] equals it.
    R_m : float
        Terminal resistance [ohm] (> 0).
    V : float
        Supply voltage [V] (> 0).
    I_max : float
        Current limit [A] (> 0).
    rotor_inertia : float
        Rotor's axial inertia [kg m^2] (>= 0).
    """

    k_t: float
    R_m: float
    V: float
    I_max: float
    rotor_inertia: float = 0.0

    def __post_init__(self) -> None:
        for name in ("k_t", "R_m", "V", "I_max"):
            object.__setattr__(self, name, number(getattr(self, name), name, positive=True))
        J = number(self.rotor_inertia, "rotor_inertia", nonnegative=True)
        object.__setattr__(self, "rotor_inertia", J)

    @property
    def k_e(self) -> float:
        """Back-EMF constant [V s/rad] (= k_t in SI units)."""
        return self.k_t

    @property
    def current_limit_torque(self) -> float:
        """``k_t I_max`` [N m]: the shaft torque at the current limit."""
        return self.k_t * self.I_max

    @property
    def stall_torque(self) -> float:
        """``k_t V / R_m`` [N m]: the voltage line at zero speed (ignoring the current limit)."""
        return self.k_t * self.V / self.R_m

    @property
    def no_load_speed(self) -> float:
        """``V / k_e`` [rad/s]: the shaft speed where the voltage line reaches zero torque."""
        return self.V / self.k_e

    @property
    def peak_torque(self) -> float:
        """The envelope's top, ``k_t min(I_max, V / R_m)`` [N m] (at zero speed)."""
        return self.k_t * min(self.I_max, self.V / self.R_m)

    def torque_limit(self, speed: np.ndarray | float) -> np.ndarray:
        """Envelope ``k_t min(I_max, (V - k_e |w_m|) / R_m)`` [N m] at shaft speeds [rad/s].

        Negative beyond the no-load speed (no torque is available there).
        """
        w = np.abs(np.asarray(speed, dtype=float))
        return self.k_t * np.minimum(self.I_max, (self.V - self.k_e * w) / self.R_m)

    def torque_margin(self, speed: np.ndarray | float, torque: np.ndarray | float) -> np.ndarray:
        """``torque_limit(w_m) - |tau_m|`` [N m]: >= 0 inside the envelope, < 0 outside."""
        return self.torque_limit(speed) - np.abs(np.asarray(torque, dtype=float))

    def relative_torque_margin(
        self, speed: np.ndarray | float, torque: np.ndarray | float
    ) -> np.ndarray:
        """``torque_margin(w_m, tau_m) / peak_torque`` [-]: 0 on the envelope, at most 1."""
        return self.torque_margin(speed, torque) / self.peak_torque

    def through(self, ratio: float, efficiency: float) -> GearedMotor:
        """This motor through a gear of ratio ``G`` and efficiency ``eta``."""
        return GearedMotor(self, ratio, efficiency)


def shaft_speed(wheel_speed: np.ndarray | float, ratio: float) -> np.ndarray:
    """Motor shaft speed ``G w`` [rad/s] for wheel speed ``w`` [rad/s]."""
    return ratio * np.asarray(wheel_speed, dtype=float)


def shaft_torque(
    tau: np.ndarray | float,
    speed: np.ndarray | float,
    accel: np.ndarray | float,
    ratio: float,
    efficiency: float,
    rotor_inertia: float = 0.0,
) -> np.ndarray:
    """Motor shaft torque [N m] that drives wheel torque ``tau`` through the gear.

    ``tau / (G eta)`` while driving (``tau w >= 0``; a held load at w = 0 counts as
    driving, the conservative side), ``tau eta / G`` while braking (the gear's losses
    then help the motor), plus the rotor's ``J_rotor G dw/dt``.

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
    if not ratio > 0:
        raise ConfigError(f"expected a positive gear ratio, got {ratio!r}")
    if not 0 < efficiency <= 1:
        raise ConfigError(f"expected an efficiency in (0, 1], got {efficiency!r}")
    if not rotor_inertia >= 0:
        raise ConfigError(f"expected a non-negative rotor inertia, got {rotor_inertia!r}")
    tau = np.asarray(tau, dtype=float)
    driving = tau * np.asarray(speed, dtype=float) >= 0.0
    load = np.where(driving, tau / (ratio * efficiency), tau * efficiency / ratio)
    return load + rotor_inertia * ratio * np.asarray(accel, dtype=float)


@dataclass(frozen=True)
class GearedMotor:
    """A :class:`DcMotor` through a gear, seen at the wheel (SI units).

    The planner imposes the envelope as ``|tau| <= current_limit_torque`` and
    ``|tau| + torque_speed_slope |w| <= stall_torque``.

    Parameters
    ----------
    motor : DcMotor
    ratio : float
        Gear ratio G = motor speed / wheel speed [-] (> 0).
    efficiency : float
        Gear efficiency eta in (0, 1].
    """

    motor: DcMotor
    ratio: float
    efficiency: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "ratio", number(self.ratio, "ratio", positive=True))
        eta = number(self.efficiency, "efficiency", positive=True)
        if eta > 1.0:
            raise ConfigError(f"expected an efficiency in (0, 1], got {eta!r}", key="efficiency")
        object.__setattr__(self, "efficiency", eta)

    @property
    def current_limit_torque(self) -> float:
        """``G eta k_t I_max`` [N m]: the wheel torque at the current limit."""
        m = self.motor
        return self.ratio * self.efficiency * m.k_t * m.I_max

    @property
    def stall_torque(self) -> float:
        """``G eta k_t V / R_m`` [N m]: the voltage line at zero wheel speed."""
        m = self.motor
        return self.ratio * self.efficiency * m.k_t * m.V / m.R_m

    @property
    def torque_speed_slope(self) -> float:
        """``G eta k_t k_e G / R_m`` [N m s/rad]: the voltage line's slope at the wheel."""
        m = self.motor
        return self.ratio**2 * self.efficiency * m.k_t * m.k_e / m.R_m

    @property
    def no_load_speed(self) -> float:
        """``stall_torque / torque_speed_slope`` = ``V / (k_e G)`` [rad/s], at the wheel."""
        return self.stall_torque / self.torque_speed_slope

    @property
    def peak_torque(self) -> float:
        """The envelope's top at the wheel, ``min(current_limit_torque, stall_torque)`` [N m]."""
        return min(self.current_limit_torque, self.stall_torque)

    @property
    def copper_coefficient(self) -> float:
        """``R_m / (G eta k_t)^2`` [W/(N m)^2]: copper loss per wheel torque squared."""
        m = self.motor
        return m.R_m / (self.ratio * self.efficiency * m.k_t) ** 2

    @property
    def reflected_inertia(self) -> float:
        """``G^2 J_rotor`` [kg m^2]: the rotor's inertia as the wheel feels it."""
        return self.ratio**2 * self.motor.rotor_inertia

    def torque_limit(self, speed: np.ndarray | float) -> np.ndarray:
        """Envelope ``G eta k_t min(I_max, (V - k_e G |w|) / R_m)`` [N m] at wheel speeds
        ``w`` [rad/s]."""
        w = np.abs(np.asarray(speed, dtype=float))
        return np.minimum(
            self.current_limit_torque, self.stall_torque - self.torque_speed_slope * w
        )

    def torque_margin(self, speed: np.ndarray | float, torque: np.ndarray | float) -> np.ndarray:
        """``torque_limit(w) - |tau|`` [N m] at the wheel: >= 0 inside the envelope."""
        return self.torque_limit(speed) - np.abs(np.asarray(torque, dtype=float))

    def shaft_speed(self, wheel_speed: np.ndarray | float) -> np.ndarray:
        """Motor shaft speed ``G w`` [rad/s] (see :func:`shaft_speed`)."""
        return shaft_speed(wheel_speed, self.ratio)

    def shaft_torque(
        self, tau: np.ndarray | float, speed: np.ndarray | float, accel: np.ndarray | float
    ) -> np.ndarray:
        """Motor shaft torque [N m] for the wheel's torque, speed and acceleration,
        rotor included (see :func:`shaft_torque`)."""
        return shaft_torque(
            tau, speed, accel, self.ratio, self.efficiency, self.motor.rotor_inertia
        )

    def drive(self) -> DriveParams:
        """The rotors as the model's drive, ``DriveParams(G, J_rotor)``."""
        return DriveParams(self.ratio, self.motor.rotor_inertia)
