"""Tests of sphere_ocp.codegen: generated C against CasADi's virtual machine.

Every library is compiled into a cache under pytest's ``tmp_path``.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
from support.gcc_only import gcc_only_path

from sphere_ocp.codegen import (
    DEFAULT_OPT_LEVEL,
    cclean,
    compile_count,
    compile_function,
    compile_library,
    compiler_available,
    derivative_names,
)
from sphere_ocp.codegen import build as cg_build
from sphere_ocp.codegen.compiler import (
    CANDIDATES,
    _forget_identities,
    compiler_identity,
    find_compiler,
)
from sphere_ocp.errors import CompileError

REPO = Path(__file__).resolve().parents[1]
LOGGER = "sphere_ocp.codegen"

needs_cc = pytest.mark.skipif(
    not compiler_available(), reason="no C compiler ($CC, cc, gcc, clang)"
)


@pytest.fixture(autouse=True)
def fresh_state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """Point the cache into tmp_path and forget memo, counter and the warned flag."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("SPHERE_OCP_CACHE", str(cache))
    cg_build._reset_process_state()
    yield cache
    cg_build._reset_process_state()


def sparse_function() -> ca.Function:
    """A nonlinear SX Function with three named inputs, three outputs and sparsity."""
    a = ca.SX.sym("a", 3)
    lower = ca.SX.sym("L", ca.Sparsity.lower(3))
    c = ca.SX.sym("c")
    y = ca.mtimes(lower, a) * ca.sin(c) + ca.exp(0.1 * a) * a[0]
    # a diagonal output: structurally sparse
    d = ca.diag(ca.vertcat(ca.cos(a[1] * c), ca.SX(0), ca.atan2(a[2], 1 + c**2)))
    d = ca.sparsify(d)
    s = ca.sumsqr(lower) / (1 + a[1] ** 2) + ca.log(1 + c**2)
    return ca.Function("sparse_f", [a, lower, c], [y, d, s], ["a", "L", "c"], ["y", "D", "s"])


def random_inputs(f: ca.Function, rng: np.random.Generator) -> list[ca.DM]:
    """Random values with each input's sparsity."""
    out = []
    for i in range(f.n_in()):
        sp = f.sparsity_in(i)
        out.append(ca.DM(sp, rng.uniform(-2.0, 2.0, sp.nnz())))
    return out


def assert_close(got: ca.DM, want: ca.DM, rtol: float = 1e-12) -> None:
    """Same sparsity and values equal to ``rtol`` relative to the largest entry."""
    assert got.sparsity() == want.sparsity()
    g, w = np.asarray(got.nonzeros()), np.asarray(want.nonzeros())
    scale = max(1.0, float(np.max(np.abs(w)))) if w.size else 1.0
    np.testing.assert_allclose(g, w, rtol=0, atol=rtol * scale)


@needs_cc
def test_compiled_matches_vm_and_keeps_signature() -> None:
    f = sparse_function()
    fc = compile_function(f)
    assert fc.class_name() == "External"
    assert fc.name() == f.name()
    assert fc.name_in() == f.name_in()
    assert fc.name_out() == f.name_out()
    for i in range(f.n_in()):
        assert fc.sparsity_in(i) == f.sparsity_in(i)
    for i in range(f.n_out()):
        assert fc.sparsity_out(i) == f.sparsity_out(i)
    rng = np.random.default_rng(1)
    for _ in range(5):
        args = random_inputs(f, rng)
        for got, want in zip(fc.call(args), f.call(args), strict=True):
            assert_close(got, want)
    # Same Function again in this process: no second compile.
    assert compile_count() == 1
    assert compile_function(f).class_name() == "External"
    assert compile_count() == 1


@needs_cc
def test_library_with_two_functions_is_one_compile() -> None:
    f = sparse_function()
    x = ca.SX.sym("x", 2)
    g = ca.Function("g", [x], [ca.tanh(x) * x[1]], ["x"], ["z"])
    lib = compile_library([f, g], name="twofuncs", derivatives=1)
    assert compile_count() == 1
    assert set(lib) == {"sparse_f", "g"}
    assert all(fun.class_name() == "External" for fun in lib.values())
    assert_close(lib["g"](ca.DM([0.3, -1.2])), g(ca.DM([0.3, -1.2])))
    assert_close(lib["g"].jacobian()(ca.DM([0.3, -1.2]), 0), g.jacobian()(ca.DM([0.3, -1.2]), 0))


@needs_cc
def test_jacobian_of_compiled_matches_original() -> None:
    f = sparse_function()
    fc = compile_function(f, derivatives=1)
    jc, jf = fc.jacobian(), f.jacobian()
    # The Jacobian must come from the library, not from a VM or finite differences.
    assert jc.class_name() == "External"
    assert jc.name() == "jac_sparse_f"
    rng = np.random.default_rng(2)
    args = random_inputs(f, rng)
    nominal = [ca.DM(f.sparsity_out(i)) for i in range(f.n_out())]
    for got, want in zip(jc.call(args + nominal), jf.call(args + nominal), strict=True):
        assert_close(got, want)
    # Inside an MX graph: reverse mode through the compiled call (adj1_*) too.
    a = ca.MX.sym("a", 3)
    expr_c = fc(a, args[1], args[2])
    expr_f = f(a, args[1], args[2])
    grad_c = ca.Function("gc", [a], [ca.gradient(expr_c[2], a), ca.jacobian(expr_c[0], a)])
    grad_f = ca.Function("gf", [a], [ca.gradient(expr_f[2], a), ca.jacobian(expr_f[0], a)])
    for got, want in zip(grad_c(args[0]), grad_f(args[0]), strict=True):
        assert_close(got, want)
    # Without generated derivatives an External refuses to differentiate (enable_fd off).
    f0 = compile_function(f, derivatives=0)
    with pytest.raises(RuntimeError, match="Derivatives cannot be calculated"):
        f0.jacobian()


def pendulum_defect() -> ca.Function:
    """Trapezoidal collocation defect and running cost of a torque-driven pendulum."""
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u")
    xn = ca.SX.sym("xn", 2)
    un = ca.SX.sym("un")
    h = 0.1

    def rhs(s: ca.SX, v: ca.SX) -> ca.SX:
        return ca.vertcat(s[1], -9.81 * ca.sin(s[0]) - 0.1 * s[1] + v)

    defect = xn - x - h / 2 * (rhs(x, u) + rhs(xn, un))
    cost = h / 2 * (u**2 + un**2 + ca.cos(x[0]) * x[1] ** 2)
    return ca.Function("F", [x, u, xn, un], [defect, cost], ["x", "u", "xn", "un"], ["d", "l"])


def solve_swing(fun: ca.Function, n: int = 20) -> tuple[ca.Function, np.ndarray, dict]:
    """Swing the pendulum from rest at 0 to rest at 1 rad with exact-Hessian IPOPT."""
    xs = ca.MX.sym("X", 2, n + 1)
    us = ca.MX.sym("U", 1, n + 1)
    d, ell = fun.map(n)(xs[:, :-1], us[:, :-1], xs[:, 1:], us[:, 1:])
    g = ca.vertcat(ca.vec(d), xs[:, 0], xs[:, -1] - ca.DM([1.0, 0.0]))
    z = ca.vertcat(ca.vec(xs), ca.vec(us))
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-12,
        "ipopt.hessian_approximation": "exact",
    }
    solver = ca.nlpsol("s", "ipopt", {"x": z, "f": ca.sum2(ell), "g": g}, opts)
    # vec() is column-major: (angle, rate) per node, then the controls.
    guess_x = np.column_stack([np.linspace(0.0, 1.0, n + 1), np.zeros(n + 1)]).ravel()
    z0 = np.concatenate([guess_x, np.zeros(n + 1)])
    sol = solver(x0=z0, lbg=0, ubg=0, lbx=-5, ubx=5)
    return solver, np.asarray(sol["x"]).ravel(), solver.stats()


@needs_cc
def test_ipopt_exact_hessian_with_compiled_map() -> None:
    f = pendulum_defect()
    fc = compile_function(f, derivatives=2)
    assert fc.class_name() == "External"
    s_ref, x_ref, st_ref = solve_swing(f)
    s_c, x_c, st_c = solve_swing(fc)
    assert st_ref["success"] and st_c["success"], (st_ref["return_status"], st_c["return_status"])
    # Same function values up to rounding, so IPOPT follows the same iterates:
    # far tighter than the 1e-8 asked for, which only leaves room for rounding.
    np.testing.assert_allclose(x_c, x_ref, rtol=0, atol=1e-8)
    assert st_c["iter_count"] == st_ref["iter_count"]
    # The Hessian really evaluates the library's second derivative.
    used = {h.name(): h.class_name() for h in s_c.get_function("nlp_hess_l").find_functions()}
    assert used.get("jac_adj1_F") == "External", used
    assert not any(cls == "SXFunction" for cls in used.values()), used


@needs_cc
def test_first_derivatives_are_not_enough_for_exact_hessian() -> None:
    """Documents why level 2 exists: level 1 makes the exact Hessian fail."""
    fc = compile_function(pendulum_defect(), derivatives=1)
    with pytest.raises(RuntimeError, match="Derivatives cannot be calculated for adj1_F"):
        solve_swing(fc, n=3)


_CHILD = textwrap.dedent(
    """
    import json
    import casadi as ca
    from sphere_ocp.codegen import compile_count, compile_function

    x = ca.SX.sym("x", 4)
    y = x
    for k in range(40):  # enough work for the compiler that two processes overlap
        y = ca.sin(y * (1 + 0.01 * k)) + ca.vertcat(y[1:], y[0]) * 0.5
    f = ca.Function("child_f", [x], [y, ca.sumsqr(y)], ["x"], ["y", "n"])
    fc = compile_function(f, derivatives=1)
    x0 = ca.DM([0.1, -0.4, 0.7, 1.3])
    print(json.dumps({
        "compiles": compile_count(),
        "cls": fc.class_name(),
        "compiled": [float(v) for v in ca.vertcat(*fc(x0)).nonzeros()],
        "vm": [float(v) for v in ca.vertcat(*f(x0)).nonzeros()],
    }))
    """
)


def child_env(cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["SPHERE_OCP_CACHE"] = str(cache)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return env


def run_child(cache: Path, cwd: Path) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD],
        env=child_env(cache),
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def assert_cache_clean(cache: Path) -> None:
    """Exactly one library and no temporary files are left in the cache."""
    assert len(list(cache.glob("child_f-*.so"))) == 1, sorted(os.listdir(cache))
    assert not [p for p in os.listdir(cache) if p.startswith(".") or p.endswith(".tmp")]


@needs_cc
@pytest.mark.slow
def test_second_process_hits_cache(tmp_path: Path) -> None:
    cache = tmp_path / "shared_cache"
    first = run_child(cache, tmp_path)
    second = run_child(cache, tmp_path)
    assert first["compiles"] == 1
    assert second["compiles"] == 0
    for run in (first, second):
        assert run["cls"] == "External"
        np.testing.assert_allclose(run["compiled"], run["vm"], rtol=1e-12, atol=1e-14)
    assert_cache_clean(cache)


@needs_cc
@pytest.mark.slow
def test_concurrent_processes_on_empty_cache(tmp_path: Path) -> None:
    cache = tmp_path / "race_cache"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _CHILD],
            env=child_env(cache),
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    for run in results:
        assert run["cls"] == "External"
        np.testing.assert_allclose(run["compiled"], run["vm"], rtol=1e-12, atol=1e-14)
    # The lock lets one process compile while the other waits for the result.
    assert sum(run["compiles"] for run in results) >= 1
    assert_cache_clean(cache)


_SLOW_CC = """#!{python}
import os, subprocess, sys, time
# Runs the real compiler, then writes its output in two halves with a pause in
# between, so a library installed in place would be visible half-written.
args = sys.argv[1:]
real = os.environ["REAL_CC"]
if "-o" not in args:
    sys.exit(subprocess.call([real, *args]))
i = args.index("-o")
out = args[i + 1]
args[i + 1] = out + ".real"
rc = subprocess.call([real, *args])
if rc:
    sys.exit(rc)
with open(out + ".real", "rb") as fh:
    data = fh.read()
os.unlink(out + ".real")
with open(out, "wb") as fh:
    fh.write(data[: len(data) // 2])
    fh.flush()
    open(os.environ["SLOW_CC_MARKER"], "w").close()
    time.sleep(3.0)
    fh.write(data[len(data) // 2 :])
"""


@pytest.mark.slow
@needs_cc
def test_reader_never_sees_half_written_library(tmp_path: Path) -> None:
    """A process arriving while another writes the library must not load a partial file."""
    cache = tmp_path / "slow_cache"
    wrapper = tmp_path / "slow-cc"
    wrapper.write_text(_SLOW_CC.format(python=sys.executable))
    wrapper.chmod(0o755)
    marker = tmp_path / "writing"
    env = child_env(cache)
    real = find_compiler()
    assert real is not None
    env["REAL_CC"] = real[0]
    env["CC"] = str(wrapper)
    env["SLOW_CC_MARKER"] = str(marker)

    def start() -> subprocess.Popen:
        return subprocess.Popen(
            [sys.executable, "-c", _CHILD],
            env=env,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    writer = start()
    deadline = time.monotonic() + 60
    while not marker.exists():
        assert writer.poll() is None, writer.communicate()[1]
        assert time.monotonic() < deadline, "the compiler wrapper never started writing"
        time.sleep(0.02)
    reader = start()  # arrives while the first half of the library is on disk
    results = []
    for p in (writer, reader):
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    assert [run["compiles"] for run in results] == [1, 0]
    for run in results:
        np.testing.assert_allclose(run["compiled"], run["vm"], rtol=1e-12, atol=1e-14)
    assert_cache_clean(cache)


def test_compile_false_falls_back_and_warns_once(caplog: pytest.LogCaptureFixture) -> None:
    f = sparse_function()
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        a = compile_function(f, compile=False)
        b = compile_function(f, derivatives=2, compile=False)
    assert a.class_name() == "SXFunction" and b.class_name() == "SXFunction"
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING and r.name == LOGGER]
    assert len(warnings) == 1
    assert "virtual machine" in warnings[0].getMessage()
    assert "compile=False" in warnings[0].getMessage()
    assert compile_count() == 0


def test_missing_compiler_falls_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    missing = tmp_path / "no" / "such-cc"
    monkeypatch.setenv("CC", str(missing))
    assert not compiler_available()
    f = sparse_function()
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        a = compile_function(f, derivatives=1)
        compile_function(f)
    assert a.class_name() == "SXFunction"
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING and r.name == LOGGER]
    assert len(warnings) == 1
    assert "no C compiler found" in warnings[0].getMessage()
    assert str(missing) in warnings[0].getMessage()


def test_failing_compiler_raises_with_its_stderr(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_state: Path
) -> None:
    script = tmp_path / "bad-cc"
    script.write_text("#!/bin/sh\necho 'bad-cc: simulated failure 4711' >&2\nexit 1\n")
    script.chmod(0o755)
    monkeypatch.setenv("CC", str(script))
    assert compiler_available()
    with pytest.raises(CompileError, match="simulated failure 4711") as info:
        compile_function(sparse_function())
    assert "exit status 1" in str(info.value)
    assert compile_count() == 1
    assert not list(fresh_state.glob("*.so")), "a failed compile must not install a library"


def test_argument_validation() -> None:
    f = sparse_function()
    assert derivative_names("F", 2) == ["jac_F", "adj1_F", "jac_adj1_F"]
    assert derivative_names("F", ("fwd1", "jac_jac")) == ["fwd1_F", "jac_jac_F"]
    assert DEFAULT_OPT_LEVEL.startswith("-O")
    with pytest.raises(ValueError, match="derivatives level"):
        compile_function(f, derivatives=3)
    with pytest.raises(ValueError, match="chain"):
        compile_function(f, derivatives=("hess",))
    with pytest.raises(ValueError, match="opt_level"):
        compile_function(f, opt_level="-O9")
    with pytest.raises(ValueError, match="C identifier"):
        compile_library([f], name="not a name")
    x = ca.SX.sym("x")
    clash = [ca.Function("h", [x], [x**2]), ca.Function("jac_h", [x], [x**3])]
    with pytest.raises(ValueError, match="clash"):
        compile_library(clash, name="clashing", derivatives=1)


# --------------------------------------------------------------------------- compiler policy
def test_compiler_policy_order(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """$CC decides when set (found or not); else cc, gcc, clang in this order."""
    assert CANDIDATES == ("cc", "gcc", "clang")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name in ("gcc", "clang", "my-cc"):
        tool = bin_dir / name
        tool.write_text("#!/bin/sh\nexit 0\n")
        tool.chmod(0o755)
    monkeypatch.setenv("PATH", str(bin_dir))
    monkeypatch.delenv("CC", raising=False)
    assert find_compiler() == [str(bin_dir / "gcc")]
    (bin_dir / "gcc").unlink()
    assert find_compiler() == [str(bin_dir / "clang")]
    monkeypatch.setenv("CC", "my-cc -m64")
    assert find_compiler() == [str(bin_dir / "my-cc"), "-m64"]
    assert find_compiler("clang") == [str(bin_dir / "clang")]
    monkeypatch.setenv("CC", "no-such-cc")
    assert find_compiler() is None, "a $CC that is not found must not fall through to clang"
    assert not compiler_available()
    monkeypatch.setenv("CC", "  ")
    assert find_compiler() == [str(bin_dir / "clang")]


def test_planner_compile_finds_gcc_without_cc(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """On a PATH with gcc and no cc, compile_function compiles (no fallback to the VM)."""
    gcc = gcc_only_path(tmp_path / "gcc_only", monkeypatch)
    cmd = find_compiler()
    assert cmd == [str(gcc)]
    assert compiler_available()
    # The cache key names the real compiler behind the symlink.
    assert os.path.realpath(gcc) in compiler_identity(cmd)
    f = sparse_function()
    compiled = compile_function(f, derivatives=0)
    assert compiled.class_name() == "External"
    assert compile_count() == 1
    args = random_inputs(f, np.random.default_rng(3))
    for got, want in zip(compiled.call(args), f.call(args), strict=True):
        assert_close(got, want)


def test_compiler_identity_changes_with_the_compiler(tmp_path: Path) -> None:
    """The same ``cc`` symlink pointing at another compiler gives another identity (cache key)."""
    for version in ("12.2", "13.1"):
        real = tmp_path / f"gcc-{version}"
        real.write_text(f"#!/bin/sh\necho 'fake gcc {version}'\n")
        real.chmod(0o755)
    link = tmp_path / "cc"
    identities = []
    for version in ("12.2", "13.1"):
        link.unlink(missing_ok=True)
        link.symlink_to(tmp_path / f"gcc-{version}")
        _forget_identities()
        identities.append(compiler_identity([str(link)]))
        assert f"fake gcc {version}" in identities[-1]
        assert str(tmp_path / f"gcc-{version}") in identities[-1]
    assert identities[0] != identities[1]


# --------------------------------------------------------------------------- C cleaner
def test_clean_generated_c_parses_definitions() -> None:
    code = """#ifdef __cplusplus
extern "C" {
#endif
#define casadi_sq CASADI_PREFIX(sq)
/* a comment with a brace { and a fake f(int x) { */
casadi_real casadi_sq(casadi_real x) { return x*x;}
casadi_real casadi_unused(casadi_real y) { return y;}
static const char* s = "}{";
CASADI_SYMBOL_EXPORT int sphere_f(const casadi_real** arg, casadi_real** res,
                                  casadi_int* iw, casadi_real* w, int mem) {
  if (res[0]) res[0][0] = casadi_sq(arg[0][0]);
  return 0;
}
CASADI_SYMBOL_EXPORT void sphere_f_release(int mem) {
}
#ifdef __cplusplus
} /* extern "C" */
#endif
"""
    out = cclean.clean_generated_c(code)
    assert "static casadi_real casadi_sq(casadi_real x)" in out
    assert "casadi_unused" not in out.split("*/", 1)[1]
    body_f = out.split("int mem) {", 1)[1].split("return 0;", 1)[0]
    assert "(void)iw;" in body_f and "(void)w;" in body_f and "(void)mem;" in body_f
    assert "(void)arg;" not in body_f and "(void)res;" not in body_f
    assert "(void)mem;" in out.split("sphere_f_release(int mem) {", 1)[1]
    assert 'static const char* s = "}{";' in out
    assert cclean.mutable_statics(out) == []
    stateful = out.replace('static const char* s = "}{";', "static casadi_real state[3];")
    assert cclean.mutable_statics(stateful) == ["static casadi_real state[3]"]
    protos = cclean.exported_definitions(out)
    assert protos == [
        "int sphere_f(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
        "casadi_real* w, int mem);",
        "void sphere_f_release(int mem);",
    ]
