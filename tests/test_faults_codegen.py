"""Faults of the compile cache, the compiler and the C export, injected under ``tmp_path``.

Every fault here still bites for root (CI runs as root, who ignores permission
bits): damaged bytes in the cache, a regular file where the cache directory
should be, a cache under a regular file, ``os.replace`` monkeypatched to fail
in the cache only, a compiler that fails (``/bin/false`` or a script).

A damaged library is loaded in a child process, so that a crash in ``dlopen``
shows as its exit status (135 bus error, 139 segmentation fault) instead of
killing pytest.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import logging
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from sphere_ocp import export_c as ex
from sphere_ocp.codegen import build as cg_build
from sphere_ocp.codegen import compile_count, compile_function, compiler_available
from sphere_ocp.codegen import compile_run as cg_compile_run
from sphere_ocp.errors import CompileError
from sphere_ocp.export_c.docs import SINGULAR_ANGLES
from sphere_ocp.model import RobotParams, SphereRobot
from sphere_ocp.sim.checks import COS_MARGIN

REPO = Path(__file__).resolve().parents[1]
LOGGER = "sphere_ocp.codegen"
KEEP_FAILED_ENV = "SPHERE_OCP_KEEP_FAILED_SOURCES"

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


@pytest.fixture(autouse=True)
def fresh_state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A cache of this test only; memo, counter and once-per-process warnings forgotten."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("SPHERE_OCP_CACHE", str(cache))
    monkeypatch.delenv(KEEP_FAILED_ENV, raising=False)
    cg_build._reset_process_state()
    yield cache
    cg_build._reset_process_state()


def small_function(name: str = "fault_f") -> ca.Function:
    """A small nonlinear Function: compiles in well under a second."""
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.exp(x[0]) + x[1] * x[2]], ["x"], ["y"])


X0 = [0.3, -0.2, 0.7]


def vm_value(name: str = "fault_f") -> list[float]:
    return [float(v) for v in ca.DM(small_function(name)(X0)).nonzeros()]


def warnings_of(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]


def leftovers(cache: Path) -> list[str]:
    """Files in the cache that are neither a library, its checksum nor a lock file."""
    if not cache.is_dir():
        return []
    keep = (".so", ".dylib", ".dll", ".sha256", ".lock")
    return sorted(p for p in os.listdir(cache) if p.startswith(".") or not p.endswith(keep))


def sha256_of_first_build(written: list[str] | None) -> str:
    """The recorded digest, checked for form only (the first build is gone by now)."""
    assert written is not None, "no checksum beside the library"
    assert re.fullmatch(r"[0-9a-f]{64}", written[0])
    return written[0]


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def fake_cc(directory: Path, message: str) -> Path:
    """A compiler that prints ``message`` on stderr and fails."""
    directory.mkdir(parents=True, exist_ok=True)
    script = directory / "bad-cc"
    script.write_text(f"#!/bin/sh\necho '{message}' >&2\nexit 1\n")
    script.chmod(0o755)
    return script


# --------------------------------------------------------------------------- damaged entries
_CHILD = """
import json, logging, sys
import casadi as ca
logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
from sphere_ocp.codegen import compile_count, compile_function
x = ca.SX.sym("x", 3)
f = ca.Function("fault_f", [x], [ca.sin(x) * ca.exp(x[0]) + x[1] * x[2]], ["x"], ["y"])
g = compile_function(f)
y = [float(v) for v in ca.DM(g([0.3, -0.2, 0.7])).nonzeros()]
print(json.dumps({"compiles": compile_count(), "y": y, "cls": g.class_name()}))
"""


def run_child(cache: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, SPHERE_OCP_CACHE=str(cache), PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, timeout=300
    )


def damage(library: Path, how: str) -> None:
    data = library.read_bytes()
    rng = np.random.default_rng(5)
    if how == "truncated":
        library.write_bytes(data[: len(data) // 2])
    elif how == "emptied":
        library.write_bytes(b"")
    elif how == "garbage":
        library.write_bytes(rng.integers(0, 256, len(data), dtype=np.uint8).tobytes())
    elif how == "garbage_after_elf_header":  # passes dlopen's first look, then crashes
        junk = rng.integers(0, 256, len(data) - 64, dtype=np.uint8).tobytes()
        library.write_bytes(data[:64] + junk)
    elif how == "one_byte_flipped":
        i = len(data) // 3
        library.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1 :])
    elif how == "checksum_missing":
        library.with_name(library.name + ".sha256").unlink()
    else:  # pragma: no cover
        raise ValueError(how)


@needs_cc
@pytest.mark.parametrize(
    "how",
    [
        "truncated",
        "emptied",
        "garbage",
        "garbage_after_elf_header",
        "one_byte_flipped",
        "checksum_missing",
    ],
)
@pytest.mark.slow
def test_damaged_cache_entry_is_rebuilt(tmp_path: Path, how: str) -> None:
    cache = tmp_path / "shared"
    first = run_child(cache)
    assert first.returncode == 0, first.stderr
    assert json.loads(first.stdout)["compiles"] == 1
    (library,) = cache.glob("fault_f-*.so")
    checksum = library.with_name(library.name + ".sha256")
    written = checksum.read_text().split() if checksum.exists() else None

    damage(library, how)
    second = run_child(cache)
    # a crash in dlopen shows here: rc 135 (SIGBUS) or 139 (SIGSEGV)
    assert second.returncode == 0, f"rc {second.returncode}: {second.stderr[-2000:]}"
    assert written == [sha256_of_first_build(written), library.name]
    out = json.loads(second.stdout)
    assert out["compiles"] == 1, "the damaged library must be rebuilt"
    assert out["cls"] != "SXFunction", "the rebuilt library is loaded, not the VM"
    np.testing.assert_allclose(out["y"], vm_value(), rtol=1e-14, atol=1e-15)
    warnings = [ln for ln in second.stderr.splitlines() if ln.startswith("WARNING")]
    assert len(warnings) == 1, second.stderr
    assert "damaged" in warnings[0] and library.name in warnings[0] and "rebuilding" in warnings[0]
    assert checksum.read_text().split() == [sha256(library), library.name]
    assert leftovers(cache) == []

    third = run_child(cache)  # the rebuilt entry is trusted again: no compile, no warning
    assert third.returncode == 0 and json.loads(third.stdout)["compiles"] == 0
    assert "WARNING" not in third.stderr


# --------------------------------------------------------------------------- a failing compiler
def test_failing_compiler_falls_back_to_the_vm_with_one_warning(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
    fresh_state: Path,
) -> None:
    monkeypatch.setenv("CC", str(fake_cc(tmp_path / "bin", "bad-cc: simulated failure 4711")))
    with caplog.at_level(logging.INFO, logger=LOGGER):
        a = compile_function(small_function("fault_a"), derivatives=1, fallback=True)
        b = compile_function(small_function("fault_b"), fallback=True)
    assert a.class_name() == "SXFunction" and b.class_name() == "SXFunction"
    np.testing.assert_array_equal(ca.DM(a(X0)).nonzeros(), vm_value("fault_a"))
    warnings = warnings_of(caplog)
    assert len(warnings) == 1, warnings
    assert "simulated failure 4711" in warnings[0], "the warning quotes the compiler"
    assert "virtual machine" in warnings[0] and "exit status 1" in warnings[0]
    assert compile_count() == 2
    assert not list(fresh_state.glob("*.so")) and not list(fresh_state.glob("*.failed.c"))
    assert leftovers(fresh_state) == []
    # the same Function again: memoized, the compiler is not run again
    compile_function(small_function("fault_a"), derivatives=1, fallback=True)
    assert compile_count() in (2, 3)  # a new Function object is a new memo key


def test_failing_compiler_strict_raises_and_keeps_the_source_only_when_asked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_state: Path
) -> None:
    monkeypatch.setenv("CC", str(fake_cc(tmp_path / "bin", "bad-cc: no way")))
    with pytest.raises(CompileError, match="no way") as info:
        compile_function(small_function())
    assert KEEP_FAILED_ENV in str(info.value)
    assert not list(fresh_state.glob("*.failed.c")) and leftovers(fresh_state) == []

    cg_build._reset_process_state()
    monkeypatch.setenv(KEEP_FAILED_ENV, "1")
    with pytest.raises(CompileError, match="source kept at"):
        compile_function(small_function())
    (kept,) = fresh_state.glob("fault_f-*.failed.c")
    assert "fault_f" in kept.read_text()


# --------------------------------------------------------------------------- an unusable cache
def _cache_is_a_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "cache_file"
    cache.write_text("not a directory")
    return cache


def _cache_under_a_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    (tmp_path / "plain").write_text("a file")
    return tmp_path / "plain" / "cache"


def _cache_refuses_renames(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A cache that can be created but not written into (``os.replace`` fails there only)."""
    cache = tmp_path / "readonly_cache"
    real = os.replace

    def replace(src, dst, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        if Path(dst).parent == cache:
            raise PermissionError(13, "Permission denied (injected)", str(dst))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    return cache


@needs_cc
@pytest.mark.parametrize(
    "make_cache", [_cache_is_a_file, _cache_under_a_file, _cache_refuses_renames]
)
def test_unusable_cache_compiles_into_a_private_cache(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
    make_cache,  # noqa: ANN001
) -> None:
    cache = make_cache(tmp_path, monkeypatch)
    before = cache.read_text() if cache.is_file() else None
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        g = compile_function(small_function(), cache_dir=cache, fallback=True)
    assert g.class_name() != "SXFunction", "compiled, in the private cache"
    np.testing.assert_allclose(ca.DM(g(X0)).nonzeros(), vm_value(), rtol=1e-14, atol=1e-15)
    warnings = warnings_of(caplog)
    assert len(warnings) == 1, warnings
    assert str(cache) in warnings[0] and "private temporary cache" in warnings[0]
    m = re.search(r"private temporary cache (\S+),", warnings[0])
    assert m is not None
    private = Path(m.group(1))
    assert list(private.glob("fault_f-*.so")) and leftovers(private) == []
    assert leftovers(cache) == []
    if before is not None:
        assert cache.read_text() == before, "the file in the cache's place is untouched"

    cg_build._reset_process_state()
    with pytest.raises(CompileError, match="cannot be used"):
        compile_function(small_function(), cache_dir=cache)


@needs_cc
@pytest.mark.slow
def test_private_cache_is_removed_at_exit(tmp_path: Path) -> None:
    (tmp_path / "plain").write_text("a file")
    env = dict(os.environ, SPHERE_OCP_CACHE=str(tmp_path / "plain" / "c"), PYTHONPATH=str(REPO))
    child = _CHILD.replace("compile_function(f)", "compile_function(f, fallback=True)")
    proc = subprocess.run(
        [sys.executable, "-c", child], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["compiles"] == 1
    m = re.search(r"private temporary cache (\S+),", proc.stderr)
    assert m is not None, proc.stderr
    assert not Path(m.group(1)).exists(), "the private cache is removed when the process exits"


# --------------------------------------------------------------------------- progress
@needs_cc
def test_compile_logs_its_start_and_end_at_info_and_prints_nothing(
    caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    with caplog.at_level(logging.DEBUG, logger=LOGGER):
        compile_function(small_function(), derivatives=1)
    infos = [
        r.getMessage() for r in caplog.records if r.name == LOGGER and r.levelno == logging.INFO
    ]
    assert len(infos) == 2, infos
    assert re.match(r"compiling fault_f \(\d+ KB of C, -O1\) with .*: about \d+(-\d+)? s", infos[0])
    assert re.match(r"compiled fault_f .* in \d+\.\d\d s -> ", infos[1])
    assert not warnings_of(caplog)
    out, err = capfd.readouterr()
    assert out == "" and err == "", "the library logs, it never prints"

    caplog.clear()
    cg_build._reset_process_state()
    with caplog.at_level(logging.INFO, logger=LOGGER):
        compile_function(small_function(), derivatives=1)
    assert compile_count() == 0 and not [r for r in caplog.records if r.levelno >= logging.INFO]


def test_estimate_covers_the_measured_compile_times() -> None:
    """The planner's library (1476 KB) took 15.5 s, the paper's (303 KB) 3.6 s at -O1."""
    low, high = (int(v) for v in re.findall(r"\d+", cg_compile_run._estimate(1476, "-O1")))
    assert low <= 15.5 <= high and high >= 44
    low, high = (int(v) for v in re.findall(r"\d+", cg_compile_run._estimate(303, "-O1")))
    assert low <= 3.6 <= high


# --------------------------------------------------------------------------- the CLI
def _cli(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sphere_ocp.cli", *args],
        env=dict(os.environ, PYTHONPATH=str(REPO), **env),
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.slow
def test_cli_paper_with_a_failing_compiler_falls_back(tmp_path: Path) -> None:
    cache, out = tmp_path / "fresh_cache", tmp_path / "paper"
    proc = _cli("paper", "--out", str(out), "--duration", "1",
                env={"CC": "/bin/false", "SPHERE_OCP_CACHE": str(cache)})  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    warnings = [ln for ln in proc.stderr.splitlines() if ln.startswith("WARNING")]
    assert len(warnings) == 1, proc.stderr
    assert "/bin/false" in warnings[0] and "exit status 1" in warnings[0]
    assert "the compiler said" in warnings[0] and "virtual machine" in warnings[0]
    assert "Traceback" not in proc.stderr
    assert (out / "summary.json").is_file() and len(list(out.iterdir())) >= 5
    assert leftovers(cache) == [] and not list(cache.glob("*.so"))


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("quiet", [False, True], ids=["default", "quiet"])
def test_cli_shows_the_compile_progress_unless_quiet(tmp_path: Path, quiet: bool) -> None:
    args = ["paper", "--out", str(tmp_path / "paper"), "--duration", "1"]
    proc = _cli(*args, *(["--quiet"] if quiet else []),
                env={"SPHERE_OCP_CACHE": str(tmp_path / "fresh_cache")})  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    infos = [ln for ln in proc.stderr.splitlines() if ln.startswith("INFO")]
    if quiet:
        assert infos == []
    else:
        assert len(infos) == 2, proc.stderr
        assert infos[0].startswith("INFO sphere_ocp.codegen: compiling paper_ode (")
        assert "about" in infos[0] and infos[1].startswith("INFO sphere_ocp.codegen: compiled")
    assert "WARNING" not in proc.stderr


# --------------------------------------------------------------------------- export flags
@pytest.fixture(scope="module")
def robot() -> SphereRobot:
    return SphereRobot(RobotParams.paper())


@pytest.fixture(scope="module")
def export_dir(robot: SphereRobot, tmp_path_factory: pytest.TempPathFactory) -> Path:
    if ex.find_c_compiler() is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("export_flags")
    ex.export_c(out, robot)
    ex.build_export(out, example=False)
    return out


@pytest.fixture(scope="module")
def export_lib(export_dir: Path) -> ctypes.CDLL:
    return ctypes.CDLL(str(export_dir / "libsphere.so"))


def test_export_documents_the_flags(export_dir: Path) -> None:
    header = (export_dir / "sphere.h").read_text()
    assert re.search(r"#define SPHERE_NONFINITE 1\b", header)
    assert re.search(r"#define SPHERE_NEAR_SINGULAR 2\b", header)
    m = re.search(r"#define SPHERE_COS_MARGIN (\S+)", header)
    assert m is not None and float(m.group(1)) == COS_MARGIN, "the library's own margin"
    assert "Singular at: cos q5 = 0 (q[4])" in header
    assert "SPHERE_NEAR_SINGULAR" in (export_dir / "README.md").read_text()


def _eval(lib: ctypes.CDLL, name: str, *args: np.ndarray, n_out: tuple[int, ...]) -> tuple:
    fn = getattr(lib, f"sphere_{name}_eval")
    ptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    fn.argtypes = [ptr] * (len(args) + len(n_out))
    fn.restype = ctypes.c_int
    outs = [np.full(n, np.nan) for n in n_out]
    flag = fn(*(np.ascontiguousarray(a, dtype=float) for a in args), *outs)
    return flag, outs


Q = np.array([0.05, -0.1, 0.15, 0.3, -0.2])
DQ = np.array([0.12, -0.05, 0.1, 1.5, -0.7, 0.4])
TAU = np.array([0.2, -0.1, 0.05])


@pytest.mark.parametrize(
    ("q5", "flag"),
    [
        (np.pi / 2, 2),  # exactly singular: finite, ~1e46, was flag 0
        (np.pi / 2 - 0.01, 2),  # |cos q5| = 0.0100 < 0.02
        (np.pi / 2 - 0.1, 0),  # |cos q5| = 0.0998: regular
        (-np.pi / 2 + 0.005, 2),
        (-0.2, 0),
    ],
)
def test_exported_forward_dynamics_flags_the_q5_singularity(
    export_lib: ctypes.CDLL, q5: float, flag: int
) -> None:
    q = Q.copy()
    q[4] = q5
    got, (ddq,) = _eval(export_lib, "forward_dynamics", q, DQ, TAU, n_out=(6,))
    assert got == flag, (q5, got, ddq)
    assert np.all(np.isfinite(ddq)), "the outputs are written either way"
    if q5 == np.pi / 2:
        assert np.max(np.abs(ddq)) > 1e30, "why the flag is needed: the values look finite"


def test_exported_flags_combine_and_follow_each_function(export_lib: ctypes.CDLL) -> None:
    q = Q.copy()
    q[4] = np.pi / 2
    got, _ = _eval(export_lib, "forward_dynamics", q, DQ, np.array([np.nan, 0, 0]), n_out=(6,))
    assert got == 3, "SPHERE_NONFINITE | SPHERE_NEAR_SINGULAR"
    got, _ = _eval(export_lib, "forward_dynamics", Q, DQ, np.array([np.nan, 0, 0]), n_out=(6,))
    assert got == 1
    p = np.array([0.1, np.pi / 2, -0.2])  # cos q2 = 0
    v = DQ.copy()
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    got, _ = _eval(export_lib, "rates_sf", p, v, quat, n_out=(3, 4))
    assert got == 2, "the variant's kinematics are singular in q2"
    got, (dv,) = _eval(export_lib, "forward_dynamics_sf", p, v, TAU, n_out=(6,))
    assert got == 0 and np.max(np.abs(dv)) < 1e3, "the variant's dynamics are regular there"
    q = Q.copy()
    q[1] = np.pi / 2
    got, _ = _eval(export_lib, "dependent_rates", q, DQ, n_out=(5,))
    assert got == 2
    got, _ = _eval(export_lib, "forward_dynamics", q, DQ, TAU, n_out=(6,))
    assert got == 0, "the paper's dynamics are regular at cos q2 = 0"


def test_declared_singularities_match_the_functions(robot: SphereRobot) -> None:
    """Each function is flagged in exactly the angles where the CasADi Function blows up."""
    fx = dict(robot.functions())
    fx[ex.RK4_NAME] = ex.rk4_step_function(fx["forward_dynamics_sf"], fx["rates_sf"])
    rng = np.random.default_rng(3)
    for name, doc in ex.FUNCTION_DOCS.items():
        f = fx[name]
        base = [rng.uniform(-0.5, 0.5, f.nnz_in(i)) for i in range(f.n_in())]
        for i, io in enumerate(doc.inputs.values()):
            syms = [e[0] for e in io.entries]
            if "w" in syms:  # a quaternion: unit, scalar first
                k = syms.index("w")
                base[i][k : k + 4] = [1.0, 0.0, 0.0, 0.0]
            if syms == ["h"]:
                base[i][:] = 0.01

        def peak(args: list[np.ndarray], f: ca.Function = f) -> float:
            return max(float(np.max(np.abs(np.asarray(o)))) for o in f.call(args))

        def near(i: int, k: int, eps: float, base: list[np.ndarray] = base) -> list[np.ndarray]:
            args = [b.copy() for b in base]
            args[i][k] = np.pi / 2 - eps
            return args

        for i, io in enumerate(doc.inputs.values()):
            for k, (sym, _, _) in enumerate(io.entries):
                if sym not in SINGULAR_ANGLES:
                    continue
                # Singular: the outputs grow like 1/cos (100x for cos 100x smaller);
                # regular: they stay put.
                far, close = peak(near(i, k, 1e-6)), peak(near(i, k, 1e-8))
                blows_up = close > 10 * far
                assert blows_up == (sym in doc.singular), (name, sym, far, close)
                if not blows_up:
                    assert close < 10 * peak(base), (name, sym, close)
