"""The compile cache: where libraries are stored, under which key, and how they are checked.

Libraries are stored in :func:`default_cache_dir` under a name that contains
the sha256 of the generated C source, the compiler (resolved path and
``--version`` output, :func:`~sphere_ocp.codegen.compiler.compiler_identity`),
every flag and ``casadi.__version__``. The compiler is the one
:func:`~sphere_ocp.codegen.compiler.find_compiler` finds (``$CC``, else ``cc``,
``gcc``, ``clang``), the same policy as the C export's build. A library is
compiled (:mod:`sphere_ocp.codegen.compile_run`) to a uniquely named temporary
file in the cache directory and moved into place with :func:`os.replace`, so
processes sharing the cache never load a half-written file; a per-key lock file
(``fcntl.flock`` where available) keeps two processes from compiling the same
library at the same time.

Each library is installed with a checksum beside it (``<library>.sha256``, in
the format of ``sha256sum``), and every load verifies the library against it
before ``dlopen``: a truncated, emptied or overwritten library (which would
crash the process in ``dlopen`` or give CasADi's "cannot open shared object")
is rebuilt, with one warning. The cache holds only libraries, their checksums
and the (empty) lock files; temporary files are removed whatever happens.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import logging
import os
import shutil
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

import casadi as ca

from sphere_ocp.codegen.compiler import compiler_identity
from sphere_ocp.errors import CompileError

try:  # POSIX only; without it concurrent processes may compile the same key twice.
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["default_cache_dir"]

_log = logging.getLogger("sphere_ocp.codegen")

# Bump when the layout of the cache key or of the generated file changes.
# 2: every library has its checksum beside it.
_CACHE_FORMAT = 2
_CHECKSUM_SUFFIX = ".sha256"

_lock = threading.Lock()
_private: dict[str, Path] = {}
_warned_bad: set[str] = set()


def default_cache_dir() -> Path:
    """Return the directory where compiled libraries are cached.

    Returns
    -------
    pathlib.Path
        ``$SPHERE_OCP_CACHE`` if set, else ``$XDG_CACHE_HOME/sphere_ocp``, else
        ``~/.cache/sphere_ocp``. The directory is not created here.
    """
    explicit = os.environ.get("SPHERE_OCP_CACHE")
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "sphere_ocp"


class _Build:
    """What one library is made of: its source, the command and flags, its name and key."""

    def __init__(
        self,
        source: str,
        cmd: list[str],
        compile_flags: list[str],
        link_flags: list[str],
        name: str,
        key: str,
    ) -> None:
        self.source = source
        self.cmd = cmd
        self.compile_flags = compile_flags
        self.link_flags = link_flags
        self.name = name
        self.key = key

    def library(self, cache: Path) -> Path:
        return cache / f"{self.name}-{self.key}{_library_suffix()}"


def _load(names: list[str], library: Path) -> dict[str, ca.Function]:
    """``casadi.external`` for each name; a library that does not load is a CompileError."""
    try:
        return {fname: ca.external(fname, str(library)) for fname in names}
    except RuntimeError as exc:
        raise CompileError(f"loading the compiled library {library} failed: {exc}") from exc


def _checksum_path(library: Path) -> Path:
    return library.with_name(library.name + _CHECKSUM_SUFFIX)


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _verify(library: Path) -> str | None:
    """Check ``library`` against its checksum before anything loads it.

    Returns
    -------
    str or None
        None if it is intact, ``""`` if there is no library, else what is wrong.
    """
    if not library.exists():
        return ""
    try:
        recorded = _checksum_path(library).read_text().split()
    except FileNotFoundError:
        return "its checksum file is missing"
    except (OSError, UnicodeDecodeError) as exc:
        return f"its checksum file cannot be read ({exc})"
    if len(recorded) != 2 or recorded[1] != library.name or len(recorded[0]) != 64:
        return "its checksum file is malformed"
    try:
        actual = _sha256_file(library)
    except OSError as exc:
        return f"it cannot be read ({exc})"
    if actual != recorded[0]:
        size = library.stat().st_size
        return (
            f"its sha256 {actual[:12]}... differs from the recorded {recorded[0][:12]}... "
            f"({size} bytes)"
        )
    return None


def _warn_bad_entry(library: Path, problem: str) -> None:
    with _lock:
        if str(library) in _warned_bad:
            return
        _warned_bad.add(str(library))
    _log.warning("the cached library %s is damaged (%s); rebuilding it", library, problem)


def _private_cache() -> Path:
    """A cache directory of this process only, removed when it exits."""
    with _lock:
        path = _private.get("dir")
        if path is None:
            path = Path(tempfile.mkdtemp(prefix="sphere_ocp_cache-"))
            _private["dir"] = path
            atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _forget_bad_entries() -> None:
    """Forget which damaged libraries were warned about (for tests)."""
    with _lock:
        _warned_bad.clear()


def _cache_key(source: str, cmd: list[str], flags: list[str]) -> str:
    meta = {
        "format": _CACHE_FORMAT,
        "source_sha256": hashlib.sha256(source.encode()).hexdigest(),
        "compiler": compiler_identity(cmd),
        "flags": flags,
        "casadi": ca.CasadiMeta.version(),
    }
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()


def _library_suffix() -> str:
    if sys.platform == "darwin":
        return ".dylib"
    if sys.platform.startswith(("win", "cygwin")):
        return ".dll"
    return ".so"


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``path`` (a no-op without fcntl)."""
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    with open(path, "a") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
