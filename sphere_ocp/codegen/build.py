"""Generate C for CasADi Functions, compile it, cache the library and load it back.

The entry points are :func:`compile_function` (one Function) and
:func:`compile_library` (several Functions in one shared library, one
compiler run). Both return ``casadi.external`` Functions that keep the name,
the input/output names and the sparsity of the originals, and that can be
called inside MX graphs, mapped with ``Function.map`` and differentiated as
far as the derivative functions generated into the library allow.

The derivative functions generated into a library are described in
:mod:`sphere_ocp.codegen.derivatives`, the cache (its key, the checksum beside
every library) in :mod:`sphere_ocp.codegen.cache`, and the compiler's run (its
progress records, a failed compile) in :mod:`sphere_ocp.codegen.compile_run`.

Faults
------
With ``fallback=True`` (what the simulations and the planner pass), faults
do not stop the caller:

* a compiler that fails, or a library that does not load, gives CasADi's
  virtual machine (the original Functions), with one warning per process that
  quotes the compiler's output;
* a cache directory that cannot be created or written (a regular file in its
  place, a read-only directory) gives a private temporary cache, removed when
  the process exits, with one warning; if that fails too, the virtual machine.

With ``fallback=False`` (the default) both raise :class:`~sphere_ocp.errors.CompileError`.
``compile=False`` and a missing compiler give the virtual machine in both modes,
with one warning.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import threading
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from sphere_ocp.codegen.cache import (
    _Build,
    _cache_key,
    _checksum_path,
    _file_lock,
    _forget_bad_entries,
    _load,
    _private_cache,
    _verify,
    _warn_bad_entry,
    default_cache_dir,
)
from sphere_ocp.codegen.compile_run import _build, _quote, _reset_counters
from sphere_ocp.codegen.compiler import (
    _forget_identities,
    find_compiler,
    search_description,
)
from sphere_ocp.codegen.derivatives import (
    _generate_source,
    _normalize_derivatives,
    derivative_names,
)
from sphere_ocp.errors import CompileError

__all__ = ["DEFAULT_OPT_LEVEL", "compile_function", "compile_library"]

_log = logging.getLogger("sphere_ocp.codegen")

# -O1: generated code about as fast as at -O2/-O3, compiled in less time; -O0 code is
# slower (measured: docs/benchmarks.md, "sphere_ocp.codegen.build.DEFAULT_OPT_LEVEL").
DEFAULT_OPT_LEVEL = "-O1"

_C_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_OPT_LEVEL = re.compile(r"^-?O?(0|1|2|3|s|g|z|fast)$")

_lock = threading.Lock()
_state: dict[str, object] = {
    "warned": False,
    "warned_cache": False,
}
_memo: dict[tuple, tuple[tuple[ca.Function, ...], dict[str, ca.Function]]] = {}


def compile_function(
    f: ca.Function,
    *,
    derivatives: int | Sequence[str] = 0,
    opt_level: str | None = None,
    compile: bool = True,
    cache_dir: str | os.PathLike[str] | None = None,
    flags: Sequence[str] = (),
    fallback: bool = False,
) -> ca.Function:
    """Compile one CasADi Function to C and load it as an External.

    Parameters
    ----------
    f : casadi.Function
        Function to compile (SX or MX, anything CasADi can generate C for).
    derivatives : int or sequence of str, default 0
        Derivative functions to generate into the same library: a level
        (0 none, 1 first derivatives, 2 what an exact-Hessian NLP needs; see
        :data:`~sphere_ocp.codegen.derivatives.DERIVATIVE_LEVELS`) or explicit
        prefixes such as ``("jac", "adj1")``.
    opt_level : str or None, default None
        Optimisation flag, e.g. ``"-O2"`` (``"O2"`` and ``"2"`` are accepted).
        None means :data:`DEFAULT_OPT_LEVEL`.
    compile : bool, default True
        If False, return ``f`` unchanged (CasADi's virtual machine) and warn
        once per process.
    cache_dir : path-like or None, default None
        Where libraries are cached; None means :func:`default_cache_dir`.
    flags : sequence of str, default ()
        Extra compiler flags (they enter the cache key).
    fallback : bool, default False
        False: a compiler that fails, a library that does not load or a cache
        that cannot be written raises :class:`~sphere_ocp.errors.CompileError`.
        True: the first two return ``f`` (CasADi's virtual machine) and the
        third compiles into a private temporary cache, each with one warning
        per process that quotes the cause (see the module's docstring). The
        simulations and the planner pass True.

    Returns
    -------
    casadi.Function
        An External with the same name, input/output names and sparsity as
        ``f``; ``f`` itself if compilation is off, no compiler is found, or
        (with ``fallback``) compiling failed.

    Raises
    ------
    CompileError
        Without ``fallback``: the compiler failed (the message carries its
        output), the library did not load, or the cache cannot be written.
    ValueError
        If ``derivatives`` or ``opt_level`` is not understood.
    """
    out = compile_library(
        [f],
        name=f.name(),
        derivatives=derivatives,
        opt_level=opt_level,
        compile=compile,
        cache_dir=cache_dir,
        flags=flags,
        fallback=fallback,
    )
    return out[f.name()]


def compile_library(
    functions: Sequence[ca.Function],
    *,
    name: str,
    derivatives: int | Sequence[str] = 0,
    opt_level: str | None = None,
    compile: bool = True,
    cache_dir: str | os.PathLike[str] | None = None,
    flags: Sequence[str] = (),
    fallback: bool = False,
) -> dict[str, ca.Function]:
    """Compile several CasADi Functions into one shared library with one compiler run.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions to compile; their names must be distinct.
    name : str
        Name of the library: a C identifier, used as prefix of its internal
        symbols and in the cached file name.
    derivatives : int or sequence of str, default 0
        As in :func:`compile_function`, applied to every Function.
    opt_level : str or None, default None
        As in :func:`compile_function`.
    compile : bool, default True
        As in :func:`compile_function`.
    cache_dir : path-like or None, default None
        As in :func:`compile_function`.
    flags : sequence of str, default ()
        As in :func:`compile_function`.
    fallback : bool, default False
        As in :func:`compile_function`.

    Returns
    -------
    dict of str to casadi.Function
        The loaded Functions keyed by their names (the originals if
        compilation is off, no compiler is found, or with ``fallback``
        compiling failed).

    Raises
    ------
    CompileError
        As in :func:`compile_function`.
    ValueError
        If the arguments are inconsistent.
    """
    functions = tuple(functions)
    if not functions:
        raise ValueError("compile_library needs at least one Function")
    for f in functions:
        if not isinstance(f, ca.Function):
            raise ValueError(f"expected casadi.Function, got {type(f).__name__}")
    names = [f.name() for f in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"Function names must be distinct, got {names}")
    if not _C_IDENTIFIER.match(name):
        raise ValueError(f"library name must be a C identifier, got {name!r}")
    specs = _normalize_derivatives(derivatives)
    symbols = names + [d for n in names for d in derivative_names(n, specs)]
    clashes = sorted({sym for sym in symbols if symbols.count(sym) > 1})
    if clashes:
        raise ValueError(f"generated function names would clash in the library: {clashes}")
    opt = _normalize_opt_level(opt_level)
    extra = tuple(str(flag) for flag in flags)

    if not compile:
        _warn_fallback("compile=False was requested")
        return dict(zip(names, functions, strict=True))
    cmd = find_compiler()
    if cmd is None:
        _warn_fallback(f"no C compiler found ({search_description()})")
        return dict(zip(names, functions, strict=True))

    cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    memo_key = (
        tuple(hash(f) for f in functions),
        name,
        specs,
        opt,
        extra,
        tuple(cmd),
        str(cache.resolve()),
        fallback,
    )
    with _lock:
        hit = _memo.get(memo_key)
    if hit is not None:
        _log.debug("in-process memo hit for library %s", name)
        return dict(hit[1])

    source = _generate_source(functions, name, specs)
    compile_flags = [opt, *extra, "-fPIC", "-shared"]
    link_flags = ["-lm"]
    key = _cache_key(source, cmd, compile_flags + link_flags)
    build = _Build(source, cmd, compile_flags, link_flags, name, key)
    originals = dict(zip(names, functions, strict=True))
    try:
        try:
            library = _install(build, cache)
        except OSError as exc:
            if not fallback:
                raise CompileError(
                    f"the compile cache {cache} cannot be used for library {name!r}: {exc} "
                    "(set SPHERE_OCP_CACHE to a writable directory)"
                ) from exc
            private = _private_cache()
            _warn_once(
                "warned_cache",
                f"the compile cache {cache} cannot be used ({exc}); "
                f"compiling into a private temporary cache {private}, removed at exit "
                "(set SPHERE_OCP_CACHE to a writable directory to keep the libraries)",
            )
            try:
                library = _install(build, private)
            except OSError as exc2:
                raise CompileError(f"the private cache {private} failed too: {exc2}") from exc2
        loaded = _load(names, library)
    except CompileError as exc:
        if not fallback:
            raise
        _log.debug("library %s falls back to the virtual machine: %s", name, exc)
        _warn_fallback(_quote(exc))
        loaded = originals
    with _lock:
        # Keeping the originals alive keeps their hashes (object addresses) unique.
        _memo[memo_key] = (functions, loaded)
    return dict(loaded)


def _install(build: _Build, cache: Path) -> Path:
    """Return the path of a verified library for ``build`` in ``cache``, compiling it if needed.

    Raises
    ------
    OSError
        The cache directory cannot be created or written.
    CompileError
        The compiler failed.
    """
    library = build.library(cache)
    problem = _verify(library)
    if problem is None:
        _log.debug("cache hit: %s", library)
        return library
    if problem:
        _warn_bad_entry(library, problem)
    cache.mkdir(parents=True, exist_ok=True)
    if not cache.is_dir():  # mkdir(exist_ok=True) accepts a symlink to a file
        raise NotADirectoryError(f"not a directory: {cache}")
    with _file_lock(cache / f"{build.name}-{build.key}.lock"):
        problem = _verify(library)
        if problem is None:
            _log.debug("cache hit after waiting for another process: %s", library)
            return library
        if problem:  # still bad: nobody rebuilt it meanwhile
            for stale in (library, _checksum_path(library)):
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()
        _build(build, library)
    return library


def _reset_process_state() -> None:
    """Forget the memo, the compile counter and the once-per-process warning (for tests)."""
    with _lock:
        _memo.clear()
        _state["warned"] = False
        _state["warned_cache"] = False
    _forget_identities()
    _reset_counters()
    _forget_bad_entries()


def _warn_once(flag: str, message: str) -> None:
    with _lock:
        if _state[flag]:
            _log.debug("%s", message)
            return
        _state[flag] = True
    _log.warning("%s", message)


def _warn_fallback(reason: str) -> None:
    _warn_once(
        "warned",
        f"{reason}; evaluation falls back to CasADi's virtual machine "
        "(slower, but numerically equivalent)",
    )


def _normalize_opt_level(opt_level: str | None) -> str:
    if opt_level is None:
        return DEFAULT_OPT_LEVEL
    m = _OPT_LEVEL.match(str(opt_level).strip())
    if m is None:
        raise ValueError(f"opt_level must look like '-O0'..'-O3', '-Os', got {opt_level!r}")
    return f"-O{m.group(1)}"
