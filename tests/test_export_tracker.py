"""The TVLQR tracker in C (``export-c --tracker``) against the Python tracker.

The tracker's C source is compiled alone with the export's strict flags (and more) and
loaded with ctypes. Its torques are compared with :meth:`TVLQR.law` (saturated at the
plan's ``tau_max``) on the same measured states: at random times and at the edges of
the lookups (samples, mesh times, the plan's end, a rounding either side), for states
near the plan, far from it (saturating), with the yaw and the spin near +-pi. Then both
run the closed loop on the Python plant with the bench scenario's plant errors, noise
and delay. The C does the Python's floating-point operations, bar the order of the sum
in ``K e``, so 1e-9 N m leaves many orders of magnitude of room and still catches a
wrong row, interval, wrap or sign.
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import _session_cache
from support.paths import PROBLEMS
from support.results import axis_angle_quat

from sphere_ocp import export_c as ex
from sphere_ocp.cli import main
from sphere_ocp.codegen.compiler import find_compiler
from sphere_ocp.control import TVLQR, Plan, load_scenario, run_closed_loop
from sphere_ocp.state import PLATFORM, QUAT, SPEEDS, WHEEL_ANGLES, XY

TOL = 1e-9  # [N m]
CC = find_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
BENCH = PROBLEMS / "scenarios" / "bench.yaml"
EXTRA_WARNINGS = (
    "-Wpedantic",
    "-Wmissing-prototypes",
    "-Wstrict-prototypes",
    "-Wshadow",
    "-Wdeclaration-after-statement",
    "-Wconversion",
)


# --------------------------------------------------------------------------- helpers
def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product of scalar-first quaternions."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return np.r_[aw * bw - av @ bv, aw * bv + bw * av + np.cross(av, bv)]


def near(rng: np.random.Generator, x_plan: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """A measured state about ``x_plan``: every entry off, the shell turned about a
    random axis (its tilt and its spin), the wheel angles anywhere."""
    x = x_plan.copy()
    x[XY] += rng.normal(0.0, 0.02 * scale, 2)
    x[PLATFORM] += rng.normal(0.0, 0.05 * scale, 3)
    axis = rng.normal(size=3)
    x[QUAT] = qmul(axis_angle_quat(axis, rng.normal(0.0, 0.05 * scale)), x_plan[QUAT])
    x[WHEEL_ANGLES] = rng.uniform(-10.0, 10.0, 3)
    x[SPEEDS] += rng.normal(0.0, 0.05 * scale, 6) * np.r_[1.0, 1.0, 1.0, 10.0, 10.0, 10.0]
    return x


class CTracker:
    """``sphere_tracker_*`` of a shared library, called with numpy arrays."""

    def __init__(self, lib_path: Path):
        self.lib = lib = ctypes.CDLL(str(lib_path))
        ptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        for name in ("sphere_tracker_step", "sphere_tracker_reference"):
            fn = getattr(lib, name)
            fn.argtypes = [ctypes.c_double, ptr] + ([ptr] if name.endswith("step") else [])
            fn.restype = ctypes.c_int
        for name in ("t0", "t_end", "tau_max", "period"):
            fn = getattr(lib, "sphere_tracker_" + name)
            fn.argtypes, fn.restype = [], ctypes.c_double

    def step(self, t: float, x: np.ndarray) -> tuple[int, np.ndarray]:
        u = np.full(3, np.nan)
        flag = self.lib.sphere_tracker_step(float(t), np.ascontiguousarray(x, dtype=float), u)
        return int(flag), u

    def reference(self, t: float) -> tuple[int, np.ndarray]:
        x = np.full(18, np.nan)
        return int(self.lib.sphere_tracker_reference(float(t), x)), x

    def value(self, name: str) -> float:
        return float(getattr(self.lib, "sphere_tracker_" + name)())


def compile_tracker(src_dir: Path, out: Path, cc: list[str], *flags: str) -> None:
    """``sphere_tracker.c`` of ``src_dir`` into the shared library ``out``."""
    cmd = [*cc, *ex.STRICT_CFLAGS, *flags, "-fPIC", "-shared",
           str(src_dir / ex.TRACKER_SOURCE), "-o", str(out), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _make(out_dir: Path) -> None:
    assert CC is not None
    cmd = ["make", "-s", f"CC={' '.join(CC)}", "CFLAGS=" + " ".join(ex.STRICT_CFLAGS)]
    proc = subprocess.run(cmd, cwd=out_dir, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """The S-curve's first 1.5 s, planned on 15 mesh intervals."""
    from sphere_ocp.api import Problem, solve

    problem = Problem.from_yaml(PROBLEMS / "s_curve_tracking.yaml")
    with _session_cache(tmp_path_factory):
        return solve(problem.with_horizon(duration=1.5).with_N(15), refine=False)


@pytest.fixture(scope="module")
def plan(solved) -> Plan:
    return Plan(solved.problem, solved.raw)


@pytest.fixture(scope="module")
def tvlqr(plan, tmp_path_factory) -> TVLQR:
    with _session_cache(tmp_path_factory):
        return TVLQR(plan)


@pytest.fixture(scope="module")
def tables(tvlqr) -> ex.TrackerTables:
    return ex.TrackerTables.from_tvlqr(tvlqr, source="s_curve_1.5s")


@pytest.fixture(scope="module")
def c_tracker(tables, tmp_path_factory) -> CTracker:
    """The tracker's source alone, compiled with the strict flags and more warnings."""
    if CC is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("tracker")
    ex.write_tracker(out, tables, with_params=False)
    compile_tracker(out, out / "libtracker.so", CC, *EXTRA_WARNINGS)
    return CTracker(out / "libtracker.so")


@pytest.fixture(scope="module")
def result_dir(solved, tmp_path_factory) -> Path:
    """The plan written as ``sphere-ocp solve`` writes it."""
    out = tmp_path_factory.mktemp("result") / "s_curve"
    solved.save(out, report=False)
    return out


# --------------------------------------------------------------------------- the source
def test_tables_are_the_python_trackers_and_read_back_exactly(tvlqr, tables, plan):
    src = ex.render_tracker_source(tables)
    for name, values in (("times_", tvlqr.times), ("x_plan_", tvlqr.x_plan),
                         ("gains_", tvlqr.K), ("mesh_", plan.mesh),
                         ("u_plan_", plan.result.U)):  # fmt: skip
        body = src.split(f"sphere_tracker_{name}[", 1)[1].split("= {", 1)[1].split("};", 1)[0]
        body = re.sub(r"/\*.*?\*/", "", body)
        numbers = np.array([float(s) for s in re.findall(r"[-+0-9.eE]+", body)])
        np.testing.assert_array_equal(numbers, np.ravel(values), err_msg=name)
    assert f"sphere_tracker_tau_max_ = {plan.tau_max!r};" in src
    assert tables.t0 == plan.t0 and tables.t_end == plan.t_end
    assert tables.rate_hz == pytest.approx(100.0) and ex.TRACKER_T_EPS == 1e-9


def test_tables_refuse_bad_input(tables):
    import dataclasses

    with pytest.raises(ValueError, match="gains must be"):
        dataclasses.replace(tables, gains=tables.gains[:, :2])
    with pytest.raises(ValueError, match="not finite"):
        dataclasses.replace(tables, u_plan=np.full_like(tables.u_plan, np.nan))
    with pytest.raises(ValueError, match="increasing"):
        dataclasses.replace(tables, times=tables.times[::-1].copy())
    with pytest.raises(ValueError, match="tau_max"):
        dataclasses.replace(tables, tau_max=math.inf)


@needs_cc
def test_tracker_compiles_clean_with_gcc_and_clang(c_tracker, tables, tmp_path):
    """The fixture compiled it with the strict flags and extra warnings; clang too, and
    gcc with -pedantic-errors."""
    ex.write_tracker(tmp_path, tables, with_params=False)
    compile_tracker(tmp_path, tmp_path / "gcc.so", ["gcc"], "-pedantic-errors", *EXTRA_WARNINGS)
    if shutil.which("clang") is None:
        pytest.skip("clang not installed")
    compile_tracker(tmp_path, tmp_path / "clang.so", ["clang"], *EXTRA_WARNINGS)


# --------------------------------------------------------------------------- the law
def _times(tvlqr: TVLQR, plan: Plan, rng: np.random.Generator) -> np.ndarray:
    """Random times over the plan and past it, and the edges of every lookup."""
    s, m, t0, t1 = tvlqr.times, plan.mesh, plan.t0, plan.t_end
    return np.concatenate([
        rng.uniform(t0, t1 + 0.5, 300),
        s, s - 0.5e-9, s + 0.5e-9, s - 2e-9,
        m, m - 0.5e-9, m + 0.5e-9, m - 1e-6, m + 1e-6,
        [t1 + 1e-12, t1 + 1e-9, t1 + 0.004, t1 + 1.0, t1 + 100.0, t0 - 1e-10],
    ])  # fmt: skip


@pytest.mark.slow
def test_c_torques_equal_the_python_law(c_tracker, tvlqr, plan):
    rng = np.random.default_rng(26)
    tau_max = plan.tau_max
    worst, saturated = 0.0, 0
    times = _times(tvlqr, plan, rng)
    for t, x_plan in zip(times, plan.state(times), strict=True):
        for scale in (1.0, 30.0):
            x = near(rng, x_plan, scale)
            flag, u = c_tracker.step(t, x)
            expected = tvlqr.law(t, x, saturate=tau_max)
            before = t + ex.TRACKER_T_EPS < plan.t0  # the law of the first sample, flagged
            assert flag == (ex.tracker.FLAG_BEFORE_START if before else 0), t
            worst = max(worst, float(np.abs(u - expected).max()))
            saturated += int(np.any(np.abs(expected) == tau_max))
    print(f"largest |C - Python| torque at random states: {worst:.3g} N m")
    assert worst <= TOL
    assert saturated > 100  # the far states saturate: the clip is compared too


def test_c_torques_equal_the_python_law_near_pi(c_tracker, tvlqr, plan):
    """The yaw's error wrapped at +-pi (and by whole turns), the spin error taken the
    short way round near a half turn, a quaternion of another norm or sign."""
    rng = np.random.default_rng(7)
    worst = 0.0
    cases = 0
    for t in rng.uniform(plan.t0, plan.t_end, 12):
        x_plan = plan.state(t)[0]
        for d in (0.0, 1e-12, 1e-9, 1e-6, -1e-9, -1e-6):
            for sign in (1.0, -1.0):
                for turns in (0, 1, -2):
                    x = near(rng, x_plan, 0.2)
                    x[2] = x_plan[2] + sign * (math.pi - d) + 2.0 * math.pi * turns
                    spin = axis_angle_quat([0.0, 0.0, 1.0], sign * (math.pi - d))
                    x[QUAT] = qmul(spin, x_plan[QUAT]) * rng.choice([1.0, -1.0, 1.7])
                    flag, u = c_tracker.step(t, x)
                    assert flag == 0
                    expected = tvlqr.law(t, x, saturate=plan.tau_max)
                    worst = max(worst, float(np.abs(u - expected).max()))
                    cases += 1
    print(f"largest |C - Python| torque near +-pi: {worst:.3g} N m ({cases} states)")
    assert worst <= TOL


def test_flags_reference_and_accessors(c_tracker, tvlqr, plan):
    rng = np.random.default_rng(1)
    x = near(rng, tvlqr.x_plan[0])
    for t in (plan.t0 - 1e-8, plan.t0 - 1.0):  # before the start: the first sample's law
        flag, u = c_tracker.step(t, x)
        assert flag == ex.tracker.FLAG_BEFORE_START
        assert np.abs(u - tvlqr.law(t, x, saturate=plan.tau_max)).max() <= TOL
        assert c_tracker.reference(t)[0] == ex.tracker.FLAG_BEFORE_START
    for t, bad in ((math.nan, x), (0.3, np.r_[x[:7], math.inf, x[8:]]), (0.3, np.r_[x[:-1],
                   math.nan]), (0.3, np.r_[x[:5], np.zeros(4), x[9:]])):  # fmt: skip
        flag, u = c_tracker.step(t, bad)
        assert flag == ex.tracker.FLAG_NONFINITE and np.all(u == 0.0)
    assert c_tracker.reference(math.nan)[0] == ex.tracker.FLAG_NONFINITE
    for t in np.r_[tvlqr.times, tvlqr.times - 0.5e-9, tvlqr.times + 0.004, plan.t_end + 3.0]:
        flag, xp = c_tracker.reference(t)
        assert flag == 0
        np.testing.assert_array_equal(xp, tvlqr.x_plan[tvlqr.index(t)])
    assert c_tracker.value("t0") == plan.t0 and c_tracker.value("t_end") == plan.t_end
    assert c_tracker.value("tau_max") == plan.tau_max
    assert c_tracker.value("period") == tvlqr.dt


# --------------------------------------------------------------------------- closed loop
class HeldLaw:
    """A tracker's torques at each sample, held over the step (as on the robot)."""

    plan_feedforward = False

    def __init__(self, name, law):
        self.name, self.law = name, law

    def reset(self) -> None:
        pass

    def __call__(self, t, x_measured):
        return self.law(t, x_measured)


@pytest.mark.slow
def test_closed_loop_with_the_c_tracker_matches_the_python_tracker(c_tracker, tvlqr, plan):
    """The bench scenario (plant errors, friction, noise, one sample of delay) on the
    plan: the C tracker in the loop gives the Python tracker's torques on the same
    measurements, and the loop the Python tracker runs on its own draws the same run."""
    scenario = load_scenario(BENCH)
    tau_max = plan.tau_max
    same_input: list[float] = []

    def c_law(t, x):
        flag, u = c_tracker.step(t, x)
        assert flag == 0
        same_input.append(float(np.abs(u - tvlqr.law(t, x, saturate=tau_max)).max()))
        return u

    def py_law(t, x):
        return tvlqr.law(t, x, saturate=tau_max)

    for run in (0, 1):
        rec_c = run_closed_loop(plan, HeldLaw("tvlqr_c", c_law), scenario, run)
        rec_py = run_closed_loop(plan, HeldLaw("tvlqr_py", py_law), scenario, run)
        assert not rec_c.diverged and not rec_py.diverged
        assert len(rec_c.t) == len(rec_py.t) == len(tvlqr.times)
        loops = float(np.abs(rec_c.tau_commanded - rec_py.tau_commanded).max())
        print(f"run {run}: largest |C - Python| torque, same measurements "
              f"{max(same_input):.3g} N m, separate loops {loops:.3g} N m")  # fmt: skip
        assert max(same_input) <= TOL and loops <= TOL
        np.testing.assert_allclose(rec_c.X, rec_py.X, rtol=0, atol=1e-9)
        # The feedback acts: the torques are not the plan's.
        feedback = rec_c.tau_commanded[:-1] - plan.torque(rec_c.t[:-1])
        assert np.abs(feedback).max() > 1e-2


# --------------------------------------------------------------------------- the CLI
def test_bad_tracker_arguments_exit_2(result_dir, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    broken = tmp_path / "broken"
    shutil.copytree(result_dir, broken)
    (broken / "solution.npz").write_bytes(b"not an npz file")
    robot = tmp_path / "robot.yaml"
    robot.write_text((PROBLEMS / "robot_compact.yaml").read_text())
    cases = [
        (["--tracker", str(tmp_path / "missing")], "missing"),
        (["--tracker", str(empty)], "solution.npz"),
        (["--tracker", str(broken)], "broken"),
        (["--tracker", str(result_dir), "--robot", str(robot)], "robot.yaml"),
        (["--scenario", str(BENCH)], "--scenario"),
        (["--tracker", str(result_dir), "--scenario", str(tmp_path / "none.yaml")], "none.yaml"),
    ]
    for extra, named in cases:
        out = tmp_path / "out"
        assert main(["export-c", *extra, "--no-compile", "--out", str(out)]) == 2, extra
        err = capsys.readouterr().err
        assert named in err and "Traceback" not in err, err
        assert not out.exists()
    code = main(["export-c", "--tracker", str(result_dir), "--out", str(result_dir)])
    assert code == 2 and "would replace" in capsys.readouterr().err
    assert (result_dir / "solution.npz").is_file()


@pytest.mark.slow
@needs_cc
def test_export_with_tracker_builds_with_make_and_tracks(result_dir, tvlqr, plan, tmp_path):
    """``export-c --tracker RESULT --scenario bench``: the sources, built by their
    Makefile with the strict flags; the library's step is the Python law (the CLI
    linearised in CasADi's virtual machine: gains within about 1e-12 relative), every
    symbol is prefixed, and the example tracks the plan on the exported model."""
    out = tmp_path / "export"
    args = ["export-c", "--tracker", str(result_dir), "--scenario", str(BENCH), "--no-compile"]
    assert main([*args, "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {ex.TRACKER_HEADER, ex.TRACKER_SOURCE, ex.TRACKER_EXAMPLE} <= names
    readme, header = (out / "README.md").read_text(), (out / ex.HEADER_NAME).read_text()
    assert "sphere_tracker_step" in readme and ex.TRACKER_HEADER in header
    assert f"--tracker {result_dir} --scenario {BENCH}" in header
    assert ex.TRACKER_SOURCE in (out / "Makefile").read_text()
    assert ex.TRACKER_SOURCE in (out / "CMakeLists.txt").read_text()
    _make(out)
    lib = CTracker(out / "libsphere.so")
    rng = np.random.default_rng(3)
    worst = 0.0
    for t in rng.uniform(plan.t0, plan.t_end + 0.2, 200):
        x = near(rng, plan.state(t)[0])
        worst = max(worst, float(np.abs(lib.step(t, x)[1] - tvlqr.law(t, x,
                    saturate=plan.tau_max)).max()))  # fmt: skip
    print(f"largest |C - Python| torque of the built export: {worst:.3g} N m")
    assert worst <= TOL
    if shutil.which("nm"):
        syms = subprocess.run(["nm", "-g", "--defined-only", str(out / "libsphere.so")],
                              capture_output=True, text=True, check=True).stdout  # fmt: skip
        defined = set(re.findall(r"^\S*\s*[A-Z]\s+(\S+)$", syms, re.M))
        assert "sphere_tracker_step" in defined
        assert all(s.startswith(ex.PUBLIC_PREFIX) for s in defined), defined
    run = subprocess.run([str(out / "example_tracker")], capture_output=True, text=True,
                         timeout=60)  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    err = float(re.search(r"max position error = (\S+) m", run.stdout).group(1))
    steps = int(re.search(r"steps = (\d+)", run.stdout).group(1))
    assert steps == len(tvlqr.times) - 1 and err < 1e-3, run.stdout
    # The example against the header of an export whose functions take p_robot last.
    params = tmp_path / "params"
    assert main(["export-c", "--tracker", str(result_dir), "--with-params", "--no-compile",
                 "--out", str(params)]) == 0  # fmt: skip
    assert "sphere_p_robot_default()" in (params / ex.TRACKER_EXAMPLE).read_text()
    for d in (out, params):
        cmd = [*CC, *ex.STRICT_CFLAGS, *EXTRA_WARNINGS, "-c", str(d / ex.TRACKER_EXAMPLE),
               "-o", str(tmp_path / f"{d.name}_example.o")]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    if shutil.which("cmake"):
        build = tmp_path / "build"
        for cmd in (["cmake", "-S", str(out), "-B", str(build), f"-DCMAKE_C_COMPILER={CC[0]}"],
                    ["cmake", "--build", str(build), "-j", "2"]):  # fmt: skip
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, proc.stdout + proc.stderr
        assert (build / "example_tracker").exists()
