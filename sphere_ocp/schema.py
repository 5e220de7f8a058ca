"""The one owner of the result schema: file names, summary keys, certificate criteria
and CSV column names.

Writers (:mod:`sphere_ocp.outputs`), readers (:mod:`sphere_ocp.results`,
:mod:`sphere_ocp.analysis`), the report and the tests take these names from here,
so that a renamed key or column changes in one place. The keys are a contract with
users' scripts (model-spec, "Interfaces").
"""

from __future__ import annotations

from sphere_ocp.state import WHEELS

# ------------------------------------------------------------------ files of a result
SUMMARY_FILE = "summary.json"
SOLUTION_CSV = "solution.csv"
SOLUTION_NPZ = "solution.npz"
SOLVE_INFO_FILE = "solve_info.json"
PAPER_CSV = "paper_s_curve.csv"
PROBLEM_FILE = "problem.yaml"
REPORT_FILE = "report.html"
RESULT_CSVS = (SOLUTION_CSV, PAPER_CSV)
"""The CSV of a RESULT directory: a solve's, or a paper run's."""

# -------------------------------------------------------------------- certificate
CERTIFICATE_THRESHOLDS: dict[str, float] = {
    "max_dev_xy_m": 1e-3,
    "max_dev_q4_rad": 1e-3,
    "max_dev_platform_rad": 1e-3,
    "max_midpoint_residual": 1e-2,
    "quat_norm_error": 1e-4,
}
"""Every criterion that decides a certificate's ``passed``, with its threshold (why each
value: :mod:`sphere_ocp.ocp.certificate`)."""

CERTIFICATE_CRITERIA: tuple[str, ...] = tuple(CERTIFICATE_THRESHOLDS)
"""The certificate's criteria, in order."""

DEVIATION_CRITERIA: tuple[str, ...] = ("max_dev_xy_m", "max_dev_q4_rad", "max_dev_platform_rad")
"""The criteria measured against the re-simulation (infinite when it fails)."""

CERTIFICATE_SUMMARY_KEYS: tuple[str, ...] = (
    "max_dev_xy_m",
    "max_dev_q4_rad",
    "max_dev_platform_rad",
    "max_midpoint_residual",
    "passed",
)
"""The keys of the ``certificate`` entry of a solve's ``summary.json``."""

# ----------------------------------------------------------------------- summaries
WHEEL_PEAK_KEYS: tuple[str, ...] = ("max_abs_tau_Nm", "max_abs_speed_rad_s", "max_abs_power_W")
"""Per-wheel peaks (lists of 3, wheels 7, 8, 9) in every ``summary.json``."""

COMMON_SUMMARY_KEYS: tuple[str, ...] = ("success", "status", *WHEEL_PEAK_KEYS)
"""The keys every ``summary.json`` has."""

SOLVE_SUMMARY_KEYS: tuple[str, ...] = (
    *COMMON_SUMMARY_KEYS,
    "iterations",
    "t_build_s",
    "t_solve_s",
    "objective",
    "tracking_rms_m",
    "tracking_max_m",
    "final_time_s",
    "certificate",
)
"""The keys of a solve's ``summary.json``, in order."""

PAPER_SUMMARY_KEYS: tuple[str, ...] = (*COMMON_SUMMARY_KEYS, "energy_residual_J")
"""The interface keys of a paper run's ``summary.json`` (it adds context after them)."""


# ---------------------------------------------------------------------- CSV columns
def wheel_columns(prefix: str) -> tuple[str, str, str]:
    """Per-wheel column names: ``wheel_columns("tau") == ("tau7", "tau8", "tau9")``."""
    return tuple(f"{prefix}{j}" for j in WHEELS)  # type: ignore[return-value]


TORQUE_COLUMNS = wheel_columns("tau")
"""``tau7, tau8, tau9`` [N m]."""
POWER_COLUMNS = wheel_columns("power")
"""``power7, power8, power9`` [W]."""
WHEEL_RATE_COLUMNS = wheel_columns("dq")
"""``dq7, dq8, dq9`` [rad/s]."""
WHEEL_ANGLE_COLUMNS = wheel_columns("q")
"""``q7, q8, q9`` [rad]."""
TIME_COLUMN = "t"
"""The first column of every result CSV [s]."""
SAMPLE_RATE_HZ = 100
"""Result CSVs are sampled at 100 Hz, both ends included."""
