"""A ``PATH`` on which the only C compiler is called ``gcc`` (no ``cc``, no ``clang``).

The directory holds symlinks to the real gcc and the binutils it and the
export's build run (``as``, ``ld``, ``ar``), so the compiler policy can be
tested on a machine that has ``cc``. Symlinks, not permissions: the tests may
run as root, for whom ``chmod`` hides nothing.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

TOOLS = ("gcc", "as", "ld", "ar")


def gcc_only_path(directory: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Make ``directory`` the whole ``PATH``, holding gcc and its tools only; unset ``CC``.

    Skips the test if the machine has no gcc (or one of its tools).
    """
    found = {tool: shutil.which(tool) for tool in TOOLS}
    missing = [tool for tool, path in found.items() if path is None]
    if missing:
        pytest.skip(f"needs {', '.join(missing)} on PATH")
    directory.mkdir(parents=True, exist_ok=True)
    for tool, path in found.items():
        assert path is not None
        (directory / tool).symlink_to(os.path.realpath(path))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(directory))
    assert shutil.which("cc") is None and shutil.which("clang") is None
    return directory / "gcc"
