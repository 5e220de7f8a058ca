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
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import threading

__all__ = [
    "CANDIDATES",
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


def _forget_identities() -> None:
    """Drop the memoized identities (for tests)."""
    with _lock:
        _identities.clear()
