"""The one place where YAML files become validated, frozen dataclasses.

Every error raised here is a :class:`~sphere_ocp.errors.ConfigError` naming
the file, the (dotted) key and what was expected.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import ROBOT_KEYS, RobotParams

_REQUIRED_ROBOT_KEYS = ("r", "l", "L1", "m1", "m2", "m3", "J_B1", "J_B2", "J_B3")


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


def robot_from_mapping(
    data: Mapping[str, Any], *, file: str | None = None, prefix: str | None = None
) -> RobotParams:
    """Build :class:`RobotParams` from a mapping with the YAML keys.

    ``L2`` is accepted only when it equals ``l`` (the paper's L2 is the
    distance from the shell centre to a wheel's centre of gravity).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"expected a mapping of robot parameters, got {type(data).__name__}",
            file=file,
            key=prefix,
        )
    check_keys(data, (*ROBOT_KEYS, "L2"), _REQUIRED_ROBOT_KEYS, file=file, prefix=prefix)
    kwargs = {k: v for k, v in data.items() if k != "L2"}
    try:
        params = RobotParams(**kwargs)
    except ConfigError as exc:
        raise exc.located(file=file, key_prefix=prefix) from None
    if "L2" in data:
        key = f"{prefix}.L2" if prefix else "L2"
        l2 = data["L2"]
        if isinstance(l2, bool) or not isinstance(l2, (int, float)):
            raise ConfigError(f"expected a number, got {l2!r}", file=file, key=key)
        if abs(float(l2) - params.l) > 1e-12 * max(1.0, params.l):
            raise ConfigError(
                f"L2 is the distance to the wheel's centre of gravity and must equal l "
                f"({params.l!r}); got {l2!r}",
                file=file,
                key=key,
            )
    return params


def load_robot(path: str | Path) -> RobotParams:
    """Read a robot file (keys as :class:`RobotParams` fields)."""
    data = read_yaml_mapping(path)
    return robot_from_mapping(data, file=str(path))
