"""Result directories written whole: staged beside the target, moved into place at the end.

``solve``, ``paper``, ``inverse`` and ``export-c`` write through :func:`staged_output`
(the one place that knows how), so that a result directory never mixes two runs:

* The target is checked before any work (:func:`check_output_dir`). A regular file,
  a path under a regular file, or a folder where no directory can be made is bad input:
  a :class:`~sphere_ocp.errors.ConfigError` naming it (the CLI's exit 2).
* The run writes into a fresh directory ``.NAME.staging-XXXX/NAME`` beside the target.
* At the end, whether the run succeeded or failed, what it wrote replaces the target
  whole; :data:`~sphere_ocp.schema.RUN_FILE` records the command, ``complete`` or
  ``failed``, and the error. A run that wrote nothing (bad input found late) leaves
  the target as it was.

Replacement policy: a target that does not exist, is empty, or is a result directory
(it holds :data:`~sphere_ocp.schema.RUN_FILE` or :data:`~sphere_ocp.schema.SUMMARY_FILE`)
is replaced. Any other non-empty directory is refused unless ``force`` is given (the
CLI's ``--force``), so that ``--out ~`` cannot delete a home directory.

Sweeps do not come through here: they append their rows in place. ``report`` writes
its two files into an existing directory with :func:`write_text_atomic` semantics.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError

log = logging.getLogger(__name__)

#: Files that make a directory a result of this package (it may be replaced).
RESULT_MARKERS: tuple[str, ...] = (schema.RUN_FILE, schema.SUMMARY_FILE)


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
        Allow replacing a non-empty directory that is not a result.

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
    existing = next(p for p in (target, *target.parents) if p.exists())
    if existing != target and not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot create a directory in {existing} (not writable)",
                          file=str(target), key=key)  # fmt: skip
    return target


def _make_stage(target: Path, key: str) -> tuple[Path, Path]:
    """Create ``.NAME.staging-XXXX/NAME`` beside ``target``; return (holder, work dir)."""
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        holder = Path(tempfile.mkdtemp(prefix=f".{target.name}.staging-", dir=parent))
    except OSError as exc:
        raise ConfigError(f"cannot create a directory in {parent} ({exc.strerror or exc})",
                          file=str(target), key=key) from None  # fmt: skip
    work = holder / target.name
    work.mkdir()
    return holder, work


def _write_run_file(work: Path, command: str, error: str | None) -> None:
    record = {
        "command": command,
        "status": "complete" if error is None else "failed",
        "error": error,
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    (work / schema.RUN_FILE).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")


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
        data["status"] = f"interrupted: {error}"
        path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _move_into_place(work: Path, target: Path) -> None:
    """Replace ``target`` by ``work`` (the old one moved aside first, then deleted)."""
    old: Path | None = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rename(target, old / target.name)
    try:
        os.rename(work, target)
    except OSError:
        if old is not None:
            os.rename(old / target.name, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged_output(
    target: str | Path, command: str, *, key: str = "--out", force: bool = False
) -> Iterator[Stage]:
    """Write a result into a fresh directory and move it to ``target`` at the end.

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
        If ``target`` cannot take a result (checked before the block runs).

    Notes
    -----
    On an exception inside the block, what was written is moved into place too,
    marked failed (:data:`~sphere_ocp.schema.RUN_FILE`, and ``success: false`` in a
    summary that says otherwise), and the exception propagates. If nothing was
    written, the target is left untouched.
    """
    dest = check_output_dir(target, key=key, force=force)
    holder, work = _make_stage(dest, key)
    stage = Stage(work, dest)
    try:
        try:
            yield stage
        except BaseException as exc:
            if any(work.iterdir()):
                _mark_summary_failed(work, exc)
                _write_run_file(work, command, str(exc) or type(exc).__name__)
                _move_into_place(work, dest)
                log.info("moved the failed run's files into %s", dest)
            raise
        _write_run_file(work, command, stage.error)
        _move_into_place(work, dest)
    finally:
        shutil.rmtree(holder, ignore_errors=True)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file beside it and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
