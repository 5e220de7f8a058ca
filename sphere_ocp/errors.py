"""Exception types shared by every layer of sphere_ocp."""

from __future__ import annotations

from typing import Any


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
        self.file = None if file is None else str(file)
        self.key = key
        self.reason = message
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
