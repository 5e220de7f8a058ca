"""Schema-agnostic YAML helpers shared by every domain's parser.

Each domain (the robot in :mod:`sphere_ocp.model`, the problem in :mod:`sphere_ocp.ocp`,
the sweep in :mod:`sphere_ocp.sweep`, the catalog in :mod:`sphere_ocp.analysis`) parses
its own section on these; every error is a :class:`~sphere_ocp.errors.ConfigError`
naming the file, the dotted key and what was expected.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from sphere_ocp.errors import ConfigError


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML file whose top level must be a mapping."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", file=str(path))
    try:
        with path.open("r", encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ConfigError(f"not valid YAML ({exc})".replace("\n", " "), file=str(path)) from None
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"expected a mapping of keys at the top level, got {type(data).__name__}",
            file=str(path),
        )
    return dict(data)


def check_keys(
    mapping: Mapping[str, Any],
    allowed: Iterable[str],
    required: Iterable[str] = (),
    *,
    file: str | None = None,
    prefix: str | None = None,
) -> None:
    """Refuse unknown keys and report missing ones, naming the allowed keys."""
    allowed = list(allowed)
    for key in mapping:
        if key not in allowed:
            full = f"{prefix}.{key}" if prefix else str(key)
            raise ConfigError(
                f"unknown key; allowed keys are: {', '.join(allowed)}", file=file, key=full
            )
    for key in required:
        if key not in mapping:
            full = f"{prefix}.{key}" if prefix else key
            raise ConfigError("missing required key", file=file, key=full)


def relocate(exc: ConfigError, file: str, section: str) -> ConfigError:
    """``exc`` placed in ``file`` under ``section`` (unless its key already is there).

    A key ``a`` becomes ``section.a``; a key already starting with ``section`` is kept;
    no key becomes ``section``. The file of ``exc`` wins over ``file`` if it has one.
    """
    key = exc.key
    if not key:
        key = section
    elif not (key == section or key.startswith(section + ".")):
        key = f"{section}.{key}"
    return ConfigError(exc.reason, file=exc.file or file, key=key)


def section(
    data: Mapping[str, Any],
    name: str,
    file: str | None,
    allowed: Iterable[str] | None = None,
) -> dict[str, Any]:
    """The mapping under ``name`` (empty if absent or null), its keys checked against
    ``allowed`` when given."""
    sec = data.get(name) or {}
    if not isinstance(sec, Mapping):
        raise ConfigError(f"expected a mapping, got {type(sec).__name__}", file=file, key=name)
    if allowed is not None:
        check_keys(sec, allowed, file=file, prefix=name)
    return dict(sec)


def relative_path(value: object, base: Path) -> Path:
    """``value`` as a path, relative to ``base`` unless absolute."""
    path = Path(str(value))
    return path if path.is_absolute() else base / path
