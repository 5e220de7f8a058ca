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

**Closed loop** (:func:`size_ensemble`, the runs of a ``track`` result). Feedback needs
torque beyond the plan's, so the requirement is a percentile P of the runs, not the
feedforward. Percentiles are by nearest rank: of n values, the k-th smallest with
k = ceil(P n / 100) (:func:`runs_needed`), so at least k runs are at or below it. Each
run that did not diverge is judged whole, as a plan is; a motor x ratio is feasible
when at least k of the n runs fit (every check at once, on the same run). This keeps
the torque-speed envelope exact (each run's own (speed, torque) samples; no binned
envelope of the ensemble), and for any one check it is the same as comparing that
check's figure at the P-th percentile with its limit. The row's figures are those
percentiles over the runs (the envelope margin's from the worse side: the k-th
largest), its points those of the run that sets the envelope margin; the wheel-side
requirement is every figure's percentile per wheel (:func:`percentile_figures`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sphere_ocp.analysis.gearing import ShaftProfile, shaft_profile
from sphere_ocp.analysis.requirements import (
    DriveFigures,
    TrackEnsemble,
    WheelTrajectory,
    wheel_requirements,
)
from sphere_ocp.errors import ConfigError
from sphere_ocp.model.catalog import Catalog, Gearhead, Motor

log = logging.getLogger(__name__)

#: Reason codes of an infeasible row ("runs": too few closed-loop runs fit, though no
#: check fails at its percentile).
REASONS = ("envelope", "rms", "speed", "runs")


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
    runs_fit, runs_used, runs_needed : int or None
        Closed loop only: how many runs fit, how many were judged, and how many must.
    envelope_run : int or None
        Closed loop only: the run whose samples :attr:`profile` holds.
    shaft_percentiles : tuple of DriveFigures or None
        Closed loop only: the motor-side figures at the percentile, per wheel.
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
    runs_fit: int | None = None
    runs_used: int | None = None
    runs_needed: int | None = None
    envelope_run: int | None = None
    shaft_percentiles: tuple[DriveFigures, ...] | None = field(default=None, repr=False)

    @property
    def shaft_figures(self) -> tuple[DriveFigures, ...]:
        """Motor-side figures, one per wheel (closed loop: at the percentile)."""
        if self.shaft_percentiles is not None:
            return self.shaft_percentiles
        return self.profile.figures

    @property
    def label(self) -> str:
        """``motor + gearhead G``."""
        return f"{self.motor.name} + {self.gearhead.name} {self.ratio:g}:1"

    def to_row(self) -> dict[str, Any]:
        """The flat row of the verdict table (CSV and JSON); the closed-loop keys only
        on a closed-loop row."""
        row = {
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
        if self.runs_used is not None:
            row.update(runs_fit=self.runs_fit, runs_used=self.runs_used,
                       runs_needed=self.runs_needed, envelope_run=self.envelope_run)  # fmt: skip
        return row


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
    closed_loop : ClosedLoop or None
        The runs judged, when this sizing is of a track result (then ``trajectory`` is
        its first run, and ``wheel_figures`` the percentiles).
    """

    trajectory: WheelTrajectory
    catalog: Catalog
    wheel_figures: tuple[DriveFigures, ...]
    verdicts: tuple[Verdict, ...]
    closed_loop: ClosedLoop | None = None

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


# ------------------------------------------------------------ closed-loop runs
def check_percentile(percentile: float) -> float:
    """``percentile`` as a float in (0, 100], else a ConfigError naming ``--percentile``."""
    p = float(percentile)
    if not (math.isfinite(p) and 0.0 < p <= 100.0):
        raise ConfigError(f"expected a percentile in (0, 100], got {percentile!r}",
                          key="--percentile")  # fmt: skip
    return p


def runs_needed(n: int, percentile: float) -> int:
    """The nearest rank of the ``percentile``-th percentile of ``n`` values:
    ``ceil(percentile n / 100)``, at least 1 (the 95th of 10 values is the 10th)."""
    return max(1, math.ceil(check_percentile(percentile) * n / 100.0 - 1e-9))


def nearest_rank(values: Sequence[float], percentile: float) -> float:
    """The ``percentile``-th percentile of ``values`` by nearest rank: the
    :func:`runs_needed`-th smallest, so that at least that many values are at most it."""
    ordered = sorted(float(v) for v in values)
    if not ordered:
        raise ValueError("no values")
    return ordered[runs_needed(len(ordered), percentile) - 1]


def percentile_figures(
    runs: Sequence[Sequence[DriveFigures]], percentile: float
) -> tuple[DriveFigures, ...]:
    """Per drive, every figure of :class:`DriveFigures` at the nearest-rank ``percentile``
    over ``runs`` (each a tuple of figures, one per drive, in the same order). The
    regenerated work counts by its magnitude: its percentile is the more negative side."""
    out = []
    for i, first in enumerate(runs[0]):
        col = [r[i] for r in runs]

        def pick(name: str, col: list[DriveFigures] = col) -> float:
            return nearest_rank([getattr(f, name) for f in col], percentile)

        out.append(
            DriveFigures(
                wheel=first.wheel,
                peak_abs_torque=pick("peak_abs_torque"),
                rms_torque=pick("rms_torque"),
                peak_abs_speed=pick("peak_abs_speed"),
                peak_power=pick("peak_power"),
                peak_abs_power=pick("peak_abs_power"),
                positive_work=pick("positive_work"),
                negative_work=-nearest_rank([-f.negative_work for f in col], percentile),
                duration=pick("duration"),
            )
        )
    return tuple(out)


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """What a closed-loop sizing judged.

    Attributes
    ----------
    ensemble : TrackEnsemble
        The runs (those that diverged are left out).
    percentile : float
        P, in (0, 100].
    runs_needed : int
        How many runs a feasible row fits (:func:`runs_needed`).
    feedforward : SizingResult or None
        The same catalog judged on the plan alone, for comparison (None when the plan
        is not available: :attr:`TrackEnsemble.feedforward_note` says why).
    """

    ensemble: TrackEnsemble
    percentile: float
    runs_needed: int
    feedforward: SizingResult | None


def _ordinal(p: float) -> str:
    """``95`` -> ``95th``, ``1`` -> ``1st``, ``99.5`` -> ``99.5th``."""
    if p != int(p):
        return f"{p:g}th"
    n = int(p)
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def judge_runs(
    runs: Sequence[WheelTrajectory],
    run_ids: Sequence[int],
    motor: Motor,
    gearhead: Gearhead,
    ratio: float,
    percentile: float,
) -> Verdict:
    """The closed-loop verdict of ``motor`` through ``gearhead`` at ``ratio``: feasible
    when at least :func:`runs_needed` of ``runs`` fit (the module says why)."""
    per = [judge(r, motor, gearhead, ratio) for r in runs]
    need = runs_needed(len(per), percentile)
    fit = sum(v.feasible for v in per)
    order = range(len(per))

    def at_rank(key) -> int:  # the run whose figure is the need-th smallest of ``key``
        return sorted(order, key=lambda i: key(per[i]))[need - 1]

    env = at_rank(lambda v: -v.envelope_margin)
    rms = at_rank(lambda v: v.rms_ratio)
    spd = at_rank(lambda v: v.speed_ratio)
    peak = at_rank(lambda v: v.peak_torque_ratio)
    failed, reasons = [], []
    for code, i in (("envelope", env), ("rms", rms), ("speed", spd)):
        if code in per[i].failed:
            failed.append(code)
            why = per[i].reasons[per[i].failed.index(code)]
            reasons.append(f"run {run_ids[i]} (the {_ordinal(percentile)} percentile): {why}")
    if fit < need:
        if not failed:
            failed.append("runs")
        reasons.append(f"{fit} of {len(per)} runs fit; the {_ordinal(percentile)} "
                       f"percentile needs {need}")  # fmt: skip
    return Verdict(
        motor=motor,
        gearhead=gearhead,
        ratio=float(ratio),
        feasible=fit >= need,
        failed=tuple(failed),
        reasons=tuple(reasons),
        envelope_margin=per[env].envelope_margin,
        envelope_wheel=per[env].envelope_wheel,
        envelope_time=per[env].envelope_time,
        rms_ratio=per[rms].rms_ratio,
        speed_ratio=per[spd].speed_ratio,
        peak_torque_ratio=per[peak].peak_torque_ratio,
        peak_current=per[peak].peak_current,
        price=per[0].price,
        profile=per[env].profile,
        runs_fit=fit,
        runs_used=len(per),
        runs_needed=need,
        envelope_run=int(run_ids[env]),
        shaft_percentiles=percentile_figures([v.profile.figures for v in per], percentile),
    )


def size_ensemble(ens: TrackEnsemble, catalog: Catalog, percentile: float = 95.0) -> SizingResult:
    """Judge every motor x gear ratio of ``catalog`` on the closed-loop runs ``ens`` at
    ``percentile`` (the module says how), and on the plan alone when it is available."""
    p = check_percentile(percentile)
    if not ens.runs:
        raise ConfigError("no closed-loop run to judge", file=ens.source)
    verdicts = tuple(
        judge_runs(ens.runs, ens.run_ids, m, g, G, p)
        for m in catalog.motors
        for g in catalog.gearheads
        for G in g.ratios
    )
    n_ok = sum(v.feasible for v in verdicts)
    log.info("closed-loop sizing at the %s percentile of %d runs: %d of %d feasible",
             _ordinal(p), len(ens.runs), n_ok, len(verdicts))  # fmt: skip
    ff = None if ens.feedforward is None else size_motors(ens.feedforward, catalog)
    return SizingResult(
        trajectory=ens.runs[0],
        catalog=catalog,
        wheel_figures=percentile_figures([wheel_requirements(r) for r in ens.runs], p),
        verdicts=verdicts,
        closed_loop=ClosedLoop(ens, p, runs_needed(len(ens.runs), p), ff),
    )
