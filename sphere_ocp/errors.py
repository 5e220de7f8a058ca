"""Exception types shared by every layer of sphere_ocp."""

from __future__ import annotations

import errno
import reprlib
from pathlib import Path
from typing import Any

MESSAGE_LIMIT = 1000
"""The most characters a :class:`ConfigError`'s reason keeps (a longer one is cut)."""
KEY_LIMIT = 200
"""The most characters of a key a :class:`ConfigError` names (a key comes from the file)."""


class _ShortRepr(reprlib.Repr):
    """``reprlib`` limits, and no decimal string of a huge integer (Python refuses to
    make one past 4300 digits, and it would be long anyway)."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel = 3
        self.maxlist = self.maxtuple = self.maxset = self.maxdict = 6
        self.maxstring = self.maxother = 60
        self.maxlong = 40

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() <= 128:
            return super().repr_int(x, level)
        digits = int(x.bit_length() * 0.30102999566398) + 1  # exact, or one too many
        if digits > 20_000:  # not worth a power of ten that large
            return f"<an integer of about {digits} digits>"
        if abs(x) < 10 ** (digits - 1):
            digits -= 1
        return f"<an integer of {digits} digits>"


_SHORT_REPR = _ShortRepr()


def shown(value: object, limit: int = 80) -> str:
    """A repr of ``value`` for a message: at most ``limit`` characters, and bounded work
    whatever ``value`` holds (a deep or huge structure shows only its first items)."""
    return _cut(_SHORT_REPR.repr(value), limit)


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


class SphereOcpError(Exception):
    """Base class of every error raised on purpose by sphere_ocp."""

    partial: Any = None
    """What a run had computed before it failed, where it keeps it (e.g. a paper run's
    samples up to a singularity), else None."""


class ConfigError(SphereOcpError, ValueError):
    """Bad input: names the file, the key and what was expected.

    Parameters
    ----------
    message : str
        What was expected (and what was found).
    file : str or None
        The file the value came from, if any.
    key : str or None
        The dotted key inside the file, if any.
    """

    def __init__(self, message: str, file: str | None = None, key: str | None = None):
        # The key and the message may quote the file's content: both are capped.
        self.file = None if file is None else str(file)
        self.key = None if key is None else _cut(str(key), KEY_LIMIT)
        self.reason = _cut(str(message), MESSAGE_LIMIT)
        key = self.key
        message = self.reason
        where = []
        if self.file:
            where.append(self.file)
        if key:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)

    def located(self, file: str | None = None, key_prefix: str | None = None) -> ConfigError:
        """Return a copy of this error placed in ``file`` under ``key_prefix``."""
        key = self.key
        if key_prefix:
            key = f"{key_prefix}.{key}" if key else key_prefix
        return ConfigError(self.reason, file=file or self.file, key=key)


class SingularityError(SphereOcpError, ArithmeticError):
    """A motion reached a singularity of the coordinates in use."""


class CompileError(SphereOcpError, RuntimeError):
    """The C compiler failed; the message carries the compiler's output."""


#: errno values of a disk that cannot take the write (named in :class:`OutputWriteError`).
DISK_ERRNOS = frozenset(
    e for e in (errno.ENOSPC, errno.EFBIG, errno.EIO, getattr(errno, "EDQUOT", None),
                errno.EROFS) if e is not None
)  # fmt: skip


class OutputWriteError(SphereOcpError):
    """Writing a result failed (an ``OSError``: a full disk, a size limit, an I/O error).

    The message says what failed and what is at the target now (the previous result,
    or nothing); the CLI prints it as one line and exits 1.

    Attributes
    ----------
    target : Path
        The result directory or file that was to be written.
    """

    def __init__(self, message: str, target: str | Path):
        super().__init__(message)
        self.target = Path(target)
