"""Result directories written whole: staged beside the target, swapped into place at the end.

``solve``, ``paper``, ``inverse``, ``export-c`` and ``size`` write through
:func:`staged_output` (the one place that knows how), so that a result directory never
mixes two runs and is never torn:

* The target is checked before any work (:func:`check_output_dir`). A regular file,
  a path under a regular file, or a folder where no directory can be made is bad input:
  a :class:`~sphere_ocp.errors.ConfigError` naming it (the CLI's exit 2).
* The run holds a lock on the target
  (:func:`~sphere_ocp.outputs.lock.output_lock`): an ``fcntl.flock`` on ``.NAME.lock``
  beside it, which the kernel releases however the run ends (SIGKILL
  included). A second run on the same target is refused (``ConfigError``, naming the
  holder's process id).
* Holding the lock, the run removes what killed runs left beside the target
  (``.NAME.staging-XXXXXXXX``, ``.NAME.old-XXXXXXXX``): their owners are gone, or they
  would hold the lock.
* The run writes into a fresh directory ``.NAME.staging-XXXXXXXX/NAME`` beside the target.
* At the end, what it wrote is synced to disk and swapped with the target in one step
  (:func:`exchange`: Linux's ``renameat2(RENAME_EXCHANGE)``). Where the OS or the file
  system has no such call, the old target is first renamed aside into
  ``.NAME.old-XXXXXXXX/NAME`` and the new one renamed into place; a run killed between
  the two renames leaves no target, and the next run on it puts the old one back.

What is at the target afterwards:

* A run that finishes, or whose computation fails (a failed solve that still writes
  its files, or an exception from the computation), replaces the target whole;
  :data:`~sphere_ocp.schema.RUN_FILE` records the command, ``complete`` or ``failed``,
  and the error. A run that wrote nothing (bad input found late) leaves the target as
  it was.
* A run whose *write* fails (an ``OSError``: a full disk, a file size limit, an I/O
  error) or that is interrupted (Ctrl-C, a kill) leaves the target as it was: the
  previous result, or nothing. ``OSError`` becomes :class:`OutputWriteError` and Ctrl-C
  :class:`Interrupted`, each with one line that says what was kept.

Replacement policy: a target that does not exist, is empty, or is a result directory
(it holds :data:`~sphere_ocp.schema.RUN_FILE` or :data:`~sphere_ocp.schema.SUMMARY_FILE`)
is replaced. Any other non-empty directory is refused unless ``force`` is given (the
CLI's ``--force``), so that ``--out ~`` cannot delete a home directory.

Sweeps do not come through here: they append their rows in place, under the same
:func:`output_lock`. ``report`` writes its two files into an existing directory, each
with :func:`write_text_atomic` or :func:`atomic_path`.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import logging
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sphere_ocp import schema
from sphere_ocp.errors import DISK_ERRNOS, ConfigError, OutputWriteError
from sphere_ocp.interrupts import sigint_held
from sphere_ocp.outputs.lock import output_lock

try:  # POSIX; without it runs on one target are not kept apart
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

#: Files that make a directory a result of this package (it may be replaced).
RESULT_MARKERS: tuple[str, ...] = (schema.RUN_FILE, schema.SUMMARY_FILE)

_RENAME_EXCHANGE = 2  # linux/fs.h
_AT_FDCWD = -100  # fcntl.h


class Interrupted(KeyboardInterrupt):
    """Ctrl-C while a result was written; ``kept`` says what is at the target now."""

    def __init__(self, kept: str):
        super().__init__(kept)
        self.kept = kept


@dataclass
class Stage:
    """The directory a staged run writes into.

    Attributes
    ----------
    path : Path
        Where to write; its name is the target's.
    target : Path
        Where the result goes at the end.
    error : str or None
        Set it when the run failed without an exception (a failed solve that still
        writes its files): :data:`~sphere_ocp.schema.RUN_FILE` then says ``failed``.
    """

    path: Path
    target: Path
    error: str | None = None


# ------------------------------------------------------------------ checking the target
def _blocking_file(path: Path) -> Path | None:
    """The first part of ``path`` (itself included) that exists and is not a directory."""
    for part in (*reversed(path.parents), path):
        if part.exists() and not part.is_dir():
            return part
    return None


def is_result_dir(path: str | Path) -> bool:
    """True if ``path`` is a directory holding one of :data:`RESULT_MARKERS`."""
    p = Path(path)
    return p.is_dir() and any((p / m).is_file() for m in RESULT_MARKERS)


def check_output_dir(path: str | Path, *, key: str = "--out", force: bool = False) -> Path:
    """Check that a result can be written to ``path`` (and replace what is there).

    Parameters
    ----------
    path : path-like
        The target directory.
    key : str
        The option that named it, for the message.
    force : bool
        Allow replacing a non-empty directory that is not a result (a command that
        writes in place, such as ``sweep``, passes True: it deletes nothing of others).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        Naming ``path`` (or the regular file in its way) and what was expected.
    """
    target = Path(path)
    try:
        return _check(target, key, force)
    except OSError as exc:  # e.g. a folder on the way that this user may not enter
        raise ConfigError(f"cannot check the directory ({exc.strerror or exc}: {exc.filename})",
                          file=str(target), key=key) from None  # fmt: skip


def _check(target: Path, key: str, force: bool) -> Path:
    blocking = _blocking_file(target)
    if blocking == target:
        raise ConfigError("is a regular file; expected a directory (or a new name)",
                          file=str(target), key=key)  # fmt: skip
    if blocking is not None:
        raise ConfigError(f"cannot make a directory under the regular file {blocking}",
                          file=str(target), key=key)  # fmt: skip
    if target.is_dir():
        if not os.access(target, os.W_OK | os.X_OK):
            raise ConfigError("the directory is not writable", file=str(target), key=key)
        if not force and any(target.iterdir()) and not is_result_dir(target):
            raise ConfigError(
                "the directory is not empty and is not a result of sphere-ocp; choose "
                "another directory, or pass --force to replace it",
                file=str(target),
                key=key,
            )
    _check_creatable(target, key)
    return target


def _check_creatable(target: Path, key: str) -> None:
    existing = next(p for p in (target, *target.parents) if p.exists())
    if existing != target and not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot create a directory in {existing} (not writable)",
                          file=str(target), key=key)  # fmt: skip


def check_output_file(path: str | Path, *, key: str = "--out") -> Path:
    """Check that a file can be written at ``path`` (replacing a file there).

    Raises
    ------
    ConfigError
        ``path`` is a directory, lies under a regular file, or its folder cannot be
        created or written.
    """
    target = Path(path)
    try:
        if target.is_dir():
            raise ConfigError("is a directory; expected a file name", file=str(target), key=key)
        blocking = _blocking_file(target.parent)
        if blocking is not None:
            raise ConfigError(f"cannot make a directory under the regular file {blocking}",
                              file=str(target), key=key)  # fmt: skip
        folder = target.parent
        if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
            raise ConfigError(f"the directory {folder} is not writable", file=str(target),
                              key=key)  # fmt: skip
        _check_creatable(folder, key)
    except OSError as exc:
        raise ConfigError(f"cannot check the file ({exc.strerror or exc}: {exc.filename})",
                          file=str(target), key=key) from None  # fmt: skip
    return target


# ------------------------------------------------------------------ leftovers of killed runs
def _leftover_pattern(target: Path) -> re.Pattern[str]:
    # tempfile.mkdtemp's names: the prefix, then 8 of [a-z0-9_]
    return re.compile(rf"\.{re.escape(target.name)}\.(staging|old)-[a-z0-9_]{{8}}")


def remove_leftovers(target: str | Path) -> list[Path]:
    """Remove the staging and old directories that killed runs left beside ``target``.

    Call it holding :func:`output_lock` on ``target``: no live run then owns them
    (without ``fcntl`` there is no lock, and nothing is removed). An old result that a
    run killed between its two renames left aside (the fallback of :func:`exchange`) is
    put back first, if nothing is at ``target``.

    Returns
    -------
    list of Path
        The directories removed.
    """
    target = Path(target)
    if fcntl is None:  # pragma: no cover - without the lock, a live run's could go too
        return []
    pattern = _leftover_pattern(target)
    try:
        names = sorted(p for p in target.parent.iterdir() if pattern.fullmatch(p.name))
    except OSError:
        return []
    found = [p for p in names if p.is_dir() and not p.is_symlink()]
    for p in found:
        kept = p / target.name
        if p.name.startswith(f".{target.name}.old-") and not os.path.lexists(target):
            if is_result_dir(kept):
                os.rename(kept, target)
                log.warning("put back the previous result %s, which a run killed while "
                            "replacing it had moved aside", target)  # fmt: skip
        shutil.rmtree(p, ignore_errors=True)
    if found:
        log.info("removed %d directories that killed runs left beside %s", len(found), target)
    return found


# ------------------------------------------------------------------ the swap
_renameat2_fn: list = []


def _renameat2():
    """glibc's ``renameat2``, or None (not Linux, or a C library without it)."""
    if not _renameat2_fn:
        fn = None
        if sys.platform.startswith("linux"):
            try:
                fn = ctypes.CDLL(None, use_errno=True).renameat2
                fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                               ctypes.c_uint]  # fmt: skip
                fn.restype = ctypes.c_int
            except (OSError, AttributeError):
                fn = None
        _renameat2_fn.append(fn)
    return _renameat2_fn[0]


def exchange(a: str | Path, b: str | Path) -> bool:
    """Swap the paths ``a`` and ``b`` in one step (``renameat2(RENAME_EXCHANGE)``).

    Returns
    -------
    bool
        True if swapped; False where the OS, its C library or the file system has no
        such call (nothing is changed then, and the caller falls back to two renames).

    Raises
    ------
    OSError
        The call exists and failed.
    """
    fn = _renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a), None, str(b))


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EBADF, errno.ENOTSUP):  # cannot be synced
            raise
    finally:
        os.close(fd)


def _sync_tree(root: Path) -> None:
    """Every file and directory under ``root`` on disk, so that the swap never shows a
    result whose bytes are not there yet (after a power cut)."""
    for folder, _, files in os.walk(root):
        for name in files:
            p = Path(folder, name)
            if not p.is_symlink():
                _fsync(p)
        _fsync(Path(folder))


def _move_into_place(work: Path, target: Path) -> None:
    """Put ``work`` at ``target``: a swap where the OS has one, else two renames."""
    _sync_tree(work)
    if not os.path.lexists(target):
        os.rename(work, target)
    elif not exchange(work, target):  # the old result is at ``work`` after a swap
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rename(target, old / target.name)
        try:
            os.rename(work, target)
        except BaseException:
            os.rename(old / target.name, target)
            raise
        shutil.rmtree(old, ignore_errors=True)
    with contextlib.suppress(OSError):
        _fsync(target.parent)


# ------------------------------------------------------------------ staged runs
def _make_stage(target: Path, key: str) -> tuple[Path, Path]:
    """Create ``.NAME.staging-XXXX/NAME`` beside ``target``; return (holder, work dir)."""
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        holder = Path(tempfile.mkdtemp(prefix=f".{target.name}.staging-", dir=parent))
    except OSError as exc:
        if exc.errno in DISK_ERRNOS:
            raise
        raise ConfigError(f"cannot create a directory in {parent} ({exc.strerror or exc})",
                          file=str(target), key=key) from None  # fmt: skip
    work = holder / target.name
    try:
        work.mkdir()
    except BaseException:
        shutil.rmtree(holder, ignore_errors=True)
        raise
    return holder, work


def _write_run_file(work: Path, command: str, error: str | None) -> None:
    record = {
        "command": command,
        "status": "complete" if error is None else "failed",
        "error": error,
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    (work / schema.RUN_FILE).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")


def _why(error: BaseException) -> str:
    return str(error) or type(error).__name__


def _mark_summary_failed(work: Path, error: BaseException) -> None:
    """A summary that a failed run left saying success true is set to false."""
    path = work / schema.SUMMARY_FILE
    if not path.is_file():
        return
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if isinstance(data, dict) and data.get("success") is not False:
        data["success"] = False
        data["status"] = f"interrupted: {_why(error)}"
        path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _kept(target: Path, before: bool, what: str = "result") -> str:
    """What is at ``target`` after a run that did not write it."""
    if before:
        return f"the previous {what} at {target} is kept"
    return f"nothing was written to {target}"


def _shown(path: object, work: Path | None, target: Path) -> str:
    """A path of an error, with the staging directory (gone by then) shown as ``target``."""
    text = os.fsdecode(path) if isinstance(path, (str, bytes, os.PathLike)) else str(path)
    if work is not None and text.startswith(str(work)):
        return str(target) + text[len(str(work)) :]
    return text


def write_error(
    exc: OSError, target: Path, kept: str, *, work: Path | None = None
) -> OutputWriteError:
    """The :class:`OutputWriteError` of ``exc``: what failed, where, and what was kept."""
    where = f" ({_shown(exc.filename, work, target)})" if exc.filename else ""
    return OutputWriteError(
        f"could not write {target}: {exc.strerror or exc}{where}; {kept}", target
    )


def _commit(work: Path, dest: Path, command: str, error: str | None) -> None:
    """Record the run and swap it into place; a Ctrl-C meanwhile is raised after it."""
    with sigint_held() as got:
        _write_run_file(work, command, error)
        _move_into_place(work, dest)
    if got:
        raise Interrupted(f"the new result at {dest} was written whole first")


@contextlib.contextmanager
def write_errors(target: str | Path, kept: str, *, work: Path | None = None) -> Iterator[None]:
    """Turn an ``OSError`` into :class:`OutputWriteError` and Ctrl-C into
    :class:`Interrupted`, both saying ``kept`` (what is at ``target`` now).

    Parameters
    ----------
    target : path-like
        What was being written.
    kept : str
        What is there now, e.g. ``"the previous result at out/p is kept"``.
    work : Path, optional
        A staging directory that stands for ``target`` in error messages.
    """
    target = Path(target)
    try:
        yield
    except (Interrupted, OutputWriteError):
        raise
    except KeyboardInterrupt:
        raise Interrupted(kept) from None
    except OSError as exc:
        raise write_error(exc, target, kept, work=work) from None


@contextlib.contextmanager
def staged_output(
    target: str | Path, command: str, *, key: str = "--out", force: bool = False
) -> Iterator[Stage]:
    """Write a result into a fresh directory and swap it to ``target`` at the end.

    Parameters
    ----------
    target : path-like
        The result directory.
    command : str
        What is writing (recorded in :data:`~sphere_ocp.schema.RUN_FILE`).
    key : str
        The option that named ``target``, for messages.
    force : bool
        See :func:`check_output_dir`.

    Yields
    ------
    Stage
        Its ``path`` is the directory to write into (named as ``target``).

    Raises
    ------
    ConfigError
        If ``target`` cannot take a result, or another run holds it (checked before
        the block runs).
    OutputWriteError
        An ``OSError`` in the block or while moving into place: ``target`` is as it was.
    Interrupted
        Ctrl-C in the block: ``target`` is as it was.

    Notes
    -----
    On any other exception inside the block (a failed computation), what was written
    is moved into place too, marked failed (:data:`~sphere_ocp.schema.RUN_FILE`, and
    ``success: false`` in a summary that says otherwise), and the exception propagates.
    If nothing was written, the target is left untouched.
    """
    dest = check_output_dir(target, key=key, force=force)
    with output_lock(dest, command, key=key):
        holder: Path | None = None
        try:
            with write_errors(dest, f"nothing was changed at {dest}"):
                remove_leftovers(dest)
                holder, work = _make_stage(dest, key)
            with write_errors(dest, _kept(dest, os.path.lexists(dest)), work=work):
                stage = Stage(work, dest)
                try:
                    yield stage
                except (OSError, OutputWriteError, KeyboardInterrupt):
                    raise  # a failed write or an interrupt: nothing moves
                except BaseException as exc:
                    _fail(work, dest, command, exc)
                    raise
                _commit(work, dest, command, stage.error)
        finally:
            if holder is not None:
                shutil.rmtree(holder, ignore_errors=True)


def _fail(work: Path, dest: Path, command: str, exc: BaseException) -> None:
    """A failed computation: what it wrote goes into place, marked failed."""
    if any(work.iterdir()):
        _mark_summary_failed(work, exc)
        _commit(work, dest, command, _why(exc))
        log.info("moved the failed run's files into %s", dest)


# ------------------------------------------------------------------ single files
def _umask() -> int:
    """This process's umask (read from /proc where it can be, without changing it)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _like_a_new_file(path: str | Path) -> None:
    """Give a file from ``mkstemp`` (mode 0600) the mode ``open`` would have given it."""
    os.chmod(path, 0o666 & ~_umask())


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary name beside ``path`` (with its suffix) to write to: renamed to
    ``path`` at the end, removed on any exception (a previous file at ``path`` is then
    as it was). Wrap it in :func:`write_errors` for the CLI's messages."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _like_a_new_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file beside it and a rename (the
    file gets the mode a plain ``open`` would give it: 0644 under the usual umask)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path
