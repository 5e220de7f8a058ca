"""Verdicts: can motor M through gear ratio G drive every selected wheel through the maneuver?

One :class:`Verdict` per motor x gear ratio (the ratios of every gearhead in
the catalog). The same motor and gear are assumed on every selected wheel,
so each figure is the worst over the wheels. A combination is feasible when

* every (motor speed, motor torque) sample lies inside the envelope,
  |tau_m| <= k_t min(I_max, (V - k_e |w_m|) / R_m)
  (:meth:`~sphere_ocp.model.motor.DcMotor.torque_limit`);
* the RMS motor torque is below the motor's continuous torque;
* the peak motor shaft speed is below the motor's maximum speed.

Margins reported:

* ``envelope_margin``: min over samples of (limit(w_m) - |tau_m|) / peak_torque
  (:meth:`~sphere_ocp.model.motor.DcMotor.relative_torque_margin`), with
  peak_torque = k_t min(I_max, V / R_m) the envelope's top; 0 on the envelope,
  negative outside, at most 1;
* ``rms_ratio``: RMS motor torque / continuous torque;
* ``speed_ratio``: peak |w_m| / maximum speed.

The cost proxy of a row is the price of one drive (motor + gearhead). The
cheapest feasible row wins; ties go to the larger envelope margin.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sphere_ocp.analysis.gearing import ShaftProfile, shaft_profile
from sphere_ocp.analysis.requirements import DriveFigures, WheelTrajectory, wheel_requirements
from sphere_ocp.model.catalog import Catalog, Gearhead, Motor

log = logging.getLogger(__name__)

#: Reason codes of an infeasible row.
REASONS = ("envelope", "rms", "speed")


@dataclass(frozen=True, eq=False)
class Verdict:
    """One motor through one gear ratio, on every selected wheel.

    Attributes
    ----------
    motor : Motor
    gearhead : Gearhead
    ratio : float
        G.
    feasible : bool
    failed : tuple of str
        Codes among :data:`REASONS` of the checks that failed (empty if feasible).
    reasons : tuple of str
        One sentence per failed check, with the numbers.
    envelope_margin : float
        Min (limit - |tau_m|) / peak_torque over samples and wheels (>= 0 inside).
    envelope_wheel : int
        The wheel where that minimum occurs.
    envelope_time : float
        When it occurs [s].
    rms_ratio : float
        Max over wheels of RMS motor torque / continuous torque.
    speed_ratio : float
        Max over wheels of peak |motor speed| / maximum speed.
    peak_torque_ratio : float
        Max |tau_m| / peak_torque.
    peak_current : float
        Max |tau_m| / k_t [A].
    price : float
        Motor + gearhead price of one drive.
    profile : ShaftProfile
        The motor-side samples (for plots).
    """

    motor: Motor
    gearhead: Gearhead
    ratio: float
    feasible: bool
    failed: tuple[str, ...]
    reasons: tuple[str, ...]
    envelope_margin: float
    envelope_wheel: int
    envelope_time: float
    rms_ratio: float
    speed_ratio: float
    peak_torque_ratio: float
    peak_current: float
    price: float
    profile: ShaftProfile = field(repr=False)

    @property
    def shaft_figures(self) -> tuple[DriveFigures, ...]:
        """Motor-side figures, one per wheel."""
        return self.profile.figures

    @property
    def label(self) -> str:
        """``motor + gearhead G``."""
        return f"{self.motor.name} + {self.gearhead.name} {self.ratio:g}:1"

    def to_row(self) -> dict[str, Any]:
        """The flat row of the verdict table (CSV and JSON)."""
        return {
            "motor": self.motor.name,
            "gearhead": self.gearhead.name,
            "ratio": self.ratio,
            "efficiency": self.gearhead.efficiency,
            "feasible": self.feasible,
            "envelope_margin": self.envelope_margin,
            "envelope_wheel": self.envelope_wheel,
            "envelope_time_s": self.envelope_time,
            "rms_ratio": self.rms_ratio,
            "speed_ratio": self.speed_ratio,
            "peak_torque_ratio": self.peak_torque_ratio,
            "peak_current_A": self.peak_current,
            "peak_motor_torque_Nm": max(f.peak_abs_torque for f in self.shaft_figures),
            "rms_motor_torque_Nm": max(f.rms_torque for f in self.shaft_figures),
            "peak_motor_speed_rad_s": max(f.peak_abs_speed for f in self.shaft_figures),
            "price": self.price,
            "failed": ";".join(self.failed),
            "why": "; ".join(self.reasons) if self.reasons else "feasible",
        }


@dataclass(frozen=True, eq=False)
class SizingResult:
    """Every verdict of one maneuver against one catalog.

    Attributes
    ----------
    trajectory : WheelTrajectory
    catalog : Catalog
    wheel_figures : tuple of DriveFigures
        The wheel-side figures, one per selected wheel.
    verdicts : tuple of Verdict
        Motors in catalog order, then gearheads, then ratios.
    """

    trajectory: WheelTrajectory
    catalog: Catalog
    wheel_figures: tuple[DriveFigures, ...]
    verdicts: tuple[Verdict, ...]

    @property
    def feasible(self) -> tuple[Verdict, ...]:
        return tuple(v for v in self.verdicts if v.feasible)

    @property
    def cheapest(self) -> Verdict | None:
        """The cheapest feasible row (ties: larger envelope margin), or None."""
        ok = self.feasible
        if not ok:
            return None
        return min(ok, key=lambda v: (v.price, -v.envelope_margin))

    def best_for(self, motor: Motor) -> Verdict:
        """The motor's row to show: cheapest feasible, else the least bad one."""
        rows = [v for v in self.verdicts if v.motor.name == motor.name]
        ok = [v for v in rows if v.feasible]
        if ok:
            return min(ok, key=lambda v: (v.price, -v.envelope_margin))
        return max(rows, key=lambda v: min(v.envelope_margin, 1 - v.rms_ratio, 1 - v.speed_ratio))


def judge(traj: WheelTrajectory, motor: Motor, gearhead: Gearhead, ratio: float) -> Verdict:
    """The verdict for ``motor`` through ``gearhead`` at ``ratio`` on ``traj``."""
    prof = shaft_profile(traj, ratio, gearhead.efficiency, motor.rotor_inertia)
    margin = motor.relative_torque_margin(prof.speed, prof.torque)
    k, i = np.unravel_index(int(np.argmin(margin)), margin.shape)
    env_margin = float(margin[k, i])
    rms_all = [f.rms_torque for f in prof.figures]
    spd_all = [f.peak_abs_speed for f in prof.figures]
    i_rms, i_spd = int(np.argmax(rms_all)), int(np.argmax(spd_all))
    rms_ratio = rms_all[i_rms] / motor.continuous_torque
    speed_ratio = spd_all[i_spd] / motor.max_speed
    peak_tau = float(np.max(np.abs(prof.torque)))

    failed, reasons = [], []
    if env_margin < 0:
        failed.append("envelope")
        w_m, t_m = float(prof.speed[k, i]), float(prof.torque[k, i])
        limit = float(motor.torque_limit(w_m))
        what = (
            f"limit {limit:.4g} N m"
            if limit > 0
            else f"beyond the no-load speed {motor.no_load_speed:.4g} rad/s"
        )
        reasons.append(
            f"outside the voltage/current envelope: wheel {traj.wheels[i]} at "
            f"t = {traj.t[k]:.2f} s needs |tau_m| = {abs(t_m):.4g} N m at {abs(w_m):.4g} rad/s, "
            + what
        )
    if not rms_ratio < 1:
        failed.append("rms")
        reasons.append(
            f"RMS torque {rms_all[i_rms]:.4g} N m (wheel {traj.wheels[i_rms]}) is "
            f"{rms_ratio:.2f} x the continuous {motor.continuous_torque:.4g} N m"
        )
    if not speed_ratio < 1:
        failed.append("speed")
        reasons.append(
            f"shaft speed {spd_all[i_spd]:.4g} rad/s (wheel {traj.wheels[i_spd]}) is "
            f"{speed_ratio:.2f} x the maximum {motor.max_speed:.4g} rad/s"
        )
    return Verdict(
        motor=motor,
        gearhead=gearhead,
        ratio=float(ratio),
        feasible=not failed,
        failed=tuple(failed),
        reasons=tuple(reasons),
        envelope_margin=env_margin,
        envelope_wheel=traj.wheels[i],
        envelope_time=float(traj.t[k]),
        rms_ratio=float(rms_ratio),
        speed_ratio=float(speed_ratio),
        peak_torque_ratio=peak_tau / motor.peak_torque,
        peak_current=peak_tau / motor.k_t,
        price=motor.price + gearhead.price,
        profile=prof,
    )


def size_motors(traj: WheelTrajectory, catalog: Catalog) -> SizingResult:
    """Judge every motor x gear ratio of ``catalog`` on the maneuver ``traj``."""
    verdicts = tuple(
        judge(traj, m, g, G) for m in catalog.motors for g in catalog.gearheads for G in g.ratios
    )
    n_ok = sum(v.feasible for v in verdicts)
    log.info("sizing: %d of %d motor x ratio combinations feasible", n_ok, len(verdicts))
    return SizingResult(
        trajectory=traj,
        catalog=catalog,
        wheel_figures=wheel_requirements(traj),
        verdicts=verdicts,
    )
