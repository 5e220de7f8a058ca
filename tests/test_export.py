"""The standalone C export, checked against the CasADi Functions it came from.

Every exported function is evaluated from the built shared library (through
the one-call ``_eval`` wrappers with ctypes, and through CasADi's calling
convention with ``casadi.external``) at seeded random states and compared with
the CasADi Function, to 1e-12 in max-norm relative to the output's max-norm:
the generated C does the same floating-point operations as CasADi's virtual
machine, so only reassociation by the compiler could separate them.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from support.gcc_only import gcc_only_path

from sphere_ocp import export_c as ex
from sphere_ocp import state as st
from sphere_ocp.codegen.compiler import find_compiler
from sphere_ocp.errors import CompileError
from sphere_ocp.model import PARAM_NAMES, RobotParams, SphereRobot

#: Every test here solves plans, runs sweeps, builds exports or installs the project.
pytestmark = pytest.mark.slow

RTOL = 1e-12
N_STATES = 5

CC = ex.find_c_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")


# --------------------------------------------------------------------------- helpers
def _other_robot() -> RobotParams:
    """A robot unlike the paper's in every parameter (valid, asymmetric inertia)."""
    return RobotParams(
        r=0.05,
        l=0.3,
        L1=0.15,
        m1=12.0,
        m2=3.5,
        m3=0.6,
        J_B1=((0.6, 0.02, -0.01), (0.02, 0.7, 0.03), (-0.01, 0.03, 0.5)),
        J_B2=0.2,
        J_B3=(0.0012, 0.0025),
        alpha_deg=40.0,
        psi0_deg=10.0,
        g=9.7,
    )


def _unit_quat(rng: np.random.Generator) -> np.ndarray:
    qt = rng.normal(size=4)
    return qt / np.linalg.norm(qt)


def _random_input(name: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """A random value of the input ``name``, away from the coordinate singularities."""
    if name in ("q", "p"):
        return rng.uniform(-0.6, 0.6, n)
    if name == "q_full":
        return np.concatenate(
            [rng.uniform(-2, 2, 2), rng.uniform(-0.6, 0.6, 5), rng.uniform(-3, 3, 4)]
        )
    if name in ("dq", "v"):
        return np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-5, 5, 3)])
    if name in ("ddq", "dv"):
        return np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-10, 10, 3)])
    if name == "ddq_u":
        return rng.uniform(-0.3, 0.3, n)
    if name == "tau":
        return rng.uniform(-1, 1, n)
    if name == "quat":
        return _unit_quat(rng)
    if name == "h":
        return np.array([rng.uniform(0.005, 0.05)])
    if name == "X":
        return np.concatenate(
            [
                rng.uniform(-1, 1, 2),
                rng.uniform(-0.5, 0.5, 3),
                _unit_quat(rng),
                rng.uniform(-3, 3, 3),
                rng.uniform(-0.5, 0.5, 3),
                rng.uniform(-5, 5, 3),
            ]
        )
    raise KeyError(name)


def _flat(x) -> np.ndarray:
    """A CasADi result (DM) as a flat numpy array, column-major like the C storage."""
    if isinstance(x, ca.DM):
        x = ca.densify(x).full()
    return np.asarray(x, dtype=float).ravel(order="F")


def _rel_err(got: np.ndarray, ref: np.ndarray) -> float:
    got, ref = np.ravel(got), np.ravel(ref)
    scale = float(np.max(np.abs(ref)))
    diff = float(np.max(np.abs(got - ref)))
    return diff / scale if scale > 0 else diff


def _reference_functions(robot: SphereRobot, with_params: bool) -> dict[str, ca.Function]:
    """The model's own Functions by base name, plus the RK4 reference step."""
    if with_params:
        fp = robot.functions_p()
        funcs = {n: fp[n + "_p"] for n in ex.MODEL_FUNCTIONS}
    else:
        funcs = dict(robot.functions())
    return funcs


def _python_rk4(funcs: dict[str, ca.Function], X, tau, h, *extra) -> np.ndarray:
    """One classical RK4 step done in Python, evaluating the CasADi Functions numerically."""
    fd, rt = funcs["forward_dynamics_sf"], funcs["rates_sf"]

    def rhs(x):
        p, quat, v = x[st.PLATFORM], x[st.QUAT], x[st.SPEEDS]
        dv = _flat(fd(p, v, tau, *extra))
        dp, dquat = (_flat(o) for o in rt(p, v, quat, *extra))
        return np.concatenate([v[st.V_XY], dp, dquat, v[st.V_WHEELS], dv])

    X = np.asarray(X, float)
    k1 = rhs(X)
    k2 = rhs(X + h / 2 * k1)
    k3 = rhs(X + h / 2 * k2)
    k4 = rhs(X + h * k3)
    xn = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    xn[st.QUAT] /= np.linalg.norm(xn[st.QUAT])
    return xn


def _eval_c(lib: ctypes.CDLL, ef: ex.ExportedFunction, args: list[np.ndarray]) -> list[np.ndarray]:
    """Call ``<name>_eval`` of the shared library with numpy arrays."""
    f = ef.function
    outs = [np.full(f.nnz_out(i), np.nan) for i in range(f.n_out())]
    fn = getattr(lib, ef.c_name + "_eval")
    ptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    fn.argtypes = [ptr] * (f.n_in() + f.n_out())
    fn.restype = ctypes.c_int
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in args]
    assert fn(*arrays, *outs) == 0
    return outs


def _make(out_dir: Path, *extra: str) -> None:
    assert CC is not None
    cmd = ["make", "-s", f"CC={' '.join(CC)}", *extra]
    proc = subprocess.run(cmd, cwd=out_dir, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def robot() -> SphereRobot:
    return SphereRobot(RobotParams.paper())


@pytest.fixture(scope="module")
def fixed_export(robot, tmp_path_factory):
    """Numbers built in; built with the Makefile and the strict flags given explicitly."""
    if CC is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("export_fixed")
    res = ex.export_c(out, robot, with_params=False, robot_source="paper")
    if shutil.which("make"):
        _make(out, "CFLAGS=" + " ".join(ex.STRICT_CFLAGS))
    else:
        ex.build_export(out)
    return res


@pytest.fixture(scope="module")
def param_export(robot, tmp_path_factory):
    """p_robot as last input; built directly with cc and the strict flags."""
    if CC is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("export_params")
    res = ex.export_c(out, robot, with_params=True, robot_source="robots/test robot.yaml")
    build = ex.build_export(out, cflags=ex.STRICT_CFLAGS)
    assert build.cflags == ex.STRICT_CFLAGS
    return res


@pytest.fixture(params=[False, True], ids=["fixed", "params"])
def export(request, fixed_export, param_export):
    return param_export if request.param else fixed_export


# --------------------------------------------------------------------------- the build
@needs_cc
def test_export_files_and_strict_build(fixed_export, param_export):
    for res in (fixed_export, param_export):
        names = sorted(p.name for p in res.files)
        assert names == sorted(
            [
                "sphere.h",
                "sphere_casadi.c",
                "sphere_eval.c",
                "example.c",
                "Makefile",
                "CMakeLists.txt",
                "README.md",
            ]
        )
        for product in ("libsphere.a", "libsphere.so", "example"):
            assert (res.out_dir / product).stat().st_size > 0
        text = (res.out_dir / "sphere_casadi.c").read_text()
        assert "#pragma" not in text and "diagnostic" not in text
        assert "casadi/" not in text  # no CasADi headers
    # The Makefile's own default flags are the strict ones.
    makefile = (fixed_export.out_dir / "Makefile").read_text()
    assert f"CFLAGS ?= {' '.join(ex.STRICT_CFLAGS)}" in makefile


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang not installed")
def test_clang_strict_build(fixed_export, tmp_path):
    for src in (*ex.SOURCES, ex.EXAMPLE_SOURCE):
        cmd = [
            "clang",
            *ex.STRICT_CFLAGS,
            "-c",
            str(fixed_export.out_dir / src),
            "-o",
            str(tmp_path / (Path(src).stem + ".o")),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr


EXTRA_WARNINGS = (
    "-Wpedantic",
    "-Wmissing-prototypes",
    "-Wstrict-prototypes",
    "-Wshadow",
    "-Wdeclaration-after-statement",
)


@needs_cc
def test_extra_warnings_clean(param_export, tmp_path):
    """Beyond the promised flags: prototypes for every symbol, declarations first."""
    for src in (*ex.SOURCES, ex.EXAMPLE_SOURCE):
        cmd = [
            *CC,
            *ex.STRICT_CFLAGS,
            *EXTRA_WARNINGS,
            "-c",
            str(param_export.out_dir / src),
            "-o",
            str(tmp_path / (Path(src).stem + ".o")),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr


@needs_cc
def test_raw_casadi_output_fails_strict_flags_and_cleaned_passes(tmp_path):
    """The cleaning is needed (CasADi's raw C fails -Werror) and sufficient."""
    x = ca.SX.sym("x", 3)
    f = ca.Function("sphere_toy", [x], [ca.sin(x[0]) ** 2 + x[1] ** 2], ["x"], ["y"])
    cg = ca.CodeGenerator("toy.c", {"prefix": "sphere", "verbose": False})
    cg.add(f)
    raw = cg.dump()
    for label, code, ok in (("raw", raw, False), ("clean", ex.clean_generated_c(raw), True)):
        src = tmp_path / f"{label}.c"
        src.write_text(code)
        proc = subprocess.run(
            [*CC, *ex.STRICT_CFLAGS, "-c", str(src), "-o", str(tmp_path / f"{label}.o")],
            capture_output=True,
            text=True,
        )
        assert (proc.returncode == 0) == ok, proc.stderr


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not installed")
@needs_cc
def test_cmake_build(fixed_export, tmp_path):
    build = tmp_path / "build"
    for cmd in (
        ["cmake", "-S", str(fixed_export.out_dir), "-B", str(build), f"-DCMAKE_C_COMPILER={CC[0]}"],
        ["cmake", "--build", str(build), "-j", "2"],
    ):
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (build / "libsphere.a").exists() and (build / "libsphere.so").exists()
    run = subprocess.run([str(build / "example")], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0 and "ddq =" in run.stdout


# --------------------------------------------------------------------------- symbols
@pytest.mark.skipif(shutil.which("nm") is None, reason="nm not installed")
def test_every_exported_symbol_has_the_prefix(export):
    for lib in ("libsphere.so", "libsphere.a"):
        out = subprocess.run(
            ["nm", "-g", "--defined-only", str(export.out_dir / lib)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        syms = {m.group(2) for m in re.finditer(r"^\S*\s*([A-Z])\s+(\S+)$", out, re.M)}
        assert syms, out
        bad = sorted(s for s in syms if not s.startswith(ex.PUBLIC_PREFIX))
        assert not bad, f"{lib}: symbols without the prefix: {bad}"
        for c_name in export.functions:
            for suffix in (
                "",
                "_work",
                "_checkout",
                "_release",
                "_incref",
                "_decref",
                "_sparsity_in",
                "_sparsity_out",
                "_n_in",
                "_n_out",
                "_name_in",
                "_name_out",
                "_eval",
            ):
                assert c_name + suffix in syms, (lib, c_name + suffix)
    assert set(export.functions) == {
        ex.PUBLIC_PREFIX + n for n in (*ex.MODEL_FUNCTIONS, "rk4_step")
    }


# --------------------------------------------------------------------------- numbers
@needs_cc
def test_example_prints_the_forward_dynamics(export, robot):
    run = subprocess.run(
        [str(export.out_dir / "example")], capture_output=True, text=True, timeout=30
    )
    assert run.returncode == 0, run.stderr
    vals = {}
    for line in run.stdout.splitlines():
        m = re.fullmatch(r"(\w+) =((?: \S+)+)", line.strip())
        if m:
            vals[m.group(1)] = np.array([float(t) for t in m.group(2).split()])
    for name, ref in ex.EXAMPLE_STATE.items():
        np.testing.assert_array_equal(vals[name], ref)
    ref = _flat(robot.forward_dynamics(*(np.array(v) for v in ex.EXAMPLE_STATE.values())))
    assert vals["ddq"].shape == (6,)
    assert _rel_err(vals["ddq"], ref) <= RTOL
    assert "max |eval - raw| = 0" in run.stdout


@needs_cc
def test_every_function_matches_casadi(export, robot):
    """ctypes on the _eval wrappers and casadi.external on the raw convention."""
    lib = ctypes.CDLL(str(export.out_dir / "libsphere.so"))
    refs = _reference_functions(robot, export.with_params)
    rng = np.random.default_rng(20240611)
    worst = {}
    for c_name, ef in export.functions.items():
        base = c_name[len(ex.PUBLIC_PREFIX) :]
        f = ef.function
        external = ca.external(c_name, str(export.out_dir / "libsphere.so"))
        assert external.name_in() == f.name_in() and external.name_out() == f.name_out()
        for _ in range(N_STATES):
            names = list(f.name_in())
            if export.with_params:
                names = names[:-1]
            args = [_random_input(n, f.nnz_in(i), rng) for i, n in enumerate(names)]
            if export.with_params:
                args.append(robot.p_robot)
            if base == "rk4_step":
                ref_out = [_python_rk4(refs, args[0], args[1], float(args[2][0]), *args[3:])]
            else:
                res = refs[base].call(args)
                ref_out = [_flat(r) for r in res]
            c_out = _eval_c(lib, ef, args)
            ext_out = external.call(args)
            for k, ref in enumerate(ref_out):
                assert np.all(np.isfinite(ref))
                err = max(
                    _rel_err(c_out[k], ref),
                    _rel_err(_flat(ext_out[k]), ref),
                )
                worst[c_name] = max(worst.get(c_name, 0.0), err)
                assert err <= RTOL, (c_name, f.name_out(k), err)
    assert len(worst) == 12


@needs_cc
def test_params_variant_uses_the_given_robot(param_export):
    """p_robot really is read, in the spec's order: another robot's vector gives its numbers."""
    other = SphereRobot(_other_robot())
    lib = ctypes.CDLL(str(param_export.out_dir / "libsphere.so"))
    rng = np.random.default_rng(7)
    fixed = other.functions()
    for base in ("forward_dynamics", "dynamics_terms", "energy_sf", "rates_sf"):
        ef = param_export.functions[ex.PUBLIC_PREFIX + base]
        f = fixed[base]
        args = [_random_input(n, f.nnz_in(i), rng) for i, n in enumerate(f.name_in())]
        c_out = _eval_c(lib, ef, [*args, other.p_robot])
        for k, r in enumerate(f.call(args)):
            assert _rel_err(c_out[k], _flat(r)) <= RTOL
    lib.sphere_p_robot_default.restype = ctypes.POINTER(ctypes.c_double)
    default = lib.sphere_p_robot_default()
    np.testing.assert_array_equal([default[i] for i in range(18)], param_export.p_robot)


@needs_cc
def test_eval_reports_non_finite_outputs(fixed_export):
    lib = ctypes.CDLL(str(fixed_export.out_dir / "libsphere.so"))
    ptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    fn = lib.sphere_forward_dynamics_eval
    fn.argtypes = [ptr] * 4
    fn.restype = ctypes.c_int
    q, dq, tau = (np.array(v) for v in ex.EXAMPLE_STATE.values())
    ddq = np.zeros(6)
    assert fn(q, dq, tau, ddq) == 0
    assert re.search(r"#define SPHERE_NONFINITE 1\b", fixed_export.header.read_text())
    assert fn(q, dq, np.array([np.nan, 0.0, 0.0]), ddq) == 1
    assert np.isnan(ddq).any()


@needs_cc
def test_rk4_step_against_python(fixed_export, robot):
    lib = ctypes.CDLL(str(fixed_export.out_dir / "libsphere.so"))
    ef = fixed_export.functions["sphere_rk4_step"]
    funcs = robot.functions()
    rng = np.random.default_rng(3)
    for _ in range(5):
        X = _random_input("X", 18, rng)
        tau = rng.uniform(-1, 1, 3)
        h = 0.02
        (xn,) = _eval_c(lib, ef, [X, tau, np.array([h])])
        ref = _python_rk4(funcs, X, tau, h)
        assert _rel_err(xn, ref) <= RTOL
        assert abs(np.linalg.norm(xn[st.QUAT]) - 1.0) <= 1e-15 * 4
        assert np.max(np.abs(xn - X)) > 1e-3  # the step moves the state
    # Fourth order: halving h divides the one-step error (against 8 tiny steps) by ~32.
    X = _random_input("X", 18, rng)
    tau = rng.uniform(-1, 1, 3)

    def c_step(x, hh):
        return _eval_c(lib, ef, [x, tau, np.array([hh])])[0]

    def fine(x, hh, n=64):
        for _ in range(n):
            x = c_step(x, hh / n)
        return x

    e1 = np.max(np.abs(c_step(X, 0.2) - fine(X, 0.2)))
    e2 = np.max(np.abs(c_step(X, 0.1) - fine(X, 0.1)))
    assert 16 < e1 / e2 < 64, (e1, e2)


@needs_cc
def test_readme_program_builds_and_runs(export, robot, tmp_path):
    readme = (export.out_dir / "README.md").read_text()
    program = re.search(r"```c\n(.*?)```", readme, re.S).group(1)
    (tmp_path / "main.c").write_text(program)
    exe = tmp_path / "main"
    cmd = [
        *CC,
        *ex.STRICT_CFLAGS,
        f"-I{export.out_dir}",
        str(tmp_path / "main.c"),
        str(export.out_dir / "libsphere.a"),
        "-lm",
        "-o",
        str(exe),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stderr
    m = re.match(r"x'' = (\S+) m/s\^2, q7'' = (\S+) rad/s\^2", run.stdout)
    ddq = _flat(robot.forward_dynamics(np.zeros(5), np.zeros(6), [0.1, 0.0, 0.0]))
    assert m and abs(float(m.group(2)) - ddq[3]) <= 1e-5 * abs(ddq[3])  # printed with %g


# --------------------------------------------------------------------------- docs
def test_header_documents_every_function(export):
    header = export.header.read_text()
    for c_name, ef in export.functions.items():
        f = ef.function
        sz = f"sz_arg = {f.sz_arg()}, sz_res = {f.sz_res()}, sz_iw = {f.sz_iw()}, sz_w = {f.sz_w()}"
        block = header.split(f" * {c_name}: (", 1)[1].split("*/", 1)[0]
        assert sz in block, c_name
        for i in range(f.n_in()):
            assert f"arg[{i}] {f.name_in(i)}[{f.nnz_in(i)}]" in block
        for i in range(f.n_out()):
            assert f"res[{i}] {f.name_out(i)}[{f.nnz_out(i)}]" in block
        assert f"#define {c_name.upper()}_SZ_W {f.sz_w()}" in header
        assert re.search(rf"int {c_name}_eval\(", header)
    assert "thread-safe" in header
    assert export.robot_source in header
    for k, name in enumerate(PARAM_NAMES):
        assert re.search(rf"\[{k:2d}\] {name}\s+= {re.escape(repr(export.p_robot[k]))} ", header)
    assert (f"#define SPHERE_WITH_PARAMS {int(export.with_params)}") in header
    if export.with_params:
        assert all(ef.function.name_in()[-1] == "p_robot" for ef in export.functions.values())


def test_param_doc_matches_the_model_order():
    assert tuple(s for s, _, _ in ex.P_ROBOT_DOC.entries) == PARAM_NAMES


def test_export_refuses_undocumented_signatures(tmp_path):
    x = ca.SX.sym("x", 5)
    wrong = ca.Function("forward_dynamics", [x], [x], ["qq"], ["ddq"])
    with pytest.raises(ValueError, match="do not match"):
        ex.export_functions(
            tmp_path,
            {"forward_dynamics": wrong},
            with_params=False,
            robot_source="paper",
            p_robot=np.zeros(18),
        )


def test_rk4_state_doc_follows_the_state_layout():
    """The header's table of X has the owner's length and units, entry by entry."""
    entries = ex.RK4_STATE_DOC.entries
    assert len(entries) == st.N_STATE
    assert tuple(u for _, u, _ in entries) == st.STATE_UNITS
    assert [entries[i][0] for i in range(*st.WHEEL_ANGLES.indices(st.N_STATE))] == [
        f"q{j}" for j in st.WHEELS
    ]
    assert entries[st.W2Z][0] == "w2z"


# --------------------------------------------------------------------------- compiler policy
def _tiny_export(out: Path):
    """An export of one small stand-in for forward_dynamics (fast to compile)."""
    q, dq, tau = ca.SX.sym("q", 5), ca.SX.sym("dq", 6), ca.SX.sym("tau", 3)
    ddq = dq * ca.sin(q[0]) + ca.vertcat(tau, q[:3])
    fd = ca.Function("forward_dynamics", [q, dq, tau], [ddq], ["q", "dq", "tau"], ["ddq"])
    return ex.export_functions(
        out,
        {"forward_dynamics": fd},
        with_params=False,
        robot_source="paper",
        p_robot=np.zeros(18),
    )


def test_export_build_finds_gcc_without_cc(tmp_path, monkeypatch):
    """On a PATH with gcc and no cc, the export builds with gcc, as the planner compiles."""
    gcc = gcc_only_path(tmp_path / "gcc_only", monkeypatch)
    assert ex.find_c_compiler is find_compiler  # one policy
    res = _tiny_export(tmp_path / "export")
    build = ex.build_export(res.out_dir)
    assert build.compiler == str(gcc)
    assert build.shared_lib.exists() and build.static_lib.exists()
    proc = subprocess.run([str(build.example)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_export_build_refuses_a_missing_cc(tmp_path, monkeypatch):
    """A $CC that is not found stops the build (no silent switch to another compiler)."""
    res = _tiny_export(tmp_path / "export")
    monkeypatch.setenv("CC", str(tmp_path / "no" / "such-cc"))
    with pytest.raises(CompileError, match="no C compiler found.*such-cc"):
        ex.build_export(res.out_dir)
