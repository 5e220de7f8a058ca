"""The TVLQR tracker of one plan in C99: ``sphere_tracker.c`` and its tables.

:class:`TrackerTables` holds what the law ``u = u_plan(t) + K_k e`` of a
:class:`~sphere_ocp.control.tvlqr.TVLQR` needs: the control samples with their planned
states and gains, the plan's mesh times with its torques, the saturation and the
rate. :func:`render_tracker_source` writes them as ``static const double`` arrays
(each number spelled so that it reads back exactly) beside the one entry point
``sphere_tracker_step(t, x_measured, u_out)``, which does what
:meth:`TVLQR.law(t, x, saturate=tau_max) <sphere_ocp.control.tvlqr.TVLQR.law>` does,
operation for operation:

* the sample row ``k``: the last sample at or before ``t + 1e-9`` (numpy's
  ``searchsorted(..., side="right") - 1``), clamped to the table;
* the feedforward: the torque of the mesh interval holding ``t`` (right-continuous,
  the last interval's at ``t_end``), zero after ``t_end``;
* the error state of :func:`sphere_ocp.control.linearise.error_state`: differences,
  the yaw wrapped as numpy's ``(d + pi) % (2 pi) - pi`` (``fmod``, then moved into
  ``[0, 2 pi)``), the spin as the vertical component of the rotation vector of
  ``q_meas (x) conj(q_plan)`` taken the short way round;
* the clip to ``[-tau_max, tau_max]``.

The state's and the error's layouts come from :mod:`sphere_ocp.state` and
:mod:`sphere_ocp.control.linearise`, so the C has no index of its own.
:mod:`~sphere_ocp.export_c.tracker_docs` renders the header, the example and the
README's section; :func:`sphere_ocp.export_c.writer.write_tracker` writes the files.
"""

from __future__ import annotations

import math
import shlex
import textwrap
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sphere_ocp.control.linearise import E_PLATFORM, E_SPEEDS, E_SPIN, E_XY, ERROR_NAMES, N_ERROR
from sphere_ocp.control.tvlqr import _T_EPS
from sphere_ocp.export_c.buildfiles import fill
from sphere_ocp.export_c.exported import c_double, comment_safe
from sphere_ocp.state import N_STATE, PLATFORM, QUAT, SPEEDS, STATE_NAMES, XY

if TYPE_CHECKING:
    from sphere_ocp.control.tvlqr import TVLQR

__all__ = ["TRACKER_T_EPS", "TrackerTables", "error_map", "render_tracker_source"]

#: Times within this of a control sample count as at it [s]: the Python tracker's.
TRACKER_T_EPS: float = _T_EPS

#: Return flags of the C entry points (bits), as the header defines them.
FLAG_BEFORE_START = 1
FLAG_NONFINITE = 2

_NUMBERS_PER_LINE = 4


@dataclass(frozen=True)
class TrackerTables:
    """The tables of one plan's TVLQR law, as the C tracker holds them.

    Attributes
    ----------
    times : (n,) array
        The control samples [s], increasing; the last is the plan's end.
    x_plan : (n, 18) array
        The planned state at each sample (the layout of :mod:`sphere_ocp.state`).
    gains : (n, 3, 12) array
        ``K`` at each sample: ``u = u_plan + K e`` (the sign inside ``K``).
    mesh : (N + 1,) array
        The plan's mesh times [s], increasing; its torques switch at them.
    u_plan : (N, 3) array
        The plan's torque on each mesh interval [N m].
    tau_max : float
        The saturation, the plan's bound on each ``|tau_j|`` [N m].
    rate_hz : float
        The control rate the gains were computed for [Hz].
    source : str
        Where the plan came from (a RESULT directory), for the header.
    scenario : str or None
        The scenario file the rate came from, if any.
    """

    times: np.ndarray = field(repr=False)
    x_plan: np.ndarray = field(repr=False)
    gains: np.ndarray = field(repr=False)
    mesh: np.ndarray = field(repr=False)
    u_plan: np.ndarray = field(repr=False)
    tau_max: float
    rate_hz: float
    source: str
    scenario: str | None = None

    def __post_init__(self) -> None:
        n, N = len(self.times), len(self.mesh) - 1
        shapes = {
            "times": (self.times, (n,)),
            "x_plan": (self.x_plan, (n, N_STATE)),
            "gains": (self.gains, (n, 3, N_ERROR)),
            "mesh": (self.mesh, (N + 1,)),
            "u_plan": (self.u_plan, (N, 3)),
        }
        for name, (a, shape) in shapes.items():
            if np.shape(a) != shape:
                raise ValueError(f"tracker table {name} must be {shape}; got {np.shape(a)}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"tracker table {name} has entries that are not finite")
        if n < 1 or N < 1:
            raise ValueError("a tracker needs at least one sample and one mesh interval")
        for name in ("times", "mesh"):
            if np.any(np.diff(getattr(self, name)) <= 0.0):
                raise ValueError(f"tracker table {name} must be increasing")
        for name in ("tau_max", "rate_hz"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"tracker {name} must be a positive number; got {value!r}")

    @classmethod
    def from_tvlqr(cls, tvlqr: TVLQR, *, source: str, scenario: str | None = None) -> TrackerTables:
        """The tables of ``tvlqr``'s law, saturated at its plan's ``tau_max``."""
        plan = tvlqr.plan
        return cls(
            times=np.array(tvlqr.times, dtype=float),
            x_plan=np.array(tvlqr.x_plan, dtype=float),
            gains=np.array(tvlqr.K, dtype=float),
            mesh=np.array(plan.mesh, dtype=float),
            u_plan=np.array(plan.result.U, dtype=float),
            tau_max=float(plan.tau_max),
            rate_hz=1.0 / float(tvlqr.dt),
            source=source,
            scenario=scenario,
        )

    @property
    def n_samples(self) -> int:
        return len(self.times)

    @property
    def n_intervals(self) -> int:
        return len(self.mesh) - 1

    @property
    def t0(self) -> float:
        """The plan's start [s] (its first mesh time)."""
        return float(self.mesh[0])

    @property
    def t_end(self) -> float:
        """The plan's end [s]: the feedforward is zero after it."""
        return float(self.mesh[-1])

    @property
    def regen_args(self) -> str:
        """The ``export-c`` arguments that give this tracker again."""
        args = f"--tracker {shlex.quote(self.source)}"
        if self.scenario is not None:
            args += f" --scenario {shlex.quote(self.scenario)}"
        return args


# ------------------------------------------------------------------ tables
def _initializer(a: np.ndarray, indent: str, row_label: bool) -> list[str]:
    """The lines of a C initializer of ``a`` (any rank), ``{`` and ``}`` per row."""
    if a.ndim == 1:
        nums = [c_double(float(v)) for v in a]
        step = _NUMBERS_PER_LINE
        return [indent + ", ".join(nums[i : i + step]) + "," for i in range(0, len(nums), step)]
    lines: list[str] = []
    for k, sub in enumerate(a):
        lines.append(indent + (f"{{  /* [{k}] */" if row_label else "{"))
        lines += _initializer(sub, indent + "  ", False)
        lines.append(indent + "},")
    return lines


def _table(comment: str, decl: str, a: np.ndarray) -> list[str]:
    """A commented ``static const double`` table."""
    return [
        "/* " + "\n * ".join(textwrap.wrap(comment, 86)) + " */",
        f"static const double {decl} = {{",
        *_initializer(np.asarray(a, dtype=float), "  ", np.ndim(a) > 1),
        "};",
        "",
    ]


def error_map() -> list[tuple[int, str, int]]:
    """How each error entry ``i`` comes from the state: ``(i, kind, j)`` in the error's
    order, ``kind`` one of ``"diff"`` (``x[j] - xp[j]``), ``"wrap"`` (the same, the
    yaw's, wrapped) or ``"spin"`` (from the quaternions at ``j = QUAT.start``)."""
    entries: dict[int, tuple[str, int]] = {E_SPIN: ("spin", QUAT.start)}
    for e_part, x_part in ((E_XY, XY), (E_PLATFORM, PLATFORM), (E_SPEEDS, SPEEDS)):
        pairs = zip(range(e_part.start, e_part.stop), range(x_part.start, x_part.stop),
                    strict=True)  # fmt: skip
        for i, j in pairs:
            entries[i] = ("wrap" if j == PLATFORM.start else "diff", j)
    if sorted(entries) != list(range(N_ERROR)):
        raise ValueError("the error state's slices do not cover its entries")
    return [(i, *entries[i]) for i in range(N_ERROR)]


def _error_lines() -> list[str]:
    """The C statements of the error state, in its order."""
    spelled = {
        "diff": "x[{j}] - xp[{j}]",
        "wrap": "sphere_tracker_wrap_(x[{j}] - xp[{j}])",
        "spin": "sphere_tracker_spin_(x + {j}, xp + {j})",
    }
    return [f"  e[{i}] = {spelled[kind].format(j=j)};  /* {ERROR_NAMES[i]} */"
            for i, kind, j in error_map()]  # fmt: skip


SOURCE_TEMPLATE = """\
/* sphere_tracker.c: the TVLQR tracker of one plan (see sphere_tracker.h for the API),
 * generated by sphere_ocp.export_c from @SOURCE@.
 * The tables are the Python tracker's (sphere_ocp.control.TVLQR), every number
 * written so that it reads back exactly; the functions below do the same
 * floating-point operations as its law. */
#include <math.h>
#include "sphere_tracker.h"

/* pi as numpy spells it. */
#define SPHERE_TRACKER_PI_ @PI@

static const double sphere_tracker_tau_max_ = @TAU_MAX@;  /* [N m] */
static const double sphere_tracker_period_ = @PERIOD@;  /* [s] */

@TABLES@
/* The number of entries of the increasing a[0..n-1] at or below v (numpy's
 * searchsorted with side "right"). */
static int sphere_tracker_count_le_(const double* a, int n, double v) {
  int lo = 0, hi = n;
  while (lo < hi) {
    const int mid = lo + (hi - lo) / 2;
    if (a[mid] <= v) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  return lo;
}

/* The row of the sample at or before t (a sample within SPHERE_TRACKER_T_EPS counts
 * as reached), clamped to the table; *before is 1 if t is before the first. */
static int sphere_tracker_row_(double t, int* before) {
  const int k = sphere_tracker_count_le_(sphere_tracker_times_, SPHERE_TRACKER_N_SAMPLES,
                                         t + SPHERE_TRACKER_T_EPS) - 1;
  *before = k < 0;
  return k < 0 ? 0 : k;
}

/* The plan's torque at t: its mesh interval's, a mesh time belonging to the interval
 * it starts and t_end to the last one; zero after t_end. */
static void sphere_tracker_feedforward_(double t, double u[3]) {
  double tc = t;
  int k, j;
  if (t > sphere_tracker_mesh_[SPHERE_TRACKER_N_INTERVALS]) {
    u[0] = 0.0;
    u[1] = 0.0;
    u[2] = 0.0;
    return;
  }
  if (tc < sphere_tracker_mesh_[0]) tc = sphere_tracker_mesh_[0];
  k = sphere_tracker_count_le_(sphere_tracker_mesh_, SPHERE_TRACKER_N_INTERVALS + 1, tc) - 1;
  if (k > SPHERE_TRACKER_N_INTERVALS - 1) k = SPHERE_TRACKER_N_INTERVALS - 1;
  if (k < 0) k = 0;
  for (j = 0; j < 3; ++j) u[j] = sphere_tracker_u_plan_[k][j];
}

/* (a + pi) wrapped into [0, 2 pi), minus pi: numpy's (a + pi) % (2 pi) - pi. */
static double sphere_tracker_wrap_(double a) {
  const double two_pi = 2.0 * SPHERE_TRACKER_PI_;
  double m = fmod(a + SPHERE_TRACKER_PI_, two_pi);
  if (m != 0.0) {
    if (m < 0.0) m += two_pi;
  } else {
    m = 0.0;
  }
  return m - SPHERE_TRACKER_PI_;
}

/* The spin error [rad]: the world-vertical component of the rotation vector of
 * a (x) conj(p) (scalar-first quaternions), the short way round. */
static double sphere_tracker_spin_(const double a[4], const double p[4]) {
  const double bw = p[0], bx = -p[1], by = -p[2], bz = -p[3];
  double w = a[0] * bw - a[1] * bx - a[2] * by - a[3] * bz;
  double x = a[0] * bx + a[1] * bw + a[2] * bz - a[3] * by;
  double y = a[0] * by - a[1] * bz + a[2] * bw + a[3] * bx;
  double z = a[0] * bz + a[1] * by - a[2] * bx + a[3] * bw;
  double s, scale;
  if (w < 0.0) {  /* q and -q: the same rotation */
    w = -w;
    x = -x;
    y = -y;
    z = -z;
  }
  s = sqrt(x * x + y * y + z * z);
  scale = s > 1e-09 * fabs(w) ? 2.0 * atan2(s, w) / s : 2.0 / w;
  return scale * z;
}

/* The @N_ERROR@-entry error of x about the planned xp. */
static void sphere_tracker_error_(const double x[@N_STATE@], const double xp[@N_STATE@],
                                  double e[@N_ERROR@]) {
@ERROR@
}

/* 1 if t and the n entries of x are finite. */
static int sphere_tracker_finite_(double t, const double* x, int n) {
  int i;
  if (!isfinite(t)) return 0;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i])) return 0;
  }
  return 1;
}

int sphere_tracker_step(double t, const double x_measured[@N_STATE@], double u_out[3]) {
  double e[@N_ERROR@], ff[3], u[3];
  int before, k, i, j;
  if (!sphere_tracker_finite_(t, x_measured, @N_STATE@)) {
    for (j = 0; j < 3; ++j) u_out[j] = 0.0;
    return SPHERE_TRACKER_NONFINITE;
  }
  k = sphere_tracker_row_(t, &before);
  sphere_tracker_error_(x_measured, sphere_tracker_x_plan_[k], e);
  sphere_tracker_feedforward_(t, ff);
  for (j = 0; j < 3; ++j) {
    double s = 0.0;
    for (i = 0; i < @N_ERROR@; ++i) s += sphere_tracker_gains_[k][j][i] * e[i];
    u[j] = ff[j] + s;
    if (u[j] > sphere_tracker_tau_max_) u[j] = sphere_tracker_tau_max_;
    if (u[j] < -sphere_tracker_tau_max_) u[j] = -sphere_tracker_tau_max_;
  }
  if (!sphere_tracker_finite_(u[0], u + 1, 2)) {
    for (j = 0; j < 3; ++j) u_out[j] = 0.0;
    return SPHERE_TRACKER_NONFINITE;
  }
  for (j = 0; j < 3; ++j) u_out[j] = u[j];
  return before ? SPHERE_TRACKER_BEFORE_START : 0;
}

int sphere_tracker_reference(double t, double x_plan_out[@N_STATE@]) {
  int before, k, i;
  if (!isfinite(t)) {
    for (i = 0; i < @N_STATE@; ++i) x_plan_out[i] = 0.0;
    return SPHERE_TRACKER_NONFINITE;
  }
  k = sphere_tracker_row_(t, &before);
  for (i = 0; i < @N_STATE@; ++i) x_plan_out[i] = sphere_tracker_x_plan_[k][i];
  return before ? SPHERE_TRACKER_BEFORE_START : 0;
}

double sphere_tracker_t0(void) {
  return sphere_tracker_mesh_[0];
}

double sphere_tracker_t_end(void) {
  return sphere_tracker_mesh_[SPHERE_TRACKER_N_INTERVALS];
}

double sphere_tracker_tau_max(void) {
  return sphere_tracker_tau_max_;
}

double sphere_tracker_period(void) {
  return sphere_tracker_period_;
}
"""


def render_tracker_source(tables: TrackerTables) -> str:
    """The text of ``sphere_tracker.c``: the tables and the law."""
    state = ", ".join(STATE_NAMES)
    blocks = [
        _table("The control samples [s]; the law takes K and x_plan from the row of the "
               "sample at or before t.",
               "sphere_tracker_times_[SPHERE_TRACKER_N_SAMPLES]", tables.times),
        _table(f"The planned state at each sample ({state}).",
               "sphere_tracker_x_plan_[SPHERE_TRACKER_N_SAMPLES][SPHERE_TRACKER_N_STATE]",
               tables.x_plan),
        _table("The gains at each sample: wheel j's torque is u_plan[j] + sum over i of "
               "K[k][j][i] e[i].",
               "sphere_tracker_gains_[SPHERE_TRACKER_N_SAMPLES][3][SPHERE_TRACKER_N_ERROR]",
               tables.gains),
        _table("The plan's mesh times [s]; its torques switch at them.",
               "sphere_tracker_mesh_[SPHERE_TRACKER_N_INTERVALS + 1]", tables.mesh),
        _table("The plan's torque on each mesh interval [N m] (wheels 7, 8, 9).",
               "sphere_tracker_u_plan_[SPHERE_TRACKER_N_INTERVALS][3]", tables.u_plan),
    ]  # fmt: skip
    return fill(
        SOURCE_TEMPLATE,
        SOURCE=comment_safe(tables.source),
        PI=c_double(math.pi),
        TAU_MAX=c_double(tables.tau_max),
        PERIOD=c_double(1.0 / tables.rate_hz),
        TABLES="\n".join(line for block in blocks for line in block),
        ERROR="\n".join(_error_lines()),
        N_STATE=str(N_STATE),
        N_ERROR=str(N_ERROR),
    )
