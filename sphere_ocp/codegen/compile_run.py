"""Run the C compiler on one library and install the library, with its checksum, in the cache.

Progress
--------
A compile logs one INFO record on the logger ``sphere_ocp.codegen`` when it
starts (what is compiled, how much C, roughly how long it takes, from an idle
to a loaded machine; measured: docs/benchmarks.md,
"sphere_ocp.codegen.compile_run._S_PER_KB") and one when it ends.
The library never prints; the CLI shows these records unless ``--quiet``.

:func:`compile_count` and :func:`compile_seconds` count the compiler's runs in
this process.

Killed compiles
---------------
A compile writes ``.<library stem>.<pid>-<hex>.c`` and ``...<suffix>.tmp`` beside the
library, holding the library's lock file (``<library stem>.lock``), and removes them
whatever happens in Python. A process killed meanwhile (SIGKILL) cannot: the next
compile into the cache removes the temporary files of every library whose lock nobody
holds (:func:`remove_stale_temps`). The compiler itself dies with the process that ran
it (:func:`~sphere_ocp.codegen.compiler.child_dies_with_parent`).

Failures
--------
A compiler that fails raises a :class:`~sphere_ocp.errors.CompileError` that
carries its output; a fallback warning quotes its first lines. The
generated source of a failed compile is kept (as ``<library>.failed.c``) only if
the environment variable ``SPHERE_OCP_KEEP_FAILED_SOURCES`` is set to a
non-empty value other than ``0``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import secrets
import shlex
import subprocess
import threading
import time
from pathlib import Path

from sphere_ocp.codegen.cache import _CHECKSUM_SUFFIX, _Build, _checksum_path, _sha256_file
from sphere_ocp.codegen.compiler import child_dies_with_parent
from sphere_ocp.errors import CompileError

try:  # POSIX; without it stale temporary files are left for good
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["KEEP_FAILED_ENV", "compile_count", "compile_seconds", "remove_stale_temps"]

_log = logging.getLogger("sphere_ocp.codegen")

_STDERR_HEAD = 4000
_STDERR_TAIL = 1000
# How much of the compiler's output a fallback warning quotes (the error has all of it).
_QUOTE_LINES = 8
_QUOTE_CHARS = 800
#: Set to a non-empty value other than "0" to keep the C source of a failed compile.
KEEP_FAILED_ENV = "SPHERE_OCP_KEEP_FAILED_SOURCES"
# Compile time per KB of generated C at -O1 [s], from an idle to a loaded machine
# (measured: docs/benchmarks.md, "sphere_ocp.codegen.compile_run._S_PER_KB").
_S_PER_KB = (0.004, 0.030)
# Compile time relative to -O1 (measured: docs/benchmarks.md,
# "sphere_ocp.codegen.build.DEFAULT_OPT_LEVEL").
_OPT_FACTOR = {"0": 0.3, "1": 1.0}

_lock = threading.Lock()
_state: dict[str, object] = {
    "compiles": 0,
    "compile_s": 0.0,
}


def compile_seconds() -> float:
    """Wall time this process has spent running the C compiler [s]."""
    with _lock:
        return float(_state["compile_s"])  # type: ignore[arg-type]


def compile_count() -> int:
    """Return how many times this process has run the C compiler.

    Returns
    -------
    int
        Number of compiler invocations (successful or not) since the module
        was imported. A cache hit does not count.
    """
    with _lock:
        return int(_state["compiles"])  # type: ignore[call-overload]


def _reset_counters() -> None:
    """Forget the compile counter and the compile time (for tests)."""
    with _lock:
        _state["compiles"] = 0
        _state["compile_s"] = 0.0


class _CompilerFailure(CompileError):
    """The compiler ran and failed; ``summary`` quotes its output for a warning."""

    def __init__(self, message: str, summary: str) -> None:
        super().__init__(message)
        self.summary = summary


def _quote(exc: CompileError) -> str:
    """What a fallback warning says about ``exc``: the compiler's output, cut short."""
    if isinstance(exc, _CompilerFailure):
        return exc.summary
    return str(exc)


def _estimate(kb: int, opt: str) -> str:
    """Roughly how long compiling ``kb`` KB of C at ``opt`` takes, as text."""
    factor = _OPT_FACTOR.get(opt.lstrip("-O"), 2.0)
    low, high = (max(1, round(kb * s * factor)) for s in _S_PER_KB)
    return f"about {low}-{high} s" if high > low else f"about {low} s"


def _truncate(text: str) -> str:
    if len(text) <= _STDERR_HEAD + _STDERR_TAIL:
        return text
    omitted = len(text) - _STDERR_HEAD - _STDERR_TAIL
    return f"{text[:_STDERR_HEAD]}\n[... {omitted} characters omitted ...]\n{text[-_STDERR_TAIL:]}"


def _keep_failed() -> bool:
    value = os.environ.get(KEEP_FAILED_ENV, "").strip()
    return bool(value) and value != "0"


# A compile's temporary files: ".<stem>.<pid>-<8 hex>" then ".c", or a suffix and ".tmp".
_TEMP = re.compile(r"\.(?P<stem>.+)\.\d+-[0-9a-f]{8}(\.c|\.[A-Za-z0-9]+\.tmp)")


def _unheld(lock: Path) -> bool:
    """True if nobody holds ``lock`` (it is taken and released again to tell)."""
    try:
        with open(lock, "a") as handle:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
    except OSError:  # held (BlockingIOError), or the cache cannot be written
        return False
    return True


def remove_stale_temps(cache: Path, *, held: str | None = None) -> list[str]:
    """Remove the temporary files that killed compiles left in ``cache``.

    Parameters
    ----------
    cache : Path
        The cache directory.
    held : str, optional
        The stem of a library whose lock the caller holds: its temporary files are
        stale too (the caller has not written its own yet).

    Returns
    -------
    list of str
        The names removed.
    """
    if fcntl is None:  # pragma: no cover - Windows
        return []
    try:
        names = os.listdir(cache)
    except OSError:
        return []
    stale: dict[str, bool] = {}
    removed = []
    for name in names:
        m = _TEMP.fullmatch(name)
        if m is None:
            continue
        stem = m["stem"]
        if stem not in stale:
            stale[stem] = stem == held or _unheld(cache / f"{stem}.lock")
        if stale[stem]:
            with contextlib.suppress(OSError):
                (cache / name).unlink()
                removed.append(name)
    if removed:
        _log.info("removed %d temporary files of killed compiles from %s: %s", len(removed),
                  cache, ", ".join(sorted(removed)))  # fmt: skip
    return removed


def _build(build: _Build, library: Path) -> None:
    """Compile to temporary files next to ``library``; install it and its checksum atomically.

    Raises
    ------
    CompileError
        The compiler could not be run or failed (its output is in the message).
    OSError
        The directory cannot be written.
    """
    name, cmd, source = build.name, build.cmd, build.source
    stem = library.name[: -len(library.suffix)]
    tag = f"{os.getpid()}-{secrets.token_hex(4)}"
    src_path = library.with_name(f".{stem}.{tag}.c")
    tmp_lib = library.with_name(f".{stem}.{tag}{library.suffix}.tmp")
    tmp_sum = library.with_name(f".{stem}.{tag}{_CHECKSUM_SUFFIX}.tmp")
    argv = [*cmd, *build.compile_flags, "-o", str(tmp_lib), str(src_path), *build.link_flags]
    opt = build.compile_flags[0]
    kb = len(source) // 1024
    remove_stale_temps(library.parent, held=stem)
    try:
        src_path.write_text(source)
        _log.info(
            "compiling %s (%d KB of C, %s) with %s: %s, once; then it is cached in %s",
            name,
            kb,
            opt,
            os.path.basename(cmd[0]),
            _estimate(kb, opt),
            library.parent,
        )
        t0 = time.perf_counter()
        try:
            # run() kills the compiler on any exception here, Ctrl-C included
            proc = subprocess.run(argv, capture_output=True, text=True, check=False,
                                  preexec_fn=child_dies_with_parent())  # fmt: skip
        except OSError as exc:
            _log.info("compiling %s failed: could not run the compiler", name)
            raise CompileError(f"could not run the C compiler {shlex.join(argv)}: {exc}") from exc
        finally:
            with _lock:
                _state["compiles"] = int(_state["compiles"]) + 1  # type: ignore[call-overload]
        elapsed = time.perf_counter() - t0
        with _lock:
            _state["compile_s"] = float(_state["compile_s"]) + elapsed  # type: ignore[arg-type]
        if proc.returncode != 0 or not tmp_lib.exists():
            _log.info("compiling %s failed after %.2f s", name, elapsed)
            raise _failure(build, library, src_path, argv, proc, elapsed)
        digest = _sha256_file(tmp_lib)
        tmp_sum.write_text(f"{digest}  {library.name}\n")
        # Checksum first: a reader that sees the new library also sees its checksum.
        os.replace(tmp_sum, _checksum_path(library))
        os.replace(tmp_lib, library)
        _log.info(
            "compiled %s (%d KB of C, %s) in %.2f s -> %s",
            name,
            kb,
            " ".join(build.compile_flags[:-2]),
            elapsed,
            library,
        )
    finally:
        for leftover in (src_path, tmp_lib, tmp_sum):
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()


def _failure(
    build: _Build,
    library: Path,
    src_path: Path,
    argv: list[str],
    proc: subprocess.CompletedProcess[str],
    elapsed: float,
) -> _CompilerFailure:
    """The error of a failed compile; keeps the source if :data:`KEEP_FAILED_ENV` asks."""
    stem = library.name[: -len(library.suffix)]
    if _keep_failed():
        kept = library.with_name(f"{stem}.failed.c")
        os.replace(src_path, kept)
        where = f"source kept at: {kept}"
    else:
        where = f"source not kept (set {KEEP_FAILED_ENV}=1 to keep it)"
    output = (proc.stderr or "").strip() or (proc.stdout or "").strip() or "(no output)"
    lines = output.splitlines()
    quoted = "\n".join(lines[:_QUOTE_LINES])[:_QUOTE_CHARS]
    if len(lines) > _QUOTE_LINES or len(quoted) < len(output):
        quoted += " [...]"
    summary = (
        f"compiling library {build.name!r} with {shlex.join(build.cmd)} failed "
        f"(exit status {proc.returncode}); the compiler said: {quoted}"
    )
    return _CompilerFailure(
        f"compiling library {build.name!r} failed (exit status {proc.returncode}) after "
        f"{elapsed:.2f} s\ncommand: {shlex.join(argv)}\n{where}\n"
        f"compiler output:\n{_truncate(output)}",
        summary,
    )
