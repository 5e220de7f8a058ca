"""The one C compiler policy of the package: which compiler to run, and who it is.

Both the compile cache (:mod:`sphere_ocp.codegen.cache`) and the standalone C
export's build (:func:`sphere_ocp.export_c.build_export`) find their compiler
with :func:`find_compiler`:

1. an explicit command (the ``preferred`` argument), if one is given;
2. else ``$CC``, if it is set and not blank;
3. else the first of :data:`CANDIDATES` (``cc``, ``gcc``, ``clang``) on ``PATH``.

A command that is asked for (an argument or ``$CC``) is authoritative: if it
cannot be found, the search stops there instead of silently running another
compiler. :func:`compiler_identity` names the compiler that was found (its
resolved path and ``--version`` output) for the compile cache's key.

A compiler run by this package dies with it: :func:`child_dies_with_parent` gives the
``preexec_fn`` that asks Linux to kill the child when its parent dies (a SIGKILL of
the parent included), and a child is killed on any exception in the parent
(``subprocess.run`` does so, Ctrl-C included).
"""

from __future__ import annotations

import ctypes
import os
import shlex
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Callable

__all__ = [
    "CANDIDATES",
    "child_dies_with_parent",
    "compiler_available",
    "compiler_identity",
    "find_compiler",
    "search_description",
]

#: Compilers tried, in this order, when neither an argument nor ``$CC`` names one.
CANDIDATES: tuple[str, ...] = ("cc", "gcc", "clang")

_lock = threading.Lock()
_identities: dict[tuple[str, ...], str] = {}


def _requested(preferred: str | None) -> str | None:
    """The command asked for: ``preferred``, else a non-blank ``$CC``, else None."""
    if preferred is not None and preferred.strip():
        return preferred
    env = os.environ.get("CC", "").strip()
    return env or None


def find_compiler(preferred: str | None = None) -> list[str] | None:
    """Find the C compiler command.

    Parameters
    ----------
    preferred : str, optional
        An explicit compiler command (words split as by a shell, e.g.
        ``"gcc -m64"``). If given, it is the only candidate.

    Returns
    -------
    list of str or None
        The command split into words with its first word resolved to a full
        path (``shutil.which``), or None if no compiler is found.
    """
    requested = _requested(preferred)
    candidates = (requested,) if requested is not None else CANDIDATES
    for cand in candidates:
        words = shlex.split(cand)
        if not words:
            continue
        exe = shutil.which(words[0])
        if exe is not None:
            return [exe, *words[1:]]
    return None


def compiler_available() -> bool:
    """Tell whether a C compiler can be found, by the policy of :func:`find_compiler`.

    Returns
    -------
    bool
        True if ``$CC`` (when set) or else one of ``cc``, ``gcc``, ``clang``
        resolves to an executable file. Whether it actually compiles is only
        known when it is run.
    """
    return find_compiler() is not None


def search_description(preferred: str | None = None) -> str:
    """What :func:`find_compiler` looks for, for messages (``CC='...'`` or the candidates)."""
    if preferred is not None and preferred.strip():
        return f"compiler {preferred!r}"
    requested = _requested(None)
    if requested is not None:
        return f"CC={requested!r}"
    return "CC unset; tried " + ", ".join(CANDIDATES)


def compiler_identity(cmd: list[str]) -> str:
    """Return the compiler's resolved path, extra words and ``--version`` output (memoized).

    Parameters
    ----------
    cmd : list of str
        A command from :func:`find_compiler`.

    Returns
    -------
    str
        Text that changes whenever the compiler behind ``cmd`` does: the
        resolved path tells e.g. gcc-12 from gcc-13 behind the same ``cc``
        symlink, and the version output tells an upgrade in place.
    """
    key = tuple(cmd)
    with _lock:
        known = _identities.get(key)
    if known is not None:
        return known
    try:
        proc = subprocess.run(
            [*cmd, "--version"], capture_output=True, text=True, timeout=60, check=False
        )
        version = f"rc={proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    except (OSError, subprocess.TimeoutExpired) as exc:
        version = f"error: {exc}"
    identity = f"{cmd[0]}\n{os.path.realpath(cmd[0])}\n{shlex.join(cmd[1:])}\n{version}"
    with _lock:
        _identities[key] = identity
    return identity


_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_prctl_fn: list = []


def _prctl():
    """The C library's ``prctl`` on Linux, else None."""
    with _lock:
        if not _prctl_fn:
            fn = None
            if sys.platform.startswith("linux"):
                try:
                    fn = ctypes.CDLL(None, use_errno=True).prctl
                    fn.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong,
                                   ctypes.c_ulong, ctypes.c_ulong]  # fmt: skip
                    fn.restype = ctypes.c_int
                except (OSError, AttributeError):
                    fn = None
            _prctl_fn.append(fn)
        return _prctl_fn[0]


def child_dies_with_parent() -> Callable[[], None] | None:
    """A ``preexec_fn`` for ``subprocess`` that has the child killed when this process
    dies (Linux's ``PR_SET_PDEATHSIG``, SIGKILL); None where there is no such call.

    The signal follows the thread that starts the child: start it from the thread
    that waits for it (as ``subprocess.run`` does).
    """
    prctl = _prctl()
    if prctl is None:
        return None
    parent = os.getpid()

    def preexec() -> None:
        prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the call: go too
            os._exit(1)

    return preexec


def _forget_identities() -> None:
    """Drop the memoized identities (for tests)."""
    with _lock:
        _identities.clear()
