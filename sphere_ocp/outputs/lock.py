"""The lock a run holds on its ``--out`` while it writes there.

An ``fcntl.flock`` on ``.NAME.lock`` beside the target (inside it for a run that
writes in place where the folder is not writable). The kernel releases it when the
process ends, even by SIGKILL; a second run on the same target is refused, naming the
holder's process id (:mod:`sphere_ocp.outputs.staging` says how runs use it).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path

from sphere_ocp.errors import DISK_ERRNOS, ConfigError, OutputWriteError

try:  # POSIX; without it runs on one target are not kept apart
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]


def lock_path(target: str | Path) -> Path:
    """The lock file of a target: ``.NAME.lock`` beside it."""
    target = Path(target)
    return target.parent / f".{target.name}.lock"


def _holder(fd: int) -> str:
    """Who holds the lock on ``fd``, as its file says (``process 123, sphere-ocp sweep``)."""
    for _ in range(25):  # the holder writes its id just after it takes the lock
        text = os.pread(fd, 512, 0).decode("utf-8", "replace").strip()
        if text:
            pid, _, command = text.partition(" ")
            return f"process {pid}" + (f", {command}" if command else "")
        time.sleep(0.02)
    return "a process that has not written its id yet"


def _open_lock(path: Path, target: Path, key: str) -> int:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        if exc.errno in DISK_ERRNOS:
            raise OutputWriteError(
                f"could not write {target}: {exc.strerror} ({path}); nothing was changed",
                target,
            ) from None
        raise ConfigError(f"cannot create the lock file {path} ({exc.strerror or exc})",
                          file=str(target), key=key) from None  # fmt: skip


def _acquire(path: Path, target: Path, key: str) -> int:
    """Lock ``path`` (exclusive, without waiting) and return its descriptor.

    The holder unlinks the file when it is done; a process that locked a file just
    unlinked finds another inode at ``path`` and tries again."""
    while True:
        fd = _open_lock(path, target, key)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = _holder(fd)
            os.close(fd)
            raise ConfigError(
                f"another sphere-ocp run ({who}) is writing there; wait for it to end, "
                "or choose another directory",
                file=str(target),
                key=key,
            ) from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


@contextlib.contextmanager
def output_lock(
    target: str | Path, command: str, *, key: str = "--out", in_place: bool = False
) -> Iterator[Path | None]:
    """Hold the lock of ``target`` for a run (see the module docstring).

    Parameters
    ----------
    target : path-like
        The result directory or file.
    command : str
        What runs (written into the lock file, with the process id, for the message
        another run gets).
    key : str
        The option that named ``target``, for messages.
    in_place : bool
        The run writes into ``target`` itself (``sweep``, ``report``): where its folder
        is not writable, the lock file goes inside ``target``.

    Yields
    ------
    Path or None
        The lock file (None without ``fcntl``).

    Raises
    ------
    ConfigError
        Another run holds the lock (naming its process id), or no lock file can be made.
    """
    if fcntl is None:  # pragma: no cover - Windows
        yield None
        return
    target = Path(target)
    path = lock_path(target)
    if in_place and target.is_dir() and not os.access(target.parent, os.W_OK | os.X_OK):
        path = target / ".sphere-ocp.lock"
    fd = _acquire(path, target, key)
    try:
        with contextlib.suppress(OSError):  # the id is for messages only
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()} sphere-ocp {command}\n".encode(), 0)
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # while it is held: no other process holds this inode
        os.close(fd)
