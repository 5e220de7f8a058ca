"""What identifies a sweep's point and its stored row: settings, point keys and checksums.

A point's result is determined by the sweep's *settings* and the point's axis values.
The settings are a flat mapping of dotted names to text (``"discretisation.N": "60"``,
``"reference.file": "sha256:..."``, ``"sphere_ocp source": "..."``), so that a
difference can be named; :func:`point_hash` digests them with the point's values.
Every row of ``results.csv`` carries that hash and a checksum of its own cells
(:func:`row_checksum`), so a row cut mid-write, or one of another sweep, is told
apart from a finished row of this one.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SOURCE_SETTING = "sphere_ocp source"
"""The setting holding :func:`source_hash` (the version number stays 0.1.0 across changes)."""

_DIGITS = 32  # hex digits kept of a SHA-256 (128 bits)


def digest(data: bytes) -> str:
    """A short SHA-256 hex digest of ``data``."""
    return hashlib.sha256(data).hexdigest()[:_DIGITS]


def file_digest(path: str | Path) -> str:
    """``"sha256:<digest>"`` of a file's bytes, or ``"missing: PATH"`` if it is not a file."""
    p = Path(path)
    if not p.is_file():
        return f"missing: {p}"
    return f"sha256:{digest(p.read_bytes())}"


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """A digest of the installed package's ``.py`` files (names and bytes), once per process.

    Unlike the version number it changes with every edit of the code, so results computed
    by another version of the code are not taken for this one's.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:_DIGITS]


def _text(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def flatten(data: Any, prefix: str = "") -> dict[str, str]:
    """A nested mapping as dotted names to JSON text; lists stay one value.

    ``{"a": {"b": 1}, "c": [1, 2]}`` gives ``{"a.b": "1", "c": "[1, 2]"}``; an empty
    mapping under a name is kept as ``"{}"``.
    """
    if isinstance(data, Mapping) and (data or not prefix):
        out: dict[str, str] = {}
        for k, v in data.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: _text(data)}


def settings_digest(settings: Mapping[str, str]) -> str:
    """One digest of all the settings."""
    return digest(_text(dict(settings)).encode())


def point_hash(settings: Mapping[str, str], values: tuple[tuple[str, float], ...]) -> str:
    """The key of one point: its settings and its axis values, digested."""
    vals = [[n, repr(float(v))] for n, v in values]
    return digest(_text({"settings": dict(settings), "values": vals}).encode())


def _cell(value: Any) -> str:
    # what csv writes for a value (None as an empty cell)
    return "" if value is None else str(value)


def row_checksum(row: Mapping[Any, Any], skip: str) -> str:
    """A checksum of a row's non-empty cells (not of column ``skip``, which holds it).

    Empty cells are left out, so a row keeps its checksum when the table gains
    columns; it is the same for the row written and the row read back as text.
    """
    cells = {str(k): _cell(v) for k, v in row.items() if k != skip and _cell(v) != ""}
    return digest(_text(cells).encode())


def differing(old: Mapping[str, str], new: Mapping[str, str]) -> list[str]:
    """The names whose values differ between two settings (or are in one only), sorted."""
    return sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
