"""Building an export directly (no make): ``libsphere.a``, ``libsphere.so``, ``example``."""

from __future__ import annotations

import shlex
import shutil
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from sphere_ocp.codegen.compiler import find_compiler, search_description
from sphere_ocp.errors import CompileError
from sphere_ocp.export_c.names import (
    EXAMPLE_SOURCE,
    SOURCES,
    STRICT_CFLAGS,
    TRACKER_EXAMPLE,
    TRACKER_SOURCE,
)


@dataclass(frozen=True)
class BuildResult:
    """Products of :func:`build_export` (paths) and how long compiling took.

    ``tracker_example`` is the tracker's example program, when the export has a tracker
    and the examples were built."""

    static_lib: Path
    shared_lib: Path
    example: Path | None
    compiler: str
    cflags: tuple[str, ...]
    compile_time_s: float
    tracker_example: Path | None = None


#: The compiler policy of :mod:`sphere_ocp.codegen.compiler`, under the export's old name.
find_c_compiler = find_compiler


def _run(cmd: list[str], cwd: Path, timeout: float, shown: str | Path) -> None:
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise CompileError(f"timed out after {timeout} s: {shlex.join(cmd)}") from exc
    if proc.returncode != 0:
        output = (proc.stdout + proc.stderr).strip() or "(no output)"
        raise CompileError(
            f"building the C export in {shown} failed: {shlex.join(cmd)} "
            f"(exit {proc.returncode}):\n{output}"
        )


def build_export(
    out_dir: str | Path,
    *,
    cc: str | None = None,
    cflags: Sequence[str] = STRICT_CFLAGS,
    example: bool = True,
    timeout: float = 300.0,
    shown_as: str | Path | None = None,
    tracker: bool = False,
) -> BuildResult:
    """Compile an export directly (no make): ``libsphere.a``, ``libsphere.so``, ``example``.

    Parameters
    ----------
    out_dir : str or Path
        A directory written by :func:`export_c`.
    cc : str, optional
        Compiler command; by default the one
        :func:`~sphere_ocp.codegen.compiler.find_compiler` finds (``$CC``, else
        ``cc``, ``gcc``, ``clang``), as for the compile cache.
    cflags : sequence of str
        Compile flags; the default is the strict set the export guarantees.
    example : bool
        Also build the example program.
    timeout : float
        Seconds allowed per compiler call.
    shown_as : str or Path, optional
        The directory as messages name it, when ``out_dir`` is a staging directory
        that moves there afterwards (:mod:`sphere_ocp.outputs.staging`).
    tracker : bool
        The export holds a plan's tracker (``export_c(..., tracker=...)``): compile it
        into the libraries too, and build its example with the other.

    Raises
    ------
    CompileError
        No compiler, or a compiler call failed (its output is in the message).
    """
    out = Path(out_dir)
    shown = out if shown_as is None else shown_as
    compiler = find_compiler(cc)
    if compiler is None:
        raise CompileError(
            f"no C compiler found ({search_description(cc)}; set CC or install cc/gcc/clang)"
        )
    ar = shutil.which("ar")
    if ar is None:
        raise CompileError("no 'ar' found to make the static library")
    flags = tuple(cflags)
    t0 = time.perf_counter()
    objects: list[str] = []
    procs: list[tuple[list[str], subprocess.Popen[str]]] = []
    sources = (*SOURCES, TRACKER_SOURCE) if tracker else SOURCES
    for src in sources:
        obj = Path(src).with_suffix(".o").name
        cmd = [*compiler, *flags, "-fPIC", "-c", src, "-o", obj]
        procs.append(
            (
                cmd,
                subprocess.Popen(
                    cmd, cwd=out, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
                ),
            )
        )
        objects.append(obj)
    errors: list[str] = []
    for cmd, proc in procs:
        try:
            text, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            errors.append(f"timed out after {timeout} s: {shlex.join(cmd)}")
            continue
        if proc.returncode != 0:
            output = text.strip() or "(no output)"
            errors.append(f"{shlex.join(cmd)} (exit {proc.returncode}):\n{output}")
    if errors:
        raise CompileError(
            f"building the C export in {shown} failed (the sources are written; "
            "fix the compiler or build them with make):\n" + "\n".join(errors)
        )
    static_lib = out / "libsphere.a"
    static_lib.unlink(missing_ok=True)
    _run([ar, "rcs", static_lib.name, *objects], out, timeout, shown)
    _run([*compiler, *flags, "-shared", "-o", "libsphere.so", *objects, "-lm"], out, timeout, shown)
    exe: Path | None = None
    if example:
        _run(
            [*compiler, *flags, "-o", "example", EXAMPLE_SOURCE, static_lib.name, "-lm"],
            out,
            timeout,
            shown,
        )
        exe = out / "example"
    tracker_exe: Path | None = None
    if example and tracker:
        tracker_exe = out / Path(TRACKER_EXAMPLE).stem
        _run(
            [*compiler, *flags, "-o", tracker_exe.name, TRACKER_EXAMPLE, static_lib.name, "-lm"],
            out,
            timeout,
            shown,
        )
    return BuildResult(
        static_lib=static_lib,
        shared_lib=out / "libsphere.so",
        example=exe,
        compiler=" ".join(compiler),
        cflags=flags,
        compile_time_s=time.perf_counter() - t0,
        tracker_example=tracker_exe,
    )
