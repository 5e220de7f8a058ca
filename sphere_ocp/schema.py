"""The one owner of the result schema: file names, summary keys, certificate criteria
and CSV column names.

Writers (:mod:`sphere_ocp.outputs`), readers (:mod:`sphere_ocp.results`,
:mod:`sphere_ocp.analysis`), the report and the tests take these names from here,
so that a renamed key or column changes in one place. The keys are a contract with
users' scripts (model-spec, "Interfaces").
"""

from __future__ import annotations

from sphere_ocp.state import (
    PLATFORM,
    QUAT,
    SPEEDS,
    STATE_NAMES,
    STATE_UNITS,
    WHEEL_ANGLES,
    WHEELS,
    XY,
)

# ------------------------------------------------------------------ files of a result
SUMMARY_FILE = "summary.json"
SOLUTION_CSV = "solution.csv"
SOLUTION_NPZ = "solution.npz"
SOLVE_INFO_FILE = "solve_info.json"
PAPER_CSV = "paper_s_curve.csv"
INVERSE_CSV = "inverse.csv"
PROBLEM_FILE = "problem.yaml"
REPORT_FILE = "report.html"
RUN_FILE = "run.json"
"""Written by every staged run (:mod:`sphere_ocp.outputs.staging`): the command, its
``complete`` or ``failed`` status and the error."""
DESIGN_HISTORY_CSV = "design_history.csv"
"""A design study's design over the design NLP's iterations (``sphere-ocp design``)."""
DESIGN_SCENARIOS_DIR = "scenarios"
"""A design study's folder of each scenario's plan at the optimum (``snapped/``: at the
snapped design)."""
DESIGN_REPORT_FILE = "report.md"
DESIGN_FIGURE = "design_requirements.png"
"""Each requirement against each design variable near the optimum."""
RESULT_KINDS: dict[str, str] = {SOLUTION_CSV: "solve", PAPER_CSV: "paper", INVERSE_CSV: "inverse"}
"""The CSV of each kind of RESULT directory, in order of preference, with its kind."""
RESULT_CSVS = tuple(RESULT_KINDS)
"""The CSV of a RESULT directory: a solve's, a paper run's or an inverse run's."""

# -------------------------------------------------------------------- certificate
CERTIFICATE_FIGURES: tuple[str, ...] = (
    "max_dev_xy_m",
    "max_dev_q4_rad",
    "max_dev_platform_rad",
    "quat_norm_error",
    "max_dev_shell_rad",
    "max_dense_dev_xy_m",
    "max_dense_dev_platform_rad",
    "max_dense_dev_shell_rad",
    "max_midpoint_residual",
    "min_clearance_m",
)
"""Every figure of a certificate, in the order of the ``certificate`` entry of a solve's
``summary.json`` (model-spec, "Interfaces"): the criteria (:data:`CERTIFICATE_THRESHOLDS`)
and the diagnostics (:data:`CERTIFICATE_DIAGNOSTICS`)."""

CERTIFICATE_THRESHOLDS: dict[str, float] = {
    "max_dev_xy_m": 1e-3,
    "max_dev_q4_rad": 1e-3,
    "max_dev_platform_rad": 1e-3,
    "quat_norm_error": 1e-4,
    "max_dev_shell_rad": 1e-3,
    "max_dense_dev_xy_m": 1e-3,
    "max_dense_dev_platform_rad": 1e-3,
    "max_dense_dev_shell_rad": 1e-3,
    "min_clearance_m": 0.0,
}
"""Every criterion that decides a certificate's ``passed``, with its threshold (why each
value: :mod:`sphere_ocp.ocp.solving.certificate`). Each is an upper bound, except those of
:data:`CERTIFICATE_LOWER_BOUNDS`. The diagnostics (:data:`CERTIFICATE_DIAGNOSTICS`) have
none."""

CERTIFICATE_DIAGNOSTICS: tuple[str, ...] = tuple(
    k for k in CERTIFICATE_FIGURES if k not in CERTIFICATE_THRESHOLDS
)
"""The figures that decide nothing: their threshold in ``summary.json`` is null.
``max_midpoint_residual``, the collocation defect halfway between collocation points
relative to each derivative's range, says how far the polynomial is from the dynamics
between points, but not in metres or radians: the dense deviations decide that."""

CERTIFICATE_LOWER_BOUNDS: tuple[str, ...] = ("min_clearance_m",)
"""The criteria whose figure must be at least their threshold: ``min_clearance_m``,
the re-simulated path's smallest distance to an obstacle's keep-out radius (its radius,
R = l + r and its margin) [m], null (deciding nothing) without obstacles."""

CERTIFICATE_CRITERIA: tuple[str, ...] = tuple(CERTIFICATE_THRESHOLDS)
"""The certificate's criteria, in order: the figures that decide ``passed`` (where they
apply)."""

DEVIATION_CRITERIA: tuple[str, ...] = (
    "max_dev_xy_m",
    "max_dev_q4_rad",
    "max_dev_platform_rad",
    "max_dev_shell_rad",
)
"""The criteria measured against the re-simulation at the mesh points (infinite when it
fails)."""

DENSE_DEVIATION_CRITERIA: tuple[str, ...] = (
    "max_dense_dev_xy_m",
    "max_dense_dev_platform_rad",
    "max_dense_dev_shell_rad",
)
"""The criteria measured between the collocation polynomial and the re-simulation on the
dense grid (at least 100 Hz, the mesh points included; infinite when it fails)."""

CERTIFICATE_Q4_MAX_Q5_DEG = 80.0
"""``max_dev_q4_rad`` is null, and decides nothing, where the plan's |q5| exceeds this
[deg]: q4 is a chart coordinate, undefined at |q5| = 90 deg and ill-conditioned near it
(model-spec, "Heading")."""

CERTIFICATE_SUMMARY_KEYS: tuple[str, ...] = (*CERTIFICATE_FIGURES, "thresholds", "passed")
"""The keys of the ``certificate`` entry of a solve's ``summary.json``: every figure (null
where it does not apply), ``thresholds`` (figure -> threshold, null where it decides
nothing: a diagnostic, or a criterion that does not apply) and ``passed``."""

# ----------------------------------------------------------------------- summaries
WHEEL_PEAK_KEYS: tuple[str, ...] = ("max_abs_tau_Nm", "max_abs_speed_rad_s", "max_abs_power_W")
"""Per-wheel peaks (lists of 3, wheels 7, 8, 9) in every ``summary.json``."""

COMMON_SUMMARY_KEYS: tuple[str, ...] = ("success", "status", *WHEEL_PEAK_KEYS)
"""The keys every ``summary.json`` has."""

ENERGY_SUMMARY_KEYS: tuple[str, ...] = ("positive_work_J", "net_work_J", "copper_loss_J")
"""The energy of a plan in a solve's ``summary.json``, lists of 3 for wheels 7, 8, 9 [J]:
``positive_work_J`` (``int max(0, tau_j q_{6+j}') dt``), ``net_work_J``
(``int tau_j q_{6+j}' dt``) and ``copper_loss_J`` (``int R_m (tau_j / (G eta k_t))^2
dt``; null without a motor). Exact on the plan (:mod:`sphere_ocp.ocp.solving.energy`)."""

MESH_SUMMARY_KEYS: tuple[str, ...] = (
    "mesh_rounds", "final_N", "max_error_estimate", "mesh", "tolerance_met",
)  # fmt: skip
"""The mesh refinement in a solve's ``summary.json`` (``discretisation.tolerance``, or by
default when a plan fails its certificate; :mod:`sphere_ocp.ocp.solving.mesh`): the number of
solves on successive meshes, the final number of intervals, the largest error estimate of
the final mesh [m, rad], its mesh times [s], and whether the tolerance was met (the
estimate and the re-simulation's deviations within it; under the refinement by default
the certificate, not this, says whether the plan is good); all null when the mesh is not
refined."""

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
    "stage_iterations",
    *ENERGY_SUMMARY_KEYS,
    *MESH_SUMMARY_KEYS,
)
"""The keys of a solve's ``summary.json``, in order. ``iterations`` is the total of
every stage; ``stage_iterations`` gives each stage's of a staged solve (a free horizon:
``{"fixed_time": n1, "free_horizon": n2}``; after mesh refinement also
``"refinement"``, the later rounds' together), ``{}`` for a single solve; then the
energy per wheel (:data:`ENERGY_SUMMARY_KEYS`); then the mesh refinement
(:data:`MESH_SUMMARY_KEYS`)."""

PAPER_SUMMARY_KEYS: tuple[str, ...] = (*COMMON_SUMMARY_KEYS, "energy_residual_J")
"""The interface keys of a paper run's ``summary.json`` (it adds context after them)."""

INVERSE_SUMMARY_KEYS: tuple[str, ...] = (
    *COMMON_SUMMARY_KEYS,
    "energy_residual_J",
    "energy_residual_rel_max_T",
    "max_T_J",
    "max_tilt_deg",
    "duration_s",
    "samples",
)
"""The interface keys of an inverse run's ``summary.json``, in order (it adds context
after them: the robot, the source, the heading)."""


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


# --------------------------------------------------------------- full CSV layouts
def _state_columns(part: slice) -> tuple[tuple[str, str], ...]:
    return tuple(zip(STATE_NAMES[part], STATE_UNITS[part], strict=True))


SHELL_EULER_COLUMNS: tuple[tuple[str, str], ...] = (("q4", "rad"), ("q5", "rad"), ("q6", "rad"))
"""The shell's Euler angles ``R02 = Rz(q4) Rx(q5) Ry(q6)`` [rad]."""

SOLUTION_COLUMNS: tuple[tuple[str, str], ...] = (
    (TIME_COLUMN, "s"),
    *_state_columns(XY),
    *_state_columns(PLATFORM),
    *SHELL_EULER_COLUMNS,
    *_state_columns(QUAT),
    *_state_columns(WHEEL_ANGLES),
    *_state_columns(SPEEDS),
    *((name, "N m") for name in TORQUE_COLUMNS),
    *((name, "W") for name in POWER_COLUMNS),
)
"""The columns ``(name, unit)`` of a solve's ``solution.csv``, in order: the time, the
18 states in the order of :data:`sphere_ocp.state.STATE_NAMES` with the shell's Euler
angles after the platform's, the torques and the powers; a plan with a reference adds
:data:`REFERENCE_COLUMNS`."""

HEADING_REFERENCE_UNITS: dict[str, str] = {"w2z": "rad/s", "q1": "rad", "q4": "rad"}
"""The heading quantities a plan can hold to a reference, with their units."""


def reference_columns(heading: str = "q4") -> tuple[tuple[str, str], ...]:
    """The reference's columns at the end of ``solution.csv`` (only with a reference):
    ``x_ref``, ``y_ref`` and the heading term's reference, ``w2z_ref``, ``q1_ref`` or
    ``q4_ref`` (model-spec, "Heading")."""
    return (("x_ref", "m"), ("y_ref", "m"), (f"{heading}_ref", HEADING_REFERENCE_UNITS[heading]))


REFERENCE_COLUMNS: tuple[tuple[str, str], ...] = reference_columns("q4")
"""The reference columns of a plan under the paper's heading q4 (the S-curve's)."""

PAPER_COORDINATE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("x", "m"),
    ("y", "m"),
    *((f"q{i}", "rad") for i in range(1, 10)),
)
"""The paper's generalised coordinates (x, y, q1..q9), columns of ``run.q_full``."""
PAPER_SPEED_COLUMNS: tuple[tuple[str, str], ...] = (
    ("dx", "m/s"),
    ("dy", "m/s"),
    ("dq4", "rad/s"),
    *((name, "rad/s") for name in WHEEL_RATE_COLUMNS),
)
"""The paper's independent speeds (x', y', q4', q7', q8', q9'), columns of ``run.dq``."""
PAPER_ACCELERATION_COLUMNS: tuple[tuple[str, str], ...] = tuple(
    (name, "rad/s^2") for name in wheel_columns("ddq")
)
"""The wheels' angular accelerations, columns of ``run.ddq_a``."""
PAPER_DEPENDENT_RATE_COLUMNS: tuple[tuple[str, str], ...] = tuple(
    (f"dq{j}", "rad/s") for j in (1, 2, 3, 5, 6)
)
"""The rates the constraints give (q1', q2', q3', q5', q6'), columns of ``run.rates``."""
PAPER_ENERGY_COLUMNS: tuple[tuple[str, str], ...] = (("T", "J"), ("V", "J"), ("work", "J"))
"""Kinetic and potential energy and the work done by the motors."""

PAPER_COLUMNS: tuple[tuple[str, str], ...] = (
    (TIME_COLUMN, "s"),
    *PAPER_COORDINATE_COLUMNS,
    *PAPER_SPEED_COLUMNS,
    *PAPER_ACCELERATION_COLUMNS,
    *PAPER_DEPENDENT_RATE_COLUMNS,
    *((name, "N m") for name in TORQUE_COLUMNS),
    *((name, "W") for name in POWER_COLUMNS),
    *PAPER_ENERGY_COLUMNS,
)
"""The columns ``(name, unit)`` of ``paper_s_curve.csv``, in order."""

INVERSE_COLUMNS: tuple[tuple[str, str], ...] = (
    (TIME_COLUMN, "s"),
    *zip(STATE_NAMES, STATE_UNITS, strict=True),
    *PAPER_ACCELERATION_COLUMNS,
    *((name, "N m") for name in TORQUE_COLUMNS),
    *((name, "W") for name in POWER_COLUMNS),
    *PAPER_ENERGY_COLUMNS,
)
"""The columns ``(name, unit)`` of ``inverse.csv``, in order: the time, the 18 states in
the order of :data:`sphere_ocp.state.STATE_NAMES` (singularity-free: the shell as a
quaternion), the wheel accelerations ``ddq7..ddq9``, the torques, the powers and the
energies ``T``, ``V`` and the motor work."""

SHELL_QUAT_COLUMNS: tuple[str, ...] = STATE_NAMES[QUAT]
"""The shell quaternion's columns (scalar first)."""
PLATFORM_COLUMNS: tuple[str, ...] = STATE_NAMES[PLATFORM]
"""The platform angles' columns ``q1, q2, q3``."""

# ------------------------------------------------------------------- sweep files
SWEEP_RESULTS_CSV = "results.csv"
"""One row per sweep point, appended as points finish."""
SWEEP_RESULTS_JSON = "results.json"
"""The sweep's metadata, timings and rows."""
SWEEP_REQUIREMENTS_PNG = "requirements.png"
"""The requirements per wheel against the sweep's first axis."""

# ------------------------------------------------------------------- track files
TRACK_RUNS_DIR = "runs"
"""The folder of a track result that holds each run's CSV (:func:`track_run_csv`)."""
TRACK_SCENARIO_FILE = "scenario.yaml"
"""The scenario as read, every key given: ``--scenario`` with it runs the same draws."""
TRACK_FIGURES: dict[str, str] = {
    "paths": "track_paths.png",
    "torques": "track_torques.png",
    "errors": "track_errors.png",
}
"""The figures of a track result by name: the runs' paths around the plan's, the
torque envelopes per wheel with the plan's torques, and the errors against time."""
TRACK_SOLVES_FIGURE = "track_solves.png"
"""With a controller that solves online (NMPC), one more figure: every solve's time
against the period, along the runs and as a histogram."""


def track_run_csv(run: int) -> str:
    """The CSV name of run ``run`` in :data:`TRACK_RUNS_DIR`: ``run_000.csv``, ..."""
    return f"run_{int(run):03d}.csv"


def track_solves_csv(run: int) -> str:
    """The CSV of run ``run``'s online solves in :data:`TRACK_RUNS_DIR` (a controller
    that solves online, NMPC): ``run_000_solves.csv``, ... One row per solve: ``t``,
    ``solve_s`` (its wall time, everything the controller did for that sample),
    ``iterations``, ``converged`` and ``used`` (0 or 1)."""
    return f"run_{int(run):03d}_solves.csv"


TRACK_SUMMARY_KEYS: tuple[str, ...] = (
    *COMMON_SUMMARY_KEYS,
    "runs",
    "diverged",
    "diverged_runs",
    "error",
    "controller",
    "controller_settings",
    "feedforward_peak_tau_Nm",
    "peak_tau_p95_Nm",
    "headroom_ratio",
    "real_time",
    "statistics",
    "per_run",
    "plan",
    "scenario",
    "scenario_file",
    "workers",
    "scheduler",
    "wall_s",
)
"""The keys of a track result's ``summary.json``, in order. ``success`` is true when no
run diverged, ``status`` says how many did. The common peaks are the largest over every
run: the applied torque (every piece the plant received), the wheel speed and
``|tau_j q_{6+j}'|`` at the control samples. ``runs`` counts the runs, ``diverged``
those that diverged (``diverged_runs`` their indices); ``error`` says why there are no
statistics (every run diverged), else null. ``controller_settings`` is what the
controller was built with. The headroom a motor needs: ``feedforward_peak_tau_Nm``, the
plan's largest |tau_j|, beside ``peak_tau_p95_Nm``, the 95th percentile over the runs
that did not diverge of each run's peak, and ``headroom_ratio``, the second over the
first (lists of 3; null where there is no statistic). ``real_time`` sets the online
solves of every run (NMPC; null for a controller without) against their period:
``solves``, ``period_s``, the solve time's ``median_s``, ``p99_s`` and ``max_s``,
``real_time`` (the 99th percentile within the period), ``iterations_median``,
``iterations_max``, ``not_converged`` and ``not_used``
(:func:`sphere_ocp.control.metrics.real_time_summary`). ``statistics`` holds, for every
figure of a run, its ``median``, ``p95`` and ``max`` over those runs; ``per_run`` every
run's figures, its ``diverged`` flag and ``reason``, its drawn ``parameter_errors`` and
its ``csv`` (with online solves also ``solves``, the run's own ``real_time`` figures,
and ``solves_csv``, :func:`track_solves_csv`). ``plan`` names the RESULT tracked,
``scenario`` is the scenario as read (:data:`TRACK_SCENARIO_FILE`), ``scenario_file``
the file it came from."""
